#!/usr/bin/env bash
# A longer Schemathesis run than the test suite's: every operation of the running service's own OpenAPI document,
# every check, with the token. Loopback only; the service and its database are temporary.
# Usage: tools/fuzz_api.sh [EXAMPLES_PER_OPERATION [SEED]]   (from the repository root, with .venv installed)
# The defaults are the settings the conformance issue measured with: 30 examples, seed 1, one worker.
set -euo pipefail
examples="${1:-30}"
seed="${2:-1}"
dir="$(mktemp -d)"
port="$(.venv/bin/python -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
token="fuzz-token-$(.venv/bin/python -c 'import secrets; print(secrets.token_hex(8))')"
HREDM_API_TOKEN="$token" HREDM_AUTH_FAILURE_DELAY=0 HREDM_SPEEDUP=50 \
    .venv/bin/hredm serve --port "$port" --db "$dir/memory.db" 2>"$dir/serve.log" &
server=$!
trap 'kill $server 2>/dev/null; rm -rf "$dir"' EXIT
for _ in $(seq 1 100); do curl -sf "http://127.0.0.1:$port/health" >/dev/null && break; sleep 0.2; done
# A voice check's take is a WAV file (audio/wav, tools/fuzz_hooks.py): no schema can say what one is, so bytes
# Schemathesis calls schema-valid are rightly refused (422): that operation runs every check but that one (as in
# tests/service/test_fuzz.py); every other operation runs every check.
takes="/api/users/{user_id}/voice-check/takes"
st() { PYTHONPATH=. SCHEMATHESIS_HOOKS=tools.fuzz_hooks .venv/bin/st run "http://127.0.0.1:$port/openapi.json" \
    --checks all --max-examples "$examples" --seed "$seed" --workers 1 --header "Authorization: Bearer $token" \
    --no-color "$@"; }
status=0
st --exclude-path "$takes" || status=$?
st --include-path "$takes" --exclude-checks positive_data_acceptance || status=$?
exit $status
