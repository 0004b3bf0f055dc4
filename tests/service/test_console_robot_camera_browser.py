"""The console on the robot's own camera, in Debian's Chromium driven by Playwright: ``hredm robot serve --camera``
(the tests' synthetic face video) in a process of its own, ``hredm serve --robot … --robot-camera`` in another; the
console starts a "camera on the robot" session, boxes the face the robot sees (its own camera stays off), says the
camera is live, says it is silent while the robot is frozen (SIGSTOP), and live again when it wakes.

Skipped where Chromium or Playwright is missing.
"""

import os
import signal
import subprocess
import sys
import time
import urllib.request

import pytest

from tests.execution.helpers import free_port
from tests.perception.videos import head_frames, write_video
from tests.service.test_console_browser import CHROMIUM, launch, wait_for, write_y4m

TOKEN = "browser-test-token"
HREDM = [sys.executable, "-c", "from hredm.cli.main import run; run()"]

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="Chromium is not installed (apt-get install chromium)")


@pytest.fixture
def robot_and_service(tmp_path):
    video = write_video(tmp_path / "face.avi", head_frames("still", seconds=2.0))
    endpoint, port = f"tcp/127.0.0.1:{free_port()}", free_port()
    log = open(tmp_path / "processes.log", "w")  # noqa: SIM115 - closed at the end
    robot = subprocess.Popen(
        [*HREDM, "robot", "serve", "--listen", endpoint, "--camera", video, "--camera-fps", "15"], stderr=log
    )
    env = {**os.environ, "HREDM_API_TOKEN": TOKEN, "HREDM_ZOOMS": "1"}
    command = [*HREDM, "serve", "--port", str(port), "--db", str(tmp_path / "memory.db"), "--robot", endpoint]
    service = subprocess.Popen([*command, "--robot-camera"], env=env, stderr=log)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while True:
        try:
            urllib.request.urlopen(f"{url}/health", timeout=1)
            break
        except OSError:
            assert time.monotonic() < deadline, (tmp_path / "processes.log").read_text()
            time.sleep(0.2)
    try:
        yield url, robot
    finally:
        robot.send_signal(signal.SIGCONT)
        for process in (service, robot):
            process.terminate()
            process.wait(15)
        log.close()


def test_the_console_follows_the_robots_camera_and_says_when_it_is_silent(robot_and_service, tmp_path):
    sync_api = pytest.importorskip("playwright.sync_api")
    url, robot = robot_and_service
    with sync_api.sync_playwright() as playwright:
        browser = launch(playwright, write_y4m(tmp_path / "unused.y4m", seconds=0.5))
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 1100})
            page.goto(f"{url}/#token={TOKEN}")
            wait_for(page, "document.getElementById('status').textContent === 'connected'")
            page.fill("#new-user-name", "Ann")
            page.click("#create-user")
            wait_for(page, "document.querySelectorAll('#user-select option').length === 1")
            page.select_option("#mode", "robot-camera")
            assert page.is_visible("#camera-topic")
            page.click("#start")
            wait_for(page, "/^[0-9]+ face/.test(document.getElementById('faces').textContent)", timeout=60_000)
            wait_for(page, "document.getElementById('camera-state').textContent.endsWith(': live')", timeout=20_000)
            assert "camera/image_raw/compressed" in page.text_content("#camera-state")
            assert page.evaluate("() => document.getElementById('video').srcObject === null")  # its own camera off
            robot.send_signal(signal.SIGSTOP)  # the robot freezes: its camera falls silent
            wait_for(page, "document.getElementById('camera-state').textContent.includes('silent')", timeout=15_000)
            assert page.get_attribute("#camera-state", "class") == "error"
            robot.send_signal(signal.SIGCONT)
            wait_for(page, "document.getElementById('camera-state').textContent.endsWith(': live')", timeout=20_000)
        finally:
            browser.close()
