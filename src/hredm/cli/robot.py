"""``hredm robot``: the simulated robot behind the Zenoh bus, and a client that sends it goals."""

from __future__ import annotations

import logging
import math
import os
import signal
import threading
import time
from pathlib import Path

import typer

from hredm.cli._errors import reports_errors
from hredm.errors import BusError, ConfigError
from hredm.execution.bus.action_server import RobotServer
from hredm.execution.bus.keys import robot_prefix
from hredm.execution.bus.navigator import BusNavigator
from hredm.execution.bus.session import DEFAULT_ENDPOINT, BusConfig, open_session
from hredm.execution.house import Pose, load_house
from hredm.execution.speech import default_speaker
from hredm.execution.tasks import TaskResult

app = typer.Typer(help="The robot on the Zenoh bus (ROS 2 messages).", no_args_is_help=True)
EXIT_FAILED = 2  # the goal did not succeed
EXIT_LEFT_RUNNING = 3  # a second Ctrl-C left a goal the robot never answered the cancel of: it may still run
NOT_ANSWERING = 1.0  # seconds without an answer to the cancel before goto says the robot is not answering
SAY_AGAIN = 15.0  # seconds between those notes while it goes on


@app.command("serve")
@reports_errors
def serve(
    listen: list[str] = typer.Option(
        [], "--listen", help=f"Endpoint(s) to listen on [{DEFAULT_ENDPOINT} unless --connect is given]."
    ),
    connect: list[str] = typer.Option([], "--connect", help="Endpoint(s) to connect to (a Zenoh router)."),
    name: str | None = typer.Option(
        None, "--name", help="The robot's name on a router network, also its ROS namespace (not with --prefix)."
    ),
    prefix: str = typer.Option("", "--prefix", help="The robot's ROS namespace (its keys' prefix)."),
    nav2: str = typer.Option("jazzy", "--nav2", help="NavigateToPose's result layout to answer in: jazzy or humble."),
    ros_transport: str = typer.Option(
        "bridge", "--ros-transport", help="Keys of zenoh-bridge-ros2dds (bridge) or of rmw_zenoh (no bridge)."
    ),
    domain_id: int = typer.Option(0, "--domain-id", help="ROS domain id, with --ros-transport rmw_zenoh."),
    map_file: Path | None = typer.Option(None, "--map", help="Your own map_server YAML (default: the shipped house)."),
    places_file: Path | None = typer.Option(None, "--places", help="Your own places file (with --map)."),
    speedup: float = typer.Option(10.0, "--speedup", help="Simulated seconds per real second."),
    tls_root_ca: str | None = typer.Option(None, "--tls-root-ca", help="CA certificate to trust for tls/ endpoints."),
    user: str | None = typer.Option(None, "--user", help="Bus user; the password is HREDM_BUS_PASSWORD."),
    camera: str | None = typer.Option(
        None, "--camera", help="Publish a camera: a video file, an image or a folder of images (looped)."
    ),
    camera_topic: str = typer.Option(
        "camera/image_raw/compressed",
        "--camera-topic",
        help="The camera's topic: ending in compressed, CompressedImage (JPEG); otherwise Image (rgb8).",
    ),
    camera_fps: float | None = typer.Option(
        None, "--camera-fps", help="Frames a second (default: the video's own, 15 for images)."
    ),
) -> None:
    """Run the simulated robot behind the bus until stopped (Ctrl-C or SIGTERM).

    Example (through a router): hredm robot serve --connect tcp/127.0.0.1:7447 --name robot1
    """
    if name is not None and prefix:
        raise ConfigError("--name sets the namespace (NAME); give --name or --prefix, not both")
    if name is not None:
        prefix = robot_prefix(name)
    house = load_house(map_file, places_file)
    if not listen and not connect:
        listen = [DEFAULT_ENDPOINT]
    config = BusConfig(
        listen=tuple(listen),
        connect=tuple(connect),
        prefix=prefix,
        mode="client" if connect and not listen else "peer",
        ros_transport=ros_transport,
        domain_id=domain_id,
        tls_root_ca=tls_root_ca,
        user=user,
        password=_password(user),
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with open_session(config) as session:
        server = RobotServer(session, config, house, default_speaker(), speedup=speedup, name=name, layout=nav2)
        eye = None
        if camera is not None:
            from hredm.execution.bus.camera import CameraPublisher

            try:
                eye = CameraPublisher(session, config, camera, camera_topic, camera_fps)
            except BaseException:
                server.close()
                raise
            typer.echo(f"camera: {camera} on {camera_topic!r} at {eye.fps:g} frames/s", err=True)
        typer.echo(
            f"robot serving NavigateToPose on {', '.join(listen or connect)} (namespace {prefix!r}); stop with Ctrl-C",
            err=True,
        )
        try:
            server.serve(stop)
        finally:
            if eye is not None:
                eye.close()
            server.close()
    typer.echo("robot stopped", err=True)


@app.command("goto")
@reports_errors
def goto(
    place: str = typer.Argument(..., help="A place of the house (home, kitchen, dining_table, ...)."),
    connect: list[str] = typer.Option([DEFAULT_ENDPOINT], "--connect", help="Endpoint(s) of the robot or a router."),
    prefix: str = typer.Option("", "--prefix", help="Key prefix of the robot."),
    name: str | None = typer.Option(None, "--name", help="The robot's name on a router network (not with --prefix)."),
    places_file: Path | None = typer.Option(None, "--places", help="The places file the robot uses."),
    map_file: Path | None = typer.Option(None, "--map", help="The map the places belong to."),
    timeout: float = typer.Option(5.0, "--timeout", help="Seconds to wait for the robot to answer."),
    ros_transport: str = typer.Option(
        "bridge", "--ros-transport", help="Keys of zenoh-bridge-ros2dds (bridge) or of rmw_zenoh (no bridge)."
    ),
    domain_id: int = typer.Option(0, "--domain-id", help="ROS domain id, with --ros-transport rmw_zenoh."),
    tls_root_ca: str | None = typer.Option(None, "--tls-root-ca", help="CA certificate to trust for tls/ endpoints."),
    user: str | None = typer.Option(None, "--user", help="Bus user; the password is HREDM_BUS_PASSWORD."),
) -> None:
    """Send one goal (Nav2's NavigateToPose) over the bus and print the robot's progress and outcome.

    Ctrl-C (or SIGTERM) cancels the goal on the robot and waits, however long
    the robot is away, until it answers the cancel or reports the goal ended.
    A second Ctrl-C leaves the goal running (after a warning) and exits.

    Exit status:
    0  the goal succeeded;
    1  an error (an unknown place, no robot answering the goal);
    2  the goal did not succeed: aborted, rejected, canceled, or the robot
       fell silent (its goal cancelled first);
    3  left running by a second Ctrl-C: the goal may still run on the robot.
    """
    if name is not None and prefix:
        raise ConfigError("--name sets the namespace (NAME); give --name or --prefix, not both")
    if name is not None:
        prefix = robot_prefix(name)
    house = load_house(map_file, places_file)
    goal = house.place(place).pose
    config = BusConfig(
        connect=tuple(connect),
        prefix=prefix,
        ros_transport=ros_transport,
        domain_id=domain_id,
        tls_root_ca=tls_root_ca,
        user=user,
        password=_password(user),
    )
    stop = _Stop()
    logging.getLogger("hredm.bus.retries").setLevel(logging.ERROR)  # said on screen by _settle, not every 5 s
    with open_session(config) as session:
        navigator = BusNavigator(session, config, answer_timeout=timeout, frame_id=house.frame_id)
        navigator.guard = stop.refusal  # no goal (re-)sent once a stop is asked for
        try:
            code = _drive(navigator, goal, place, stop)
        finally:
            _shut(navigator)
            # The goal has ended or was left: a signal now changes nothing. Ignored, not handled: at exit Python
            # puts its own handlers back to the default, and a second Ctrl-C then killed goto (status 130) while
            # it closed (the hostile review of 2026-12-23); an ignored signal stays ignored.
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, signal.SIG_IGN)
    raise typer.Exit(code)


class _Stop:
    """The signals of ``goto``: the first Ctrl-C or SIGTERM asks for the stop; a second Ctrl-C leaves the goal
    running. SIGTERM again changes nothing: under a process manager the cancel goes on until its grace period ends
    and it kills the process. The handlers only note what came (printing from a handler could break a print)."""

    def __init__(self) -> None:
        self.requested = False
        self.interrupts = 0
        signal.signal(signal.SIGINT, self._on_signal)
        signal.signal(signal.SIGTERM, self._on_signal)

    def _on_signal(self, signum: int, _frame: object) -> None:
        self.requested = True
        self.interrupts += signum == signal.SIGINT

    @property
    def leave(self) -> bool:
        return self.interrupts >= 2

    def refusal(self) -> str | None:
        return "stopped before the robot accepted it" if self.requested else None


def _drive(navigator: BusNavigator, goal: Pose, place: str, stop: _Stop) -> int:
    """Send the goal and follow it to its end; the exit status."""
    if not navigator.submit(goal):
        _settle(navigator, stop, place)  # a goal that may have reached the robot is cancelled first
        raise BusError(f"goal {place} not accepted: {navigator.last_error}")
    typer.echo(f"goal {place} ({goal.x:.2f}, {goal.y:.2f}) accepted")
    last = 0.0
    while not navigator.is_complete() and not stop.requested:
        navigator.wait(0.2)
        feedback = navigator.feedback()
        if feedback is not None and time.monotonic() - last > 1.0:
            eta = f", about {feedback.time_remaining:.0f} s" if feedback.time_remaining is not None else ""
            typer.echo(
                f"  {feedback.distance_remaining:5.2f} m to go{eta}, at ({feedback.pose.x:.2f}, {feedback.pose.y:.2f})"
            )
            last = time.monotonic()
    if stop.requested:
        typer.echo("stopping: cancelling the goal on the robot", err=True)
        navigator.cancel()
    _settle(navigator, stop, place)
    while not navigator.is_complete():  # its end, once the robot answered the cancel (bounded by its silence)
        navigator.wait(0.2)
    result = navigator.result()
    feedback = navigator.feedback()
    where = f" at ({feedback.pose.x:.2f}, {feedback.pose.y:.2f}) after {feedback.elapsed:.1f} s" if feedback else ""
    typer.echo(f"{place}: {result.value}{where}{': ' + navigator.last_error if navigator.last_error else ''}")
    return 0 if result is TaskResult.SUCCEEDED else EXIT_FAILED


def _settle(navigator: BusNavigator, stop: _Stop, place: str) -> None:
    """Wait, however long the robot is away, until it has answered every cancel (or reported the goal's end),
    saying so while it does not; a second Ctrl-C leaves the goal running (exit 3, after a loud warning)."""
    began, said = time.monotonic(), -math.inf
    while navigator.unstopped():
        if stop.leave:
            left = navigator.abandon("left running by a second Ctrl-C")
            for goal_id in left:
                typer.echo(
                    f"WARNING: the robot never answered the cancel: its goal {goal_id} ({place}) MAY STILL BE "
                    "RUNNING. Stop the robot on its side.",
                    err=True,
                )
            raise typer.Exit(EXIT_LEFT_RUNNING)
        if time.monotonic() - began >= NOT_ANSWERING and time.monotonic() - said >= SAY_AGAIN:
            again = "again" if stop.interrupts else "twice"
            typer.echo(f"robot not answering; still cancelling — press Ctrl-C {again} to leave it running", err=True)
            said = time.monotonic()
        navigator.wait(0.2)


def _shut(navigator: BusNavigator) -> None:
    """Close the navigator and wait for its threads, so that nothing is inside a Zenoh call when the session
    closes and the interpreter ends (native Zenoh code entering a finalising interpreter aborts the process)."""
    navigator.close(wait=0.0)
    if navigator.unstopped():  # only an unforeseen error gets here with a cancel unanswered: said, not hidden
        navigator.abandon("hredm robot goto ended on an error")
    navigator.join(timeout=5.0)


@app.command("announce")
@reports_errors
def announce(
    name: str = typer.Option(..., "--name", help="The robot's name: it is announced as hredm/robots/NAME."),
    connect: list[str] = typer.Option([DEFAULT_ENDPOINT], "--connect", help="Endpoint(s) of the Zenoh router."),
    tls_root_ca: str | None = typer.Option(None, "--tls-root-ca", help="CA certificate to trust for tls/ endpoints."),
    user: str | None = typer.Option(None, "--user", help="Bus user; the password is HREDM_BUS_PASSWORD."),
) -> None:
    """Hold a real robot's liveliness token (hredm/robots/NAME/alive) while this runs: run it beside the robot's
    zenoh-bridge-ros2dds, whose namespace is NAME; when the robot (and so this) stops, services see it offline at
    once.
    """
    from hredm.execution.bus.keys import alive_key

    key = alive_key(name)
    config = BusConfig(
        connect=tuple(connect),
        mode="client",
        tls_root_ca=tls_root_ca,
        user=user,
        password=_password(user),
    )
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with open_session(config) as session:
        token = session.liveliness().declare_token(key)
        typer.echo(f"robot {name} announced on {', '.join(connect)}; stop with Ctrl-C", err=True)
        stop.wait()
        token.undeclare()
    typer.echo(f"robot {name} withdrawn", err=True)


def _password(user: str | None) -> str | None:
    """The bus password, from ``HREDM_BUS_PASSWORD`` only (a command line shows in ``ps``)."""
    return os.environ.get("HREDM_BUS_PASSWORD") if user else None
