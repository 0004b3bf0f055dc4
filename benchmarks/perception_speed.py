"""Frames per second of the whole perception pipeline on 640×480 video, and how the time splits between stages.

Detect (RetinaFace on a 320-pixel-wide copy, or Haar on a 400-pixel one, every 3rd frame), track (optical flow),
crop, recognise (the shipped ONNX model), smooth and read gestures, on a clip made from a real face photo
(scikit-image's astronaut) turning its head: nodding, still, shaking.

Run: .venv/bin/python benchmarks/perception_speed.py [--frames 300] [--detector retinaface|haar] [--zooms 1]
     [--detect-width 960] [--recognise-every 1]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.perception_whole_frames import zooms_argument
from tests.perception.videos import FPS, head_frames

from hredm.perception.faces import AlignedFraming
from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
from hredm.perception.retinaface import RetinaFaceDetector
from hredm.perception.sources import Frame
from hredm.recognition.recognizer import EmotionRecognizer


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--model", type=Path, help="ONNX emotion model (default: the shipped one)")
    parser.add_argument("--detector", default="retinaface", help="retinaface or haar")
    parser.add_argument("--detect-width", type=int, default=960, help="RetinaFace's whole-frame scan width")
    parser.add_argument("--recognise-every", type=int, default=1)
    parser.add_argument(
        "--zooms", type=zooms_argument, default="1,1.08,1.16", help="crops per face with landmarks (1: one)"
    )
    args = parser.parse_args()
    cycle = list(head_frames("nod")) + list(head_frames("still")) + list(head_frames("shake"))
    clip = [cycle[i % len(cycle)] for i in range(args.frames)]
    framing = AlignedFraming(zooms=args.zooms)
    config = PerceptionConfig(detector=args.detector, recognise_every=args.recognise_every, framing=framing)
    detector = RetinaFaceDetector(detect_width=args.detect_width) if args.detector == "retinaface" else None
    pipeline = PerceptionPipeline(EmotionRecognizer(args.model), config=config, detector=detector)
    for i, image in enumerate(clip[:10]):  # warm-up
        pipeline.process(Frame(image, i / FPS, i, "warm-up"))
    pipeline = PerceptionPipeline(pipeline.recognizer, config=config, detector=detector)
    start = time.perf_counter()
    for i, image in enumerate(clip):
        pipeline.process(Frame(image, i / FPS, i, "clip"))
    elapsed = time.perf_counter() - start
    width = f" (scans {args.detect_width} px wide)" if args.detector == "retinaface" else ""
    zooms = ",".join(f"{z:g}" for z in framing.zooms)
    print(f"detector {args.detector}{width}, zooms {zooms}, recognition every {args.recognise_every} frame(s)")
    print(f"{len(clip)} frames of 640x480 in {elapsed:.2f} s: {len(clip) / elapsed:.1f} frames/s")
    for stage, seconds in pipeline.totals.items():
        print(f"  {stage:16} {seconds / len(clip) * 1000:6.2f} ms/frame  ({seconds / elapsed:5.1%})")


if __name__ == "__main__":
    main()
