"""Pictures of the decision layer: the Q-table heatmap (Fig. 9) and the reward curve (Fig. 8)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hredm.decision.qtable import QTable
from hredm.emotions import EMOTIONS
from hredm.plotting import pyplot, save_figure


def plot_qtable(table: QTable, path: str | Path, title: str | None = None) -> Path:
    """A heatmap laid out as Fig. 9: rows behaviors, columns emotions, each cell's value written in it."""
    plt = pyplot()
    values = table.values.T
    fig, ax = plt.subplots(figsize=(1.3 * len(EMOTIONS) + 3, 0.55 * len(table.behaviors) + 1.5))
    limit = float(np.abs(values).max()) or 1.0
    image = ax.imshow(values, cmap="RdYlGn", vmin=-limit, vmax=limit, aspect="auto")
    ax.set_xticks(range(len(EMOTIONS)), [e.label for e in EMOTIONS])
    ax.set_yticks(range(len(table.behaviors)), [b.replace("_", " ") for b in table.behaviors])
    best = values.argmax(axis=0)
    for row in range(values.shape[0]):
        for column in range(values.shape[1]):
            weight = "bold" if best[column] == row else "normal"
            ax.text(column, row, f"{values[row, column]:.3f}", ha="center", va="center", fontsize=8, weight=weight)
    ax.set_title(title or f"Q-table ({table.catalog})")
    fig.colorbar(image, ax=ax, label="Q(s, a)")
    return save_figure(fig, path)


def plot_rewards(rewards: Sequence[float], path: str | Path, title: str = "Reward per episode") -> Path:
    """Total reward per training episode with a moving average, as Fig. 8."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    episodes = np.arange(1, len(rewards) + 1)
    ax.plot(episodes, rewards, color="tab:blue", alpha=0.45, label="episode reward")
    window = max(1, min(10, len(rewards) // 5))
    if window > 1:
        smooth = np.convolve(rewards, np.ones(window) / window, mode="valid")
        ax.plot(episodes[window - 1 :], smooth, color="tab:blue", label=f"mean of {window}")
    ax.axhline(0.0, color="grey", linewidth=0.8)
    ax.set_xlabel("episode")
    ax.set_ylabel("reward")
    ax.set_title(title)
    ax.legend(loc="lower right")
    return save_figure(fig, path)


def plot_nonpreferred(curves: dict[str, np.ndarray], path: str | Path, users: int) -> Path:
    """Cumulative non-preferred proposals against proposals, one line per learner (the personalisation benchmark)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, curve in curves.items():
        ax.plot(np.arange(1, len(curve) + 1), curve, label=name, linewidth=1.8)
    ax.set_xlabel("proposals to a new user")
    ax.set_ylabel("non-preferred proposals so far (mean)")
    ax.set_title(f"Learning a new user's preferences ({users} simulated users)")
    ax.grid(alpha=0.3)
    ax.legend()
    return save_figure(fig, path)
