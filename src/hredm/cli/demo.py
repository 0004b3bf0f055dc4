"""``hredm demo``: the main job on embedded defaults (no server, nothing to download)."""

from __future__ import annotations

import contextlib
import json
import secrets
import tempfile
import webbrowser
from pathlib import Path

import numpy as np
import typer

from hredm.catalogs import load_catalog
from hredm.cli._errors import reports_errors
from hredm.cli._format import table
from hredm.cli.policy import best_behavior_headers, best_behavior_rows
from hredm.decision.env import SimulatedUserEnv
from hredm.decision.evaluation import evaluate_policy, greedy_policy, random_policy
from hredm.decision.qlearning import get_preset
from hredm.decision.qtable import QTable
from hredm.decision.runs import OUTPUT_FILES, train_qtable, write_training_run
from hredm.decision.users import get_user
from hredm.errors import ConfigError, OutputExistsError
from hredm.execution.house import load_house
from hredm.files import atomic_write_text, staged_output_dir
from hredm.interaction.demo import faces_by_emotion, run_loop_demo
from hredm.memory.store import Interaction, Memory

MARKER = "demo.json"


@reports_errors
def demo(
    out: Path = typer.Option(Path("hredm-demo"), "--out", help="Folder for the pictures and tables."),
    seed: int = typer.Option(0, "--seed", help="Random seed."),
    episodes: int = typer.Option(20, "--episodes", help="Episodes of the live loop (each until the user is happy)."),
    faces: Path | None = typer.Option(
        None,
        "--faces",
        help="Image-folder set of faces the robot must recognise (for instance ../shared/data/fer2013/val).",
    ),
    serve: bool = typer.Option(False, "--serve", help="Then open the console on a temporary database."),
) -> None:
    """The whole HREDM loop on embedded defaults: no server to start, nothing to download.

    1. The paper's offline training (Algorithm 2) against the paper's simulated user, compared with Fig. 9.
    2. The live loop (Fig. 14) with that user in the simulated house: propose, ask, drive, observe, learn;
       its memory is an SQLite file in a temporary folder.

    Writes the Q-table, reward curve and heatmap of step 1, and the first live episode as loop.gif/loop.png, to
    OUT (default ./hredm-demo). A previous demo's folder is replaced; any other non-empty folder is refused.

    Example: hredm demo --out /tmp/demo --faces ../shared/data/fer2013/val
    """
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise OutputExistsError(f"{out} exists, is not empty and is no hredm demo folder; choose another --out")
    if episodes < 1:
        raise ConfigError(f"--episodes must be at least 1, got {episodes}")
    if faces is not None and not faces.is_dir():
        raise ConfigError(f"--faces {faces}: not a folder of class subfolders (angry/, happy/, ...)")
    catalog, user, config = load_catalog("simulation"), get_user("paper-sim"), get_preset("paper")
    typer.echo(
        f"hredm demo: Q-learning (Algorithm 2, preset 'paper': {config.episodes} episodes, ε={config.epsilon}, "
        f"learning rate {config.learning_rate}, discount {config.discount}) against simulated user "
        f"{user.name!r} on the {len(catalog)} activities of the {catalog.name!r} catalog.\n"
    )
    learned, result = train_qtable(catalog, user, config, seed)
    typer.echo(table(best_behavior_headers(catalog.name), best_behavior_rows(learned)))

    env = SimulatedUserEnv(catalog, user)
    greedy = evaluate_policy(env, greedy_policy(learned), 1000, seed + 1)
    rand = evaluate_policy(env, random_policy(len(catalog), np.random.default_rng(seed + 1)), 1000, seed + 1)
    typer.echo("\nThe learned policy against the paper's random control (1000 episodes each):")
    typer.echo(
        table(
            ["policy", "mean reward", "success rate", "steps to happiness"],
            [
                [name, r.mean_reward, r.success_rate, r.mean_steps_to_happiness]
                for name, r in (("HREDM (greedy)", greedy), ("random", rand))
            ],
        )
    )
    files = [*OUTPUT_FILES, "loop.gif", "loop.png"]
    with staged_output_dir(out, force=True) as staging:  # all of the demo's files, or none of them
        write_training_run(learned, result, staging, force=True)
        loop = _live_loop(learned, staging, seed, episodes, faces)
        summary = {"seed": seed, "greedy": greedy.to_dict(), "random": rand.to_dict(), "loop": loop, "files": files}
        atomic_write_text(staging / MARKER, json.dumps(summary, indent=2) + "\n")
    typer.echo(f"\nWrote {', '.join(files)} and {MARKER} to {out.resolve()}")
    typer.echo("Reproduce over 20 seeds and both paper users with: hredm policy reproduce")
    if serve:
        _serve_console()


def _live_loop(learned: QTable, out: Path, seed: int, episodes: int, faces: Path | None) -> dict[str, object]:
    catalog, user, house = load_catalog("simulation"), get_user("paper-sim"), load_house()
    rng = np.random.default_rng(seed + 2)
    shown, recognizer = None, None
    if faces is not None:
        from hredm.recognition.recognizer import EmotionRecognizer

        shown, recognizer = faces_by_emotion(faces, 200, rng), EmotionRecognizer()
    typer.echo(
        f"\nThe live loop (Fig. 14): the robot serves simulated user {user.name!r} in the simulated house,"
        f" starting from the table above; {episodes} episodes, each until the user is happy."
        + (
            f" The user's emotion is read from real faces of {faces}."
            if faces
            else " The user enters their emotion (the paper's simulation mode)."
        )
    )
    with tempfile.TemporaryDirectory(prefix="hredm-demo-") as folder:
        memory = Memory(Path(folder) / "memory.db")
        lines: list[str] = []

        def show(episode: int, record: Interaction) -> None:
            if episode < 2:
                answer = "yes" if record.accepted else "no"
                reward = "-" if record.reward is None else f"{record.reward:+.1f}"
                after = record.emotion_after or "uncertain"
                lines.append(
                    f"  episode {episode + 1}: {record.emotion_before:<9} -> propose {record.behavior:<30}"
                    f" {answer:<3} {record.outcome:<9} -> {after:<9}  reward {reward}"
                )

        loop = run_loop_demo(
            memory,
            catalog,
            house,
            user,
            learned,
            episodes,
            rng,
            out / "loop.gif",
            shown,
            recognizer,
            on_interaction=show,
        )
        typer.echo("\n".join(lines))
        summary = loop.summary()
        stored = memory.count("interactions", loop.user_id), memory.model(loop.user_id, catalog)
        memory.close()
        typer.echo(
            f"  ... {summary['interactions']} interactions in {summary['episodes']} episodes:"
            f" {summary['accepted']} accepted, {summary['declined']} declined, {summary['executed']} executed;"
            f" {summary['episodes_reaching_happiness']} episodes reached happiness;"
            f" mean reward {summary['mean_reward']:+.3f} per interaction."
        )
        if loop.recognised is not None:
            correct, total = loop.recognised
            typer.echo(
                f"  The recogniser read {correct} of {total} faces right ({correct / max(total, 1):.0%});"
                f" {summary['uncertain_waits']} uncertain readings made the robot wait instead of acting."
            )
        version = stored[1][1] if stored[1] else 0
        typer.echo(f"  Memory (SQLite, {folder}, removed now): {stored[0]} interactions, model version {version}.")
    return summary


def _serve_console() -> None:
    import uvicorn
    from pydantic import SecretStr

    from hredm.service.app import create_app
    from hredm.service.settings import Settings

    with tempfile.TemporaryDirectory(prefix="hredm-console-") as folder:
        token = secrets.token_urlsafe(16)
        settings = Settings(db=Path(folder) / "memory.db", api_token=SecretStr(token))
        url = f"http://{settings.host}:{settings.port}/#token={token}"
        typer.echo(f"\nConsole: {url}  (Ctrl-C to stop; the database is temporary)")
        with contextlib.suppress(Exception):
            webbrowser.open(url)
        uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="warning")
