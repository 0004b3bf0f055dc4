"""``hredm study``: the paper's satisfaction study with simulated volunteers through the service's API, and
``hredm study report`` / ``hredm study list`` for any study in a memory (volunteers real or simulated)."""

from __future__ import annotations

import json
import secrets
import signal
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from hredm.cli._errors import reports_errors
from hredm.errors import ConfigError
from hredm.files import check_output_dir

if TYPE_CHECKING:
    from hredm.memory.store import Memory

app = typer.Typer(
    help="Studies with volunteers: simulated ones through the API (the paper's Figs. 15-16), reports of any study.",
    add_completion=False,
    invoke_without_command=True,
)


def _memory(db: str) -> Memory:
    """The memory at ``db``, read-only (a file or a URL; never created or migrated by these commands)."""
    from hredm.memory.backends import is_postgres_url
    from hredm.memory.store import Memory

    if is_postgres_url(db):
        return Memory(db, migrate=False)
    if not Path(db).is_file():
        raise ConfigError(f"{db}: no such memory file")
    return Memory(Path(db), migrate=False)


@app.callback()
@reports_errors
def study(
    ctx: typer.Context,
    volunteers: int = typer.Option(10, "--volunteers", help="Simulated volunteers (the paper had ten)."),
    episodes: int = typer.Option(5, "--episodes", help="Episodes per volunteer and condition."),
    conditions: str = typer.Option("hredm,random,bayes", "--conditions", help="Conditions, comma-separated."),
    design: str = typer.Option("within", "--design", help="within (every volunteer meets every condition) or between."),
    questionnaire: Path | None = typer.Option(
        None, "--questionnaire", help="A questionnaire YAML file (default: hredm's, docs/study.md)."
    ),
    seed: int = typer.Option(0, "--seed", help="Random seed: the same seed gives the same study."),
    out: Path | None = typer.Option(None, "--out", help="Folder for the report and the study's memory (study.db)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report's summary as one JSON object."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output folder."),
) -> None:
    """Simulated volunteers take part through the service's own API, blinded (a study in a memory, enrolment with
    consent, a study session per condition over its WebSocket, the questionnaire after each), then the report.
    Their ratings are a model (docs/study.md)."""
    if ctx.invoked_subcommand is not None:
        return
    from hredm.catalogs import load_catalog
    from hredm.interaction.study import population_prior
    from hredm.memory.store import Memory
    from hredm.service.local import local_service
    from hredm.studies.conditions import check_conditions
    from hredm.studies.questionnaire import load_questionnaire
    from hredm.studies.report import build_report, report_text, write_report
    from hredm.studies.store import StudyStore, check_questionnaire
    from hredm.studies.volunteers import Client, run_volunteers

    if volunteers < 1 or episodes < 1:
        raise ConfigError(f"--volunteers and --episodes must be at least 1, got {volunteers} and {episodes}")
    names = [c.strip() for c in conditions.split(",") if c.strip()]
    check_conditions(names)
    sheet = load_questionnaire(questionnaire) if questionnaire is not None else None
    if sheet is not None:
        check_questionnaire(sheet)
    if design not in ("within", "between"):
        raise ConfigError(f"--design must be within or between, got {design[:20]!r}")
    if episodes > 50:
        raise ConfigError(f"--episodes must be at most 50, got {episodes}")
    if out is not None:
        check_output_dir(out, force=force)
    # A terminate or hang-up ends the run as Ctrl-C does: the service stops, the temporary folder goes.
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _interrupt)
    with tempfile.TemporaryDirectory(prefix="hredm-study-") as folder:
        db, prior = Path(folder) / "study.db", Path(folder) / "prior.json"
        population_prior(load_catalog("simulation"), seed).save(prior)
        token = secrets.token_urlsafe(24)
        files = [questionnaire] if questionnaire is not None else []
        with local_service(db, token, prior=prior, questionnaires=files) as url:
            client = Client(url, token)
            study_id = run_volunteers(
                client,
                names,
                volunteers,
                episodes,
                seed=seed,
                design=design,
                questionnaire=sheet.name if sheet else None,
            )
        memory = Memory(db)
        try:
            store = StudyStore(memory)
            report = build_report(store, study_id, seed)
            if out is not None:
                write_report(report, store, out, force=force, extra={"study.db": db})
        finally:
            memory.close()
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    typer.echo(report_text(report))
    if out is not None:
        typer.echo(f"wrote the report and the study's memory (study.db, study {study_id}) into {out}")


def _interrupt(signum: int, _frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@app.command("report")
@reports_errors
def report(
    db: str = typer.Option(..., "--db", help="The memory (an SQLite file or a postgresql:// URL)."),
    study_id: str = typer.Option(..., "--study", help="The study's id (hredm study list)."),
    out: Path = typer.Option(
        ..., "--out", help="Folder for answers.csv, sessions.csv, summary.json, report.md, scores.png."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the bootstrap intervals."),
    force: bool = typer.Option(False, "--force", help="Replace a non-empty output folder."),
) -> None:
    """A study's report: raw answers, per condition mean, SD and bootstrap 95 % interval, the paired (within) or
    independent (between) tests with effect sizes, proposals until happy and declines from the logs, the picture.
    The report names the condition behind each label: the blinding ends here."""
    from hredm.studies.report import build_report, report_text, write_report
    from hredm.studies.store import StudyStore

    check_output_dir(out, force=force)
    memory = _memory(db)
    try:
        store = StudyStore(memory)
        result = build_report(store, study_id, seed)
        write_report(result, store, out, force=force)
    finally:
        memory.close()
    typer.echo(report_text(result))
    typer.echo(f"wrote {', '.join(sorted(p.name for p in out.iterdir()))} into {out}")


@app.command("list")
@reports_errors
def list_studies(
    db: str = typer.Option(..., "--db", help="The memory (an SQLite file or a postgresql:// URL)."),
) -> None:
    """The studies in a memory, with their participants and answer sheets."""
    from hredm.studies.store import StudyStore

    memory = _memory(db)
    try:
        store = StudyStore(memory)
        for s in store.studies():
            sheets = len(store.answers(s.id))
            typer.echo(
                f"{s.id}  {s.name}  {s.design}, {len(s.conditions)} conditions, "
                f"{len(store.participants(s.id))} participants, {sheets} answer sheets"
            )
    finally:
        memory.close()
