"""Evaluate a decision policy against a simulated user (greedy Q-table vs the paper's random control)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from hredm.decision.env import SimulatedUserEnv
from hredm.decision.qtable import QTable
from hredm.errors import ConfigError

Policy = Callable[[int], int]
"""Maps an emotion index to a behavior index."""


@dataclass(frozen=True)
class EvaluationResult:
    """Statistics over evaluation episodes.

    Attributes:
        episodes: Number of episodes played.
        mean_reward: Mean total reward per episode.
        std_reward: Standard deviation of the total reward.
        success_rate: Fraction of episodes that reached happiness before the step cap.
        mean_steps_to_happiness: Mean number of behaviors until happiness, over successful episodes.
        preferred_rate: Fraction of all behaviors that were the user's preferred one for the emotion.
    """

    episodes: int
    mean_reward: float
    std_reward: float
    success_rate: float
    mean_steps_to_happiness: float
    preferred_rate: float

    def to_dict(self) -> dict[str, float | int]:
        return asdict(self)


def greedy_policy(table: QTable) -> Policy:
    """Always the behavior with the highest Q-value in the current emotion."""
    best = table.values.argmax(axis=1)
    return lambda state: int(best[state])


def random_policy(n_actions: int, rng: np.random.Generator) -> Policy:
    """The paper's control (Section IV.D): a uniformly random behavior, whatever the emotion."""
    return lambda state: int(rng.integers(n_actions))


def evaluate_policy(env: SimulatedUserEnv, policy: Policy, episodes: int, seed: int) -> EvaluationResult:
    """Play ``episodes`` episodes with ``policy`` and summarise them.

    Raises:
        ConfigError: If ``episodes`` is below 1.
    """
    if episodes < 1:
        raise ConfigError(f"episodes must be at least 1, got {episodes}")
    rewards, steps_to_goal = [], []
    preferred = total_steps = 0
    state, _ = env.reset(seed=seed)
    for episode in range(episodes):
        if episode:
            state, _ = env.reset()
        total, steps, terminated, truncated = 0.0, 0, False, False
        while not (terminated or truncated):
            state, reward, terminated, truncated, info = env.step(policy(int(state)))
            total += reward
            steps += 1
            preferred += bool(info["preferred"])
        rewards.append(total)
        total_steps += steps
        if terminated:
            steps_to_goal.append(steps)
    return EvaluationResult(
        episodes=episodes,
        mean_reward=float(np.mean(rewards)),
        std_reward=float(np.std(rewards)),
        success_rate=len(steps_to_goal) / episodes,
        mean_steps_to_happiness=float(np.mean(steps_to_goal)) if steps_to_goal else float("nan"),
        preferred_rate=preferred / total_steps,
    )
