"""The console's voice check in a real browser: Debian's Chromium with a fake microphone that plays real yeses
(Google Speech Commands clips from /work/shared/data/speech_dev, with silence between them, written to a WAV file
in the test's temporary folder), against ``hredm serve``. The recorder asks for each take in turn, records 2 s of
the microphone, sends it as a WAV file, redoes the last take when asked, runs the check and shows the verdict;
canceling keeps nothing.

Skipped where Chromium, Playwright or the recordings are missing.
"""

import io
import json
import time
import urllib.error
import urllib.request
import wave
from pathlib import Path

import numpy as np
import pytest

from hredm.memory.store import Memory
from hredm.voice.hearing import read_wav
from tests.service.test_console_a11y import VIEWPORTS, api, axe_violations, connect
from tests.service.test_console_browser import ARTIFACTS, CHROMIUM, TOKEN, service, wait_for, write_y4m

SPEECH = Path("/work/shared/data/speech_dev")
pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium)"),
    pytest.mark.skipif(not (SPEECH / "yes").is_dir(), reason="no /work/shared/data/speech_dev here"),
]
__all__ = ["service"]  # the fixture, shared with the console's other browser tests
TAKES = 13


def fake_microphone(path: Path) -> Path:
    """Real yeses, each followed by 0.8 s of silence: what Chromium's fake microphone plays, over and over."""
    parts = []
    for clip in sorted((SPEECH / "yes").glob("*.wav"))[:6]:
        parts += [read_wav(clip), np.zeros(12_800, np.int16)]
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16_000)
        w.writeframes(np.concatenate(parts).astype("<i2").tobytes())
    return path


@pytest.fixture
def browser(tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    args = [
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--use-fake-ui-for-media-stream",
        "--use-fake-device-for-media-stream",
        f"--use-file-for-fake-video-capture={write_y4m(tmp_path / 'face.y4m')}",
        f"--use-file-for-fake-audio-capture={fake_microphone(tmp_path / 'yeses.wav')}",
        "--autoplay-policy=no-user-gesture-required",
    ]
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=args, headless=True)
        yield browser
        browser.close()


def text(page, selector):
    return page.text_content(selector) or ""


def record(page, expected):
    """Press Record and wait for the take to be recorded and sent (``expected`` takes now)."""
    page.click("#voice-record")
    wait_for(page, f"document.getElementById('voice-check-count').textContent === '{expected} of {TAKES}'", 15_000)


def test_the_recorder_sends_the_microphones_takes_and_shows_the_verdict(service, browser, tmp_path):
    user = api(service, "POST", "/api/users", {"display_name": "Ann", "answering": {"channels": ["voice", "buttons"]}})
    page = browser.new_page(viewport=VIEWPORTS["desktop"])
    connect(page, service)
    assert "Voice check: not done yet." in text(page, "#user-channels")
    assert page.is_hidden("#voice-recorder")
    page.click("#voice-check")
    wait_for(page, "!document.getElementById('voice-recorder').hidden")
    assert page.get_attribute("#voice-check", "aria-expanded") == "true"
    assert page.evaluate("() => document.activeElement.id") == "voice-record"  # the focus goes to the recorder
    assert "Record take 1 of 13: Say “yes”" in text(page, "#voice-record")
    assert page.get_attribute("#voice-run", "aria-disabled") == "true"
    for n in range(1, 4):
        record(page, n)
    assert "Say “yes”" in text(page, "#voice-record")  # take 4 of 13
    page.click("#voice-redo")  # the third take again
    wait_for(page, f"document.getElementById('voice-check-count').textContent === '2 of {TAKES}'")
    wait_for(page, "document.getElementById('voice-check-say').textContent.includes('record it again')")
    for n in range(3, 6):
        record(page, n)
    assert "Record take 6 of 13: Say “no”" in text(page, "#voice-record")
    for n in range(6, 11):
        record(page, n)
    assert "Say another word" in text(page, "#voice-record")
    for n in range(11, TAKES + 1):
        record(page, n)
    assert page.get_attribute("#voice-record", "aria-disabled") == "true"
    assert page.get_attribute("#voice-run", "aria-disabled") == "false"
    assert axe_violations(page) == []
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "voice-check-recorder.png"), full_page=True)
    page.check("#voice-keep")
    page.click("#voice-run")
    wait_for(page, "document.getElementById('voice-check-result').textContent.includes('only channel')", 60_000)
    result = text(page, "#voice-check-result")
    kept = api(service, "GET", f"/api/users/{user['id']}")["voice_check"]
    assert kept is not None and kept["takes"] == {"yes": 5, "no": 5, "other": 3} and kept["kept_recordings"]
    verdict = "can be" if kept["only_channel"] else "should not be"
    assert f"Voice {verdict} this user's only channel" in result
    assert "At the usual setting: yes heard" in result and "The recordings were kept" in result
    wait_for(page, "document.getElementById('user-channels').textContent.includes('Voice check (')")
    assert f"voice {verdict} this user's only channel" in text(page, "#user-channels")
    assert page.is_hidden("#voice-recorder") and page.evaluate("() => document.activeElement.id") == "voice-check"
    assert axe_violations(page) == []
    page.screenshot(path=str(ARTIFACTS / "voice-check-verdict.png"), full_page=True)
    # what was sent is the fake microphone: 2 s WAV files of 16 kHz mono 16-bit, with speech in each
    memory = Memory(tmp_path / "memory.db", migrate=False)
    try:
        takes = memory.voice_takes(user["id"])
    finally:
        memory.close()
    assert [label for label, _ in takes] == ["yes"] * 5 + ["no"] * 5 + ["other"] * 3
    for _, wav in takes:
        with wave.open(io.BytesIO(wav)) as w:
            assert (w.getframerate(), w.getnchannels(), w.getsampwidth(), w.getnframes()) == (16_000, 1, 2, 32_000)
            samples = np.frombuffer(w.readframes(32_000), "<i2").astype(np.float64)
        assert np.abs(samples).max() > 1000  # a yes of the fake microphone, not silence


def test_canceling_the_recorder_keeps_nothing(service, browser):
    user = api(service, "POST", "/api/users", {"display_name": "Bo"})
    page = browser.new_page(viewport=VIEWPORTS["phone"])
    connect(page, service)
    page.click("#voice-check")
    wait_for(page, "!document.getElementById('voice-recorder').hidden")
    record(page, 1)
    # the page's own upload function sends a take as the recorder does (what the service holds now: 2 yes)
    held = page.evaluate(
        "async (id) => (await uploadTake(id, 'yes', wavOf(new Float32Array(16000).fill(0.1)))).takes", user["id"]
    )
    assert held == {"yes": 2, "no": 0, "other": 0}
    for selector in ("#voice-check", "#voice-record", "#voice-redo", "#voice-cancel", "#voice-run"):
        width, height = page.eval_on_selector(selector, "e => [e.offsetWidth, e.offsetHeight]")
        assert width >= 44 and height >= 44, (selector, width, height)
    assert page.evaluate("() => document.documentElement.scrollWidth") <= VIEWPORTS["phone"]["width"] + 1
    page.click("#voice-cancel")
    wait_for(page, "document.getElementById('voice-check-result').textContent.includes('nothing was kept')")
    assert page.is_hidden("#voice-recorder") and page.evaluate("() => document.activeElement.id") == "voice-check"
    # the service discarded the takes: a check now has none to run on
    deadline = time.monotonic() + 10  # the console discards them as it closes the recorder
    path = f"/api/users/{user['id']}/voice-check"
    while "has 0 yes takes and 0 no takes" not in (answer := refusal(service, path)):
        assert time.monotonic() < deadline, answer
        time.sleep(0.1)
    assert answer.startswith("409")
    assert api(service, "GET", f"/api/users/{user['id']}")["voice_check"] is None


def refusal(url, path):
    """A POST of ``{}`` that the service refuses: ``"status: detail"``."""
    request = urllib.request.Request(
        f"{url}{path}",
        method="POST",
        data=b"{}",
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    try:
        urllib.request.urlopen(request, timeout=10)
    except urllib.error.HTTPError as error:
        return f"{error.code}: {json.loads(error.read())['detail']}"
    raise AssertionError("the check ran")
