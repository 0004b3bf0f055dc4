import json

import numpy as np

from hredm.interaction.study import CONDITIONS, rate, run_study
from tests.conftest import snapshot


def test_satisfaction_bands():
    assert [rate(p) for p in (1.0, 1.5, 2.0, 3.9, 5.0, 6.5, 30, np.nan)] == [5, 5, 4, 3, 2, 1, 1, 1]


def test_the_study_is_blinded_reproducible_and_ranks_the_conditions():
    first = run_study(volunteers=4, episodes=3, seed=1, prior_users=40)
    assert first.to_dict() == run_study(volunteers=4, episodes=3, seed=1, prior_users=40).to_dict()
    orders = {v.order for v in first.volunteers}
    assert all(sorted(o) == sorted(CONDITIONS) for o in orders) and len(orders) > 1  # each in its own order
    for volunteer in first.volunteers:
        for condition in CONDITIONS:
            assert len(volunteer.proposals[condition]) == 3
            assert 1 <= volunteer.score(condition) <= 5
    summary = first.to_dict()
    assert summary["mean_proposals"]["random"] > summary["mean_proposals"]["hredm"]


def test_study_command_writes_its_files_and_refuses_a_foreign_folder(cli, tmp_path):
    result = cli("study", "--volunteers", "2", "--episodes", "2", "--out", tmp_path / "s")
    assert result.exit_code == 0, result.output
    assert "HREDM (paper)" in result.stdout and "The paper: HREDM 3.7" in result.stdout
    summary = json.loads((tmp_path / "s" / "study.json").read_text())
    assert len(summary["volunteers"]) == 2 and set(summary["mean_score"]) == set(CONDITIONS)
    assert (tmp_path / "s" / "study.png").stat().st_size > 1000
    before = snapshot(tmp_path / "s")
    again = cli("study", "--volunteers", "2", "--episodes", "2", "--out", tmp_path / "s")
    assert again.exit_code == 1 and "pass --force" in again.stderr
    assert snapshot(tmp_path / "s") == before
    bad = cli("study", "--volunteers", "0")
    assert bad.exit_code == 1 and "must be at least 1" in bad.stderr
