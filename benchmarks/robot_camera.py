"""The robot's camera as a session's eyes, on loopback: ``hredm robot serve --camera`` in a process of its own
publishes a 640×480 synthetic face video (the tests' astronaut, keeping still) as ``sensor_msgs/CompressedImage``
JPEG; the service, in this process, runs one camera session on it through the real pipeline.

Prints, per setting: frames received and perceived a second (steady state, after a warm-up), frames dropped while
perception lagged, and the latency from a frame's stamp (the robot's wall clock as it sent it: the same machine's
clock as this process's) to the ``faces`` event carrying that frame's emotion, p50/p95/p99. Targets: ≥ 25 frames
perceived a second at 640×480, p95 < 150 ms.

Usage: .venv/bin/python benchmarks/robot_camera.py [--seconds 20] [--fps 30] [--zooms 1,1.08,1.16 1]
       [--recognitions 15 0] [--transport bridge rmw_zenoh]
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
TOKEN = "camera-bench-0123456789abcdef"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Timed(collections.deque):  # type: ignore[type-arg]
    """A session's event history that also keeps every ``faces`` event with the wall time it was published."""

    def __init__(self, history: collections.deque) -> None:  # type: ignore[type-arg]
        super().__init__(history, maxlen=history.maxlen)
        self.faces: list[tuple[float, dict[str, Any]]] = []

    def append(self, event: dict[str, Any]) -> None:
        if event["type"] == "faces":
            self.faces.append((time.time(), event))
        super().append(event)


@contextlib.contextmanager
def robot(video: Path, fps: float, transport: str) -> Iterator[str]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    command = [sys.executable, "-m", "hredm", "robot", "serve", "--listen", endpoint, "--camera", str(video)]
    command += ["--camera-fps", str(fps), "--ros-transport", transport]
    process = subprocess.Popen(command, stderr=subprocess.DEVNULL)
    try:
        time.sleep(2.0)
        if process.poll() is not None:
            raise SystemExit(f"the robot exited: {process.returncode}")
        yield endpoint
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(15)


def measure(
    video: Path, fps: float, zooms: str, rate: float, transport: str, seconds: float, warmup: float
) -> dict[str, Any]:
    from fastapi.testclient import TestClient

    from hredm.service.app import create_app
    from hredm.service.settings import Settings

    auth = {"Authorization": f"Bearer {TOKEN}"}
    with tempfile.TemporaryDirectory() as folder, robot(video, fps, transport) as endpoint:
        settings = Settings(
            db=Path(folder) / "memory.db",
            api_token=TOKEN,
            robot_connect=endpoint,
            robot_transport=transport,  # type: ignore[arg-type]
            robot_camera=True,
            zooms=zooms,
            recognitions_per_second=rate,
        )
        with TestClient(create_app(settings)) as api:
            user = api.post("/api/users", json={"display_name": "Bench"}, headers=auth).json()
            body = {"user_id": user["id"], "mode": "camera", "camera": "robot"}
            started = api.post("/api/sessions", json=body, headers=auth).json()
            session = api.app.state.services.sessions.get(started["id"])
            timed = session.events.history = Timed(session.events.history)
            deadline = time.monotonic() + 60
            while session.camera is None or session.camera.processed < 5:
                if time.monotonic() > deadline:
                    raise SystemExit("no frame of the robot's camera was perceived in 60 s")
                time.sleep(0.1)
            time.sleep(warmup)
            camera = session.camera
            begin = (time.time(), camera.received, camera.processed, camera.lagging)
            time.sleep(seconds)
            end = (time.time(), camera.received, camera.processed, camera.lagging)
            status = camera.status()
            api.post(f"/api/sessions/{started['id']}/control", json={"action": "stop"}, headers=auth)
    elapsed = end[0] - begin[0]
    window = [(at, e) for at, e in timed.faces if begin[0] <= at <= end[0]]
    latencies = sorted((at - e["stamp"]) * 1000 for at, e in window if e["target"]["emotion"] is not None)
    if not latencies:
        raise SystemExit("no emotion was read in the measured window")

    def pct(q: float) -> float:
        return latencies[min(len(latencies) - 1, round(q * (len(latencies) - 1)))]

    return {
        "received": (end[1] - begin[1]) / elapsed,
        "processed": (end[2] - begin[2]) / elapsed,
        "lagging": end[3] - begin[3],
        "bad": sum(status["bad"].values()),
        "emotions": len(latencies),
        "p50": statistics.median(latencies),
        "p95": pct(0.95),
        "p99": pct(0.99),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0, help="measured seconds per setting")
    parser.add_argument("--warmup", type=float, default=3.0)
    parser.add_argument("--fps", type=float, default=30.0, help="the robot camera's rate")
    parser.add_argument("--zooms", nargs="+", default=["1,1.08,1.16", "1"], help="HREDM_ZOOMS settings to run")
    parser.add_argument(
        "--recognitions",
        nargs="+",
        type=float,
        default=[15.0],
        help="HREDM_RECOGNITIONS_PER_SECOND settings to run (0: every frame)",
    )
    parser.add_argument("--transport", nargs="+", default=["bridge", "rmw_zenoh"], choices=["bridge", "rmw_zenoh"])
    args = parser.parse_args()
    from tests.perception.videos import head_frames, write_video

    print(f"{os.cpu_count()} CPU cores; robot camera at {args.fps:g} frames/s, 640×480 JPEG (quality 80)")
    with tempfile.TemporaryDirectory() as folder:
        video = Path(write_video(str(Path(folder) / "face.avi"), head_frames("still", seconds=4.0)))
        for transport in args.transport:
            for zooms, rate in ((z, r) for z in args.zooms for r in args.recognitions):
                r = measure(video, args.fps, zooms, rate, transport, args.seconds, args.warmup)
                print(
                    f"{transport:9s} zooms {zooms:12s} recognitions/s {rate or 'all':4} "
                    f"received {r['received']:5.1f}/s, perceived "
                    f"{r['processed']:5.1f} frames/s, dropped while lagging {r['lagging']}, bad {r['bad']}; "
                    f"frame → emotion event ({r['emotions']} events) p50 {r['p50']:.1f} ms, p95 {r['p95']:.1f} ms, "
                    f"p99 {r['p99']:.1f} ms",
                    flush=True,
                )


if __name__ == "__main__":
    main()
