"""``hredm robot serve`` and ``hredm robot goto`` as separate processes talking over Zenoh on loopback."""

import contextlib
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.execution.helpers import free_port
from tests.execution.test_router import wait_for
from tests.service.test_robot_stops import robot_process as slow_robot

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


# -- stops: Ctrl-C and SIGTERM keep cancelling until the robot answers ---------------------------------------------

NOT_ANSWERING = "robot not answering; still cancelling — press Ctrl-C again to leave it running"


class Goto:
    """``hredm robot goto`` in a process of its own, its output in files (read while it runs)."""

    def __init__(self, tmp_path, place, endpoint):
        self.out, self.err = tmp_path / "goto.out", tmp_path / "goto.err"
        with open(self.out, "w") as out, open(self.err, "w") as err:
            command = [*HREDM, "robot", "goto", place, "--connect", endpoint, "--timeout", "2"]
            self.process = subprocess.Popen(command, stdout=out, stderr=err, text=True)

    def stdout(self):
        return self.out.read_text()

    def stderr(self):
        return self.err.read_text()

    def clean(self):
        """No traceback, no abort, no stop given up."""
        said = self.stderr()
        return not any(bad in said for bad in ("Traceback", "FATAL", "could not stop the robot"))


@contextlib.contextmanager
def driving_goto(tmp_path):
    """A slow robot in a process of its own, and goto driving it (accepted, moving); yields (goto, robot, watch)."""
    with slow_robot(tmp_path) as (endpoint, robot, watch):
        goto = Goto(tmp_path, "study", endpoint)
        try:
            wait_for(lambda: "accepted" in goto.stdout(), timeout=30)
            wait_for(watch.moving, timeout=15)
            yield goto, robot, watch
        finally:
            if goto.process.poll() is None:
                goto.process.kill()
                goto.process.wait(10)


def test_ctrl_c_cancels_the_goal_on_a_robot_that_answers(tmp_path):
    with driving_goto(tmp_path) as (goto, _, watch):
        goto.process.send_signal(signal.SIGINT)
        assert goto.process.wait(15) == 2  # the goal did not succeed: it was canceled
        wait_for(watch.still, timeout=5)
        assert watch.canceled() and "study: canceled" in goto.stdout() and goto.clean()
        assert "stopping: cancelling the goal on the robot" in goto.stderr() and NOT_ANSWERING not in goto.stderr()


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_ctrl_c_keeps_cancelling_a_robot_frozen_for_30_s_until_the_cancel_reaches_it(tmp_path):
    with driving_goto(tmp_path) as (goto, robot, watch):
        os.kill(robot.pid, signal.SIGSTOP)  # unreachable: no answer, no report (the bus drops its link meanwhile)
        frozen = time.monotonic()
        goto.process.send_signal(signal.SIGINT)
        wait_for(lambda: NOT_ANSWERING in goto.stderr(), timeout=10)
        time.sleep(max(0.0, 30.0 - (time.monotonic() - frozen)))
        assert goto.process.poll() is None  # after 30 s it is still cancelling (it gave up at about 10 s)
        os.kill(robot.pid, signal.SIGCONT)  # it wakes, and would drive on: the cancel reaches it
        assert goto.process.wait(30) == 2
        wait_for(lambda: watch.canceled() and watch.still(), timeout=10)
        assert "study: canceled" in goto.stdout() and goto.clean()


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_a_second_ctrl_c_leaves_the_goal_running_with_a_warning_and_exit_3(tmp_path):
    with driving_goto(tmp_path) as (goto, robot, _):
        os.kill(robot.pid, signal.SIGSTOP)
        goto.process.send_signal(signal.SIGINT)
        wait_for(lambda: NOT_ANSWERING in goto.stderr(), timeout=10)
        goto.process.send_signal(signal.SIGINT)
        left = time.monotonic()
        assert goto.process.wait(30) == 3
        assert time.monotonic() - left < 15  # even if the bus cannot close cleanly with its peer frozen
        said = goto.stderr()
        assert "WARNING: the robot never answered the cancel" in said and "MAY STILL BE RUNNING" in said
        assert "Traceback" not in said and "FATAL" not in said and "still trying" not in said
        # (Whether it drives on when it wakes depends on cancels already on their way to it: it "may" run.)


@pytest.mark.skipif(not hasattr(signal, "SIGSTOP"), reason="needs SIGSTOP")
def test_sigterm_keeps_cancelling_however_often_it_comes(tmp_path):
    with driving_goto(tmp_path) as (goto, robot, watch):
        os.kill(robot.pid, signal.SIGSTOP)
        goto.process.send_signal(signal.SIGTERM)
        wait_for(lambda: "robot not answering; still cancelling" in goto.stderr(), timeout=10)
        goto.process.send_signal(signal.SIGTERM)  # a process manager's again: still cancelling, until it kills it
        time.sleep(3.0)
        assert goto.process.poll() is None
        os.kill(robot.pid, signal.SIGCONT)
        assert goto.process.wait(30) == 2
        wait_for(lambda: watch.canceled() and watch.still(), timeout=10)
        assert "study: canceled" in goto.stdout() and goto.clean()
