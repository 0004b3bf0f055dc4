"""Training runs that write their results to a folder: the Q-table, its heatmap and the reward curve."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from hredm.catalogs import Catalog
from hredm.decision.env import SimulatedUserEnv
from hredm.decision.plots import plot_qtable, plot_rewards
from hredm.decision.qlearning import QLearningConfig, TrainingResult, train
from hredm.decision.qtable import QTable
from hredm.decision.rewards import PAPER_REWARD, RewardConfig
from hredm.decision.users import UserModel
from hredm.files import atomic_write_text, staged_output_dir

OUTPUT_FILES = ("qtable.json", "qtable.csv", "qtable.png", "rewards.csv", "rewards.png")


@dataclass
class TrainingRun:
    """A finished training run and where its files are."""

    table: QTable
    result: TrainingResult
    out: Path


def train_qtable(
    catalog: Catalog,
    user: UserModel,
    config: QLearningConfig,
    seed: int,
    reward: RewardConfig = PAPER_REWARD,
    on_episode: Callable[[int, float], None] | None = None,
) -> tuple[QTable, TrainingResult]:
    """Train Algorithm 2 against ``user`` and wrap the agent's table with its provenance."""
    env = SimulatedUserEnv(catalog, user, reward=reward, max_steps=config.max_steps)
    result = train(env, config, seed, on_episode=on_episode)
    table = QTable.from_array(
        catalog,
        result.agent.q,
        hyperparameters={**config.to_dict(), "reward": reward.to_dict()},
        seed=seed,
        user_model=user.to_dict(),
    )
    return table, result


def write_training_run(table: QTable, result: TrainingResult, out: str | Path, *, force: bool = False) -> Path:
    """Write the five output files into ``out`` atomically (all of them or, on an error, none)."""
    with staged_output_dir(out, force=force) as staging:
        table.save(staging / "qtable.json")
        atomic_write_text(staging / "qtable.csv", table.to_csv())
        plot_qtable(table, staging / "qtable.png", title=f"Q-table: {table.catalog}, seed {table.seed}")
        atomic_write_text(staging / "rewards.csv", rewards_csv(result))
        plot_rewards(result.episode_rewards, staging / "rewards.png", title=f"Reward per episode ({table.catalog})")
    return Path(out)


def rewards_csv(result: TrainingResult) -> str:
    """One row per episode: total reward, steps, whether the user ended happy."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["episode", "reward", "steps", "reached_happiness"])
    rows = zip(result.episode_rewards, result.episode_steps, result.episode_success, strict=True)
    for episode, (reward, steps, success) in enumerate(rows, start=1):
        writer.writerow([episode, f"{reward:.4f}", steps, int(success)])
    return buffer.getvalue()
