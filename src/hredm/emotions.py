"""The five emotions of the paper (Table 4), with the names datasets and ROS4HRI use for them."""

from __future__ import annotations

import enum

from hredm.errors import ConfigError


class Emotion(enum.IntEnum):
    """The paper's state space (Table 4), in its order: s1 … s5.

    The integer value is the state index used by Q-tables and the Gymnasium environment.
    """

    ANGER = 0
    HAPPINESS = 1
    NEUTRAL = 2
    SADNESS = 3
    SURPRISE = 4

    @property
    def label(self) -> str:
        """The lower-case name used in files and on the command line (``"anger"``)."""
        return self.name.lower()

    @property
    def ros4hri(self) -> str:
        """The ROS4HRI ``hri_msgs/Expression`` string (``"angry"``, ``"happy"`` ...)."""
        return _ROS4HRI[self]

    @classmethod
    def parse(cls, name: str) -> Emotion:
        """Return the emotion a name or alias stands for (case-insensitive).

        Raises:
            ConfigError: If the name is no emotion or alias.
        """
        key = name.strip().lower()
        if key in _ALIASES:
            return _ALIASES[key]
        known = ", ".join(e.label for e in cls)
        raise ConfigError(f"unknown emotion {name!r}; expected one of {known} (or an alias such as 'happy')")

    @classmethod
    def from_alias(cls, name: str) -> Emotion | None:
        """Like :meth:`parse`, but ``None`` for names outside the five (for example FER2013's ``fear``)."""
        return _ALIASES.get(name.strip().lower())


GOAL = Emotion.HAPPINESS
"""The desired state of training (Section IV.C): an episode ends when the user is happy."""

EMOTIONS: tuple[Emotion, ...] = tuple(Emotion)

_ROS4HRI = {
    Emotion.ANGER: "angry",
    Emotion.HAPPINESS: "happy",
    Emotion.NEUTRAL: "neutral",
    Emotion.SADNESS: "sad",
    Emotion.SURPRISE: "surprised",
}

_ALIASES: dict[str, Emotion] = {
    **{e.label: e for e in Emotion},
    **{name: e for e, name in _ROS4HRI.items()},
    "anger": Emotion.ANGER,
    "angry": Emotion.ANGER,
    "happiness": Emotion.HAPPINESS,
    "happy": Emotion.HAPPINESS,
    "sadness": Emotion.SADNESS,
    "sad": Emotion.SADNESS,
    "surprise": Emotion.SURPRISE,
    "surprised": Emotion.SURPRISE,
}


def emotion_names() -> list[str]:
    """Every name :meth:`Emotion.parse` takes: the five labels and their aliases, sorted."""
    return sorted(_ALIASES)
