import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hredm.decision import ENV_ID, SimulatedUserEnv
from hredm.emotions import GOAL, Emotion
from hredm.errors import ConfigError


def test_passes_gymnasium_env_checker():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(ENV_ID, render_mode="ansi").unwrapped, skip_render_check=False)


def test_registered_id():
    env = gym.make(ENV_ID, catalog="real", user="paper-real")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs) and env.action_space.n == 6
    assert info["emotion"] == Emotion(int(obs)).label
    env.close()


def test_spaces_and_step_contract():
    env = SimulatedUserEnv()
    assert env.observation_space.n == 5 and env.action_space.n == 7
    env.reset(seed=0, options={"emotion": "sadness"})
    preferred = env.catalog.index("psychological_counseling")
    obs, reward, terminated, _truncated, info = env.step(preferred)
    assert terminated == (obs == GOAL)
    assert reward == (1.0 if terminated else -0.5)
    assert info["preferred"] is True and info["accept_probability"] == 0.9


def test_seeded_episodes_repeat():
    def rollout(seed):
        env = SimulatedUserEnv()
        obs, _ = env.reset(seed=seed)
        trace = [int(obs)]
        for action in [0, 1, 2, 3, 4, 5, 6] * 3:
            obs, *_ = env.step(action)
            trace.append(int(obs))
        return trace

    assert rollout(7) == rollout(7)
    assert rollout(7) != rollout(8)


def test_start_happy_continues_until_happy_again():
    env = SimulatedUserEnv()
    env.reset(seed=0, options={"emotion": Emotion.HAPPINESS})
    eating = env.catalog.index("eating")  # not preferred when happy: turns the user neutral
    obs, reward, terminated, truncated, _ = env.step(eating)
    assert obs == Emotion.NEUTRAL and reward == pytest.approx(-0.1) and not terminated and not truncated


def test_truncated_at_step_cap():
    env = SimulatedUserEnv(max_steps=3)
    env.reset(seed=0, options={"emotion": "anger"})
    eating = env.catalog.index("eating")
    flags = [env.step(eating)[2:4] for _ in range(3)]
    assert flags[-1] == (False, True) and all(not t for t, _ in flags)


def test_empirical_transitions_match_the_model():
    env = SimulatedUserEnv()
    env.reset(seed=11)
    action, start, n = env.catalog.index("eating"), Emotion.ANGER, 20000
    counts = np.zeros(5)
    for _ in range(n):
        env.emotion = start
        counts[int(env.step(action)[0])] += 1
    np.testing.assert_allclose(counts / n, env.transitions[start, action], atol=0.015)


def test_invalid_arguments():
    with pytest.raises(ConfigError, match="action must be in"):
        env = SimulatedUserEnv()
        env.reset(seed=0)
        env.step(9)
    with pytest.raises(ConfigError, match="max_steps"):
        SimulatedUserEnv(max_steps=0)
    with pytest.raises(ConfigError, match="render_mode"):
        SimulatedUserEnv(render_mode="human")
