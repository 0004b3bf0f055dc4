"""A caregiver's voice check over the API (``voice/check.py``): the takes wait in this process's memory until the
check runs.

A take is one WAV file (16 kHz mono 16-bit, at most :data:`TAKE_SECONDS`: it fits the service's 64 KiB body limit)
of the user saying what they were asked: yes, no or another word. Takes are held per user in RAM, never in the
database (the recordings are kept only if the caregiver asks, when the check runs), at most
:data:`~hredm.voice.check.MAX_TAKES` per user and for :data:`PENDING_USERS` users at once; they are discarded when
the check runs, when the caregiver discards them, when the user is deleted, and :data:`IDLE_SECONDS` after the
last take was added. A check answers no proposal and touches no session.
"""

from __future__ import annotations

import io
import threading
import wave
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import numpy as np

from hredm.errors import CapacityError, ConfigError, ConflictError
from hredm.memory.store import Memory
from hredm.voice.check import LABELS, MAX_TAKES, MIN_TAKES, VoiceCheck

TAKE_SECONDS = 2.0
"""The longest take the service takes (a 2 s take of 16 kHz 16-bit mono is 64,044 bytes as WAV)."""
IDLE_SECONDS = 30 * 60.0
"""A user's pending takes are discarded this long after the last one was added."""
PENDING_USERS = 32
"""The most users with pending takes at once (each holds at most ``MAX_TAKES`` takes of 64 KB)."""
RATE = 16_000


@dataclass(frozen=True)
class Take:
    label: str
    wav: bytes
    samples: np.ndarray


@dataclass
class _Pending:
    takes: list[Take] = field(default_factory=list)
    timer: threading.Timer | None = None
    checking: bool = False


def parse_take(body: bytes) -> np.ndarray:
    """The samples of one take's WAV file.

    Raises:
        ConfigError: If it is empty, not a WAV file, not 16 kHz mono 16-bit, holds no audio or is over
            :data:`TAKE_SECONDS` long.
    """
    if not body:
        raise ConfigError("the take is empty: send one WAV file (16 kHz mono 16-bit) as the request's body")
    try:
        with wave.open(io.BytesIO(body), "rb") as w:
            rate, channels, width, frames = w.getframerate(), w.getnchannels(), w.getsampwidth(), w.getnframes()
            data = w.readframes(frames)
    except (wave.Error, EOFError, ValueError) as exc:
        raise ConfigError(f"the take is not a readable WAV file ({exc})") from None
    if (rate, channels, width) != (RATE, 1, 2):
        raise ConfigError(
            f"a take must be 16 kHz mono 16-bit audio, got {rate} Hz, {channels} channel(s), {8 * width}-bit"
        )
    if len(data) != 2 * frames:
        raise ConfigError(f"the take is cut short: its header says {frames} samples, it holds {len(data) // 2}")
    if not frames:
        raise ConfigError("the take holds no audio")
    if frames > TAKE_SECONDS * RATE:
        raise ConfigError(f"the take is {frames / RATE:.2f} s; a take is at most {TAKE_SECONDS:g} s")
    return np.frombuffer(data, dtype="<i2").astype(np.int16)


def counts(takes: list[Take]) -> dict[str, int]:
    return {label: sum(t.label == label for t in takes) for label in LABELS}


class PendingTakes:
    """The takes of voice checks under way, per user, in this process's memory (see the module docstring).

    Args:
        memory: The service's memory (a take is for a user who exists; the check is kept there).
        idle_seconds: How long a user's takes wait after the last one was added.
        max_users: Users with pending takes at most.
    """

    def __init__(self, memory: Memory, idle_seconds: float = IDLE_SECONDS, max_users: int = PENDING_USERS) -> None:
        self.memory, self.idle_seconds, self.max_users = memory, idle_seconds, max_users
        self._lock = threading.Lock()
        self._pending: dict[str, _Pending] = {}

    def add(self, user_id: str, label: str, body: bytes) -> dict[str, int]:
        """Add one take (the WAV file ``body``) of ``label`` for the user; the takes per label now.

        Raises:
            ConfigError: For an unknown label or a take that is not a check's (:func:`parse_take`).
            NotFoundError: If there is no such user.
            ConflictError: If the user already has :data:`MAX_TAKES` takes, or their check is running.
            CapacityError: If :data:`PENDING_USERS` other users have takes waiting.
        Nothing is added on an error.
        """
        if label not in LABELS:
            raise ConfigError(f"a take's label is one of {', '.join(LABELS)}")
        samples = parse_take(body)
        # The user is looked up under the lock that a deletion's discard takes too: a take added while the user is
        # deleted is either refused (404) or discarded with them, never left behind.
        with self._lock:
            self.memory.user(user_id)
            pending = self._pending.get(user_id)
            if pending is None:
                if len(self._pending) >= self.max_users:
                    raise CapacityError(
                        f"voice checks of {self.max_users} users are waiting for takes: run or discard one first"
                    )
                pending = self._pending[user_id] = _Pending()
            if pending.checking:
                raise ConflictError("this user's voice check is running: add takes when it has ended")
            if len(pending.takes) >= MAX_TAKES:
                raise ConflictError(
                    f"this user's voice check already holds {MAX_TAKES} takes, the most one check may hold: "
                    "run the check, or discard the takes"
                )
            pending.takes.append(Take(label, bytes(body), samples))
            self._restart_timer(user_id, pending)
            return counts(pending.takes)

    def counts(self, user_id: str) -> dict[str, int]:
        with self._lock:
            pending = self._pending.get(user_id)
            return counts(pending.takes if pending else [])

    def discard(self, user_id: str) -> None:
        """Forget the user's pending takes (none: nothing happens). A check that is running keeps its own."""
        with self._lock:
            pending = self._pending.pop(user_id, None)
        if pending is not None and pending.timer is not None:
            pending.timer.cancel()

    def run(
        self,
        user_id: str,
        check: Callable[[dict[str, list[np.ndarray]]], VoiceCheck],
        keep_recordings: bool,
    ) -> VoiceCheck:
        """Run ``check`` on the user's pending takes, keep its result with the user (and the takes' WAV files
        where ``keep_recordings``), then discard the takes.

        Raises:
            NotFoundError: If there is no such user.
            ConflictError: If they have fewer than :data:`MIN_TAKES` yes or no takes (the takes stay, to add
                more), or their check is already running.
        Where the check or keeping it fails, nothing is kept and the takes stay.
        """
        with self._lock:
            self.memory.user(user_id)
            pending = self._pending.get(user_id)
            takes = list(pending.takes) if pending else []
            have = counts(takes)
            short = [f"{have[label]} {label} takes" for label in ("yes", "no") if have[label] < MIN_TAKES]
            if short:
                raise ConflictError(
                    f"a voice check needs at least {MIN_TAKES} yes and {MIN_TAKES} no takes; this user has "
                    f"{' and '.join(short)}: add more"
                )
            assert pending is not None
            if pending.checking:
                raise ConflictError("this user's voice check is already running")
            pending.checking = True
        try:
            by_label = {label: [t.samples for t in takes if t.label == label] for label in LABELS}
            result = check(by_label)
            recordings = [(t.label, t.wav) for t in takes] if keep_recordings else []
            self.memory.save_voice_check(user_id, result, recordings)
        except BaseException:
            with self._lock:
                pending.checking = False
            raise
        with self._lock:
            if self._pending.get(user_id) is pending:
                del self._pending[user_id]
        if pending.timer is not None:
            pending.timer.cancel()
        return result

    def close(self) -> None:
        """Forget every pending take (the service stops)."""
        with self._lock:
            pending, self._pending = list(self._pending.values()), {}
        for p in pending:
            if p.timer is not None:
                p.timer.cancel()

    def __len__(self) -> int:
        with self._lock:
            return len(self._pending)

    def _restart_timer(self, user_id: str, pending: _Pending) -> None:
        if pending.timer is not None:
            pending.timer.cancel()
        pending.timer = threading.Timer(self.idle_seconds, self._expire, (user_id, pending))
        pending.timer.daemon = True
        pending.timer.start()

    def _expire(self, user_id: str, pending: _Pending) -> None:
        with self._lock:
            if self._pending.get(user_id) is pending and not pending.checking:
                del self._pending[user_id]


def library_check(keep: bool) -> Callable[[dict[str, list[np.ndarray]]], VoiceCheck]:
    """The check as ``hredm voice check`` runs it: the shipped recogniser (one per check: it is not thread-safe),
    at the population's setting and, where that misses the user's yeses, at their adapted threshold."""

    def run(takes: dict[str, list[np.ndarray]]) -> VoiceCheck:
        from hredm.voice.check import check_voice, hearer
        from hredm.voice.hearing import YesNoRecognizer

        recognizer = YesNoRecognizer()
        checked = datetime.now(UTC).isoformat(timespec="seconds")
        return check_voice(takes, hearer(recognizer), recognizer.population_yes_threshold, checked, keep=keep)

    return run


def takes_out(user_id: str, takes: dict[str, int]) -> dict[str, Any]:
    """What the API answers about a user's pending takes."""
    ready = all(takes[label] >= MIN_TAKES for label in ("yes", "no"))
    return {
        "user_id": user_id,
        "takes": takes,
        "total": sum(takes.values()),
        "max_takes": MAX_TAKES,
        "min_takes": MIN_TAKES,
        "ready": ready,
    }
