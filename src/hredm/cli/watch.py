"""``hredm watch``: faces, emotions and head gestures from a camera, a video, an image or a folder of images."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from hredm.cli._errors import reports_errors


@reports_errors
def watch(
    source: str = typer.Option(..., "--source", help="A camera index (0), a video file, an image or a folder."),
    out: Path | None = typer.Option(None, "--out", help="Write an annotated video (.mp4), or an image for images."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per frame or image."),
    model: Path | None = typer.Option(None, "--model", help="An exported .onnx emotion model (default: shipped)."),
    max_frames: int | None = typer.Option(None, "--max-frames", help="Stop after this many frames."),
    detector: str = typer.Option(
        "retinaface", "--detector", help="Face detector: retinaface (learned, with landmarks) or haar."
    ),
    detect_width: int | None = typer.Option(
        None, "--detect-width", help="Width of the frame the detector scans (default: retinaface 960, haar 400)."
    ),
    zooms: str | None = typer.Option(
        None, "--zooms", help="Crops per face, their readings averaged (faces with landmarks) [1,1.08,1.16]; 1: one."
    ),
) -> None:
    """Detect, track and recognise faces, and read nods (yes) and shakes (no) of the target user.

    Example: hredm watch --source clip.mp4 --out annotated.mp4 --json
    """
    from hredm.errors import ConfigError
    from hredm.perception.annotate import AnnotatedOutput, annotate
    from hredm.perception.faces import AlignedFraming, make_detector, parse_zooms
    from hredm.perception.pipeline import PerceptionConfig, PerceptionPipeline
    from hredm.perception.sources import CameraSource, FolderSource, open_source
    from hredm.recognition.recognizer import EmotionRecognizer

    if out is not None and out.suffix.lower() not in (".mp4", ".avi", ".png", ".jpg"):
        raise ConfigError(f"--out must end in .mp4, .avi, .png or .jpg, got {out}")
    face_detector = make_detector(detector, detect_width)  # before the source opens: a wrong name opens no camera
    framing = AlignedFraming(zooms=parse_zooms(zooms)) if zooms is not None else AlignedFraming()
    stream = open_source(source)
    config = PerceptionConfig(detector=detector, framing=framing)
    pipeline = PerceptionPipeline(EmotionRecognizer(model), face_detector, config=config)
    writer = AnnotatedOutput(out, getattr(stream, "fps", 30.0), stream.independent) if out is not None else None
    frames, frames_in = 0, iter(stream)
    try:
        while True:
            started = time.perf_counter()
            frame = next(frames_in, None)
            if frame is None:
                break
            pipeline.totals["read"] += time.perf_counter() - started
            if stream.independent:
                pipeline.reset()
            result = pipeline.process(frame)
            frames += 1
            if as_json:
                typer.echo(json.dumps(result.to_dict()))
            elif result.gestures or frame.index % 30 == 0 or stream.independent:
                target = result.target
                said = target.emotion.label if target.emotion is not None else f"uncertain ({target.reason})"
                gesture = f"  gesture: {result.gestures[0].gesture.value}" if result.gestures else ""
                typer.echo(f"{frame.source} #{frame.index}: {len(result.faces)} face(s), target {said}{gesture}")
            if writer is not None:
                writer.write(annotate(result), frame.source)
            if max_frames is not None and frames >= max_frames:
                break
    finally:
        stream.close()
        if writer is not None:
            writer.close()
    if isinstance(stream, FolderSource) and stream.skipped:
        for name, problem in stream.skipped:
            typer.echo(f"skipped {name}: {problem}", err=True)
    if isinstance(stream, CameraSource) and stream.stopped_reason:
        typer.echo(f"stopped: {stream.stopped_reason}", err=True)
    if pipeline.frames and not as_json:
        per_stage = ", ".join(f"{k} {v / pipeline.frames * 1000:.1f} ms" for k, v in pipeline.totals.items())
        typer.echo(f"{pipeline.frames} frames; per frame: {per_stage}")
