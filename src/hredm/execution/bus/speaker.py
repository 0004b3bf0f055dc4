"""Speech through the robot: a Speaker that sends sentences to the robot, and how long saying one takes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from hredm.execution.bus.navigator import BusNavigator


def speech_seconds(text: str) -> float:
    """How long a robot may take to say ``text``, generously: a second to begin and the audio's way back, then
    0.09 s a character (text-to-speech at 160 words a minute takes about 0.07)."""
    return 1.0 + 0.09 * len(text)


@dataclass
class BusSpeaker:
    """A :class:`~hredm.execution.speech.Speaker` that sends sentences to the robot to say."""

    navigator: BusNavigator
    spoken: list[str] = field(default_factory=list)

    def speak(self, text: str) -> None:
        self.spoken.append(text)
        self.navigator.say(text)
