import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.env import SimulatedUserEnv
from hredm.decision.evaluation import evaluate_policy, greedy_policy, random_policy
from hredm.decision.qtable import QTable
from hredm.decision.users import get_user
from hredm.emotions import EMOTIONS
from hredm.errors import ConfigError


def oracle_table():
    catalog, user = load_catalog("simulation"), get_user("paper-sim")
    values = np.zeros((5, len(catalog)))
    for e in EMOTIONS:
        values[e, catalog.index(user.preferred(e))] = 1.0
    return QTable.from_array(catalog, values)


def test_oracle_greedy_policy_beats_random():
    env = SimulatedUserEnv()
    greedy = evaluate_policy(env, greedy_policy(oracle_table()), 2000, seed=1)
    rand = evaluate_policy(env, random_policy(7, np.random.default_rng(1)), 2000, seed=1)
    assert greedy.preferred_rate == 1.0 and greedy.success_rate == 1.0
    # Preferred behavior succeeds with p = 0.8 per step: a geometric number of steps with mean 1.25.
    assert greedy.mean_steps_to_happiness == pytest.approx(1.25, abs=0.05)
    assert rand.mean_reward < greedy.mean_reward
    assert rand.preferred_rate == pytest.approx(1 / 7, abs=0.02)


def test_episodes_must_be_positive():
    with pytest.raises(ConfigError, match="episodes must be at least 1"):
        evaluate_policy(SimulatedUserEnv(), greedy_policy(oracle_table()), 0, seed=0)
