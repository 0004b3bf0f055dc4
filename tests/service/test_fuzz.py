"""Property-based fuzzing of the API from its own OpenAPI document (Schemathesis), against a real ``hredm serve``
on loopback, with the token and without it: no answer may be a server error or break the documented schema.

Bounded for CI (``HREDM_FUZZ_EXAMPLES`` examples per operation, 8 by default); ``make fuzz`` runs a longer one.
"""

import os
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402

TOKEN = "fuzz-token-0123456789abcdef"
EXAMPLES = int(os.environ.get("HREDM_FUZZ_EXAMPLES", "8"))


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    port = free_port()
    db = tmp_path_factory.mktemp("fuzz") / "memory.db"
    # Unauthenticated cases are answered at once (no growing delay) so that the run stays short; the limit and
    # the delay themselves are tested in test_security.py.
    env = {**os.environ, "HREDM_API_TOKEN": TOKEN, "HREDM_AUTH_FAILURE_DELAY": "0", "HREDM_SPEEDUP": "50"}
    command = [sys.executable, "-c", "from hredm.cli.main import run; run()", "serve", "--port", str(port)]
    process = subprocess.Popen([*command, "--db", str(db)], env=env, stderr=subprocess.PIPE, text=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            urllib.request.urlopen(f"{url}/health", timeout=1)
            break
        except OSError:
            if time.monotonic() > deadline or process.poll() is not None:
                process.kill()
                pytest.fail(f"the service did not start: {process.stderr.read()}")
            time.sleep(0.2)
    # Real data for the fuzzer to find: a user (whose id it may guess or not) and the shipped catalogs.
    request = urllib.request.Request(
        f"{url}/api/users",
        data=b'{"display_name": "Ann"}',
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    urllib.request.urlopen(request, timeout=5)
    yield schemathesis.openapi.from_url(f"{url}/openapi.json")
    process.terminate()
    process.wait(10)
    assert process.returncode in (0, -15), process.stderr.read()


FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), database=None)


def fuzz(schema, headers, check=None):
    """Every operation, ``EXAMPLES`` generated cases each, every Schemathesis check on every answer; the figures.

    (Schemathesis's pytest plugin does not load under this pytest, so the cases are drawn with Hypothesis here.)
    """
    from hypothesis import given

    figures = {"operations": 0, "cases": 0, "server errors": 0}
    failures = []
    for result in schema.get_all_operations():
        operation = result.ok()
        figures["operations"] += 1

        @given(case=operation.as_strategy())
        @FUZZ
        def run(case):
            figures["cases"] += 1
            try:
                response = case.call_and_validate(headers=headers)
            except Exception as exc:  # a failed check: keep going, report all
                failures.append(f"{case.method} {case.formatted_path}: {str(exc).splitlines()[0][:200]}")
                return
            if response.status_code >= 500:
                figures["server errors"] += 1
            if check is not None:
                check(case, response, failures)

        run()
    print(figures)
    return figures, failures


def test_with_the_token_no_server_error_and_every_answer_as_documented(api_schema):
    figures, failures = fuzz(api_schema, {"Authorization": f"Bearer {TOKEN}"})
    assert figures["operations"] >= 19 and figures["server errors"] == 0
    assert failures == []


def test_without_the_token_every_data_operation_is_refused_as_documented(api_schema):
    def refused(case, response, failures):
        if case.path.startswith("/api/") and response.status_code not in (401, 429):
            failures.append(f"{case.method} {case.formatted_path}: {response.status_code} without a token")

    figures, failures = fuzz(api_schema, {}, refused)
    assert figures["server errors"] == 0
    assert failures == []
