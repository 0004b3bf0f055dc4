"""``hredm policy``: train, evaluate and reproduce the paper's Q-learning decision model."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
import typer
from tqdm import tqdm

from hredm.catalogs import Catalog, load_catalog
from hredm.cli._errors import reports_errors
from hredm.cli._format import table
from hredm.decision.env import SimulatedUserEnv
from hredm.decision.evaluation import evaluate_policy, greedy_policy, random_policy
from hredm.decision.paper import PAPER_FIGURES, paper_best
from hredm.decision.qlearning import QLearningConfig, get_preset
from hredm.decision.qtable import QTable
from hredm.decision.reproduce import reproduce as reproduce_paper
from hredm.decision.reproduce import rows_to_dicts
from hredm.decision.runs import train_qtable, write_training_run
from hredm.decision.users import UserModel, load_user
from hredm.emotions import EMOTIONS
from hredm.errors import ConfigError
from hredm.files import check_output_dir

app = typer.Typer(help="The paper's Q-learning decision model against simulated users.", no_args_is_help=True)


def resolve_catalog(behaviors: str, catalog_file: Path | None) -> Catalog:
    """``--catalog FILE`` wins over ``--behaviors NAME``."""
    return load_catalog(catalog_file if catalog_file is not None else behaviors)


def resolve_user(user: str, catalog: Catalog) -> UserModel:
    """A user preset or file, checked against the catalog it will be trained on."""
    model = load_user(user)
    model.check_catalog(catalog)
    return model


def best_behavior_rows(learned: QTable) -> list[list[object]]:
    """Per emotion: the learned behavior and Q next to the paper's (for shipped catalogs)."""
    paper = paper_best(learned.catalog) if learned.catalog in PAPER_FIGURES else {}
    rows: list[list[object]] = []
    for emotion in EMOTIONS:
        behavior = learned.best_behavior(emotion)
        row: list[object] = [emotion.label, behavior, learned.value(emotion, behavior)]
        if paper:
            paper_behavior, paper_q = paper[emotion]
            row += [paper_behavior, paper_q, behavior == paper_behavior]
        rows.append(row)
    return rows


def best_behavior_headers(catalog: str) -> list[str]:
    headers = ["emotion", "learned best behavior", "Q"]
    if catalog in PAPER_FIGURES:
        headers += [f"paper ({PAPER_FIGURES[catalog]})", "paper Q", "same"]
    return headers


@app.command()
@reports_errors
def train(
    out: Path = typer.Option(..., "--out", help="Output folder (must be new or empty, unless --force)."),
    behaviors: str = typer.Option("simulation", "--behaviors", help="Shipped behavior catalog: simulation or real."),
    catalog_file: Path | None = typer.Option(None, "--catalog", help="Your own catalog file (overrides --behaviors)."),
    user: str = typer.Option("paper-sim", "--user", help="Simulated user: paper-sim, paper-real or a YAML file."),
    preset: str = typer.Option("paper", "--preset", help="Hyperparameter preset: paper or long."),
    episodes: int | None = typer.Option(None, "--episodes", help="Training episodes (preset: 100)."),
    epsilon: float | None = typer.Option(None, "--epsilon", help="Probability of the greedy action (paper: 0.9)."),
    learning_rate: float | None = typer.Option(None, "--learning-rate", help="Learning rate (paper: 0.01)."),
    discount: float | None = typer.Option(None, "--discount", help="Discount of the next state's value (0.9)."),
    seed: int = typer.Option(0, "--seed", help="Random seed: the same seed gives the same Q-table."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output folder."),
) -> None:
    """Train the Q-table of Algorithm 2 and write qtable.{json,csv,png} and rewards.{csv,png}.

    Example: hredm policy train --behaviors simulation --user paper-sim --episodes 100 --seed 0 --out runs/sim
    """
    check_output_dir(out, force=force)
    catalog = resolve_catalog(behaviors, catalog_file)
    model = resolve_user(user, catalog)
    overrides: dict[str, Any] = {
        "episodes": episodes,
        "epsilon": epsilon,
        "learning_rate": learning_rate,
        "discount": discount,
    }
    config = dataclasses.replace(get_preset(preset), **{k: v for k, v in overrides.items() if v is not None})
    with tqdm(total=config.episodes, desc="training", unit="episode", leave=False, disable=None) as bar:

        def advance(episode: int, reward: float) -> None:
            bar.update()

        learned, result = train_qtable(catalog, model, config, seed, on_episode=advance)
    write_training_run(learned, result, out, force=force)
    typer.echo(f"Trained {config.episodes} episodes on catalog {catalog.name!r} against user {model.name!r}.")
    typer.echo(table(best_behavior_headers(catalog.name), best_behavior_rows(learned)))
    typer.echo(f"Wrote {out}/qtable.json, qtable.csv, qtable.png, rewards.csv, rewards.png")


@app.command()
@reports_errors
def evaluate(
    qtable: Path = typer.Option(..., "--qtable", help="A qtable.json written by 'hredm policy train'."),
    user: str = typer.Option("paper-sim", "--user", help="Simulated user: paper-sim, paper-real or a YAML file."),
    catalog_file: Path | None = typer.Option(None, "--catalog", help="The catalog file, for a custom catalog."),
    episodes: int = typer.Option(1000, "--episodes", help="Evaluation episodes."),
    max_steps: int = typer.Option(100, "--max-steps", help="Step cap of one episode."),
    seed: int = typer.Option(1, "--seed", help="Random seed of the evaluation episodes."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of a table."),
) -> None:
    """Compare the Q-table's greedy policy with the paper's random control on a simulated user.

    Example: hredm policy evaluate --qtable runs/sim/qtable.json --user paper-sim --episodes 1000 --seed 1
    """
    model = load_user(user)
    catalog = load_catalog(catalog_file if catalog_file is not None else model.catalog)
    model.check_catalog(catalog)
    learned = QTable.load(qtable, catalog)
    env = SimulatedUserEnv(catalog, model, max_steps=max_steps)
    results = {
        "greedy": evaluate_policy(env, greedy_policy(learned), episodes, seed),
        "random": evaluate_policy(env, random_policy(len(catalog), np.random.default_rng(seed)), episodes, seed),
    }
    if as_json:
        typer.echo(
            json.dumps({"user": model.name, "qtable": str(qtable), **{k: v.to_dict() for k, v in results.items()}})
        )
        return
    rows = [
        [name, r.mean_reward, r.success_rate, r.mean_steps_to_happiness, r.preferred_rate]
        for name, r in results.items()
    ]
    typer.echo(f"{episodes} episodes against user {model.name!r} (seed {seed}, at most {max_steps} steps each)")
    typer.echo(table(["policy", "mean reward", "success rate", "steps to happiness", "preferred rate"], rows))


@app.command()
@reports_errors
def reproduce(
    seeds: int = typer.Option(20, "--seeds", help="Number of seeds (0 … N-1) per user."),
    preset: str = typer.Option("paper", "--preset", help="Hyperparameter preset."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
) -> None:
    """Train the preset over many seeds for both paper users and compare with Figs. 9 and 12.

    Example: hredm policy reproduce --seeds 20
    """
    if seeds < 1:
        raise ConfigError(f"--seeds must be at least 1, got {seeds}")
    config: QLearningConfig = get_preset(preset)
    rows = reproduce_paper(config, range(seeds))
    if as_json:
        typer.echo(json.dumps({"preset": preset, "seeds": seeds, "rows": rows_to_dicts(rows)}))
        return
    for figure in dict.fromkeys(r.figure for r in rows):
        part = [r for r in rows if r.figure == figure]
        typer.echo(f"\nUser {part[0].user!r} vs {figure}: preset {preset!r}, {seeds} seeds")
        typer.echo(
            table(
                ["emotion", f"paper ({figure})", "paper Q", "learned (most seeds)", "match", "mean Q", "std Q"],
                [
                    [
                        r.emotion,
                        r.paper_behavior,
                        r.paper_q,
                        r.learned_behavior,
                        f"{r.match_rate:.0%}",
                        r.mean_q_preferred,
                        r.std_q_preferred,
                    ]
                    for r in part
                ],
            )
        )
    overall = np.mean([r.match_rate for r in rows])
    typer.echo(f"\nOverall: the paper's preferred behavior is learned in {overall:.0%} of (seed, emotion) pairs.")


@app.command("benchmark")
@reports_errors
def benchmark(
    users: int = typer.Option(500, "--users", help="Simulated users (seeds SEED ... SEED+USERS-1)."),
    proposals: int = typer.Option(60, "--proposals", help="Proposals per user."),
    seed: int = typer.Option(0, "--seed", help="First user seed: the same seed gives the same figures."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object keyed by learner."),
    plot: Path | None = typer.Option(None, "--plot", help="PNG of cumulative non-preferred proposals."),
) -> None:
    """Personalisation benchmark: how fast each learner finds a new user's preferred behaviors.

    The fixed protocol of docs/personalisation.md: random, the paper's Q-learning online, the personalised
    learner without a prior (bayes) and with a population prior fitted on other users' logs (bayes_prior).
    """
    from hredm.decision.benchmark import report, run_benchmark
    from hredm.decision.plots import plot_nonpreferred

    if plot is not None and plot.suffix.lower() != ".png":
        raise ConfigError(f"--plot {plot}: expected a .png file")
    results = run_benchmark(users, proposals, seed)
    figures = report(results)
    if plot is not None:
        plot_nonpreferred({name: r.cumulative_nonpreferred() for name, r in results.items()}, plot, users)
    if as_json:
        typer.echo(json.dumps(figures, indent=2))
        return
    headers = ["learner", "non-preferred @20", "@40", f"@{proposals}", "late rate (41-60)", "declines", "reward"]
    rows: list[list[object]] = [
        [
            name,
            f["nonpreferred_at_20"],
            f["nonpreferred_at_40"],
            f["nonpreferred_at_60"],
            f["late_rate"],
            f["declines"],
            f["mean_reward"],
        ]
        for name, f in figures.items()
    ]
    typer.echo(f"{users} simulated users, {proposals} proposals each, seeds {seed}-{seed + users - 1}:")
    typer.echo(table(headers, rows))
    if plot is not None:
        typer.echo(f"wrote {plot}")


@app.command("prior")
@reports_errors
def prior(
    db: str = typer.Option(..., "--db", help="A service database (hredm serve --db): a file or a postgresql:// URL."),
    out: Path = typer.Option(..., "--out", help="The prior JSON to write (for hredm serve's HREDM_PRIOR)."),
    behaviors: str = typer.Option("simulation", "--behaviors", help="The catalog whose interactions are used."),
    force: bool = typer.Option(False, "--force", help="Replace an existing prior file."),
) -> None:
    """Fit the population prior of the personalised learner from a service database's interaction log."""
    from hredm.decision.personal import counts_from_log, fit_prior
    from hredm.errors import DataFileError, OutputExistsError
    from hredm.memory.backends import is_postgres_url
    from hredm.memory.store import Memory

    if not is_postgres_url(db) and not Path(db).is_file():
        raise DataFileError(db, "database not found")
    if out.exists() and not force:
        raise OutputExistsError(f"{out} exists; pass --force to replace it")
    catalog = load_catalog(behaviors)
    memory = Memory(db, migrate=False)
    try:
        counts = counts_from_log(memory.interactions(limit=10_000_000), catalog)
    finally:
        memory.close()
    if counts.shape[0] == 0:
        where = memory.backend.name if is_postgres_url(db) else db  # a URL's password stays out of the message
        raise DataFileError(where, f"no interactions with behaviors of catalog {catalog.name!r} to fit a prior on")
    fitted = fit_prior(catalog, counts)
    fitted.save(out)
    typer.echo(f"fitted on {fitted.interactions} interactions of {fitted.users} users; wrote {out}")
    for emotion in EMOTIONS:
        row = fitted.preference[emotion]
        best = int(np.argmax(row))
        typer.echo(f"  {emotion.label:<9} most often preferred: {catalog.ids[best]} ({row[best]:.2f})")
