"""The paper's decision model: tabular Q-learning with its ε-greedy convention (Algorithms 1 and 2)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np

from hredm.decision.env import SimulatedUserEnv
from hredm.errors import ConfigError


@dataclass(frozen=True)
class QLearningConfig:
    """Hyperparameters of Algorithm 2.

    Attributes:
        episodes: Training episodes (the paper: 100).
        epsilon: Probability of taking the greedy action. This is the paper's convention (Algorithm 1:
            ``if random p < ε then argmax``), the reverse of the usual one: ε = 0.9 means 90 % greedy.
        learning_rate: Step size (the paper's γ): 0.01.
        discount: Discount of the next state's value (the paper's λ, whose value it does not give). 0.9 is our
            choice: high enough that a behavior leading towards a state with a good behavior is valued, low
            enough that the immediate emotion dominates, as Fig. 9's small non-preferred entries suggest.
        init_scale: Q starts uniform in ``[-init_scale, init_scale]`` ("initial Q(s,a) at random"); small, so
            that it only breaks ties, as Fig. 9's untouched entries (≈0) show.
        max_steps: Step cap of one episode (truncation).
    """

    episodes: int = 100
    epsilon: float = 0.9
    learning_rate: float = 0.01
    discount: float = 0.9
    init_scale: float = 1e-4
    max_steps: int = 100

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ConfigError(f"episodes must be at least 1, got {self.episodes}")
        if self.max_steps < 1:
            raise ConfigError(f"max_steps must be at least 1, got {self.max_steps}")
        for name in ("epsilon", "learning_rate", "discount"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ConfigError(f"{name.replace('_', ' ')} must be in [0, 1], got {value!r}")
        if not 0.0 <= self.init_scale < 1.0:
            raise ConfigError(f"init scale must be in [0, 1), got {self.init_scale!r}")

    def to_dict(self) -> dict[str, float | int]:
        """The hyperparameters as stored in Q-table files."""
        return asdict(self)


QLEARNING_PRESETS: dict[str, QLearningConfig] = {
    "paper": QLearningConfig(),
    "long": QLearningConfig(episodes=2000, epsilon=0.5, learning_rate=0.1),
    "online": QLearningConfig(epsilon=0.9, learning_rate=0.1),
}
"""``paper``: Section IV.C's settings. ``long``: enough experience and exploration for the greedy policy to
settle on the user's preferences in every state, the happy one included (a happy user is seen rarely, and with
discounting a behavior that turns them neutral is worth almost as much as the preferred one, so the greedy
policy needs more exploration there than ε = 0.9 gives in 100 episodes). ``online``: the interaction loop's
default with a person: the paper's ε (few random proposals to a real user) with a learning rate of 0.1, so that
one interaction moves the table visibly (at 0.01 a person would wait dozens of proposals for any change)."""


def get_preset(name: str) -> QLearningConfig:
    """A Q-learning preset by name.

    Raises:
        ConfigError: If no preset has that name.
    """
    try:
        return QLEARNING_PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown preset {name!r}; expected one of {', '.join(QLEARNING_PRESETS)}") from None


class QLearningAgent:
    """Owns the Q-table ``q[state, action]`` and updates it as Algorithm 2 does.

    Args:
        n_states: Number of emotions.
        n_actions: Number of behaviors in the catalog.
        config: Hyperparameters.
        rng: Source of randomness for the initial table and for exploration.
    """

    def __init__(self, n_states: int, n_actions: int, config: QLearningConfig, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        # Algorithm 2, line 1: initial Q(s, a) at random.
        self.q = rng.uniform(-config.init_scale, config.init_scale, size=(n_states, n_actions))

    def act(self, state: int) -> int:
        """Algorithm 1: the greedy action if ``random p < ε``, else a uniformly random one."""
        if self.rng.random() < self.config.epsilon:
            return self.greedy(state)
        return int(self.rng.integers(self.q.shape[1]))

    def greedy(self, state: int) -> int:
        """``argmax_a Q(state, a)``."""
        return int(np.argmax(self.q[state]))

    def update(self, state: int, action: int, reward: float, next_state: int, terminal: bool) -> float:
        """Apply one update of Algorithm 2 and return the temporal-difference error.

        Non-terminal (line 9): ``Q(s,a) += γ [r + λ max_a' Q(s',a') - Q(s,a)]``.
        Terminal, the user is happy (line 11): ``Q(s,a) += γ [r - Q(s,a)]``.
        """
        target = reward if terminal else reward + self.config.discount * float(self.q[next_state].max())
        error = target - float(self.q[state, action])
        self.q[state, action] += self.config.learning_rate * error
        return error


@dataclass
class TrainingResult:
    """What :func:`train` returns: the agent and per-episode statistics (Fig. 8's curve)."""

    agent: QLearningAgent
    episode_rewards: list[float] = field(default_factory=list)
    episode_steps: list[int] = field(default_factory=list)
    episode_success: list[bool] = field(default_factory=list)


def train(
    env: SimulatedUserEnv,
    config: QLearningConfig,
    seed: int,
    on_episode: Callable[[int, float], None] | None = None,
) -> TrainingResult:
    """Train a fresh agent against a simulated user (Fig. 6's flow, Algorithm 2).

    Args:
        env: The simulated user.
        config: Hyperparameters.
        seed: Seeds the agent's generator and the environment; the same seed gives the same Q-table.
        on_episode: Called after each episode with its index and total reward (for progress bars).
    """
    agent_seed, env_seed = np.random.SeedSequence(seed).spawn(2)
    n_states, n_actions = int(env.observation_space.n), int(env.action_space.n)
    agent = QLearningAgent(n_states, n_actions, config, np.random.default_rng(agent_seed))
    result = TrainingResult(agent)
    state, _ = env.reset(seed=int(env_seed.generate_state(1)[0]))
    for episode in range(config.episodes):
        if episode:
            state, _ = env.reset()
        total, steps, done = 0.0, 0, False
        while not done:
            action = agent.act(int(state))
            next_state, reward, terminated, truncated, _ = env.step(action)
            agent.update(int(state), action, reward, int(next_state), terminated)
            total += reward
            steps += 1
            state = next_state
            done = terminated or truncated or steps >= config.max_steps
        result.episode_rewards.append(total)
        result.episode_steps.append(steps)
        result.episode_success.append(bool(terminated))
        if on_episode is not None:
            on_episode(episode, total)
    return result
