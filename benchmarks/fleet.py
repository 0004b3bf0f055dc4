"""Throughput of the memory and latency of the bus, for one machine and for a fleet; loopback only.

1. Interactions per second: U simulated users (no camera; emotions and answers over each session's WebSocket, as
   a console sends them) each run K interactions at once against ``hredm serve`` processes: SQLite with one
   replica, PostgreSQL (a temporary cluster) with one and with two replicas sharing it (users split between
   them). The robot is the simulated house inside each service, driven fast (``HREDM_SPEEDUP``), so the figure is
   the loop and the memory, not the robot's driving.
2. Bus latency: a goal sent until the robot's first status comes back (``BusNavigator.submit``), R goals,
   peer to peer (the robot listens, the client connects) against through a Zenoh router (both clients).

Run: .venv/bin/python benchmarks/fleet.py [--users 6] [--interactions 10] [--goals 200]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import statistics
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator

import numpy as np

from hredm.fleet import HREDM, _up, request, simulated_user, start_session
from hredm.memory.pgcluster import TemporaryCluster, free_port

TOKEN = "fleet-bench-token-0123456789"


@contextlib.contextmanager
def services(database: str, replicas: int) -> Iterator[list[str]]:
    env = {**os.environ, "HREDM_API_TOKEN": TOKEN, "HREDM_SPEEDUP": "2000"}
    processes, urls = [], []
    try:
        for _ in range(replicas):
            port = free_port()
            command = [*HREDM, "serve", "--port", str(port), "--db", database]
            processes.append(subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
            urls.append(f"http://127.0.0.1:{port}")
        deadline = time.monotonic() + 60
        while not all(_up(u) for u in urls):
            if time.monotonic() > deadline:
                raise RuntimeError("the services did not come up")
            time.sleep(0.1)
        yield urls
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(20)


def throughput(urls: list[str], users: int, interactions: int) -> tuple[float, int]:
    ids = [request(f"{urls[0]}/api/users", TOKEN, "POST", {"display_name": f"U{i}"})[1]["id"] for i in range(users)]
    done, failures = [], []

    def person(index: int, user_id: str) -> None:
        url = urls[index % len(urls)]
        try:
            session = start_session(url, TOKEN, user_id)
            done.append(len(simulated_user(url, TOKEN, session, interactions, seed=index).interactions))
        except Exception as exc:  # reported below
            failures.append(repr(exc))

    threads = [threading.Thread(target=person, args=(i, u)) for i, u in enumerate(ids)]
    began = time.perf_counter()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    seconds = time.perf_counter() - began
    if failures:
        raise RuntimeError(f"{len(failures)} simulated users failed: {failures[:2]}")
    total = sum(done)
    logged = sum(len(request(f"{urls[-1]}/api/interactions?user_id={u}", TOKEN)[1]) for u in ids)
    assert logged == total, f"{total} interactions shown, {logged} logged"
    return total / seconds, total


def bus_latency(goals: int) -> dict[str, list[float]]:
    from hredm.execution.bus.action_server import RobotServer
    from hredm.execution.bus.keys import robot_prefix
    from hredm.execution.bus.navigator import BusNavigator
    from hredm.execution.bus.session import BusConfig, open_session
    from hredm.execution.house import load_house
    from hredm.execution.speech import LogSpeaker

    house = load_house()
    places = [p.pose for p in house.places.values()]
    results: dict[str, list[float]] = {}

    def measure(robot_config: BusConfig, client_config: BusConfig, label: str) -> None:
        stop = threading.Event()
        with open_session(robot_config) as robot_bus:
            server = RobotServer(robot_bus, robot_config, house, LogSpeaker(), speedup=1000)
            thread = threading.Thread(target=server.serve, args=(stop, 0.005), daemon=True)
            thread.start()
            with open_session(client_config) as bus:
                navigator = BusNavigator(bus, BusConfig(prefix=robot_config.prefix), answer_timeout=5)
                navigator.submit(places[0])  # the link is up, and the first goal's set-up is not timed
                times = []
                for i in range(goals):
                    began = time.perf_counter()
                    accepted = navigator.submit(places[(i + 1) % len(places)])
                    times.append((time.perf_counter() - began) * 1000)
                    if not accepted:
                        raise RuntimeError(f"{label}: goal {i} not accepted: {navigator.last_error}")
                navigator.close()
            stop.set()
            thread.join(5)
            server.close()
        results[label] = times

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    measure(BusConfig(listen=(endpoint,)), BusConfig(connect=(endpoint,)), "peer to peer")
    router = f"tcp/127.0.0.1:{free_port()}"
    with open_session(BusConfig(listen=(router,), mode="router")):
        robot = BusConfig(connect=(router,), mode="client", prefix=robot_prefix("robot1"))
        measure(robot, BusConfig(connect=(router,), mode="client"), "through a router")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--users", type=int, default=6)
    parser.add_argument("--interactions", type=int, default=10, help="per user")
    parser.add_argument("--goals", type=int, default=200)
    args = parser.parse_args()
    print(f"{os.cpu_count()} CPU cores; {args.users} simulated users x {args.interactions} interactions, at once")
    with tempfile.TemporaryDirectory() as folder, services(f"{folder}/bench.db", 1) as urls:
        rate, total = throughput(urls, args.users, args.interactions)
        print(f"  {'SQLite, 1 replica:':23s} {rate:6.1f} interactions/s ({total} interactions)")
    with TemporaryCluster() as cluster:
        for replicas in (1, 2):
            with services(cluster.new_database(), replicas) as urls:
                rate, total = throughput(urls, args.users, args.interactions)
                label = f"PostgreSQL, {replicas} replica{'s' if replicas > 1 else ''}:"
                print(f"  {label:23s} {rate:6.1f} interactions/s ({total} interactions)")
    print(f"bus: a goal until the robot's first status, {args.goals} goals (ms)")
    for label, times in bus_latency(args.goals).items():
        p50, p95 = statistics.median(times), float(np.percentile(times, 95))
        print(f"  {label:17s} p50 {p50:6.2f}  p95 {p95:6.2f}  max {max(times):6.2f}")


if __name__ == "__main__":
    main()
