"""``hredm emotion``: train, evaluate, export and run the SE-ResNet emotion recogniser."""

from __future__ import annotations

from pathlib import Path

import typer
from tqdm import tqdm

from hredm.cli._errors import reports_errors

app = typer.Typer(help="The paper's SE-ResNet emotion recogniser (Table 1).", no_args_is_help=True)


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
    no_bf16: bool = typer.Option(False, "--no-bf16", help="Train in float32 instead of bf16 autocast."),
    resume: bool = typer.Option(False, "--resume", help="Continue the run in OUT from its last checkpoint."),
    force: bool = typer.Option(False, "--force", help="Start afresh in a non-empty OUT."),
) -> None:
    """Train on the train split, keep the best epoch on the validation split, checkpoint every epoch.

    Example: hredm emotion train --data ../shared/data/fer2013 --out runs/emotion --epochs 30
    """
    from hredm.recognition.data import load_splits
    from hredm.recognition.train import TrainConfig
    from hredm.recognition.train import train as run_training

    config = TrainConfig(model=model, epochs=epochs, batch_size=batch_size, learning_rate=learning_rate,
                         seed=seed, threads=threads, bf16=not no_bf16)
    if not resume and out.is_dir() and any(out.iterdir()) and not force:
        from hredm.errors import OutputExistsError

        raise OutputExistsError(f"output folder {out} is not empty; pass --resume to continue or --force to restart")
    train_set, val_set = load_splits(data, config.preprocessing.size)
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

    def report(m) -> None:  # type: ignore[no-untyped-def]
        typer.echo(f"epoch {m.epoch:3d}  train loss {m.train_loss:.3f} acc {m.train_accuracy:.3f}  "
                   f"val loss {m.val_loss:.3f} acc {m.val_accuracy:.4f} macro-F1 {m.val_macro_f1:.4f}  "
                   f"lr {m.learning_rate:.2e}  {m.seconds:.0f}s", )

    history = run_training(config, train_set, val_set, out, resume=resume, force=force, data_description=str(data),
                           on_epoch=report, progress=progress)
    best = max(history, key=lambda h: h.val_accuracy)
    typer.echo(f"best epoch {best.epoch}: validation accuracy {best.val_accuracy:.4f}; checkpoint {out / 'best.pt'}")
