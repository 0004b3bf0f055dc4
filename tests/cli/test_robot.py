"""``hredm robot serve`` and ``hredm robot goto`` as separate processes talking over Zenoh on loopback."""

import signal
import subprocess
import sys
import time

import pytest

from tests.execution.helpers import free_port

HREDM = [sys.executable, "-c", "from hredm.cli.main import run; run()"]


@pytest.fixture
def robot_process():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    process = subprocess.Popen(
        [*HREDM, "robot", "serve", "--listen", endpoint, "--speedup", "40"],
        stderr=subprocess.PIPE,
        text=True,
    )
    line = process.stderr.readline()
    assert "robot serving NavigateToPose on" in line, line
    yield endpoint, process
    process.send_signal(signal.SIGTERM)
    assert process.wait(10) == 0
    assert "robot stopped" in process.stderr.read()


def goto(*args):
    return subprocess.run([*HREDM, "robot", "goto", *args], capture_output=True, text=True, timeout=60)


def test_goals_from_another_process_reach_the_served_robot(robot_process):
    endpoint, _ = robot_process
    started = time.monotonic()
    result = goto("study", "--connect", endpoint)
    assert result.returncode == 0, result.stderr
    assert "goal study (4.70, 6.40) accepted" in result.stdout
    assert "m to go" in result.stdout  # feedback while driving
    assert "study: succeeded at (4.7" in result.stdout
    assert time.monotonic() - started < 20  # simulated time runs faster than real time
    back = goto("home", "--connect", endpoint)  # the robot continues from where it is
    assert back.returncode == 0 and "home: succeeded" in back.stdout


def test_an_unknown_place_is_refused_before_anything_is_sent(robot_process):
    endpoint, _ = robot_process
    result = goto("garden", "--connect", endpoint)
    assert result.returncode == 1
    assert "error: unknown place 'garden'; expected one of home" in result.stderr


def test_goto_without_a_robot_times_out_with_a_clear_error():
    result = goto("kitchen", "--connect", f"tcp/127.0.0.1:{free_port()}", "--timeout", "1")
    assert result.returncode == 1
    assert result.stderr.strip().endswith(
        "error: goal kitchen not accepted: the robot did not answer the goal: nothing on the bus answered "
        "'navigate_to_pose/_action/send_goal' within 1 s"
    )


def test_serve_on_a_taken_port_is_a_clear_error():
    port = free_port()
    import socket

    with socket.socket() as busy:
        busy.bind(("127.0.0.1", port))
        busy.listen()
        result = subprocess.run(
            [*HREDM, "robot", "serve", "--listen", f"tcp/127.0.0.1:{port}"], capture_output=True, text=True, timeout=30
        )
    assert result.returncode == 1 and "error: cannot open the bus" in result.stderr
