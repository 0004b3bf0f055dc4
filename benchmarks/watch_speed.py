"""Frames per second of the whole ``hredm watch`` command on a 640×480 video, measured from outside.

Writes an MP4 of a real face (scikit-image's astronaut) turning its head in 3D, nodding and shaking, then times
``hredm watch --source clip.mp4`` as a subprocess: once for the first frame only (start-up: interpreter, imports,
models) and once for the whole clip. Frames per second = (frames − 1) / (whole − start-up), each the median of
``--repeat`` runs. The command's own per-stage timings (its last line) are printed too.

Run: .venv/bin/python benchmarks/watch_speed.py [--frames 600] [--detector retinaface] [--repeat 3] [--zooms 1]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.perception_whole_frames import zooms_argument
from tests.perception.videos import FPS, head_frames


def write_clip(path: Path, frames: int) -> None:
    import cv2

    cycle = list(head_frames("nod")) + list(head_frames("still")) + list(head_frames("shake"))
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (640, 480))
    for i in range(frames):
        writer.write(cv2.cvtColor(cycle[i % len(cycle)], cv2.COLOR_RGB2BGR))
    writer.release()


def timed(command: list[str]) -> tuple[float, str]:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=True)
    return time.perf_counter() - start, done.stdout.strip().splitlines()[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--detector", default="retinaface")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--zooms", type=zooms_argument, help="hredm watch --zooms (default: the command's own, 1,1.08,1.16)"
    )
    args = parser.parse_args()
    hredm = str(Path(sys.executable).with_name("hredm"))
    with tempfile.TemporaryDirectory() as folder:
        clip = Path(folder) / "clip.mp4"
        write_clip(clip, args.frames)
        base = [hredm, "watch", "--source", str(clip), "--detector", args.detector]
        base += ["--zooms", ",".join(map(repr, args.zooms))] if args.zooms is not None else []
        startup = statistics.median(timed([*base, "--max-frames", "1"])[0] for _ in range(args.repeat))
        runs = [timed(base) for _ in range(args.repeat)]
    whole = statistics.median(seconds for seconds, _ in runs)
    fps = (args.frames - 1) / (whole - startup)
    print(f"hredm watch on {args.frames} frames of 640x480 MP4, detector {args.detector}, median of {args.repeat}:")
    print(f"  start-up (first frame only) {startup:.2f} s, whole clip {whole:.2f} s")
    print(f"  {fps:.1f} frames/s (wall time of the whole command minus its start-up)")
    print(f"  the command's own account: {runs[-1][1]}")


if __name__ == "__main__":
    main()
