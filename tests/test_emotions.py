import pytest

from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError


def test_paper_order_table_4():
    assert [e.label for e in EMOTIONS] == ["anger", "happiness", "neutral", "sadness", "surprise"]
    assert GOAL is Emotion.HAPPINESS and int(GOAL) == 1


@pytest.mark.parametrize(
    ("alias", "emotion"),
    [
        ("angry", Emotion.ANGER),
        ("Happy", Emotion.HAPPINESS),
        ("sad", Emotion.SADNESS),
        ("surprised", Emotion.SURPRISE),
        ("neutral", Emotion.NEUTRAL),
        (" anger ", Emotion.ANGER),
    ],
)
def test_aliases(alias, emotion):
    assert Emotion.parse(alias) is emotion


def test_ros4hri_names():
    assert [e.ros4hri for e in EMOTIONS] == ["angry", "happy", "neutral", "sad", "surprised"]


def test_unknown_emotion_is_a_clear_error():
    with pytest.raises(ConfigError, match="unknown emotion 'fear'"):
        Emotion.parse("fear")
    assert Emotion.from_alias("fear") is None
