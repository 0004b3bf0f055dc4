"""The simulated user as a Gymnasium environment (the training set-up of Fig. 6)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hredm.catalogs import Catalog, load_catalog
from hredm.decision.rewards import PAPER_REWARD, RewardConfig
from hredm.decision.users import UserModel, get_user
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError

ENV_ID = "hredm/SimulatedUser-v0"


class SimulatedUserEnv(gym.Env[np.int64, np.int64]):
    """A simulated user whose emotion the robot tries to turn into happiness.

    ## Description
    The training environment of the paper's Fig. 6. An episode starts from a random emotion; each step the robot
    performs one behavior of its catalog and the user's emotion changes as the :class:`UserModel` says. The
    episode ends when the user is happy.

    ## Action Space
    ``Discrete(len(catalog))``: the index of a behavior in catalog order (Table 5's a1, a2, ...).

    ## Observation Space
    ``Discrete(5)``: the user's current emotion in Table 4's order (0 anger, 1 happiness, 2 neutral,
    3 sadness, 4 surprise).

    ## Rewards
    Eq. (5) on the emotion *after* the behavior: -1 anger, +1 happiness, -0.5 sadness, -0.1 otherwise
    (configurable through ``reward``).

    ## Starting State
    Uniform over the five emotions, or ``options={"emotion": "sadness"}``. An episode that starts happy is
    played like any other: the robot acts, and the episode terminates if the user is still happy afterwards;
    if the behavior turned them neutral, the robot goes on from neutral.

    ## Episode End
    Terminated when the emotion after a step is happiness; truncated after ``max_steps`` steps.

    ## Information
    ``info["emotion"]`` is the emotion's name; after a step ``info["preferred"]`` tells whether the behavior was
    the user's preferred one for the emotion it was chosen in, and ``info["accept_probability"]`` how likely
    the user would have accepted it as a spoken proposal.

    ## Arguments
    ``catalog`` (name, path or :class:`Catalog`, default ``"simulation"``), ``user`` (preset name or
    :class:`UserModel`, default ``"paper-sim"``), ``reward`` (:class:`RewardConfig`), ``max_steps`` (default
    100), ``render_mode`` (``"ansi"`` or ``None``).
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(
        self,
        catalog: str | Catalog = "simulation",
        user: str | UserModel = "paper-sim",
        reward: RewardConfig = PAPER_REWARD,
        max_steps: int = 100,
        render_mode: str | None = None,
    ) -> None:
        self.catalog = catalog if isinstance(catalog, Catalog) else load_catalog(catalog)
        self.user = user if isinstance(user, UserModel) else get_user(user)
        if max_steps < 1:
            raise ConfigError(f"max_steps must be at least 1, got {max_steps}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.reward = reward
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.transitions = self.user.transition_matrix(self.catalog)
        self.accept = self.user.acceptance(self.catalog)
        self.observation_space: spaces.Discrete = spaces.Discrete(len(EMOTIONS))
        self.action_space: spaces.Discrete = spaces.Discrete(len(self.catalog))
        self._rewards = reward.as_array()
        self.emotion = Emotion.NEUTRAL
        self.steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("emotion")
        if start is None:
            self.emotion = Emotion(int(self.np_random.integers(len(EMOTIONS))))
        else:
            self.emotion = start if isinstance(start, Emotion) else Emotion.parse(str(start))
        self.steps = 0
        return np.int64(self.emotion), {"emotion": self.emotion.label}

    def step(self, action: np.int64 | int) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        a = int(action)
        if not 0 <= a < len(self.catalog):
            raise ConfigError(f"action must be in [0, {len(self.catalog) - 1}], got {a}")
        before = self.emotion
        after = Emotion(int(self.np_random.choice(len(EMOTIONS), p=self.transitions[before, a])))
        self.emotion = after
        self.steps += 1
        info = {
            "emotion": after.label,
            "preferred": self.catalog.ids[a] == self.user.preferred(before),
            "accept_probability": float(self.accept[before, a]),
        }
        return np.int64(after), float(self._rewards[after]), after == GOAL, self.steps >= self.max_steps, info

    def render(self) -> str | None:
        if self.render_mode == "ansi":
            return f"step {self.steps}: the user feels {self.emotion.label}\n"
        return None
