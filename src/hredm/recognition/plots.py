"""Pictures of the recognition layer: the training curve (Fig. 5) and the confusion matrix."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hredm.plotting import pyplot, save_figure
from hredm.recognition.metrics import ClassificationReport


def plot_training_curve(history: Sequence[Any], path: str | Path) -> Path:
    """Validation accuracy and loss per epoch (as Fig. 5), with training accuracy for reference."""
    plt = pyplot()
    epochs = [h.epoch for h in history]
    fig, acc_ax = plt.subplots(figsize=(7, 3.8))
    acc_ax.plot(epochs, [h.val_accuracy for h in history], "o-", color="tab:green", label="validation accuracy")
    acc_ax.plot(
        epochs,
        [h.train_accuracy for h in history],
        "--",
        color="tab:green",
        alpha=0.5,
        label="training accuracy (augmented)",
    )
    acc_ax.set_xlabel("epoch")
    acc_ax.set_ylabel("accuracy")
    acc_ax.set_ylim(0, 1)
    loss_ax = acc_ax.twinx()
    loss_ax.plot(epochs, [h.val_loss for h in history], "s-", color="tab:red", label="validation loss")
    loss_ax.set_ylabel("loss")
    lines = acc_ax.get_legend_handles_labels()
    more = loss_ax.get_legend_handles_labels()
    acc_ax.legend(lines[0] + more[0], lines[1] + more[1], loc="center right")
    acc_ax.set_title("Emotion recognition: validation accuracy and loss")
    return save_figure(fig, path)


def plot_confusion(report: ClassificationReport, path: str | Path, title: str = "Confusion matrix") -> Path:
    """Row-normalised confusion matrix with counts."""
    plt = pyplot()
    matrix = report.confusion
    rates = matrix / matrix.sum(axis=1, keepdims=True).clip(min=1)
    fig, ax = plt.subplots(figsize=(5.5, 4.8))
    image = ax.imshow(rates, cmap="Blues", vmin=0, vmax=1)
    names = list(report.class_names)
    ax.set_xticks(range(len(names)), names, rotation=30)
    ax.set_yticks(range(len(names)), names)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(
                j,
                i,
                f"{matrix[i, j]}\n{rates[i, j]:.0%}",
                ha="center",
                va="center",
                fontsize=7,
                color="white" if rates[i, j] > 0.5 else "black",
            )
    ax.set_title(f"{title}: accuracy {report.accuracy:.3f}")
    fig.colorbar(image, ax=ax)
    return save_figure(fig, path)
