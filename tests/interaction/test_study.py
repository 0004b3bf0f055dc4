import numpy as np

from hredm.interaction.study import CONDITIONS, rate, run_study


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
