"""``hredm sim``: the decision carried out in the simulated house, recorded as pictures (Fig. 10)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hredm.cli._errors import reports_errors
from hredm.cli.policy import resolve_catalog
from hredm.decision.qlearning import get_preset
from hredm.decision.qtable import QTable
from hredm.decision.runs import train_qtable
from hredm.decision.users import load_user
from hredm.emotions import Emotion
from hredm.execution.episode import simulate_behavior
from hredm.execution.house import load_house
from hredm.execution.speech import default_speaker
from hredm.files import atomic_write_text, check_output_dir, staged_output_dir

app = typer.Typer(help="The robot in the simulated house.", no_args_is_help=True)
_USER_OF_CATALOG = {"simulation": "paper-sim", "real": "paper-real"}


@app.command("run")
@reports_errors
def run(
    emotion: str = typer.Option(
        ..., "--emotion", help="The user's emotion: anger, happiness, neutral, sadness, surprise."
    ),
    out: Path = typer.Option(..., "--out", help="Output folder for episode.gif, final.png and result.json."),
    behaviors: str = typer.Option("simulation", "--behaviors", help="Shipped behavior catalog: simulation or real."),
    catalog_file: Path | None = typer.Option(None, "--catalog", help="Your own catalog file (overrides --behaviors)."),
    qtable: Path | None = typer.Option(None, "--qtable", help="A qtable.json; without it the paper preset is trained."),
    map_file: Path | None = typer.Option(None, "--map", help="Your own map_server YAML (default: the shipped house)."),
    places_file: Path | None = typer.Option(None, "--places", help="Your own places file (with --map)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the training run when no --qtable is given."),
    frames: bool = typer.Option(False, "--frames", help="Also write every frame as PNG into OUT/frames/."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output folder."),
) -> None:
    """Decide with the Q-table, announce the behavior, drive to its place, and write the episode's pictures.

    Running this command is the request to act: the interaction loop ('hredm demo', 'hredm serve') asks the user.
    """
    check_output_dir(out, force=force)
    state = Emotion.parse(emotion)
    catalog = resolve_catalog(behaviors, catalog_file)
    house = load_house(map_file, places_file)
    if qtable is not None:
        table = QTable.load(qtable, catalog)
        source = str(qtable)
    else:
        user = load_user(_USER_OF_CATALOG.get(catalog.name, "paper-sim"))
        user.check_catalog(catalog)
        table, _ = train_qtable(catalog, user, get_preset("paper"), seed)
        source = f"trained now: preset paper, user {user.name}, seed {seed}"
    behavior = table.best_behavior(state)
    speaker = default_speaker()
    label = f"{state.label} -> {catalog.behavior(behavior).name}"
    episode = simulate_behavior(house, catalog, behavior, speaker, label=label)
    result = {"emotion": state.label, "qtable": source, "said": speaker.spoken, **episode.outcome.to_dict()}
    with staged_output_dir(out, force=force) as staging:
        assert episode.recorder is not None  # record=True above
        episode.recorder.save(staging / "episode.gif", staging / "final.png")
        if frames:
            episode.recorder.save_frames(staging / "frames")
        episode.recorder.close()
        atomic_write_text(staging / "result.json", json.dumps(result, indent=2) + "\n")
    outcome = episode.outcome
    why = f"; {outcome.reason}" if outcome.reason else ""
    typer.echo(
        f"{state.label}: {behavior} at {outcome.place}: {outcome.result.value}"
        f" ({outcome.path_length:.2f} m in {outcome.seconds:.1f} simulated s){why}"
    )
    typer.echo(f"wrote {out / 'episode.gif'}, {out / 'final.png'}, {out / 'result.json'}")
    if not outcome.succeeded:
        raise typer.Exit(2)
