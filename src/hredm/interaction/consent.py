"""How each user says yes or no: their consent channels, their answer time, their switch.

HREDM's users differ in what they can do: one cannot nod reliably, another cannot use a mouse, a third can only
press one switch. A user's :class:`ConsentSettings` (kept with the user in the memory) says which channels count:

- ``nod``: a head nod is yes, a shake no (the camera, ``perception/gestures.py``);
- ``voice``: a spoken "yes" or "no" (``voice/hearing.py``, offline; anything unclear asks again);
- ``switch``: a single switch (a key or a button; Space or Enter by default, as switch interfaces emulate) is yes
  within the answer window; a second switch, if configured, is no; no press is no;
- ``buttons``: the console's on-screen Yes and No (and the Y and N keys).

An answer by a channel the user does not use answers nothing. Every answer is recorded with its channel, and a
proposal nobody answers within the user's answer time is a no.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from typing import Any

from hredm.errors import ConfigError

CHANNELS = ("nod", "voice", "switch", "buttons")
DEFAULT_CHANNELS = ("nod", "buttons")
"""What a new user answers with unless told otherwise: today's console (a nod, or the on-screen buttons)."""
ANSWER_SECONDS = (5.0, 300.0)
"""The shortest and longest answer time a user may have."""
MAX_EXTENSION = 600.0
"""The most seconds one proposal may be extended by, in all."""
KEY = re.compile(r"^[A-Za-z0-9]$|^(Space|Enter|Escape|Tab|Backspace|Arrow(Up|Down|Left|Right)|F([1-9]|1[0-2]))$")
"""A switch key as the browser's ``KeyboardEvent.key`` names it (Space for " "): a letter, a digit or a named key."""

# What the interactions table records as ``consent_via`` for each channel's answers.
VIA_OF_CHANNEL = {"nod": ("nod", "shake"), "voice": ("voice",), "switch": ("switch",), "buttons": ("click",)}


@dataclass(frozen=True)
class ConsentSettings:
    """A user's consent channels.

    Attributes:
        channels: The channels whose answers count (a non-empty subset of :data:`CHANNELS`).
        answer_seconds: How long a proposal waits for an answer before it is a no; ``None``: the service's default
            (``hredm serve``'s consent timeout).
        switch_yes: Keys that are yes within the answer window (``switch`` channel).
        switch_no: Keys that are no (none by default: for a single switch, no press is no).
    """

    channels: tuple[str, ...] = DEFAULT_CHANNELS
    answer_seconds: float | None = None
    switch_yes: tuple[str, ...] = ("Space", "Enter")
    switch_no: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not self.channels:
            raise ConfigError("a user needs at least one consent channel, or they could never say yes or no")
        unknown = [c for c in self.channels if c not in CHANNELS]
        if unknown:
            raise ConfigError(f"unknown consent channel {unknown[0][:20]!r}; expected some of {', '.join(CHANNELS)}")
        if len(set(self.channels)) != len(self.channels):
            raise ConfigError("a consent channel is listed twice")
        low, high = ANSWER_SECONDS
        seconds = self.answer_seconds
        if seconds is not None and (isinstance(seconds, bool) or not isinstance(seconds, int | float)):
            raise ConfigError(f"answer time must be a number of seconds, got {str(seconds)[:20]}")
        if seconds is not None and not low <= seconds <= high:
            raise ConfigError(f"answer time must be {low:g} to {high:g} seconds, got {str(seconds)[:20]}")
        for key in (*self.switch_yes, *self.switch_no):
            if not isinstance(key, str) or not KEY.fullmatch(key):
                raise ConfigError(f"unknown switch key {str(key)[:20]!r}: a letter, a digit, Space, Enter, Escape, …")
        if set(self.switch_yes) & set(self.switch_no):
            raise ConfigError("a switch key cannot be both yes and no")
        if not self.switch_yes:
            raise ConfigError("the switch needs at least one key for yes")

    def allows(self, via: str) -> bool:
        """Whether an answer recorded as ``via`` comes from one of the user's channels."""
        return any(via in VIA_OF_CHANNEL[c] for c in self.channels)

    def switch_answer(self, key: str) -> bool | None:
        """Yes, no, or ``None`` for a key that is neither."""
        if key in self.switch_yes:
            return True
        if key in self.switch_no:
            return False
        return None

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    def to_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ConsentSettings:
        known = {"channels", "answer_seconds", "switch_yes", "switch_no"}
        extra = set(data) - known
        if extra:
            raise ConfigError(f"unknown consent setting {sorted(extra)[0][:20]!r}")
        values: dict[str, Any] = {}
        for name in ("channels", "switch_yes", "switch_no"):
            if name in data:
                if not isinstance(data[name], list | tuple):
                    raise ConfigError(f"{name} must be a list")
                values[name] = tuple(data[name])
        if "answer_seconds" in data:
            values["answer_seconds"] = data["answer_seconds"]
        return cls(**values)

    @classmethod
    def from_json(cls, text: str | None) -> ConsentSettings:
        """The stored settings; an empty document (a user from before they existed) gives the defaults."""
        if not text:
            return cls()
        data = json.loads(text)
        return cls.from_dict(data) if data else cls()
