"""``hredm demo``: the main job on embedded defaults (no server, nothing to download)."""

from __future__ import annotations

import json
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
from hredm.decision.runs import OUTPUT_FILES, train_qtable, write_training_run
from hredm.decision.users import get_user
from hredm.errors import OutputExistsError
from hredm.files import atomic_write_text

MARKER = "demo.json"


@reports_errors
def demo(
    out: Path = typer.Option(Path("hredm-demo"), "--out", help="Folder for the pictures and tables."),
    seed: int = typer.Option(0, "--seed", help="Random seed."),
) -> None:
    """Train the paper's model against the paper's simulated user and compare it with Fig. 9.

    Writes the Q-table, the reward curve and the heatmap to OUT (default ./hredm-demo). A previous demo's
    folder is replaced; any other non-empty folder is refused.

    Example: hredm demo --out /tmp/demo
    """
    if out.is_dir() and any(out.iterdir()) and not (out / MARKER).is_file():
        raise OutputExistsError(f"{out} exists, is not empty and is no hredm demo folder; choose another --out")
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
    write_training_run(learned, result, out, force=True)
    summary = {"seed": seed, "greedy": greedy.to_dict(), "random": rand.to_dict(), "files": list(OUTPUT_FILES)}
    atomic_write_text(out / MARKER, json.dumps(summary, indent=2) + "\n")
    typer.echo(f"\nWrote {', '.join(OUTPUT_FILES)} and {MARKER} to {out.resolve()}")
    typer.echo("Reproduce over 20 seeds and both paper users with: hredm policy reproduce")
