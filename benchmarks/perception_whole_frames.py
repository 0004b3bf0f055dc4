"""Proxy for whole-face photographs: FER2013 validation faces placed into larger frames.

Each face crop is scaled (80–220 px), placed at a random position of a 640×480 frame over a random background
(smooth gradients and texture), and relit (gain and an illumination ramp). The whole frame goes through the
perception pipeline (detect, crop, recognise). Reported: how often the face is found, the five-class accuracy on
whole frames (a frame whose face is not found counts as wrong) and on the found ones, next to the recogniser's
accuracy on the original crops of the same faces.

A face counts as found when a box overlaps the placed crop (IoU > 0.3) or lies mostly inside it (at least 0.6 of
the box's area) and is at least 0.35 of its side: some of FER2013's crops are zoomed out, and their face, found,
is a smaller box inside the crop (a fragment of a face, an eye, is smaller still). The backgrounds hold no face,
so a box there is the crop's. The share found by overlap alone (the first criterion) is printed too; the
recognition is read from the hit that overlaps the crop best.

Run: .venv/bin/python benchmarks/perception_whole_frames.py [--data ../shared/data/fer2013/val] [--limit 1000]
     [--detector retinaface|haar] [--detect-width 960] [--no-align] [--max-tilt 10] [--zooms 1,1.08,1.16]
     [--model M] [--flip-average]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hredm.errors import ConfigError
from hredm.perception.faces import AlignedFraming, Box, parse_zooms
from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
from hredm.perception.retinaface import RetinaFaceDetector
from hredm.perception.sources import Frame
from hredm.recognition.data import CLASS_NAMES, load_image_folder
from hredm.recognition.recognizer import EmotionRecognizer

WIDTH, HEIGHT = 640, 480


def compose(face: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, Box, np.ndarray]:
    """A 640×480 RGB frame with ``face`` (gray) somewhere in it, where it is, and the rescaled face before the
    relighting."""
    import cv2

    side = int(rng.integers(80, 221))
    scaled = cv2.resize(face, (side, side), interpolation=cv2.INTER_CUBIC).astype(np.float32)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    angle = rng.uniform(0, 2 * np.pi)
    background = 60 + 120 * (0.5 + 0.5 * np.sin((xx * np.cos(angle) + yy * np.sin(angle)) / rng.uniform(80, 400)))
    background += rng.normal(0, rng.uniform(2, 12), (HEIGHT, WIDTH))
    x, y = int(rng.integers(0, WIDTH - side)), int(rng.integers(0, HEIGHT - side))
    frame = background
    frame[y : y + side, x : x + side] = scaled
    ramp = 1 + rng.uniform(-0.25, 0.25) * (xx / WIDTH - 0.5) * 2
    frame = np.clip(frame * rng.uniform(0.7, 1.25) * ramp, 0, 255).astype(np.uint8)
    return np.repeat(frame[:, :, None], 3, axis=2), Box(x, y, side, side), scaled.clip(0, 255).astype(np.uint8)


def is_the_placed_face(box: Box, placed: Box) -> tuple[bool, bool]:
    """(found by either criterion, found by overlap alone): see the module's docstring."""
    overlap = box.iou(placed) > 0.3
    inside = box.area > 0 and box.intersection(placed) >= 0.6 * box.area and min(box.w, box.h) >= 0.35 * placed.w
    return overlap or inside, overlap


def zooms_argument(text: str) -> tuple[float, ...]:
    """``--zooms`` of the perception benchmarks: :func:`parse_zooms`, its error an argparse error (no traceback)."""
    try:
        return parse_zooms(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data/fer2013/val"))
    parser.add_argument("--limit", type=int, default=1000, help="faces used (a seeded sample), 0 for all")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--detector", default="retinaface", help="retinaface or haar")
    parser.add_argument("--detect-width", type=int, default=960, help="RetinaFace's whole-frame scan width")
    parser.add_argument("--no-align", action="store_true", help="square crops around the box, even with landmarks")
    parser.add_argument("--max-tilt", type=float, default=AlignedFraming().max_tilt, help="tilt kept in aligned crops")
    parser.add_argument(
        "--zooms",
        type=zooms_argument,
        default=AlignedFraming().zooms,
        help="aligned crops per face, e.g. 1,1.08,1.16 or 1",
    )
    parser.add_argument("--model", type=Path, help="ONNX emotion model (default: the shipped one)")
    parser.add_argument("--flip-average", action="store_true", help="classify each crop and its mirror image")
    args = parser.parse_args()
    data = load_image_folder(args.data, 48, dedupe=False)
    rng = np.random.default_rng(args.seed)
    order = rng.permutation(len(data))[: args.limit or None]
    framing = AlignedFraming(max_tilt=args.max_tilt, zooms=args.zooms)
    config = PerceptionConfig(detector=args.detector, align=not args.no_align, framing=framing)
    detector = RetinaFaceDetector(detect_width=args.detect_width) if args.detector == "retinaface" else None
    recognizer = EmotionRecognizer(args.model, flip_average=args.flip_average)
    pipeline = PerceptionPipeline(recognizer, config=config, detector=detector)
    crop_predictions = pipeline.recognizer.predict([data.images[i] for i in order]).argmax(1)
    found, found_by_overlap, whole_correct, found_correct, found_crop_correct, cut_correct = 0, 0, 0, 0, 0, 0
    rescaled_correct = 0
    for n, index in enumerate(order):
        image, placed, rescaled = compose(data.images[index], rng)
        pipeline.reset()
        result = pipeline.process(Frame(image, 0.0, n, "proxy"))
        # The placed crop cut back out of the frame: what the proxy's resampling and relighting alone cost.
        cut = image[int(placed.y) : int(placed.y + placed.h), int(placed.x) : int(placed.x + placed.w)]
        cut_correct += int(pipeline.recognizer.predict([cut]).argmax()) == data.labels[index]
        rescaled_correct += int(pipeline.recognizer.predict([rescaled]).argmax()) == data.labels[index]
        hit = [f for f in result.faces if f.box is not None and is_the_placed_face(f.box, placed)[0]]
        found_by_overlap += any(f.box is not None and is_the_placed_face(f.box, placed)[1] for f in result.faces)
        if hit:
            found += 1
            face = max(hit, key=lambda f: f.box.iou(placed) if f.box is not None else 0.0)
            best = max(face.probabilities, key=lambda k: face.probabilities[k])
            correct = best == CLASS_NAMES[data.labels[index]]
            whole_correct += correct
            found_correct += correct
            found_crop_correct += crop_predictions[n] == data.labels[index]
    total = len(order)
    crop_accuracy = float(np.mean(crop_predictions == data.labels[order]))
    zooms = ", ".join(f"{z:g}" for z in framing.zooms)
    aligned = f"aligned crops with landmarks (tilt kept: {args.max_tilt:g}°, zooms {zooms}, readings averaged)"
    crops = "square crops" if args.no_align else aligned
    print(f"{total} FER2013 validation faces from {args.data}, placed into 640x480 frames (seed {args.seed})")
    width = f" (scans {args.detect_width} px wide)" if args.detector == "retinaface" else ""
    flip = ", crop and mirror averaged" if args.flip_average else ""
    print(f"  detector {args.detector}{width}, {crops}, model {pipeline.recognizer.path.name}{flip}")
    print(f"  face found (a box over the placed crop, or inside it):      {found / total:.4f}")
    print(f"  face found (IoU > 0.3 with the placed crop alone):          {found_by_overlap / total:.4f}")
    print(f"  five-class accuracy, whole frames (missed = wrong): {whole_correct / total:.4f}")
    print(f"  five-class accuracy, frames where the face was found: {found_correct / max(found, 1):.4f}")
    print(f"  five-class accuracy, the found faces as crops:       {found_crop_correct / max(found, 1):.4f}")
    print(f"  five-class accuracy, all faces as crops:             {crop_accuracy:.4f}")
    print(f"  five-class accuracy, all placed crops cut out of the frames: {cut_correct / total:.4f}")
    print(f"  five-class accuracy, all crops rescaled, before relighting:  {rescaled_correct / total:.4f}")


if __name__ == "__main__":
    main()
