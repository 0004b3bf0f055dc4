"""``hredm emotion``: train, evaluate, export and run the SE-ResNet emotion recogniser."""

from __future__ import annotations

from pathlib import Path

import typer
from tqdm import tqdm

from hredm.cli._errors import reports_errors

app = typer.Typer(help="The paper's SE-ResNet emotion recogniser (Table 1).", no_args_is_help=True)


def _require_training_extra() -> None:
    """Training and export need PyTorch and ONNX, which inference does not: say how to get them."""
    try:
        import onnx  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        from hredm.errors import ConfigError

        raise ConfigError(
            f"this command needs the training extra ({exc.name} is missing): pip install 'hredm[train]'"
        ) from None


@app.command()
@reports_errors
def train(
    data: Path = typer.Option(..., "--data", help="Image-folder root with train/ and val/ splits of face crops."),
    out: Path = typer.Option(..., "--out", help="Run folder: checkpoints, metrics.csv and curve.png."),
    model: str = typer.Option("se_resnet50", "--model", help="Architecture: se_resnet50, resnet50, se_resnet_small."),
    epochs: int = typer.Option(30, "--epochs", help="Epochs (with --resume: the new total)."),
    batch_size: int = typer.Option(64, "--batch-size", help="Batch size."),
    learning_rate: float = typer.Option(2e-3, "--learning-rate", help="Peak learning rate (AdamW)."),
    seed: int = typer.Option(0, "--seed", help="Random seed."),
    threads: int | None = typer.Option(None, "--threads", help="CPU threads for torch (default: all cores)."),
    bf16: bool | None = typer.Option(
        None, "--bf16/--no-bf16", help="bf16 autocast, or float32 (default: bf16 where the CPU computes it natively)."
    ),
    low_res_size: int = typer.Option(48, "--low-res-size", help="Input side of all but the last epochs (0: none)."),
    full_res_epochs: int = typer.Option(3, "--full-res-epochs", help="Last epochs at the model's size (64)."),
    ema_decay: float = typer.Option(0.998, "--ema-decay", help="Average of the weights per step (0: none)."),
    full_res_lr: float | None = typer.Option(
        None, "--full-res-lr", help="Peak of a cosine of their own for the full-size epochs (default: one cosine)."
    ),
    init: Path | None = typer.Option(None, "--init", help="Start from an exported .onnx model's weights."),
    erase: float = typer.Option(0.0, "--erase", help="Probability of random erasing per image."),
    relight: float = typer.Option(
        0.0, "--relight", help="Probability of relighting per image (a saturating gain and a light ramp, toned again)."
    ),
    compile_model: bool = typer.Option(False, "--compile", help="torch.compile the training step (faster)."),
    labels: str = typer.Option(
        "fer2013", "--labels", help="What to learn: fer2013 (single labels), ferplus (the ten votes) or blend."
    ),
    vote_weight: float = typer.Option(0.5, "--vote-weight", help="With --labels blend: the votes' share, in [0, 1]."),
    mixup: float = typer.Option(0.0, "--mixup", help="Mixup's Beta(α, α) on images and soft labels (0: none)."),
    no_tone_train: bool = typer.Option(
        False, "--no-tone-train", help="Do not apply the tone step to training images (a pre-toned split)."
    ),
    tone: str = typer.Option(
        "fer2013-equalize", "--tone", help="The model's tone step, in training and at inference (none: no step)."
    ),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in OUT from its last checkpoint."),
    force: bool = typer.Option(False, "--force", help="Start afresh in a non-empty OUT."),
) -> None:
    """Train on the train split, keep the best epoch on the validation split, checkpoint every epoch.

    Example: hredm emotion train --data ../shared/data/fer2013 --out runs/emotion --epochs 30
    """
    _require_training_extra()
    from hredm.errors import DataFileError
    from hredm.recognition.augment import AugmentConfig
    from hredm.recognition.data import for_training, load_splits
    from hredm.recognition.preprocess import Preprocessing
    from hredm.recognition.train import (
        LAST,
        EpochMetrics,
        TrainConfig,
        check_init,
        check_run_folder,
        epoch_score,
        native_bf16,
    )
    from hredm.recognition.train import train as run_training

    config = TrainConfig(
        model=model,
        epochs=epochs,
        batch_size=batch_size,
        learning_rate=learning_rate,
        seed=seed,
        threads=threads,
        bf16=native_bf16() if bf16 is None else bf16,
        low_res_size=low_res_size or None,
        full_res_epochs=full_res_epochs,
        ema_decay=ema_decay,
        full_res_learning_rate=full_res_lr,
        init=str(init) if init is not None else None,
        compile=compile_model,
        augment=AugmentConfig(erase=erase, relight=relight),
        labels=labels,
        vote_weight=vote_weight,
        mixup=mixup,
        tone_train=not no_tone_train,
        preprocessing=Preprocessing(tone=None if tone == "none" else tone),
    )
    check_run_folder(out, resume=resume, force=force)  # before the slow data load
    if resume and (out / LAST).is_file():
        if init is not None or full_res_lr is not None:
            typer.echo("note: resuming: the run's own recipe holds; --init and --full-res-lr are not used", err=True)
    else:
        check_init(config)  # a model that cannot start this run is said now, not after the data load
    train_set, val_set = load_splits(data, config.preprocessing.size)
    if config.labels != "fer2013" and train_set.votes is None:
        raise DataFileError(data, f"--labels {config.labels} needs FER+ votes: no ferplus.csv beside train/ and val/")
    train_set = for_training(train_set, config.labels)
    for name, split in (("train", train_set), ("val", val_set)):
        skipped = ", ".join(f"{n} {reason}" for reason, n in sorted(split.skipped.items())) or "nothing"
        typer.echo(f"{name}: {len(split)} images {split.class_counts()}; skipped {skipped}")
    bar: tqdm | None = None

    def progress(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = tqdm(total=total, unit="batch", leave=False, disable=None)
        bar.update()
        if done == total:
            bar.close()
            bar = None

    def report(m: EpochMetrics) -> None:
        typer.echo(
            f"epoch {m.epoch:3d}  train loss {m.train_loss:.3f} acc {m.train_accuracy:.3f}  "
            f"val loss {m.val_loss:.3f} acc {m.val_accuracy:.4f} macro-F1 {m.val_macro_f1:.4f} "
            f"(EMA {m.val_accuracy_ema:.4f})  FER+ {m.val_accuracy_ferplus:.4f} "
            f"(EMA {m.val_accuracy_ferplus_ema:.4f})  "
            f"{m.size} px  lr {m.learning_rate:.2e}  {m.seconds:.0f}s",
        )

    history = run_training(
        config,
        train_set,
        val_set,
        out,
        resume=resume,
        force=force,
        data_description=str(data),
        on_epoch=report,
        progress=progress,
    )
    full = [h for h in history if h.size == config.preprocessing.size] or history
    best = max(full, key=lambda h: epoch_score(config, h))
    typer.echo(
        f"best full-size epoch {best.epoch}: validation accuracy {best.val_accuracy:.4f} "
        f"(EMA {best.val_accuracy_ema:.4f}), FER+ {best.val_accuracy_ferplus:.4f} "
        f"(EMA {best.val_accuracy_ferplus_ema:.4f}); checkpoint {out / 'best.pt'}"
    )


@app.command()
@reports_errors
def evaluate(
    data: Path = typer.Option(..., "--data", help="Image folder of face crops: DIR/<class>/<image>."),
    model: Path | None = typer.Option(None, "--model", help="An exported .onnx model (default: the shipped one)."),
    flip: bool = typer.Option(False, "--flip", help="Test-time flip: average with the mirrored crop."),
    blur_sigma: float | None = typer.Option(None, "--blur-sigma", help="Override the model's input low-pass."),
    tone: str | None = typer.Option(None, "--tone", help="Override the model's tone step (a step's name, or none)."),
    out: Path | None = typer.Option(None, "--out", help="Also write report.json and confusion.png to this folder."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
    labels: str = typer.Option(
        "fer2013", "--labels", help="Compare with fer2013 (the folder's label) or ferplus (the majority of ten votes)."
    ),
    prior_shift: float | None = typer.Option(
        None,
        "--prior-shift",
        help="The class-prior knob (a logit shift towards FER2013's prior; default: the model's).",
    ),
) -> None:
    """Accuracy, macro-F1, per-class precision/recall/F1 and the confusion matrix on labelled face crops.

    With --labels ferplus (ferplus.csv in or beside the folder): against the majority of FER+'s ten votes (faces
    with a tie or a majority outside the five left out, and counted), and the agreement with the votes.

    Example: hredm emotion evaluate --data ../shared/data/fer2013/val --labels ferplus --json
    """
    import json

    from hredm.cli._format import table
    from hredm.files import atomic_write_text
    from hredm.recognition.evaluate import evaluate_folder
    from hredm.recognition.plots import plot_confusion
    from hredm.recognition.recognizer import EmotionRecognizer

    recognizer = EmotionRecognizer(model, flip_average=flip, blur_sigma=blur_sigma, tone=tone, prior_shift=prior_shift)
    evaluation = evaluate_folder(data, recognizer, labels)
    report = evaluation.report
    document = {
        "data": str(data),
        "model": str(recognizer.path),
        "labels": labels,
        "flip": flip,
        "blur_sigma": recognizer.preprocessing.blur_sigma,
        "tone": recognizer.preprocessing.tone,
        "prior_shift": recognizer.prior_shift,
        **report.to_dict(),
        **({"agreement": evaluation.agreement} if evaluation.agreement else {}),
        "skipped": dict(evaluation.skipped),
    }
    if out is not None:
        atomic_write_text(out / "report.json", json.dumps(document, indent=2) + "\n")
        plot_confusion(report, out / "confusion.png", title=f"{Path(data).name}")
    if as_json:
        typer.echo(json.dumps(document))
        return
    skipped = ", ".join(f"{n} {k}" for k, n in sorted(evaluation.skipped.items())) or "nothing"
    against = "FER+ majority of ten votes" if labels == "ferplus" else "FER2013's labels"
    typer.echo(f"{report.n} images from {data} (skipped {skipped}); model {recognizer.path.name}; {against}")
    typer.echo(f"accuracy {report.accuracy:.4f}   macro-F1 {report.macro_f1:.4f}")
    if evaluation.agreement:
        agreement = evaluation.agreement
        typer.echo(
            f"mean probability of the majority class {agreement['mean_majority_probability']}   "
            f"cross-entropy to the votes {agreement['cross_entropy_to_votes']}"
        )
    typer.echo("")
    rows = [[name, m["precision"], m["recall"], m["f1"], m["support"]] for name, m in report.per_class().items()]
    typer.echo(table(["class", "precision", "recall", "F1", "support"], rows))
    typer.echo("\n" + report.confusion_text())
    if out is not None:
        typer.echo(f"\nWrote {out / 'report.json'} and {out / 'confusion.png'}")


@app.command()
@reports_errors
def export(
    checkpoint: Path = typer.Option(..., "--checkpoint", help="A checkpoint from 'hredm emotion train' (best.pt)."),
    out: Path = typer.Option(..., "--out", help="The .onnx file to write."),
    calibrate: Path | None = typer.Option(
        None, "--calibrate", help="Fit the probabilities' temperature on this image folder of labelled crops."
    ),
    precision: float = typer.Option(
        0.85, "--precision", help="With --calibrate: the threshold's target share of right readings."
    ),
    prior_shift: float = typer.Option(
        0.0, "--prior-shift", help="The class-prior knob the model runs with by default (its calibration includes it)."
    ),
    calibrate_labels: str | None = typer.Option(
        None,
        "--calibrate-labels",
        help="With --calibrate: fit on fer2013 (the folder's labels) or ferplus (the votes' majority) "
        "[ferplus where a ferplus.csv is found, else fer2013].",
    ),
) -> None:
    """Export a checkpoint to one ONNX file with its metadata (classes, input, preprocessing, data, metrics).

    With --calibrate, a temperature fitted on held-out faces is baked into the model (calibrated probabilities),
    and the confidence threshold above which readings are right PRECISION of the time is recorded; the perception
    smoother waits on it. Both are fitted on FER+'s labels (the majority of ten people's votes) where the folder
    has them: "right" then means agreeing with what most people see, not with one person's label, and the loop
    waits ("uncertain") exactly when a reading would too often disagree with them.

    Example: hredm emotion export --checkpoint runs/emotion/best.pt --out emotion.onnx --calibrate DATA/val
    """
    _require_training_extra()
    from hredm.errors import ConfigError
    from hredm.recognition.calibration import calibrate as fit
    from hredm.recognition.data import ferplus_majority, load_image_folder
    from hredm.recognition.evaluate import with_votes
    from hredm.recognition.export import checkpoint_logits, export_onnx, read_metadata
    from hredm.recognition.recognizer import PRIOR_GAP
    from hredm.recognition.train import load_checkpoint

    if out.suffix != ".onnx":
        raise ConfigError(f"--out must name a .onnx file, got {out}")
    if not 0 < precision < 1:
        raise ConfigError(f"--precision must be in (0, 1), got {precision}")
    if not -10 <= prior_shift <= 10:
        raise ConfigError(f"--prior-shift must be in [-10, 10], got {prior_shift}")
    if calibrate_labels not in (None, "fer2013", "ferplus"):
        raise ConfigError(f"--calibrate-labels must be fer2013 or ferplus, got {calibrate_labels!r}")
    calibration = None
    if calibrate is not None:
        size = load_checkpoint(checkpoint)["config"]["preprocessing"]["size"]
        labels_used = calibrate_labels or ("ferplus" if _has_votes(calibrate) else "fer2013")
        if labels_used == "ferplus":
            held_out = with_votes(calibrate, size)
            assert held_out.votes is not None
            majority, _, _ = ferplus_majority(held_out.votes)
            held_out = held_out.subset(majority >= 0)
            targets = majority[majority >= 0]
        else:
            held_out = load_image_folder(calibrate, size, dedupe=False)
            targets = held_out.labels
        logits = checkpoint_logits(checkpoint, held_out.images)
        offset = prior_shift * PRIOR_GAP if prior_shift else None
        calibration = fit(logits, targets, f"{calibrate} ({labels_used} labels)", precision, offset)
        typer.echo(
            f"calibration on {calibration.faces} faces: temperature {calibration.temperature:.3f}, ECE "
            f"{calibration.ece_before:.4f} -> {calibration.ece_after:.4f} (fit on one half, measured on the other: "
            f"{calibration.ece_after_heldout:.4f}), NLL {calibration.nll_before:.4f} -> {calibration.nll_after:.4f}; "
            f"threshold {calibration.threshold:.3f} (right {precision:.0%} of the time, "
            f"{calibration.threshold_coverage:.0%} of faces above it)"
        )
    export_onnx(checkpoint, out, calibration, prior_shift)
    metadata = read_metadata(out)
    accuracy = metadata["validation"].get("accuracy")
    typer.echo(
        f"Wrote {out} ({out.stat().st_size / 1e6:.1f} MB): {metadata['architecture']}, best epoch "
        f"{metadata['best_epoch']}, validation accuracy {accuracy if accuracy is None else f'{accuracy:.4f}'}"
    )


@app.command()
@reports_errors
def predict(
    images: list[Path] = typer.Argument(..., help="Face crops (any size, grayscale or colour)."),
    model: Path | None = typer.Option(None, "--model", help="An exported .onnx model (default: the shipped one)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object per line."),
) -> None:
    """Probabilities over the five emotions for face crops.

    Example: hredm emotion predict face1.jpg face2.png --json
    """
    import json

    from PIL import Image, UnidentifiedImageError

    from hredm.errors import DataFileError
    from hredm.recognition.recognizer import EmotionRecognizer

    faces = []
    for path in images:
        try:
            with Image.open(path) as image:
                faces.append(image.convert("RGB"))
        except FileNotFoundError:
            raise DataFileError(path, "image not found") from None
        except (OSError, UnidentifiedImageError, Image.DecompressionBombError) as exc:
            raise DataFileError(path, f"not a readable image ({type(exc).__name__})") from None
    recognizer = EmotionRecognizer(model)
    probabilities = recognizer.predict(faces)
    for path, row in zip(images, probabilities, strict=True):
        scores = {name: round(float(p), 4) for name, p in zip(recognizer.metadata["class_names"], row, strict=True)}
        best = max(scores, key=lambda k: scores[k])
        if as_json:
            typer.echo(
                json.dumps({"image": str(path), "emotion": best, "confidence": scores[best], "probabilities": scores})
            )
        else:
            bars = "  ".join(f"{k} {v:.2f}" for k, v in scores.items())
            typer.echo(f"{path}: {best} ({scores[best]:.2f})   {bars}")


def _has_votes(folder: Path) -> bool:
    from hredm.errors import DataFileError
    from hredm.recognition.evaluate import votes_file

    try:
        votes_file(folder)
    except DataFileError:
        return False
    return True
