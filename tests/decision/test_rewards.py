import math

import pytest

from hredm.decision.rewards import PAPER_REWARD, RewardConfig
from hredm.emotions import Emotion
from hredm.errors import ConfigError


def test_eq_5():
    assert PAPER_REWARD(Emotion.ANGER) == -1.0
    assert PAPER_REWARD(Emotion.HAPPINESS) == 1.0
    assert PAPER_REWARD(Emotion.SADNESS) == -0.5
    assert PAPER_REWARD(Emotion.NEUTRAL) == -0.1
    assert PAPER_REWARD(Emotion.SURPRISE) == -0.1
    assert PAPER_REWARD.as_array().tolist() == [-1.0, 1.0, -0.1, -0.5, -0.1]


def test_configurable_per_emotion():
    reward = RewardConfig(surprise=0.2)
    assert reward(Emotion.SURPRISE) == 0.2 and reward(Emotion.ANGER) == -1.0
    assert reward.to_dict()["surprise"] == 0.2


def test_non_finite_reward_rejected():
    with pytest.raises(ConfigError, match="reward for sadness"):
        RewardConfig(sadness=math.nan)
