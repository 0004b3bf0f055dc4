"""``hredm policy``: every command end to end in a temporary folder, and every bad input."""

import csv
import json

import pytest

from hredm.decision.qtable import QTable
from hredm.decision.runs import OUTPUT_FILES
from tests.conftest import snapshot


@pytest.fixture
def trained(cli, tmp_path):
    out = tmp_path / "sim"
    result = cli(
        "policy",
        "train",
        "--behaviors",
        "simulation",
        "--user",
        "paper-sim",
        "--episodes",
        "100",
        "--seed",
        "0",
        "--out",
        out,
    )
    assert result.exit_code == 0, result.output
    return out, result


def test_train_writes_every_output(trained):
    out, result = trained
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES)
    table = QTable.load(out / "qtable.json")
    assert table.catalog == "simulation" and table.seed == 0 and table.hyperparameters["episodes"] == 100
    assert table.user_model["name"] == "paper-sim"
    with (out / "rewards.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 100 and set(rows[0]) == {"episode", "reward", "steps", "reached_happiness"}
    assert (out / "qtable.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "rewards.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for emotion, behavior in table.best_behaviors().items():
        assert f"{emotion.label}" in result.stdout and behavior in result.stdout
    assert "paper (Fig. 9)" in result.stdout


def test_train_same_seed_same_file(cli, tmp_path, trained):
    out, _ = trained
    again = tmp_path / "again"
    assert cli("policy", "train", "--episodes", "100", "--seed", "0", "--out", again).exit_code == 0
    assert QTable.load(again / "qtable.json").values.tolist() == QTable.load(out / "qtable.json").values.tolist()
    assert (again / "qtable.csv").read_text() == (out / "qtable.csv").read_text()


def test_train_options_are_recorded(cli, tmp_path):
    out = tmp_path / "real"
    result = cli(
        "policy",
        "train",
        "--behaviors",
        "real",
        "--user",
        "paper-real",
        "--epsilon",
        "0.5",
        "--learning-rate",
        "0.1",
        "--discount",
        "0.8",
        "--episodes",
        "50",
        "--out",
        out,
    )
    assert result.exit_code == 0, result.output
    hyper = QTable.load(out / "qtable.json").hyperparameters
    assert (hyper["epsilon"], hyper["learning_rate"], hyper["discount"], hyper["episodes"]) == (0.5, 0.1, 0.8, 50)
    assert "paper (Fig. 12)" in result.stdout


def test_train_with_own_catalog_and_user(cli, tmp_path):
    catalog = tmp_path / "mine.yaml"
    catalog.write_text(
        "name: mine\nbehaviors:\n"
        "  - {id: tea, name: Tea, proposal: 'Some tea?'}\n"
        "  - {id: walk, name: Walk, proposal: 'A walk?'}\n"
    )
    user = tmp_path / "user.yaml"
    user.write_text(
        "name: me\ncatalog: mine\npreferences: {anger: walk, happiness: walk, neutral: tea, "
        "sadness: tea, surprise: walk}\n"
    )
    result = cli("policy", "train", "--catalog", catalog, "--user", user, "--preset", "long", "--out", tmp_path / "o")
    assert result.exit_code == 0, result.output
    table = QTable.load(tmp_path / "o" / "qtable.json")
    assert table.behaviors == ("tea", "walk")
    assert {e.label: b for e, b in table.best_behaviors().items()} == {
        "anger": "walk",
        "happiness": "walk",
        "neutral": "tea",
        "sadness": "tea",
        "surprise": "walk",
    }


def test_evaluate_json(cli, trained):
    out, _ = trained
    result = cli(
        "policy",
        "evaluate",
        "--qtable",
        out / "qtable.json",
        "--user",
        "paper-sim",
        "--episodes",
        "300",
        "--seed",
        "1",
        "--json",
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    for policy in ("greedy", "random"):
        assert set(report[policy]) >= {"mean_reward", "success_rate", "mean_steps_to_happiness"}
        assert report[policy]["episodes"] == 300
    assert report["greedy"]["mean_reward"] > report["random"]["mean_reward"]
    assert report["greedy"]["mean_steps_to_happiness"] < report["random"]["mean_steps_to_happiness"]


def test_evaluate_table(cli, trained):
    out, _ = trained
    result = cli("policy", "evaluate", "--qtable", out / "qtable.json", "--episodes", "50")
    assert result.exit_code == 0 and "greedy" in result.stdout and "random" in result.stdout


def test_reproduce_json(cli):
    result = cli("policy", "reproduce", "--seeds", "3", "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["seeds"] == 3 and len(report["rows"]) == 10
    assert {r["figure"] for r in report["rows"]} == {"Fig. 9", "Fig. 12"}
    for row in report["rows"]:
        assert 0.0 <= row["match_rate"] <= 1.0
        assert 0.0 < row["mean_q_preferred"] < 1.0


def test_reproduce_table(cli):
    result = cli("policy", "reproduce", "--seeds", "2")
    assert result.exit_code == 0
    assert "vs Fig. 9" in result.stdout and "vs Fig. 12" in result.stdout and "Overall" in result.stdout


@pytest.mark.parametrize("command", [["policy", "train"], ["policy", "evaluate"], ["policy", "reproduce"], ["demo"]])
def test_help_has_examples(cli, command):
    result = cli(*command, "--help")
    assert result.exit_code == 0 and "Example: hredm" in result.stdout


BAD_TRAIN = [
    (["--behaviors", "kitchen"], "unknown catalog 'kitchen'"),
    (["--user", "bob"], "unknown user 'bob'"),
    (["--preset", "fast"], "unknown preset 'fast'"),
    (["--episodes", "0"], "episodes must be at least 1, got 0"),
    (["--episodes", "-3"], "episodes must be at least 1, got -3"),
    (["--epsilon", "1.5"], "epsilon must be in [0, 1], got 1.5"),
    (["--learning-rate", "-0.1"], "learning rate must be in [0, 1], got -0.1"),
    (["--behaviors", "real"], "user 'paper-sim' is defined for catalog 'simulation', not 'real'"),
]


@pytest.mark.parametrize(("args", "message"), BAD_TRAIN)
def test_train_bad_input(cli, tmp_path, args, message):
    out = tmp_path / "out"
    result = cli("policy", "train", "--out", out, *args)
    assert result.exit_code == 1
    assert result.stderr.strip() == f"error: {message}" or result.stderr.startswith(f"error: {message}")
    assert len(result.stderr.strip().splitlines()) == 1
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []


def test_train_malformed_catalog_file(cli, tmp_path):
    catalog = tmp_path / "bad.yaml"
    catalog.write_text("name: bad\nbehaviors: [{id: a}]\n")
    result = cli("policy", "train", "--catalog", catalog, "--out", tmp_path / "out")
    assert result.exit_code == 1
    assert result.stderr.startswith(f"error: {catalog}: field 'behaviors'")
    assert not (tmp_path / "out").exists()


def test_train_refuses_non_empty_output_and_keeps_it(cli, trained):
    out, _ = trained
    before = snapshot(out)
    result = cli("policy", "train", "--episodes", "10", "--seed", "9", "--out", out)
    assert result.exit_code == 1 and "exists and is not empty; pass --force" in result.stderr
    assert snapshot(out) == before


def test_train_force_replaces_output(cli, trained):
    out, _ = trained
    (out / "stale.txt").write_text("old")
    result = cli("policy", "train", "--episodes", "10", "--seed", "9", "--out", out, "--force")
    assert result.exit_code == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES)
    assert QTable.load(out / "qtable.json").seed == 9


def test_train_into_existing_empty_folder(cli, tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    assert cli("policy", "train", "--episodes", "5", "--out", out).exit_code == 0
    assert (out / "qtable.json").is_file()


def test_evaluate_corrupt_qtable(cli, tmp_path):
    path = tmp_path / "qtable.json"
    path.write_text("{not json")
    result = cli("policy", "evaluate", "--qtable", path)
    assert result.exit_code == 1 and result.stderr.startswith(f"error: {path}: not a readable Q-table")
    assert path.read_text() == "{not json"


def test_evaluate_qtable_of_another_catalog(cli, trained):
    out, _ = trained
    result = cli("policy", "evaluate", "--qtable", out / "qtable.json", "--user", "paper-real")
    assert result.exit_code == 1
    assert "Q-table is for catalog 'simulation'" in result.stderr and "not catalog 'real'" in result.stderr


def test_evaluate_missing_qtable(cli, tmp_path):
    result = cli("policy", "evaluate", "--qtable", tmp_path / "none.json")
    assert result.exit_code == 1 and "Q-table file not found" in result.stderr


def test_evaluate_bad_episodes(cli, trained):
    out, _ = trained
    result = cli("policy", "evaluate", "--qtable", out / "qtable.json", "--episodes", "0")
    assert result.exit_code == 1 and result.stderr.strip() == "error: episodes must be at least 1, got 0"


def test_reproduce_bad_input(cli):
    assert cli("policy", "reproduce", "--seeds", "0").stderr.strip() == "error: --seeds must be at least 1, got 0"
    assert "unknown preset" in cli("policy", "reproduce", "--preset", "x").stderr
