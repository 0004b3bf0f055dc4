"""Speech: espeak-ng when it is installed (``apt-get install espeak-ng``), otherwise the sentence is logged.

The service can also speak in the browser (Web Speech API); every speaker keeps what it said, for the record.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

log = logging.getLogger("hredm.speech")


class Speaker(Protocol):
    """Says a sentence to the user."""

    spoken: list[str]

    def speak(self, text: str) -> None: ...


@dataclass
class LogSpeaker:
    """Logs what it would say (and keeps it in ``spoken``)."""

    spoken: list[str] = field(default_factory=list)

    def speak(self, text: str) -> None:
        self.spoken.append(text)
        log.info("robot says: %s", text)


@dataclass
class EspeakSpeaker:
    """Speaks with espeak-ng: aloud, or into WAV files when ``wav_dir`` is given (for a robot without speakers,
    or a test).

    Args:
        voice: An espeak-ng voice (``espeak-ng --voices``).
        words_per_minute: Speaking rate; slower than espeak-ng's 175 default, for older listeners.
        wav_dir: Where to write ``speech-<n>.wav`` instead of playing.
        executable: The espeak-ng program.
    """

    voice: str = "en-us"
    words_per_minute: int = 150
    wav_dir: Path | None = None
    executable: str = "espeak-ng"
    spoken: list[str] = field(default_factory=list)

    def speak(self, text: str) -> None:
        command = [self.executable, "-v", self.voice, "-s", str(self.words_per_minute)]
        if self.wav_dir is not None:
            self.wav_dir.mkdir(parents=True, exist_ok=True)
            command += ["-w", str(self.wav_dir / f"speech-{len(self.spoken) + 1}.wav")]
        self.spoken.append(text)
        try:
            # The text goes through stdin, never the command line: no quoting, no option injection.
            subprocess.run([*command, "--stdin"], input=text.encode(), check=True, timeout=60, capture_output=True)
        except (OSError, subprocess.SubprocessError) as exc:
            log.warning("espeak-ng failed (%s); robot says: %s", exc, text)


def default_speaker(wav_dir: Path | None = None) -> Speaker:
    """espeak-ng when it is on the PATH, else a :class:`LogSpeaker`."""
    if shutil.which("espeak-ng"):
        return EspeakSpeaker(wav_dir=wav_dir)
    return LogSpeaker()
