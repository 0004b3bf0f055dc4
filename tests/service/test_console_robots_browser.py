"""The console's robots panel, in Debian's Chromium driven by Playwright: ``hredm serve --robot-router`` in a
process of its own, a Zenoh router in this one, and ``hredm robot serve --name r1`` behind it. The panel lists the
robot; a caregiver sets its camera topic (kept, and shown again after a reload), a malformed one is refused with
the service's reason and the saved one stays, and an empty one puts the service's default back.

Skipped where Chromium or Playwright is missing.
"""

import os
import subprocess
import time
import urllib.request

import pytest

from tests.execution.helpers import free_port
from tests.execution.test_router import router
from tests.service.test_console_browser import CHROMIUM, launch, wait_for, write_y4m
from tests.service.test_console_robot_camera_browser import HREDM, TOKEN

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium)")


@pytest.fixture
def fleet_service(tmp_path):
    port = free_port()
    log = open(tmp_path / "processes.log", "w")  # noqa: SIM115 - closed at the end
    with router() as endpoint:
        robot = subprocess.Popen([*HREDM, "robot", "serve", "--connect", endpoint, "--name", "r1"], stderr=log)
        env = {**os.environ, "HREDM_API_TOKEN": TOKEN}
        command = [*HREDM, "serve", "--port", str(port), "--db", str(tmp_path / "memory.db")]
        service = subprocess.Popen([*command, "--robot-router", endpoint, "--robot-camera"], env=env, stderr=log)
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 30
        while True:
            try:
                request = urllib.request.Request(f"{url}/api/robots", headers={"Authorization": f"Bearer {TOKEN}"})
                if b'"r1"' in urllib.request.urlopen(request, timeout=1).read():
                    break
            except OSError:
                pass
            assert time.monotonic() < deadline, (tmp_path / "processes.log").read_text()
            time.sleep(0.2)
        try:
            yield url
        finally:
            for process in (service, robot):
                process.terminate()
                process.wait(15)
            log.close()


def test_the_console_sets_a_robots_camera_topic(fleet_service, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    url = fleet_service
    row = "#robots tr[data-robot='r1']"
    with sync_api.sync_playwright() as playwright:
        browser = launch(playwright, write_y4m(tmp_path / "unused.y4m", seconds=0.5))
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1100})
            page.goto(f"{url}/#token={TOKEN}")
            wait_for(page, "document.getElementById('status').textContent === 'connected'")
            assert page.is_visible("#robots-panel")
            assert page.text_content(f"{row} td:nth-child(2)") == "online"
            field = f"{row} input"
            assert page.input_value(field) == "" and page.get_attribute(field, "placeholder") == (
                "camera/image_raw/compressed"
            )
            page.fill(field, "head_camera/image_raw/compressed")
            page.press(field, "Enter")
            wait_for(page, "document.getElementById('robots-message').textContent.includes('head_camera')")
            assert page.evaluate("() => document.activeElement.dataset.robot") == "r1"  # the focus stays
            page.fill(field, "/not a topic")
            page.focus(f"{row} button")
            page.keyboard.press("Enter")  # from the keyboard: the focus stays on the button through the request
            wait_for(page, "document.getElementById('robots-message').textContent.includes('not saved')")
            assert "422" in page.text_content("#robots-message")
            assert page.get_attribute("#robots-message", "class") == "error"
            assert page.evaluate("() => document.activeElement.tagName") == "BUTTON"
            page.reload()  # what the service kept, not what the page last showed
            wait_for(page, "document.getElementById('status').textContent === 'connected'")
            assert page.input_value(field) == "head_camera/image_raw/compressed"
            page.fill(field, "")
            page.click(f"{row} button")
            wait_for(page, "document.getElementById('robots-message').textContent.includes(\"service's default\")")
            assert page.input_value(field) == ""
            page.focus("#robots-refresh")
            page.keyboard.press("Enter")
            wait_for(page, "document.getElementById('robots-message').textContent === '1 robot(s)'")
            assert page.evaluate("() => document.activeElement.id") == "robots-refresh"
        finally:
            browser.close()


def test_typing_and_pressing_keys_in_the_robots_panel_never_answers_a_proposal(fleet_service, tmp_path):
    from tests.service.test_console_a11y import api

    sync_api = pytest.importorskip("playwright.sync_api")
    url = fleet_service
    user = api(url, "POST", "/api/users", {"display_name": "Ann", "answering": {"channels": ["switch", "buttons"]}})
    session = api(url, "POST", "/api/sessions", {"user_id": user["id"]})  # driving r1
    with sync_api.sync_playwright() as playwright:
        browser = launch(playwright, write_y4m(tmp_path / "unused.y4m", seconds=0.5))
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1100})
            page.goto(f"{url}/#token={TOKEN}")
            wait_for(page, "document.getElementById('stop').ariaDisabled !== 'true'")
            api(url, "POST", f"/api/sessions/{session['id']}/emotion", {"emotion": "sadness"})
            wait_for(page, "document.getElementById('accept').ariaDisabled !== 'true'", timeout=20_000)
            field, save = "#robots tr[data-robot='r1'] input", "#robots tr[data-robot='r1'] button"
            page.click(field)
            page.keyboard.type("yes y n  Y")  # a caregiver typing while the proposal is open
            page.keyboard.press("Enter")  # saves the topic (refused: not a topic), answers nothing
            for control in (save, "#robots-refresh"):
                page.focus(control)
                for key in ("Enter", " ", "y", "Enter"):  # a switch user's presses on every control
                    page.keyboard.press(key)
            time.sleep(1.0)
            now = api(url, "GET", f"/api/sessions/{session['id']}")
            assert now["asking"] is not None and now["proposal"] is not None  # still open: nobody said yes
            assert api(url, "GET", f"/api/interactions?user_id={user['id']}") == []
        finally:
            browser.close()
