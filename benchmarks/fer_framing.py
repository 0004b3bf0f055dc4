"""How FER2013 frames a face, measured with the learned detector's landmarks: the numbers behind aligned crops.

Each validation crop (48×48) is upscaled to 160 px and placed, border repeated, in the middle of a 320×320 frame;
RetinaFace finds the face and its eyes. Printed: the share of crops where a face was found, and the median (with
the 10th and 90th percentiles) of the eye distance, the distance from the eyes' to the mouth's midpoint, the
eye-line midpoint and the eye-line angle, each relative to the crop. ``faces.AlignedFraming`` takes its defaults
from these medians (docs/perception.md).

Run: .venv/bin/python benchmarks/fer_framing.py [--data ../shared/data/fer2013/val] [--limit 1000]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from hredm.perception.retinaface import RetinaFaceDetector
from hredm.recognition.data import load_image_folder

SIDE, FRAME = 160, 320


def main() -> None:
    import cv2

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"))
    parser.add_argument("--limit", type=int, default=1000, help="faces used (a seeded sample), 0 for all")
    args = parser.parse_args()
    data = load_image_folder(args.data, 48, dedupe=False)
    order = np.random.default_rng(0).permutation(len(data))[: args.limit or None]
    detector = RetinaFaceDetector(detect_width=FRAME)
    pad = (FRAME - SIDE) // 2
    rows = []
    for index in order:
        face = cv2.resize(data.images[index], (SIDE, SIDE), interpolation=cv2.INTER_CUBIC)
        frame = cv2.copyMakeBorder(face, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
        found = [b for b in detector.detect(frame) if b.landmarks is not None]
        if not found:
            continue
        best = max(found, key=lambda b: b.score or 0.0)
        (lx, ly), (rx, ry), _, (mlx, mly), (mrx, mry) = best.landmarks  # type: ignore[misc]
        distance = math.hypot(rx - lx, ry - ly) / SIDE
        mid_x, mid_y = (lx + rx) / 2, (ly + ry) / 2
        mouth = math.hypot((mlx + mrx) / 2 - mid_x, (mly + mry) / 2 - mid_y) / SIDE
        angle = math.degrees(math.atan2(ry - ly, rx - lx))
        rows.append((distance, mouth, (mid_x - pad) / SIDE, (mid_y - pad) / SIDE, angle))
    values = np.array(rows)
    print(f"{len(order)} FER2013 crops from {args.data}: a face with landmarks found in {len(rows) / len(order):.3f}")
    names = (
        "eye distance / side",
        "eyes to mouth / side",
        "eye midpoint x / side",
        "eye midpoint y / side",
        "eye-line angle (deg)",
    )
    for name, column in zip(names, values.T, strict=True):
        p10, p50, p90 = np.percentile(column, [10, 50, 90])
        print(f"  {name:24} median {p50:.3f}  (10th {p10:.3f}, 90th {p90:.3f})")


if __name__ == "__main__":
    main()
