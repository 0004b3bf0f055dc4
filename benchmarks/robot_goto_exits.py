"""How ``hredm robot goto`` exits on its success path, counted over many runs: exit codes, crashes, tracebacks.

The simulated robot (``hredm robot serve``) runs in a process of its own on loopback; ``hredm robot goto`` is run
``--runs`` times against it, each a fresh process, driving between two nearby places (each run the other one).
Every run must print ``succeeded`` and exit 0. Counted apart: a run killed by a signal (SIGABRT, "FATAL: exception
not rethrown": native Zenoh code calling into a finalising interpreter, exit 134), a traceback on stderr (an
exception that escaped, such as ``zenoh.ZError: close operation timed out!``), any other exit status, and a run
with anything on stderr at all. Prints the counts, the seconds per run (p50, p95, max) and the first failures.

Run: .venv/bin/python benchmarks/robot_goto_exits.py [--runs 1000] [--speedup 200] [--jobs 1]
(``--jobs 2``: two robots, each driven by half the runs in turn, at once)
(exit status 1 when any run failed)
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import contextlib
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def robot(endpoint: str, speedup: float) -> Iterator[subprocess.Popen[str]]:
    """``hredm robot serve`` on ``endpoint``, until the block ends (then SIGTERM, and its own exit checked)."""
    command = [sys.executable, "-m", "hredm", "robot", "serve", "--listen", endpoint, "--speedup", str(speedup)]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    try:
        assert process.stderr is not None
        line = process.stderr.readline()
        if "robot serving" not in line:
            raise RuntimeError(f"the robot did not start: {line}")
        yield process
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(20)


@dataclass
class Run:
    code: int
    seconds: float
    stdout: str
    stderr: str

    @property
    def verdict(self) -> str:
        """``ok``, or the run's failure: ``signal <name>``, ``exit 134``, ``traceback``, ``exit N``, ``stderr``,
        ``no success``."""
        if self.code < 0:
            return f"signal {signal.Signals(-self.code).name}"
        if self.code == 134 or "FATAL" in self.stderr:
            return "exit 134 (abort)"
        if "Traceback" in self.stderr:
            return "traceback"
        if self.code != 0:
            return f"exit {self.code}"
        if ": succeeded" not in self.stdout:
            return "no success"
        return "stderr" if self.stderr.strip() else "ok"


def goto(endpoint: str, place: str, timeout: float) -> Run:
    command = [sys.executable, "-m", "hredm", "robot", "goto", place, "--connect", endpoint]
    started = time.monotonic()
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else exc.stdout or ""
        return Run(-int(signal.SIGKILL), time.monotonic() - started, out, f"hung for {timeout:g} s")
    return Run(done.returncode, time.monotonic() - started, done.stdout, done.stderr)


def percentiles(values: list[float]) -> str:
    ordered = sorted(values)
    p95 = ordered[min(len(ordered) - 1, round(0.95 * (len(ordered) - 1)))]
    return f"p50 {statistics.median(ordered):.2f}  p95 {p95:.2f}  max {ordered[-1]:.2f} s"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs of hredm robot goto (default 1000)")
    parser.add_argument("--speedup", type=float, default=200.0, help="the simulated robot's speedup (default 200)")
    parser.add_argument("--places", nargs=2, default=["living_room", "home"], help="the two places driven between")
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds a run may take before it counts as hung")
    parser.add_argument("--jobs", type=int, default=1, help="robots served at once, each driven by runs in turn")
    args = parser.parse_args()
    runs: list[Run] = []
    lock, began = threading.Lock(), time.monotonic()

    def job(share: int) -> int:
        """``share`` runs against a robot of its own; the robot server's exit status."""
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        with robot(endpoint, args.speedup) as server:
            for number in range(share):
                run = goto(endpoint, args.places[number % 2], args.timeout)
                with lock:
                    runs.append(run)
                    if len(runs) % 100 == 0:
                        failed = sum(r.verdict != "ok" for r in runs)
                        print(f"  {len(runs)} runs, {failed} failed, {time.monotonic() - began:.0f} s", flush=True)
        return server.returncode

    shares = [args.runs // args.jobs + (j < args.runs % args.jobs) for j in range(args.jobs)]
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        servers = list(pool.map(job, shares))
    verdicts = collections.Counter(r.verdict for r in runs)
    took = percentiles([r.seconds for r in runs])
    print(
        f"{len(runs)} runs of hredm robot goto in {time.monotonic() - began:.0f} s ({took} a run, {args.jobs} at once)"
    )
    print("exit codes:", dict(sorted(collections.Counter(r.code for r in runs).items())))
    print("verdicts:", dict(verdicts.most_common()))
    print(f"the robot server(s) exited {servers}")
    for run in [r for r in runs if r.verdict != "ok"][:5]:
        print(f"--- {run.verdict} (exit {run.code}) ---\n{run.stdout[-400:]}\n{run.stderr[-1500:]}")
    return 0 if verdicts["ok"] == len(runs) and servers == [0] * len(servers) else 1


if __name__ == "__main__":
    sys.exit(main())
