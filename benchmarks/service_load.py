"""Load on the service: N camera sessions stream real-face 640×480 JPEG frames over their WebSockets at 10 frames/s
while other clients read the REST API; loopback only, bounded in count and time.

Prints, per N: observations (``faces`` events) per second per session (min and mean), latency from a frame sent to
the observation of that very frame received (p50/p95/p99; each ``faces`` event names its frame by a digest),
frames dropped by the latest-first queue, ``/health`` and ``GET /api/users`` p50/p99 from the REST readers, and the
service's resident memory at the start and the end of each run.

Usage: .venv/bin/python benchmarks/service_load.py [--sessions 1 5 10 20] [--duration 60] [--fps 10]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import hashlib
import io
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np
from PIL import Image

TOKEN = "load-token-0123456789abcdef"


def frames(count: int = 40) -> list[bytes]:
    """Distinct 640×480 JPEGs of a real face (scikit-image's astronaut photo), moved a little from one to the next."""
    from skimage import data

    face = np.asarray(Image.fromarray(data.astronaut()).resize((300, 300)))
    out = []
    for i in range(count):
        frame = np.full((480, 640, 3), 110, np.uint8)
        dx, dy = int(30 * np.sin(i / 6)), int(10 * np.cos(i / 5))
        frame[90 + dy : 390 + dy, 170 + dx : 470 + dx] = face
        buffer = io.BytesIO()
        Image.fromarray(frame).save(buffer, format="JPEG", quality=85)
        out.append(buffer.getvalue())
    return out


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def call(url: str, method: str = "GET", body: dict | None = None) -> dict:
    request = urllib.request.Request(
        url,
        method=method,
        data=json.dumps(body).encode() if body is not None else None,
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as response:
        return json.loads(response.read())


async def stream(base: str, user: str, jpegs: list[bytes], fps: float, duration: float) -> dict:
    import websockets

    session = await asyncio.to_thread(call, f"{base}/api/sessions", "POST", {"user_id": user, "mode": "camera"})
    ticket = await asyncio.to_thread(call, f"{base}/api/sessions/{session['id']}/ticket", "POST")
    ws_url = base.replace("http", "ws") + f"/api/sessions/{session['id']}/ws?ticket={ticket['ticket']}"
    sent: dict[str, float] = {}
    latencies: list[float] = []
    observations, dropped = 0, 0
    closed = False
    # No client pings: on 2 busy cores this process itself may answer late, and a lost connection would then be
    # the benchmark's doing, not the service's.
    async with websockets.connect(ws_url, max_size=None, ping_interval=None) as ws:
        await ws.recv()  # hello

        async def send() -> None:
            start = time.monotonic()
            for k in range(int(duration * fps)):
                await asyncio.sleep(max(0.0, start + k / fps - time.monotonic()))
                jpeg = jpegs[k % len(jpegs)]
                sent[hashlib.blake2b(jpeg, digest_size=6).hexdigest()] = time.monotonic()
                with contextlib.suppress(websockets.ConnectionClosed):
                    await ws.send(jpeg)

        sender = asyncio.create_task(send())
        deadline = time.monotonic() + duration + 3
        while time.monotonic() < deadline:
            try:
                event = json.loads(await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic())))
            except TimeoutError:
                break
            except websockets.ConnectionClosed:
                closed = True
                break
            if event.get("type") == "faces":
                observations += 1
                dropped = event.get("dropped", dropped)
                if event.get("frame") in sent:
                    latencies.append(time.monotonic() - sent[event["frame"]])
        sender.cancel()
    await asyncio.to_thread(call, f"{base}/api/sessions/{session['id']}/control", "POST", {"action": "stop"})
    return {"observations": observations, "latencies": latencies, "dropped": dropped, "closed": closed}


async def read_rest(base: str, duration: float, rate: float) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {"/health": [], "/api/users": []}
    start = time.monotonic()
    k = 0
    while time.monotonic() - start < duration:
        for path in times:
            began = time.monotonic()
            await asyncio.to_thread(call, base + path)
            times[path].append(time.monotonic() - began)
        k += 1
        await asyncio.sleep(max(0.0, start + k / rate - time.monotonic()))
    return times


async def run(base: str, n: int, jpegs: list[bytes], fps: float, duration: float) -> dict:
    users = [call(f"{base}/api/users", "POST", {"display_name": f"load {n}-{i}"})["id"] for i in range(n)]
    results = await asyncio.gather(
        *(stream(base, u, jpegs, fps, duration) for u in users), read_rest(base, duration, rate=10)
    )
    return {"streams": results[:-1], "rest": results[-1]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", type=int, nargs="+", default=[1, 5, 10, 20])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--fps", type=float, default=10.0)
    args = parser.parse_args()
    jpegs = frames()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    base = f"http://127.0.0.1:{port}"
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "HREDM_API_TOKEN": TOKEN, "HREDM_MAX_USERS": "1000", "HREDM_CONSENT_TIMEOUT": "5"}
        command = [sys.executable, "-c", "from hredm.cli.main import run; run()", "serve", "--port", str(port)]
        server = subprocess.Popen([*command, "--db", f"{tmp}/load.db"], env=env, stderr=subprocess.DEVNULL)
        try:
            for _ in range(300):
                try:
                    urllib.request.urlopen(f"{base}/health", timeout=1)
                    break
                except OSError:
                    time.sleep(0.2)
            print(
                f"{len(jpegs)} distinct {len(jpegs[0]) // 1024} kB frames, {args.fps:g} frames/s per session, "
                f"{args.duration:g} s per run, server pid {server.pid}"
            )
            header = (
                f"{'N':>3} {'obs/s/session min':>18} {'mean':>6} {'latency p50':>11} {'p95':>6} {'p99':>6} "
                f"{'dropped':>8} {'/health p50':>11} {'p99':>6} {'/api/users p99':>14} {'RSS start':>9} {'end':>6}"
            )
            print(header)
            for n in args.sessions:
                before = rss_mb(server.pid)
                result = asyncio.run(run(base, n, jpegs, args.fps, args.duration))
                after = rss_mb(server.pid)
                rates = [s["observations"] / args.duration for s in result["streams"]]
                latency = [x * 1000 for s in result["streams"] for x in s["latencies"]]
                dropped = sum(s["dropped"] for s in result["streams"])
                health = [x * 1000 for x in result["rest"]["/health"]]
                users = [x * 1000 for x in result["rest"]["/api/users"]]
                print(
                    f"{n:>3} {min(rates):>18.2f} {statistics.mean(rates):>6.2f} {percentile(latency, 50):>9.0f}ms "
                    f"{percentile(latency, 95):>4.0f}ms {percentile(latency, 99):>4.0f}ms {dropped:>8d} "
                    f"{percentile(health, 50):>9.1f}ms {percentile(health, 99):>4.0f}ms "
                    f"{percentile(users, 99):>12.0f}ms "
                    f"{before:>7.0f}MB {after:>4.0f}MB"
                    + (
                        f"  ({sum(s['closed'] for s in result['streams'])} sockets closed)"
                        if any(s["closed"] for s in result["streams"])
                        else ""
                    ),
                    flush=True,
                )
        finally:
            server.terminate()
            server.wait(30)


if __name__ == "__main__":
    main()
