"""A study's report: the raw answers, each condition's scores with their intervals, the tests between conditions,
what the logs say of each condition (proposals per episode until happy, declines), and a Fig. 16-style picture.

This is where the blinding ends: the report names the decision model behind every label.

Scores per answer sheet: the ``satisfaction`` item (or, in a questionnaire without one, its first scale item), and
per item ``group`` (a subscale such as Godspeed's likeability) the mean of its items. Tests per pair of conditions:
Wilcoxon signed-rank over the participants who answered both (within-subject), or Mann–Whitney U (between-subject);
with more than two conditions the p values are Holm-adjusted too (``p_holm``).
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from hredm.emotions import GOAL
from hredm.errors import ConfigError
from hredm.files import atomic_write_text, staged_output_dir
from hredm.plotting import pyplot, save_figure
from hredm.studies.analysis import independent, paired, summarise
from hredm.studies.store import Study, StudyStore

FILES = ("answers.csv", "sessions.csv", "summary.json", "report.md", "scores.png")


def primary_item(study: Study) -> str:
    """The item whose score the report compares: ``satisfaction``, else the questionnaire's first scale item.

    Raises:
        ConfigError: If the questionnaire has no scale item.
    """
    scales = [i.id for i in study.questionnaire.items if i.scale is not None]
    if not scales:
        raise ConfigError(f"study {study.id}'s questionnaire has no scale item to compare")
    return "satisfaction" if "satisfaction" in scales else scales[0]


LAPSED = ("paused", "stopped")  # proposals nobody answered because the caregiver stepped in (not declines)


def episodes_of(interactions: list[dict[str, Any]], max_proposals: int) -> list[tuple[int, bool]]:
    """A session's interactions cut into episodes as the session counted them: (proposals, ended happy) each,
    an episode ending when the participant is happy or after ``max_proposals`` proposals (a last, unfinished one
    is left out; a proposal that lapsed because the caregiver paused or stopped is no proposal)."""
    episodes, count = [], 0
    for interaction in interactions:
        if interaction.get("consent_via") in LAPSED:
            continue
        count += 1
        happy = interaction["emotion_after"] == GOAL.label
        if happy or count >= max_proposals:
            episodes.append((count, happy))
            count = 0
    return episodes


def build_report(store: StudyStore, study_id: str, seed: int = 0) -> dict[str, Any]:
    """Everything the report holds, as one JSON-ready document."""
    study = store.study(study_id)
    item = primary_item(study)
    groups = sorted({i.group for i in study.questionnaire.items if i.group is not None})
    sheets = store.answers(study_id)
    scores: dict[str, dict[str, float]] = {c: {} for c in study.conditions}  # condition -> participant -> score
    for sheet in sheets:
        if item in sheet["answers"]:  # required at creation; an older or hand-made study may lack it
            scores[sheet["condition"]][sheet["participant"]] = float(sheet["answers"][item])
    subscales: dict[str, dict[str, list[float]]] = {g: {c: [] for c in study.conditions} for g in groups}
    for sheet in sheets:
        for group in groups:
            values = [
                sheet["answers"][i.id]
                for i in study.questionnaire.items
                if i.group == group and i.id in sheet["answers"]
            ]
            if values:
                subscales[group][sheet["condition"]].append(float(np.mean(values)))
    logs: dict[str, dict[str, Any]] = {}
    session_logs = store.session_logs(study_id)
    for condition in study.conditions:
        # The figures of a condition come from its completed sessions: one stopped before its episodes ran (and
        # then run again) is counted apart, so that its proposals do not weigh twice.
        sessions = [s for s in session_logs if s["condition"] == condition and s["completed"]]
        episodes = [e for s in sessions for e in episodes_of(s["interactions"], study.max_proposals)]
        interactions = [i for s in sessions for i in s["interactions"] if i["consent_via"] not in LAPSED]
        logs[condition] = {
            "sessions": len(sessions),
            "stopped_early": sum(s["condition"] == condition and not s["completed"] for s in session_logs),
            "episodes": len(episodes),
            "episodes_happy": sum(happy for _, happy in episodes),
            "proposals_per_episode": round(float(np.mean([n for n, _ in episodes])), 3) if episodes else None,
            "declines": sum(not i["accepted"] for i in interactions),
            "proposals": len(interactions),
        }
    summaries = {c: asdict(summarise(list(scores[c].values()), seed)) if scores[c] else None for c in study.conditions}
    subscale_summaries = {
        g: {c: asdict(summarise(v, seed)) if v else None for c, v in by.items()} for g, by in subscales.items()
    }
    tests = _tests(study, scores)
    return {
        "study": {**study.blinded(), "conditions": list(study.conditions), "seed": study.seed},
        "labels": study.labels,
        "item": item,
        "participants": len({s["participant"] for s in sheets}),
        "sheets": len(sheets),
        "scores": {c: dict(sorted(v.items())) for c, v in scores.items()},
        "scale": _scale(study, item),
        "summary": summaries,
        "subscales": subscale_summaries,
        "tests": tests,
        "logs": logs,
    }


def _scale(study: Study, item: str) -> list[int]:
    for entry in study.questionnaire.items:
        if entry.id == item and entry.scale is not None:
            return list(entry.scale)
    return [1, 5]


def _tests(study: Study, scores: dict[str, dict[str, float]]) -> list[dict[str, Any]]:
    tests: list[dict[str, Any]] = []
    for first, second in itertools.combinations(study.conditions, 2):
        entry: dict[str, Any] = {"first": first, "second": second}
        try:
            if study.design == "within":
                both = sorted(set(scores[first]) & set(scores[second]))
                result = paired([scores[first][p] for p in both], [scores[second][p] for p in both])
            else:
                result = independent(list(scores[first].values()), list(scores[second].values()))
            entry.update(asdict(result))
        except ConfigError as exc:  # too few answers, or no difference at all: said, not a crash
            entry["note"] = str(exc)
        tests.append(entry)
    # Holm's step-down adjustment over every pair of the study, a pair that could not be tested counting as p = 1
    # (leaving it out would correct over fewer tests than were planned).
    ranked = sorted(tests, key=lambda t: t.get("p", 1.0))
    running = 0.0
    for k, test in enumerate(ranked):
        running = max(running, min(1.0, (len(ranked) - k) * test.get("p", 1.0)))
        if "p" in test:
            test["p_holm"] = running
    return tests


def write_report(
    report: dict[str, Any],
    store: StudyStore,
    out: str | Path,
    *,
    force: bool = False,
    extra: dict[str, Path] | None = None,
) -> Path:
    """Write :data:`FILES` (and copies of the ``extra`` files, by name) into ``out`` atomically: all of them, or
    on an error none."""
    study_id = report["study"]["id"]
    with staged_output_dir(out, force=force) as staging:
        for name, source in (extra or {}).items():
            shutil.copyfile(source, staging / name)
        atomic_write_text(staging / "answers.csv", _answers_csv(report, store.answers(study_id)))
        atomic_write_text(staging / "sessions.csv", _sessions_csv(report, store, study_id))
        atomic_write_text(staging / "summary.json", json.dumps(report, indent=2) + "\n")
        atomic_write_text(staging / "report.md", report_text(report))
        _plot(report, staging / "scores.png")
    return Path(out)


def _answers_csv(report: dict[str, Any], sheets: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["participant", "position", "label", "condition", "item", "answer", "time"])
    for sheet in sheets:
        for item, value in sheet["answers"].items():
            label = report["labels"][sheet["condition"]]
            writer.writerow(
                [sheet["participant"], sheet["position"], label, sheet["condition"], item, _cell(value), sheet["time"]]
            )
    return buffer.getvalue()


def _cell(value: Any) -> Any:
    """A participant's text as a spreadsheet shows it, never as a formula it would run (OWASP's CSV injection
    advice: a leading ``'``)."""
    if isinstance(value, str) and value[:1] in ("=", "+", "-", "@", "\t", "\r"):
        return "'" + value
    return value


def _sessions_csv(report: dict[str, Any], store: StudyStore, study_id: str) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["participant", "session", "label", "condition", "completed", "episode", "proposals", "happy"])
    max_proposals = report["study"]["max_proposals"]
    for session in store.session_logs(study_id):
        label = report["labels"][session["condition"]]
        for k, (count, happy) in enumerate(episodes_of(session["interactions"], max_proposals), 1):
            row = [session["participant"], session["session"], label, session["condition"], session["completed"]]
            writer.writerow([*row, k, count, happy])
    return buffer.getvalue()


def report_text(report: dict[str, Any]) -> str:
    """The report as Markdown: what a paper's results section needs."""
    study, labels = report["study"], report["labels"]
    lines = [
        f"# Study {study['id']}: {study['name']}",
        "",
        f"{study['design']}-subject design, {report['participants']} participants, {report['sheets']} answer sheets, "
        f"{study['episodes']} episodes per condition (at most {study['max_proposals']} proposals each), seed "
        f"{study['seed']}. Labels: " + ", ".join(f"{labels[c]} = {c}" for c in study["conditions"]) + ".",
        "",
        f"## {report['item']} (mean, SD, bootstrap 95 % interval)",
        "",
        "Proposals, episodes and declines come from the sessions that ran all their episodes; a session stopped "
        "before (and its condition run again) is only counted in the last column.",
        "",
        "| condition | label | n | mean | SD | 95 % interval | proposals per episode | episodes happy | declines "
        "| sessions stopped early |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in study["conditions"]:
        s, log = report["summary"][c], report["logs"][c]
        per = "–" if log["proposals_per_episode"] is None else f"{log['proposals_per_episode']:.2f}"
        happy = f"{log['episodes_happy']} of {log['episodes']}"
        if s is None:
            lines.append(
                f"| {c} | {labels[c]} | 0 | – | – | – | {per} | {happy} | {log['declines']} | {log['stopped_early']} |"
            )
        else:
            interval = f"{s['low']:.2f}–{s['high']:.2f}"
            lines.append(
                f"| {c} | {labels[c]} | {s['n']} | {s['mean']:.2f} | {s['sd']:.2f} | {interval} | {per} | {happy} "
                f"| {log['declines']} | {log['stopped_early']} |"
            )
    for group, by in report["subscales"].items():
        cells = ", ".join(f"{c} {v['mean']:.2f} (SD {v['sd']:.2f})" for c, v in by.items() if v is not None)
        lines += ["", f"{group} (mean of its items): {cells}."]
    lines += ["", "## Tests", ""]
    for t in report["tests"]:
        if "p" in t:
            holm = f", Holm {t['p_holm']:.4f}" if len(report["tests"]) > 1 else ""
            lines.append(
                f"- {t['first']} vs {t['second']}: {t['test']}, statistic {t['statistic']:.2f}, p {t['p']:.4f}{holm}, "
                f"rank-biserial r {t['effect']:+.2f} (n {t['n']})"
            )
        else:
            lines.append(f"- {t['first']} vs {t['second']}: no test ({t['note']})")
    return "\n".join(lines) + "\n"


def _plot(report: dict[str, Any], path: Path) -> None:
    """Each participant's score per condition, joined by lines in a within-subject design (cf. Fig. 16)."""
    plt = pyplot()
    conditions = report["study"]["conditions"]
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(conditions), 3.6))
    people = sorted({p for c in conditions for p in report["scores"][c]})
    rng = np.random.default_rng(0)
    for person in people:
        xs = [k for k, c in enumerate(conditions) if person in report["scores"][c]]
        ys = [report["scores"][conditions[k]][person] + rng.uniform(-0.06, 0.06) for k in xs]
        style = "o-" if report["study"]["design"] == "within" else "o"
        ax.plot(xs, ys, style, color="0.55", alpha=0.7, markersize=4, linewidth=1)
    for k, c in enumerate(conditions):
        s = report["summary"][c]
        if s is not None:
            ax.errorbar(
                k,
                s["mean"],
                yerr=[[s["mean"] - s["low"]], [s["high"] - s["mean"]]],
                fmt="s",
                color="C3",
                capsize=5,
                markersize=8,
                zorder=3,
            )
    ax.set_xticks(range(len(conditions)))
    ax.set_xticklabels([f"{c} ({report['labels'][c]})" for c in conditions])
    ax.set_xlim(-0.5, len(conditions) - 0.5)
    low, high = report["scale"]
    ax.set_ylim(low - 0.5, high + 0.5)
    ax.set_ylabel(report["item"])
    ax.set_title(f"{report['participants']} participants: each one's score, mean and 95 % interval (red)", fontsize=9)
    save_figure(fig, path)
