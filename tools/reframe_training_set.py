"""A FER2013 training split in which half of the faces are framed as the perception pipeline frames a face it
finds: each chosen face enlarged to 160 px on a canvas with replicated borders, found by the shipped RetinaFace,
cut out by its eye landmarks (``aligned_crop`` with the default ``AlignedFraming``), toned again as every camera
crop is; the other half, and the faces the detector misses, stay as they are. Classes other than the five are
left out; ``val/`` is linked, not copied.

The result goes into a run folder (never into the project: the images are the dataset's) and trains with
``hredm emotion train --data OUT`` (run 6 in docs/recognition.md).

Run: .venv/bin/python tools/reframe_training_set.py ../shared/data/fer2013 runs/fer-reframed [--share 0.5] [--seed 0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np

from hredm.emotions import Emotion
from hredm.perception.faces import AlignedFraming, Box, aligned_crop
from hredm.perception.retinaface import RetinaFaceDetector
from hredm.recognition.preprocess import fer2013_equalize, to_gray_square

FACE, BORDER = 160, 64  # the face's side on the canvas, and the border around it


def reframe(gray: np.ndarray, detector: RetinaFaceDetector, framing: AlignedFraming) -> np.ndarray | None:
    """The face as the pipeline would crop it (64 px, toned), or ``None`` if the detector does not find it."""
    canvas = cv2.copyMakeBorder(
        cv2.resize(gray, (FACE, FACE), interpolation=cv2.INTER_CUBIC), *(BORDER,) * 4, cv2.BORDER_REPLICATE
    )
    placed = Box(BORDER, BORDER, FACE, FACE)
    faces = [f for f in detector.detect(canvas) if f.landmarks is not None and f.iou(placed) > 0.3]
    if not faces:
        return None
    face = max(faces, key=lambda f: f.iou(placed))
    assert face.landmarks is not None
    return fer2013_equalize(to_gray_square(aligned_crop(canvas, face.landmarks, framing), 64))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, help="the FER2013 folder with train/ and val/")
    parser.add_argument("out", type=Path, help="a new folder for the result")
    parser.add_argument("--share", type=float, default=0.5, help="share of the faces re-framed")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    detector, framing = RetinaFaceDetector(detect_width=FACE + 2 * BORDER), AlignedFraming()
    args.out.mkdir(parents=True)
    (args.out / "val").symlink_to((args.data / "val").resolve())
    counts = {"reframed": 0, "kept": 0, "missed": 0}
    for folder in sorted((args.data / "train").iterdir()):
        if Emotion.from_alias(folder.name) is None:  # disgust, fear: not among the five
            continue
        target = args.out / "train" / folder.name
        target.mkdir(parents=True)
        for path in sorted(folder.iterdir()):
            gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if gray is None:
                continue
            chosen = rng.random() < args.share
            framed = reframe(gray, detector, framing) if chosen else None
            counts["reframed" if framed is not None else "missed" if chosen else "kept"] += 1
            cv2.imwrite(str(target / f"{path.stem}.png"), framed if framed is not None else gray)
        print(folder.name, counts, flush=True)
    print(counts)


if __name__ == "__main__":
    main()
