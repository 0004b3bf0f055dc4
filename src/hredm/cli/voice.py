"""``hredm voice``: what the voice channel hears in recordings (to test a user's voice before their first session)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import typer

from hredm.cli._errors import reports_errors

if TYPE_CHECKING:
    from hredm.voice.check import VoiceCheck

app = typer.Typer(help="The voice consent channel (offline yes/no).", no_args_is_help=True)


@app.command("hear")
@reports_errors
def hear(
    path: Path = typer.Argument(..., help="A 16 kHz mono 16-bit WAV file, or a folder of them."),
) -> None:
    """Print what each utterance of the recordings was taken for: yes, no, unclear (asks again) or ignored.

    Example: hredm voice hear recordings/ann-yes.wav
    """
    from hredm.voice.hearing import YesNoRecognizer, hear_file, wav_files

    files = wav_files(path)
    recognizer = YesNoRecognizer()
    for file in files:
        heard = hear_file(file, recognizer)
        if not heard:
            typer.echo(f"{file.name}: no speech found")
        for h in heard:
            answer = h.answer or h.kind
            p = "" if h.scores is None else f"; p(yes) {h.scores.yes:.2f}, p(no) {h.scores.no:.2f}"
            typer.echo(f"{file.name}: {answer} ({h.reason}; {h.seconds:.2f} s; decoded {h.words or '-'}{p})")


@app.command("train")
@reports_errors
def train(
    out: Path = typer.Option(..., help="Where to write the word model (.onnx)."),
    answer_takes: int = typer.Option(16, help="Clips of yes (and of no) per voice."),
    hard_takes: int = typer.Option(3, help="More clips of the words closest to yes and no, per voice."),
    noises: int = typer.Option(3000, help="Clips of noise alone."),
    epochs: int = typer.Option(14, help="Passes over the set."),
    cache: Path | None = typer.Option(None, help="Keep the set in this .npz file, and read it from there next time."),
    voices: int = typer.Option(0, help="Only the first N voices of the tuning half (0: all)."),
    seed: int = typer.Option(0, help="Random seed."),
    engines: bool = typer.Option(
        False, help="Also train on the other synthesisers' training voices (flite, Festival, MBROLA, Pico: installed)."
    ),
    engine_takes: int = typer.Option(3, help="How many times each of those voices says every word."),
    width: int = typer.Option(1, help="The network's channels, as a multiple of 16, 32, 64, 64 (shipped: 2)."),
    inputs: str = typer.Option(
        "mel",
        help="What the network is given: mel (the features alone) or mel+floor (also each band's level above "
        "its noise floor).",
    ),
    feature_noise: float = typer.Option(
        0.0, help="The share of clips that get fresh noise at each pass, added to their features (0: none)."
    ),
    mixed_takes: int = typer.Option(
        0, help="How many yes-and-no pairs in one breath each espeak-ng voice says, each word at its own rate."
    ),
) -> None:
    """Train the voice channel's word classifier on espeak-ng's tuning voices, and with --engines on other
    synthesisers' voices too (needs torch and espeak-ng; docs/consent.md lists the others).

    Example (the shipped model, whose yes threshold was then set to 0.8 by hredm voice threshold): hredm voice
    train --engines --width 2 --epochs 12 --answer-takes 24 --feature-noise 0.5 --mixed-takes 8 --cache
    runs/yesno-set10.npz --out runs/yesno-10.onnx
    """
    from hredm.voice.train import TrainSettings
    from hredm.voice.train import train as run

    settings = TrainSettings(
        answer_takes=answer_takes,
        noises=noises,
        epochs=epochs,
        seed=seed,
        voices=voices,
        hard_takes=hard_takes,
        engines=engines,
        engine_takes=engine_takes,
        width=width,
        inputs=inputs,
        feature_noise=feature_noise,
        mixed_takes=mixed_takes,
    )
    run(out, settings, progress=lambda line: typer.echo(line), cache=cache)
    typer.echo(f"Wrote {out}")


@app.command("ensemble")
@reports_errors
def ensemble(
    members: list[Path] = typer.Argument(..., help="Two or more word models (.onnx) trained on the same --cache."),
    out: Path = typer.Option(..., help="Where to write the one model made of them (.onnx)."),
    cache: Path = typer.Option(..., help="The set they were trained on (its held-out clips choose the thresholds)."),
    engine_takes: int = typer.Option(3, help="The --engine-takes they were trained with (which engines' set)."),
) -> None:
    """Make one word model of several: the mean of their probabilities, with thresholds chosen anew on the set's
    held-out clips (needs onnx, in the train extra).

    Example: hredm voice ensemble runs/yesno-7.onnx runs/yesno-8.onnx --cache
    runs/yesno-set7.npz --out src/hredm/voice/weights/yesno.onnx
    """
    from hredm.voice.train import ensemble as run

    run([str(m) for m in members], out, cache, progress=lambda line: typer.echo(line), engine_takes=engine_takes)
    typer.echo(f"Wrote {out}")


@app.command("threshold")
@reports_errors
def threshold(
    model: Path = typer.Argument(..., help="A word model (.onnx)."),
    out: Path = typer.Option(..., help="Where to write the copy with the new thresholds (.onnx)."),
    yes: float | None = typer.Option(None, help="The p(yes) a yes needs (unchanged if not given)."),
    no: float | None = typer.Option(None, help="The p(no) a no needs (unchanged if not given)."),
    why: str = typer.Option("", help="How they were chosen, kept in the model's metadata."),
) -> None:
    """Copy a word model with other thresholds. A lower yes threshold takes more words for yes: choose it on the
    tuning voices (benchmarks/voice_judges.py --yes-threshold on a --half held run), never on the test voices
    (needs onnx, in the train extra).

    Example: hredm voice threshold src/hredm/voice/weights/yesno.onnx --yes 0.5 --out runs/low.onnx
    """
    from hredm.voice.train import with_thresholds

    info = with_thresholds(model, out, yes=yes, no=no, why=why)
    typer.echo(f"Wrote {out}: yes threshold {info['yes_threshold']:g}, no threshold {info['no_threshold']:g}")


@app.command("check")
@reports_errors
def check(
    folder: Path = typer.Argument(..., help="A caregiver's recordings: yes/, no/ and other/ folders of WAV files."),
    user: str | None = typer.Option(None, "--user", help="Keep the verdict and adaptation with this user (--db)."),
    db: str | None = typer.Option(None, "--db", help="The service database (hredm serve --db) the user is in."),
    keep: bool = typer.Option(False, "--keep", help="Also keep the recordings with the user (by default: not)."),
) -> None:
    """Check how the voice channel hears one user: their yes and no (5 or more takes each) and other words, at
    the population's setting and, where it misses their yeses, at a threshold adapted to them (leave-one-out);
    and whether voice can be their only channel. Answers no proposal.

    Example: hredm voice check recordings/ann/ --user u-1a2b3c --db hredm.db
    """
    from hredm.errors import ConfigError, DataFileError
    from hredm.memory.backends import is_postgres_url
    from hredm.voice.check import check_voice, hearer, read_takes
    from hredm.voice.hearing import YesNoRecognizer

    if (user is None) != (db is None):
        raise ConfigError("--user and --db go together: the user to keep the check with, and their database")
    if keep and user is None:
        raise ConfigError("--keep keeps the recordings with a user: give --user and --db")
    if db is not None and not is_postgres_url(db) and not Path(db).is_file():
        raise DataFileError(db, "database not found")
    files = read_takes(folder)
    recognizer = YesNoRecognizer()
    takes = {label: [samples for _, samples in clips] for label, clips in files.items()}
    result = check_voice(takes, hearer(recognizer), recognizer.population_yes_threshold, _now(), keep=keep)
    _report(result)
    if user is not None and db is not None:
        _keep(result, user, db, [(label, path.read_bytes()) for label, clips in files.items() for path, _ in clips])


def _now() -> str:
    from datetime import UTC, datetime

    return datetime.now(UTC).isoformat(timespec="seconds")


def _report(result: VoiceCheck) -> None:
    for label, counts in result.heard.items():
        if result.takes[label]:
            heard = ", ".join(f"{n} {kind}" for kind, n in counts.items() if n)
            typer.echo(f"{label}: {result.takes[label]} takes, heard as {heard}")
    if result.yes_threshold is None:
        typer.echo("adaptation: none (the population's setting)")
    else:
        assert result.adapted is not None
        typer.echo(f"adaptation: yes threshold {result.yes_threshold:.2f}; leave-one-out at it:")
        for label, counts in result.adapted.items():
            if result.takes[label]:
                heard = ", ".join(f"{n} {kind}" for kind, n in counts.items() if n)
                typer.echo(f"  {label}: heard as {heard}")
    if result.only_channel:
        typer.echo("verdict: voice can be this user's only channel (every yes heard, no false yes)")
    else:
        typer.echo("verdict: voice should not be this user's only channel: " + "; ".join(result.reasons))


def _keep(result: VoiceCheck, user: str, db: str, recordings: list[tuple[str, bytes]]) -> None:
    from hredm.memory.store import Memory

    memory = Memory(db)
    try:
        memory.save_voice_check(user, result, recordings if result.kept_recordings else [])
    finally:
        memory.close()
    kept = f", and its {len(recordings)} recordings" if result.kept_recordings else " (not the recordings)"
    typer.echo(f"kept with user {user}: the verdict and adaptation{kept}")
