"""``hredm study``: the paper's satisfaction study (HREDM vs random) with simulated volunteers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer

from hredm.cli._errors import reports_errors
from hredm.cli._format import table
from hredm.errors import ConfigError
from hredm.files import atomic_write_text, check_output_dir, staged_output_dir
from hredm.plotting import pyplot, save_figure

NAMES = {"hredm": "HREDM (paper)", "random": "random", "bayes": "hredm personalised"}


@reports_errors
def study(
    volunteers: int = typer.Option(10, "--volunteers", help="Simulated volunteers (the paper had ten)."),
    episodes: int = typer.Option(5, "--episodes", help="Episodes per volunteer and condition."),
    seed: int = typer.Option(0, "--seed", help="Random seed: the same seed gives the same study."),
    out: Path | None = typer.Option(None, "--out", help="Folder for study.json and study.png (Fig. 16's layout)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object instead of tables."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output folder."),
) -> None:
    """Blinded volunteers experience HREDM, random decision-making and the personalised learner in the simulated
    house; each rates a condition by how many proposals it took until they were happy (docs/study.md)."""
    from hredm.interaction.study import SATISFACTION_BANDS, run_study

    if volunteers < 1 or episodes < 1:
        raise ConfigError(f"--volunteers and --episodes must be at least 1, got {volunteers} and {episodes}")
    if out is not None:
        check_output_dir(out, force=force)
    result = run_study(volunteers, episodes, seed=seed)
    summary = result.to_dict()
    if out is not None:
        with staged_output_dir(out, force=force) as staging:
            atomic_write_text(staging / "study.json", json.dumps(summary, indent=2) + "\n")
            _plot(summary, staging / "study.png")
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    conditions = summary["conditions"]
    rows = [
        [v["volunteer"], *(f"{v[c]['score']} ({v[c]['mean_proposals']:.1f})" for c in conditions)]
        for v in summary["volunteers"]
    ]
    rows.append(["mean", *(f"{summary['mean_score'][c]:.1f} ({summary['mean_proposals'][c]:.1f})" for c in conditions)])
    typer.echo(f"Satisfaction (1-5) and, in brackets, proposals per episode until happy; {episodes} episodes each:")
    typer.echo(table(["volunteer", *(NAMES[c] for c in conditions)], rows))
    bands = ", ".join(f"<= {limit:g}: {score}" for limit, score in SATISFACTION_BANDS)
    typer.echo(f"Rating by mean proposals per episode ({bands}, more: 1). The paper: HREDM 3.7, slightly above random.")
    if out is not None:
        typer.echo(f"wrote {out / 'study.json'} and {out / 'study.png'}")


def _plot(summary: dict, path: Path) -> None:
    plt = pyplot()
    conditions = summary["conditions"]
    people = [v["volunteer"] for v in summary["volunteers"]]
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    width = 0.8 / len(conditions)
    for i, condition in enumerate(conditions):
        scores = [v[condition]["score"] for v in summary["volunteers"]]
        label = f"{NAMES[condition]} (mean {summary['mean_score'][condition]:.1f})"
        ax.bar(np.array(people) + (i - (len(conditions) - 1) / 2) * width, scores, width, label=label)
    ax.set_xticks(people)
    ax.set_xlabel("volunteer (simulated)")
    ax.set_ylabel("satisfaction (1-5)")
    ax.set_ylim(0, 5.5)
    ax.legend(fontsize=8, loc="upper left", ncol=3)
    ax.set_title("Satisfaction of two decision models and hredm's personalised one (cf. Fig. 16)")
    save_figure(fig, path)
