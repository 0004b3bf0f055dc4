"""Frames per second of the whole perception pipeline on 640×480 video, and how the time splits between stages.

Detect (Haar on a 400-pixel-wide copy, every 3rd frame), track (optical flow), crop, recognise (the shipped ONNX
model), smooth and read gestures, on a clip made from a real face photo (scikit-image's astronaut) nodding.

Run: .venv/bin/python benchmarks/perception_speed.py [--frames 300] [--faces 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.perception.videos import FPS, astronaut_frames

from hredm.perception.pipeline import PerceptionPipeline
from hredm.perception.sources import Frame


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--model", type=Path, help="ONNX emotion model (default: the shipped one)")
    args = parser.parse_args()
    clip = astronaut_frames("nod", seconds=args.frames / FPS)
    pipeline = PerceptionPipeline()
    for i, image in enumerate(clip[:10]):  # warm-up
        pipeline.process(Frame(image, i / FPS, i, "warm-up"))
    pipeline = PerceptionPipeline(pipeline.recognizer)
    start = time.perf_counter()
    for i, image in enumerate(clip):
        pipeline.process(Frame(image, i / FPS, i, "clip"))
    elapsed = time.perf_counter() - start
    print(f"{len(clip)} frames of 640x480 in {elapsed:.2f} s: {len(clip) / elapsed:.1f} frames/s")
    for stage, seconds in pipeline.totals.items():
        print(f"  {stage:16} {seconds / len(clip) * 1000:6.2f} ms/frame  ({seconds / elapsed:5.1%})")


if __name__ == "__main__":
    main()
