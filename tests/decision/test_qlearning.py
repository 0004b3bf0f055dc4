import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.env import SimulatedUserEnv
from hredm.decision.qlearning import QLearningAgent, QLearningConfig, get_preset, train
from hredm.decision.users import get_user
from hredm.emotions import EMOTIONS
from hredm.errors import ConfigError


def make_agent(**overrides):
    config = QLearningConfig(**{"learning_rate": 0.5, "discount": 0.9, "init_scale": 0.0, **overrides})
    return QLearningAgent(5, 3, config, np.random.default_rng(0))


def test_non_terminal_update_by_hand():
    agent = make_agent()
    agent.q[2] = [0.4, 0.2, -0.6]  # next state's best value 0.4
    agent.q[0, 1] = 0.1
    # Algorithm 2, line 9: 0.1 + 0.5 * (-1 + 0.9 * 0.4 - 0.1) = -0.27
    error = agent.update(0, 1, -1.0, 2, terminal=False)
    assert agent.q[0, 1] == pytest.approx(-0.27)
    assert error == pytest.approx(-0.74)


def test_terminal_update_by_hand():
    agent = make_agent()
    agent.q[3, 0] = 0.2
    agent.q[1] = [5.0, 5.0, 5.0]  # ignored at the terminal state
    # Algorithm 2, line 11: 0.2 + 0.5 * (1 - 0.2) = 0.6
    agent.update(3, 0, 1.0, 1, terminal=True)
    assert agent.q[3, 0] == pytest.approx(0.6)


def test_two_steps_by_hand():
    agent = make_agent(learning_rate=0.01)
    agent.update(0, 2, -1.0, 0, terminal=False)  # 0.01 * (-1 + 0.9 * 0 - 0) = -0.01 (Fig. 9's -0.010000)
    assert agent.q[0, 2] == pytest.approx(-0.01)
    agent.update(2, 0, -0.1, 0, terminal=False)  # max Q(anger) is 0 -> -0.001 (Fig. 9's -0.001000)
    assert agent.q[2, 0] == pytest.approx(-0.001)


def test_epsilon_is_the_greedy_probability_as_in_algorithm_1():
    greedy = make_agent(epsilon=1.0)
    greedy.q[0] = [0.0, 1.0, 0.0]
    assert {greedy.act(0) for _ in range(200)} == {1}
    explorer = make_agent(epsilon=0.0)
    explorer.q[0] = [0.0, 1.0, 0.0]
    actions = [explorer.act(0) for _ in range(3000)]
    assert np.bincount(actions, minlength=3) / 3000 == pytest.approx([1 / 3] * 3, abs=0.03)
    paper = make_agent(epsilon=0.9)
    paper.q[0] = [0.0, 1.0, 0.0]
    share = np.mean([paper.act(0) == 1 for _ in range(5000)])
    assert share == pytest.approx(0.9 + 0.1 / 3, abs=0.015)


def test_initial_q_is_random_and_small():
    agent = QLearningAgent(5, 7, QLearningConfig(), np.random.default_rng(1))
    assert np.abs(agent.q).max() <= 1e-4 and len(np.unique(agent.q)) == 35


def test_same_seed_same_table_other_seed_other_table():
    env = SimulatedUserEnv()
    first = train(env, get_preset("paper"), seed=5).agent.q
    again = train(SimulatedUserEnv(), get_preset("paper"), seed=5).agent.q
    other = train(SimulatedUserEnv(), get_preset("paper"), seed=6).agent.q
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


@pytest.mark.parametrize("user_name", ["paper-sim", "paper-real"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_long_training_matches_the_papers_preferences_in_every_state(user_name, seed):
    user = get_user(user_name)
    env = SimulatedUserEnv(load_catalog(user.catalog), user)
    q = train(env, get_preset("long"), seed=seed).agent.q
    learned = {e: env.catalog.ids[int(np.argmax(q[e]))] for e in EMOTIONS}
    assert learned == {e: user.preferred(e) for e in EMOTIONS}


def test_paper_preset_reward_improves():
    rewards = train(SimulatedUserEnv(), get_preset("paper"), seed=0).episode_rewards
    assert np.mean(rewards[-30:]) > np.mean(rewards[:10])


@pytest.mark.parametrize(
    ("overrides", "problem"),
    [
        ({"episodes": 0}, "episodes must be at least 1"),
        ({"epsilon": 1.5}, "epsilon must be in"),
        ({"learning_rate": -0.1}, "learning rate must be in"),
        ({"discount": 2.0}, "discount must be in"),
    ],
)
def test_config_validation(overrides, problem):
    with pytest.raises(ConfigError, match=problem):
        QLearningConfig(**overrides)


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown preset 'fast'; expected one of paper, long"):
        get_preset("fast")


def test_paper_preset_is_section_iv_c():
    paper = get_preset("paper")
    assert (paper.episodes, paper.epsilon, paper.learning_rate) == (100, 0.9, 0.01)
