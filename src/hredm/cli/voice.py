"""``hredm voice``: what the voice channel hears in recordings (to test a user's voice before their first session)."""

from __future__ import annotations

from pathlib import Path

import typer

from hredm.cli._errors import reports_errors

app = typer.Typer(help="The voice consent channel (offline yes/no).", no_args_is_help=True)


@app.command("hear")
@reports_errors
def hear(
    path: Path = typer.Argument(..., help="A 16 kHz mono 16-bit WAV file, or a folder of them."),
) -> None:
    """Print what each utterance of the recordings was taken for: yes, no, unclear (asks again) or ignored.

    Example: hredm voice hear recordings/ann-yes.wav
    """
    from hredm.interaction.voice import YesNoRecognizer, hear_file, wav_files

    files = wav_files(path)
    recognizer = YesNoRecognizer()
    for file in files:
        heard = hear_file(file, recognizer)
        if not heard:
            typer.echo(f"{file.name}: no speech found")
        for h in heard:
            answer = h.answer or h.kind
            typer.echo(f"{file.name}: {answer} ({h.reason}; {h.seconds:.2f} s; decoded {h.words or '-'})")
