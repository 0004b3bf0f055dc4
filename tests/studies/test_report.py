"""A study's report from hand-made logs and answers, and the commands that write it."""

import csv
import json

import pytest
from scipy.stats import PermutationMethod, wilcoxon

from hredm.memory.store import SCHEMA_VERSION, Interaction, Memory
from hredm.studies.report import FILES, build_report, episodes_of, write_report
from hredm.studies.store import StudyStore
from tests.conftest import snapshot

# Each participant's satisfaction per condition (hand-made), and the rest of the sheet.
SATISFACTION = {"hredm": [4, 5, 3, 4, 2, 5], "random": [2, 3, 3, 1, 2, 4]}
REST = {**{f"like_{i}": 3 for i in range(1, 6)}, **{f"intel_{i}": 4 for i in range(1, 6)}}


def interaction(user_id, session_id, after, accepted=True):
    return Interaction(
        user_id,
        session_id,
        "sadness",
        0.9,
        "b1",
        accepted,
        "click",
        accepted,
        "succeeded" if accepted else "declined",
        after,
        0.0,
    )


def make_study(memory):
    """Six participants, two conditions, two episodes each: under hredm happy after 1 then 2 proposals (one
    declined), under random after 3 proposals then cut at max_proposals (4)."""
    store = StudyStore(memory)
    study = store.create("hand-made", ["hredm", "random"], episodes=2, max_proposals=4, seed=7)
    for k in range(6):
        participant = store.enroll(study.id, consent=True)
        for condition in participant.conditions:
            session = memory.start_session(participant.user_id, "simulation", study_condition=condition)
            if condition == "hredm":
                afters = [("happiness", True), ("sadness", False), ("happiness", True)]
            else:
                afters = [("sadness", True), ("anger", True), ("happiness", True)] + [("sadness", True)] * 4
            for after, accepted in afters:
                memory.record(interaction(participant.user_id, session, after, accepted))
            memory.end_session(session)
            store.complete_session(session)
            answers = {"satisfaction": SATISFACTION[condition][k], **REST, "comment": f"p{k}"}
            store.answer(participant.user_id, study.labels[condition], answers)
    return store, study


@pytest.fixture
def memory(tmp_path):
    memory = Memory(tmp_path / "m.db")
    yield memory
    memory.close()


def test_the_report_holds_the_hand_made_numbers(memory, tmp_path):
    store, study = make_study(memory)
    report = build_report(store, study.id)
    assert report["participants"] == 6 and report["sheets"] == 12 and report["item"] == "satisfaction"
    assert report["labels"] == study.labels
    hredm, random_ = report["summary"]["hredm"], report["summary"]["random"]
    assert hredm["mean"] == pytest.approx(23 / 6) and random_["mean"] == pytest.approx(15 / 6)
    assert hredm["low"] <= hredm["mean"] <= hredm["high"]
    (test,) = report["tests"]
    # tied differences, six of them: the exact conditional test
    expected = wilcoxon(SATISFACTION["hredm"], SATISFACTION["random"], method=PermutationMethod(n_resamples=2**13))
    assert test["test"] == "Wilcoxon signed-rank" and test["p"] == pytest.approx(expected.pvalue)
    assert test["effect"] > 0 and test["n"] == 6
    assert report["subscales"]["likeability"]["hredm"]["mean"] == 3.0
    logs = report["logs"]
    assert logs["hredm"] == {
        "sessions": 6,
        "stopped_early": 0,
        "episodes": 12,
        "episodes_happy": 12,
        "proposals_per_episode": 1.5,
        "declines": 6,
        "proposals": 18,
    }
    assert logs["random"]["episodes"] == 12 and logs["random"]["episodes_happy"] == 6
    assert logs["random"]["proposals_per_episode"] == 3.5 and logs["random"]["declines"] == 0

    out = write_report(report, store, tmp_path / "report")
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    rows = list(csv.DictReader((out / "answers.csv").open()))
    assert len(rows) == 12 * 12  # sheets × items (11 scale items and the comment)
    assert {r["condition"] for r in rows} == {"hredm", "random"}
    assert {(r["participant"], r["label"]) for r in rows if r["item"] == "satisfaction"} == {
        (f"P{k:02d}", study.labels[c]) for k in range(1, 7) for c in ("hredm", "random")
    }
    episodes = list(csv.DictReader((out / "sessions.csv").open()))
    assert len(episodes) == 24 and {e["proposals"] for e in episodes if e["condition"] == "random"} == {"3", "4"}
    assert json.loads((out / "summary.json").read_text())["summary"]["hredm"]["n"] == 6
    text = (out / "report.md").read_text()
    assert f"{study.labels['hredm']} = hredm" in text and "| hredm |" in text and "Wilcoxon" in text
    assert (out / "scores.png").stat().st_size > 5000


def test_episodes_are_cut_as_the_session_counts_them():
    log = [{"emotion_after": a} for a in ("sadness", "happiness", "anger", "anger", "anger", "sadness")]
    assert episodes_of(log, max_proposals=3) == [(2, True), (3, False)]  # the last, unfinished one left out


def test_a_between_subject_report_and_a_study_without_answers(memory):
    store = StudyStore(memory)
    study = store.create("groups", ["hredm", "random"], design="between", seed=1)
    report = build_report(store, study.id)
    assert report["sheets"] == 0 and report["summary"] == {"hredm": None, "random": None}
    assert "note" in report["tests"][0]  # too few answers: said, not a crash


def test_the_report_command(cli, tmp_path, memory):
    _, study = make_study(memory)
    result = cli("study", "report", "--db", tmp_path / "m.db", "--study", study.id, "--out", tmp_path / "r")
    assert result.exit_code == 0, result.output
    assert "Wilcoxon signed-rank" in result.stdout and (tmp_path / "r" / "answers.csv").is_file()
    before = snapshot(tmp_path / "r")
    again = cli("study", "report", "--db", tmp_path / "m.db", "--study", study.id, "--out", tmp_path / "r")
    assert again.exit_code == 1 and "pass --force" in again.stderr and snapshot(tmp_path / "r") == before
    unknown = cli("study", "report", "--db", tmp_path / "m.db", "--study", "s-nothing", "--out", tmp_path / "x")
    assert unknown.exit_code == 1 and "no study 's-nothing'" in unknown.stderr and not (tmp_path / "x").exists()
    missing = cli("study", "report", "--db", tmp_path / "none.db", "--study", study.id, "--out", tmp_path / "y")
    assert missing.exit_code == 1 and "no such memory file" in missing.stderr and not (tmp_path / "none.db").exists()
    listed = cli("study", "list", "--db", tmp_path / "m.db")
    assert listed.exit_code == 0 and f"{study.id}  hand-made  within, 2 conditions, 6 participants, 12" in listed.stdout


def test_simulated_volunteers_take_part_through_the_api(cli, tmp_path):
    result = cli(
        "study", "--volunteers", "2", "--episodes", "1", "--conditions", "hredm,random", "--out", tmp_path / "s"
    )
    assert result.exit_code == 0, result.output
    out = tmp_path / "s"
    assert sorted(p.name for p in out.iterdir()) == sorted([*FILES, "study.db"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["participants"] == 2 and summary["sheets"] == 4
    assert all(summary["logs"][c]["sessions"] == 2 and summary["logs"][c]["episodes"] == 2 for c in ("hredm", "random"))
    # The memory kept in the folder holds the same study: the report command reads it back alike.
    again = cli("study", "report", "--db", out / "study.db", "--study", summary["study"]["id"], "--out", tmp_path / "r")
    assert again.exit_code == 0, again.output
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["scores"] == summary["scores"]
    before = snapshot(out)
    refused = cli("study", "--volunteers", "2", "--out", out)
    assert refused.exit_code == 1 and "pass --force" in refused.stderr and snapshot(out) == before
    missing = cli("study", "--questionnaire", tmp_path / "none.yaml", "--volunteers", "1")
    assert missing.exit_code == 1 and "questionnaire file not found" in missing.stderr
    bad = cli("study", "--volunteers", "0")
    assert bad.exit_code == 1 and "must be at least 1" in bad.stderr
    unknown = cli("study", "--conditions", "hredm,telepathy", "--volunteers", "1")
    assert unknown.exit_code == 1 and "unknown condition 'telepathy'" in unknown.stderr


def test_the_commands_never_change_a_file_that_is_not_an_up_to_date_memory(cli, tmp_path):
    import sqlite3

    from hredm.memory.backends import SQLITE_MIGRATIONS

    other = tmp_path / "invoices.db"
    raw = sqlite3.connect(other)
    raw.execute("CREATE TABLE invoices (id INTEGER)")
    raw.commit()
    raw.close()
    old = tmp_path / "v5.db"
    raw = sqlite3.connect(old)
    raw.executescript(
        "BEGIN; " + " ".join(SQLITE_MIGRATIONS[v] for v in range(1, 6)) + " PRAGMA user_version = 5; COMMIT;"
    )
    raw.close()
    for path, message in ((other, "not an hredm database"), (old, f"schema version 5, older than {SCHEMA_VERSION}")):
        before = path.read_bytes()
        for args in (["report", "--study", "s-00000000", "--out", tmp_path / "out"], ["list"]):
            result = cli("study", *args[:1], "--db", path, *args[1:])
            assert result.exit_code == 1 and message in result.stderr, result.output
        assert path.read_bytes() == before and not (tmp_path / "out").exists()
        assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(path.name)) == [path.name]


def test_a_condition_stopped_early_is_counted_apart_and_texts_stay_texts(memory, tmp_path):
    store, study = make_study(memory)
    person = store.enroll(study.id, consent=True)
    first = person.conditions[0]
    aborted = memory.start_session(person.user_id, "simulation", study_condition=first)
    memory.record(interaction(person.user_id, aborted, "sadness"))
    lapsed = interaction(person.user_id, aborted, "sadness", accepted=False)
    memory.record(Interaction(**{**lapsed.to_dict(), "consent_via": "stopped", "id": None}))
    memory.end_session(aborted)  # stopped before its episodes ran: run again, completed this time
    again = memory.start_session(person.user_id, "simulation", study_condition=first)
    for after in ("happiness", "happiness"):
        memory.record(interaction(person.user_id, again, after))
    store.complete_session(again)
    memory.end_session(again)
    formula = '=HYPERLINK("http://x.example/?"&A1,"click")'
    store.answer(person.user_id, study.labels[first], {"satisfaction": 5, **REST, "comment": formula})
    report = build_report(store, study.id)
    log = report["logs"][first]
    assert log["stopped_early"] == 1 and log["sessions"] == 7 and log["episodes"] == 14
    declines = {"hredm": 6, "random": 0}[first]  # the lapsed proposal of the stopped session is no decline
    assert log["declines"] == declines
    out = write_report(report, store, tmp_path / "r")
    comments = [r["answer"] for r in csv.DictReader((out / "answers.csv").open()) if r["item"] == "comment"]
    assert "'" + formula in comments  # a spreadsheet shows it, never runs it


def test_the_same_seed_gives_the_same_simulated_study(cli):
    args = ("study", "--volunteers", "1", "--episodes", "2", "--conditions", "hredm,random", "--seed", "3", "--json")
    first, second = cli(*args), cli(*args)
    assert first.exit_code == 0 and second.exit_code == 0, first.output
    one, two = json.loads(first.stdout), json.loads(second.stdout)
    assert one["scores"] == two["scores"] and one["logs"] == two["logs"]  # the service's choices are seeded too


def test_the_report_command_reads_a_postgresql_memory(cli, tmp_path, postgres_cluster):
    url = postgres_cluster.new_database()
    memory = Memory(url)
    try:
        _, study = make_study(memory)
    finally:
        memory.close()
    result = cli("study", "report", "--db", url, "--study", study.id, "--out", tmp_path / "r")
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["sheets"] == 12
    listed = cli("study", "list", "--db", url)
    assert listed.exit_code == 0 and study.id in listed.stdout
