"""A whole fleet on this machine: PostgreSQL, a Zenoh router, service replicas and simulated robots, as processes.

``hredm fleet`` (and ``make fleet``) runs one for people to try; the fleet tests and ``benchmarks/fleet.py`` run
one to measure it. Every process listens on 127.0.0.1 only; the PostgreSQL cluster lives in a temporary folder
that goes with it. :func:`simulated_user` drives one session over the same API and WebSocket a console uses,
answering as a simulated person of ``decision/users.py`` would.
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hredm.errors import ConfigError, StorageError
from hredm.memory.pgcluster import TemporaryCluster, free_port

HREDM = [sys.executable, "-c", "from hredm.cli.main import run; run()"]


@dataclass
class Fleet:
    """The processes of a running fleet and how to reach them."""

    token: str
    router: str
    database: str
    services: list[str] = field(default_factory=list)
    robots: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    processes: list[subprocess.Popen[bytes]] = field(default_factory=list)
    log: Path | None = None

    def kill_robot(self, name: str) -> None:
        """``kill -9`` a robot process (a robot that dies mid-task)."""
        self.robots[name].send_signal(signal.SIGKILL)
        self.robots[name].wait(10)


def _wait(
    condition: Any, what: str, timeout: float = 60.0, processes: tuple[subprocess.Popen[bytes], ...] | list[Any] = ()
) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        for process in processes:
            if process.poll() is not None:
                command = " ".join(str(a) for a in list(process.args)[3:])  # type: ignore[arg-type]
                raise StorageError(f"{what}: a process exited early ({command}: code {process.returncode})")
        if time.monotonic() > deadline:
            raise StorageError(f"{what}: not ready after {timeout:g} s")
        time.sleep(0.1)


def request(url: str, token: str, method: str = "GET", body: Any = None, timeout: float = 10.0) -> tuple[int, Any]:
    """One JSON request to a service: (status, parsed body)."""
    data = json.dumps(body).encode() if body is not None else None
    headers = {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}
    req = urllib.request.Request(url, data=data, method=method, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as answer:
            return answer.status, json.loads(answer.read() or b"null")
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"null")


def _up(url: str) -> bool:
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=2) as answer:
            return bool(answer.status == 200)
    except OSError:
        return False


@contextlib.contextmanager
def run_fleet(
    replicas: int = 2,
    robots: int = 3,
    port: int | None = None,
    speedup: float = 20.0,
    quiet: bool = True,
    camera: str | None = None,
) -> Iterator[Fleet]:
    """Start a fleet; stop every process and delete the cluster when the block ends. With ``camera`` (a video
    file, an image or a folder of images) every robot publishes it as its own camera (``hredm robot serve
    --camera``) and the replicas take robots' cameras (``--robot-camera``): a console's "camera on the robot".

    Raises:
        ConfigError: If PostgreSQL cannot run here, or the counts are out of range.
        StorageError: If a part does not come up.
    """
    if not 1 <= replicas <= 8 or not 0 <= robots <= 20:
        raise ConfigError(f"a fleet has 1-8 service replicas and 0-20 robots, got {replicas} and {robots}")
    with TemporaryCluster() as cluster, tempfile.TemporaryDirectory(prefix="hredm-fleet-") as folder:
        log = Path(folder) / "fleet.log"
        out = subprocess.DEVNULL if quiet else None
        fleet = Fleet(secrets.token_urlsafe(24), f"tcp/127.0.0.1:{free_port()}", cluster.new_database(), log=log)
        env = {**os.environ, "HREDM_API_TOKEN": fleet.token}
        try:
            router = subprocess.Popen([*HREDM, "bus", "router", "--listen", fleet.router], stdout=out, stderr=out)
            fleet.processes.append(router)
            router_port = int(fleet.router.rsplit(":", 1)[1])
            _wait(lambda: _listening(router_port), "the router", processes=[router])
            first = port or free_port()
            for i in range(replicas):
                service_port = first + i if port else (first if i == 0 else free_port())
                command = [*HREDM, "serve", "--port", str(service_port), "--db", fleet.database]
                command += ["--robot-router", fleet.router, *(["--robot-camera"] if camera else [])]
                fleet.processes.append(subprocess.Popen(command, env=env, stdout=out, stderr=out))
                fleet.services.append(f"http://127.0.0.1:{service_port}")
            for i in range(robots):
                name = f"robot{i + 1}"
                command = [*HREDM, "robot", "serve", "--connect", fleet.router, "--name", name]
                command += ["--camera", camera] if camera else []
                process = subprocess.Popen([*command, "--speedup", str(speedup)], stdout=out, stderr=out)
                fleet.robots[name] = process
                fleet.processes.append(process)
            for url in fleet.services:
                _wait(lambda url=url: _up(url), f"the service at {url}", processes=fleet.processes)

            def all_robots_listed() -> bool:
                status, listed = request(f"{fleet.services[0]}/api/robots", fleet.token)
                return status == 200 and sum(r["online"] for r in listed) == robots

            _wait(all_robots_listed, f"{robots} robots online", processes=fleet.processes)
            yield fleet
        finally:
            for process in reversed(fleet.processes):
                if process.poll() is None:
                    process.send_signal(signal.SIGTERM)
            for process in fleet.processes:
                try:
                    process.wait(15)
                except subprocess.TimeoutExpired:
                    process.kill()


def _listening(port: int) -> bool:
    import socket

    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


# -- a simulated person at a console ---------------------------------------------------------------------------


@dataclass
class Drive:
    """What one simulated user's session did: the interactions it was shown, and how it ended."""

    session_id: int | None = None
    robot: str | None = None
    interactions: list[dict[str, Any]] = field(default_factory=list)
    outcomes: list[dict[str, Any]] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    ended: str = ""


def start_session(url: str, token: str, user_id: str, wait: float = 60.0) -> dict[str, Any]:
    """Start a session for the user, waiting while every robot is driven by someone else.

    Raises:
        StorageError: If no robot came free within ``wait`` seconds, or the service refused otherwise.
    """
    deadline = time.monotonic() + wait
    while True:
        status, body = request(f"{url}/api/sessions", token, "POST", {"user_id": user_id})
        if status == 201:
            return dict(body)
        busy = "no robot is free" in str(body) or "is driven by another session" in str(body)
        if status != 409 or not busy or time.monotonic() > deadline:
            raise StorageError(f"could not start a session for {user_id}: {status} {body}")
        time.sleep(0.2)


def simulated_user(
    url: str,
    token: str,
    session: dict[str, Any],
    interactions: int,
    seed: int,
    preferred: dict[str, set[str]] | None = None,
    timeout: float = 60.0,
) -> Drive:
    """Drive a running session as a simulated person: an emotion (not happy), then a yes to a behavior they
    prefer for it (a no otherwise), and after an executed one the emotion it left them in (happiness after a
    preferred behavior, else the same); ``interactions`` times, then stop the session."""
    from websockets.sync.client import connect

    rng = np.random.default_rng(seed)
    preferred = preferred or {}
    drive = Drive(session["id"], session.get("robot_name"))
    status, ticket = request(f"{url}/api/sessions/{session['id']}/ticket", token, "POST")
    if status != 201:
        raise StorageError(f"no ticket for session {session['id']}: {status} {ticket}")
    ws_url = url.replace("http://", "ws://") + f"/api/sessions/{session['id']}/ws?ticket={ticket['ticket']}"
    with connect(ws_url, open_timeout=timeout, close_timeout=5) as ws:

        def until(*kinds: str) -> dict[str, Any]:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                event = json.loads(ws.recv(timeout=max(0.1, deadline - time.monotonic())))
                if event["type"] == "refused":
                    drive.refused.append(event["reason"])
                if event["type"] in kinds:
                    return dict(event)
            raise StorageError(f"session {session['id']}: no {kinds} within {timeout:g} s")

        until("hello")
        for _ in range(interactions):
            emotion = str(rng.choice(["anger", "sadness", "neutral", "surprise"]))
            ws.send(json.dumps({"type": "emotion", "emotion": emotion}))
            proposal = until("proposal", "state")
            if proposal["type"] == "state":
                drive.ended = proposal["state"]
                break
            accept = proposal["behavior"] in preferred.get(emotion, set()) or rng.random() < 0.5
            ws.send(json.dumps({"type": "consent", "accept": bool(accept), "proposal": proposal["id"]}))
            if accept:
                outcome = until("outcome", "state")
                if outcome["type"] == "state":
                    drive.ended = outcome["state"]
                    break
                drive.outcomes.append(outcome)
                liked = proposal["behavior"] in preferred.get(emotion, set())
                ws.send(json.dumps({"type": "emotion", "emotion": "happiness" if liked else emotion}))
            record = until("interaction", "state")
            if record["type"] == "state":
                drive.ended = record["state"]
                break
            drive.interactions.append(record)
    stop = request(f"{url}/api/sessions/{session['id']}/control", token, "POST", {"action": "stop"})
    drive.ended = drive.ended or (stop[1].get("state", "") if isinstance(stop[1], dict) else str(stop[0]))
    return drive
