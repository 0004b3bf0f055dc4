"""Latency of Nav2's NavigateToPose action over the bus: goal → accepted, goal → first feedback, stop → acknowledged.

The simulated robot (``hredm robot serve``) runs in a process of its own on loopback; this process is the action
client hredm uses (``BusNavigator``). Each of ``--goals`` goals is sent (a fresh UUID), timed until the robot
accepts it and until its first feedback, then cancelled and timed until the robot acknowledges the cancel (the
robot stands still then). Prints p50/p95/max in milliseconds.

Both key conventions are measured: zenoh-bridge-ros2dds' (plain CDR) and rmw_zenoh's (type hashes in the keys, an
attachment on every message and query).

Run: .venv/bin/python benchmarks/bus_latency.py [--goals 200] [--ros-transport bridge|rmw_zenoh]
"""

from __future__ import annotations

import argparse
import contextlib
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def robot(endpoint: str, transport: str) -> Iterator[None]:
    command = [sys.executable, "-m", "hredm", "robot", "serve", "--listen", endpoint, "--speedup", "1"]
    command += ["--ros-transport", transport, "--domain-id", "0"]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()
        if "robot serving" not in line:
            raise RuntimeError(f"the robot did not start: {line}")
        yield
    finally:
        process.terminate()
        process.wait(10)


def percentiles(values: list[float]) -> str:
    ordered = sorted(values)
    p95 = ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))]
    return f"p50 {statistics.median(ordered):6.2f}  p95 {p95:6.2f}  max {ordered[-1]:6.2f} ms"


def measure(goals: int, transport: str) -> dict[str, list[float]]:
    from hredm.execution.bus.navigator import BusNavigator
    from hredm.execution.bus.session import BusConfig, open_session
    from hredm.execution.house import load_house

    house = load_house()
    targets = [house.place("kitchen").pose, house.place("bathroom").pose]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    times: dict[str, list[float]] = {"accepted": [], "first feedback": [], "stop acknowledged": []}
    config = BusConfig(connect=(endpoint,), ros_transport=transport)
    with robot(endpoint, transport), open_session(config) as session:
        navigator = BusNavigator(session, config, answer_timeout=5)
        for i in range(goals + 1):  # the first goal sets the link up and is not timed
            began = time.perf_counter()
            if not navigator.submit(targets[i % 2]):
                raise RuntimeError(f"goal {i} not accepted: {navigator.last_error}")
            accepted = time.perf_counter()
            while navigator.feedback() is None:
                navigator.wait(0.001)
            fed = time.perf_counter()
            acknowledged = len(navigator.stops)
            navigator.cancel()
            while len(navigator.stops) == acknowledged:
                time.sleep(0.0005)
            if i:
                times["accepted"].append((accepted - began) * 1000)
                times["first feedback"].append((fed - began) * 1000)
                times["stop acknowledged"].append(navigator.stops[-1] * 1000)
            while not navigator.is_complete():
                navigator.wait(0.01)
        navigator.close()
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--goals", type=int, default=200, help="goals to time (default 200)")
    parser.add_argument(
        "--ros-transport", choices=("bridge", "rmw_zenoh"), action="append", help="key convention(s) (default: both)"
    )
    args = parser.parse_args()
    if args.goals < 1:
        parser.error("--goals must be at least 1")
    for transport in args.ros_transport or ["bridge", "rmw_zenoh"]:
        times = measure(args.goals, transport)
        print(f"NavigateToPose over Zenoh on loopback, {transport} keys, {args.goals} goals, robot in another process")
        for name, values in times.items():
            label = f"stop → {name.split()[1]}" if name.startswith("stop") else f"goal → {name}"
            print(f"  {label:25s} {percentiles(values)}")


if __name__ == "__main__":
    main()
