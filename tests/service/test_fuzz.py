"""Property-based fuzzing of the API from its own OpenAPI document (Schemathesis), against a real ``hredm serve``
on loopback, with the token and without it: no answer may be a server error or break the documented schema.

Bounded for CI (``HREDM_FUZZ_EXAMPLES`` examples per operation, 8 by default); ``make fuzz`` runs a longer one.
"""

import json
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from schemathesis.specs.openapi.checks import positive_data_acceptance  # noqa: E402

# A voice check's take is a WAV file (audio/wav): sent as the bytes Schemathesis makes for any binary body. No
# schema can say what a WAV file is, so the bytes it makes are "schema-valid" and answered 422 (not a WAV file):
# its check that schema-valid data is accepted does not apply to such a body. Every other check does (real takes
# are in test_voice_check_api.py).
schemathesis.serializer.alias("audio/wav", "application/octet-stream")
FILE_BODIES = ("audio/wav",)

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
    # Real data for the fuzzer to find: a user (whose id it may guess or not) and the shipped catalogs; and, per
    # operation, fresh real ids (see ``seeds``).
    post(url, "/api/users", {"display_name": "Ann"})
    SERVICE["url"] = url
    yield schemathesis.openapi.from_url(f"{url}/openapi.json")
    process.terminate()
    process.wait(10)
    assert process.returncode in (0, -15), process.stderr.read()


SERVICE: dict[str, str] = {}


def post(url, path, body):
    request = urllib.request.Request(
        f"{url}{path}",
        data=json.dumps(body).encode(),
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.loads(response.read())


def get(url, path):
    request = urllib.request.Request(f"{url}{path}", headers={"Authorization": f"Bearer {TOKEN}"})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.loads(response.read())


def seeds() -> dict[str, str]:
    """Real ids for the path parameters: a user with a live session, and a study with an enrolled participant.
    Made afresh for each operation, so that one operation's DELETE or stop leaves the next one real ids too.
    (Schemathesis alone guesses ids, and the operations that need one only ever answered 404.)"""
    url = SERVICE["url"]
    user = post(url, "/api/users", {"display_name": "Seeded"})
    session = post(url, "/api/sessions", {"user_id": user["id"]})
    # one declined proposal: a stored model, so that its export exists
    post(url, f"/api/sessions/{session['id']}/emotion", {"emotion": "sadness"})
    deadline = time.monotonic() + 10
    while (asked := get(url, f"/api/sessions/{session['id']}")["proposal"]) is None:
        assert time.monotonic() < deadline, "the seeded session made no proposal"
        time.sleep(0.05)
    post(url, f"/api/sessions/{session['id']}/consent", {"accept": False, "proposal": asked})
    study = post(url, "/api/studies", {"name": "seeded", "conditions": ["hredm", "random"], "episodes": 1})
    participant = post(url, f"/api/studies/{study['id']}/participants", {"consent": True})
    return {
        "user_id": user["id"],
        "session_id": str(session["id"]),
        "study_id": study["id"],
        "participant": participant["user_id"],
        "name": "simulation",
    }


FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), database=None)


def fuzz_operation(operation, label, real, reached, figures, failures, headers, check):
    """``EXAMPLES`` cases of one operation (its own function, so the Hypothesis test binds this operation's names)."""

    @given(case=operation.as_strategy())
    @FUZZ
    def run(case):
        figures["cases"] += 1
        if real and figures["cases"] % 2:  # every other case names real things
            for name in case.path_parameters:
                # a study's participant is a user too (whose model a blinded study keeps from view: a 409)
                participant = "/participants/" in case.path or figures["cases"] % 4 == 1
                key = "participant" if name == "user_id" and participant else name
                case.path_parameters[name] = real.get(key, case.path_parameters[name])
            if case.query and "catalog" in case.query:
                case.query["catalog"] = "simulation"
        try:
            excluded = [positive_data_acceptance] if case.media_type in FILE_BODIES else []
            response = case.call_and_validate(headers=headers, excluded_checks=excluded)
        except Exception as exc:  # a failed check: keep going, report all
            failures.append(f"{case.method} {case.formatted_path}: {str(exc).splitlines()[0][:200]}")
            return
        if response.status_code >= 500:
            figures["server errors"] += 1
        if label in reached and response.status_code != 404:
            reached[label] = True
        if check is not None:
            check(case, response, failures)

    run()


def fuzz(schema, headers, check=None):
    """Every operation, ``EXAMPLES`` generated cases each, every Schemathesis check on every answer; the figures.

    (Schemathesis's pytest plugin does not load under this pytest, so the cases are drawn with Hypothesis here.)
    """

    figures = {"operations": 0, "cases": 0, "server errors": 0}
    failures = []
    reached: dict[str, bool] = {}  # per operation with path parameters: did a case get past the 404?
    for result in schema.get_all_operations():
        operation = result.ok()
        figures["operations"] += 1
        label = f"{operation.method.upper()} {operation.path}"
        real = seeds() if "{" in operation.path and headers else {}
        if real:
            reached[label] = False

        fuzz_operation(operation, label, real, reached, figures, failures, headers, check)
    figures["operations reached with real ids"] = sum(reached.values())
    print(figures)
    never = sorted(label for label, ok in reached.items() if not ok)
    return figures, failures + [f"{label}: only ever 404" for label in never]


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


def test_every_path_answers_an_undeclared_method_with_405_and_its_own_methods(api_schema):
    """Schemathesis' ST205, which its fuzzing phase (this test's) does not send: for every path of the document, a
    method it does not declare is a 405 whose ``Allow`` names exactly the methods the document gives that path
    (the study routes once leaked ``/api/studies/{id}``'s DELETE onto ``/api/studies/conditions``)."""
    url = SERVICE["url"]
    wrong = []
    for path, item in api_schema.raw_schema["paths"].items():
        declared = {m.upper() for m in item if m in ("get", "put", "post", "delete", "patch")}
        concrete = path.replace("{user_id}", "u-0000000000").replace("{session_id}", "1")
        concrete = concrete.replace("{study_id}", "s-0000000000").replace("{name}", "simulation")
        for method in sorted({"GET", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"} - declared):
            request = urllib.request.Request(f"{url}{concrete}", method=method, data=b"{}" if method != "GET" else None)
            request.add_header("Authorization", f"Bearer {TOKEN}")
            request.add_header("Content-Type", "application/json")
            try:
                urllib.request.urlopen(request, timeout=5)
                wrong.append(f"{method} {path}: answered 2xx")
            except urllib.error.HTTPError as error:
                allow = {m.strip() for m in (error.headers.get("Allow") or "").split(",") if m.strip()}
                if error.code != 405 or allow - {"HEAD"} != declared:
                    wrong.append(f"{method} {path}: {error.code}, Allow {sorted(allow)} (declared {sorted(declared)})")
    assert wrong == []
