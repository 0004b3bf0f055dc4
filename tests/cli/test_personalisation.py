"""``hredm policy benchmark`` and ``hredm policy prior``."""

import json

import numpy as np
from PIL import Image

from hredm.catalogs import load_catalog
from hredm.decision.benchmark import population_preferences, simulate_user
from hredm.decision.personal import BayesianLearner, PopulationPrior
from hredm.emotions import Emotion
from hredm.memory.store import Interaction, Memory
from tests.conftest import snapshot


def test_benchmark_table_json_and_plot(cli, tmp_path):
    result = cli("policy", "benchmark", "--users", "20", "--proposals", "30", "--json", "--plot", tmp_path / "p.png")
    assert result.exit_code == 0, result.output
    figures = json.loads(result.stdout)
    assert {"random", "paper_q", "bayes", "bayes_prior"} <= set(figures)
    for values in figures.values():
        assert set(values) == {
            "nonpreferred_at_20",
            "nonpreferred_at_40",
            "nonpreferred_at_60",
            "late_rate",
            "declines",
            "mean_reward",
        }
    assert Image.open(tmp_path / "p.png").size[0] > 300
    table = cli("policy", "benchmark", "--users", "10", "--proposals", "20")
    assert table.exit_code == 0 and "bayes_prior" in table.stdout and "late rate" in table.stdout


def test_benchmark_bad_options(cli, tmp_path):
    assert "--users must be at least 5" in cli("policy", "benchmark", "--users", "1").stderr
    result = cli("policy", "benchmark", "--users", "10", "--plot", tmp_path / "p.jpg")
    assert result.exit_code == 1 and "expected a .png file" in result.stderr


def fill(db, users=30):
    """A service database with the logs of simulated users (as the service records them)."""
    catalog, memory = load_catalog("simulation"), Memory(db)
    rng = np.random.default_rng(0)
    for seed in range(users):
        user = memory.create_user(f"user {seed}")
        run = simulate_user(BayesianLearner(catalog), population_preferences(catalog, seed), 40, rng)
        for e, b, o in zip(*np.nonzero(run.counts), strict=True):
            for _ in range(int(run.counts[e, b, o])):
                if o in (0, 1):  # one row per answer; outcomes ride on the accepted ones below
                    after = Emotion(e).label
                    memory.record(
                        Interaction(
                            user.id,
                            None,
                            Emotion(e).label,
                            1.0,
                            catalog.ids[b],
                            o == 0,
                            "click",
                            o == 0,
                            "succeeded" if o == 0 else "declined",
                            after,
                            None,
                        )
                    )
    memory.close()


def test_prior_from_a_service_database(cli, tmp_path):
    db = tmp_path / "service.db"
    fill(db)
    result = cli("policy", "prior", "--db", db, "--out", tmp_path / "prior.json")
    assert result.exit_code == 0, result.output
    assert "of 30 users" in result.stdout
    prior = PopulationPrior.load(tmp_path / "prior.json")
    assert prior.catalog == "simulation" and prior.users == 30
    again = cli("policy", "prior", "--db", db, "--out", tmp_path / "prior.json")
    assert again.exit_code == 1 and "pass --force" in again.stderr


def test_prior_bad_inputs_leave_everything_as_it_was(cli, tmp_path):
    result = cli("policy", "prior", "--db", tmp_path / "none.db", "--out", tmp_path / "p.json")
    assert result.exit_code == 1 and "database not found" in result.stderr
    assert not (tmp_path / "none.db").exists()  # not created by asking
    Memory(tmp_path / "empty.db").close()
    before = snapshot(tmp_path)
    result = cli("policy", "prior", "--db", tmp_path / "empty.db", "--out", tmp_path / "p.json")
    assert result.exit_code == 1 and "no interactions with behaviors of catalog 'simulation'" in result.stderr
    (tmp_path / "notes.db").write_text("not a database")
    result = cli("policy", "prior", "--db", tmp_path / "notes.db", "--out", tmp_path / "p.json")
    assert result.exit_code == 1 and "not a usable hredm database" in result.stderr
    assert not (tmp_path / "p.json").exists()
    assert {k: v for k, v in snapshot(tmp_path).items() if k != "notes.db"}.keys() >= before.keys()
