"""Schemathesis hooks for tools/fuzz_api.sh (SCHEMATHESIS_HOOKS=tools.fuzz_hooks): a voice check's take is a WAV
file (audio/wav), sent as the bytes Schemathesis makes for any binary body, as tests/service/test_fuzz.py does."""

import schemathesis

schemathesis.serializer.alias("audio/wav", "application/octet-stream")
