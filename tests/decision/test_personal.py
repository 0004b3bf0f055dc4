"""The personalised learner, its population prior, and the benchmark's protocol."""

import json

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.benchmark import (
    ACCEPT_OTHER,
    ACCEPT_PREFERRED,
    FOLDS,
    HAPPY_PREFERRED,
    P_MODE,
    RandomLearner,
    fold_priors,
    population_preferences,
    report,
    run_benchmark,
    simulate_user,
)
from hredm.decision.models import BayesModel, load_model, new_model
from hredm.decision.paper import paper_best
from hredm.decision.personal import (
    ACCEPTED,
    DECLINED,
    HAPPY,
    NOT_HAPPY,
    BayesianLearner,
    Likelihoods,
    PopulationPrior,
    counts_from_log,
    fit_prior,
)
from hredm.decision.qlearning import get_preset
from hredm.emotions import EMOTIONS, Emotion
from hredm.errors import ConfigError, DataFileError

CATALOG = load_catalog("simulation")


class Fixed:
    """Always proposes the same behavior, to measure the protocol's frequencies."""

    def __init__(self, action):
        self.action = action

    def choose(self, emotion, rng, excluded=None):
        return self.action

    def learn(self, *args):
        pass


def test_the_population_follows_the_protocol():
    modes = {e: CATALOG.index(b) for e, (b, _) in paper_best("simulation").items()}
    users = np.stack([population_preferences(CATALOG, seed) for seed in range(3000)])
    for e in EMOTIONS:
        assert np.mean(users[:, e] == modes[e]) == pytest.approx(P_MODE, abs=0.03)
        others = np.bincount(users[users[:, e] != modes[e], e], minlength=7)
        assert np.delete(others, modes[e]).min() > 0.7 * np.delete(others, modes[e]).max()  # uniform over six


def test_users_answer_and_react_as_the_protocol_says():
    preferred = np.zeros(5, dtype=int)  # behavior 0 is preferred in every emotion
    runs = [simulate_user(Fixed(0), preferred, 200, np.random.default_rng(s)) for s in range(10)]
    counts = sum(r.counts for r in runs)
    accepted = counts[..., 0, ACCEPTED].sum() / counts[..., 0, [ACCEPTED, DECLINED]].sum()
    assert accepted == pytest.approx(ACCEPT_PREFERRED, abs=0.02)
    happy = counts[..., 0, HAPPY].sum() / counts[..., 0, [HAPPY, NOT_HAPPY]].sum()
    assert happy == pytest.approx(HAPPY_PREFERRED, abs=0.03)
    others = [simulate_user(Fixed(3), preferred, 200, np.random.default_rng(s)) for s in range(10)]
    counts = sum(r.counts for r in others)
    accepted = counts[..., 3, ACCEPTED].sum() / counts[..., 3, [ACCEPTED, DECLINED]].sum()
    assert accepted == pytest.approx(ACCEPT_OTHER, abs=0.02)
    assert counts[..., 3, HAPPY].sum() == 0  # another behavior never makes a non-happy user happy
    assert all(r.nonpreferred.all() for r in others) and not any(r.nonpreferred.any() for r in runs)


def test_a_decline_and_a_success_move_the_belief_as_the_model_says():
    learner = BayesianLearner(CATALOG)
    t = learner.likelihoods
    before = learner.beliefs(Emotion.ANGER)
    assert np.allclose(before, 1 / 7)
    learner.learn(Emotion.ANGER, 2, accepted=False, after=None)
    after = learner.beliefs(Emotion.ANGER)
    ratio = (after[2] / after[0]) / (before[2] / before[0])
    assert ratio == pytest.approx((1 - t.accept_preferred) / (1 - t.accept_other), rel=0.3)  # EM refits a little
    assert learner.counts[Emotion.ANGER, 2, DECLINED] == 1
    learner.learn(Emotion.ANGER, 5, accepted=True, after=Emotion.HAPPINESS)
    assert int(np.argmax(learner.beliefs(Emotion.ANGER))) == 5
    assert int(np.argmax(learner.values()[Emotion.ANGER])) == 5  # the heatmap's view agrees
    assert np.allclose(learner.beliefs(Emotion.SADNESS), 1 / 7)  # other emotions untouched
    rng = np.random.default_rng(0)
    assert learner.choose(Emotion.ANGER, rng) == 5
    assert learner.choose(Emotion.ANGER, rng, excluded={5}) != 5


def test_forgetting_follows_a_changed_preference():
    sticky, forgetful = BayesianLearner(CATALOG), BayesianLearner(CATALOG, forgetting=0.7)
    for learner in (sticky, forgetful):
        for _ in range(6):
            learner.learn(Emotion.NEUTRAL, 1, True, Emotion.HAPPINESS)
        for _ in range(4):  # the user changed their mind: 1 is now declined, 4 works
            learner.learn(Emotion.NEUTRAL, 1, False, None)
            learner.learn(Emotion.NEUTRAL, 4, True, Emotion.HAPPINESS)
    assert int(np.argmax(forgetful.beliefs(Emotion.NEUTRAL))) == 4
    assert forgetful.beliefs(Emotion.NEUTRAL)[4] > sticky.beliefs(Emotion.NEUTRAL)[4]


def test_the_prior_is_fitted_on_other_folds_only():
    rng = np.random.default_rng(0)
    population = [population_preferences(CATALOG, s) for s in range(40)]
    logs = np.stack([simulate_user(BayesianLearner(CATALOG), p, 40, rng).counts for p in population])
    priors, folds = fold_priors(CATALOG, logs)
    tampered = logs.copy()
    tampered[folds == 0] *= 0  # the held-out fold's own logs: whatever they are ...
    tampered[folds == 0, :, 6, 0] = 50  # ... (here: everyone loves career training)
    again, _ = fold_priors(CATALOG, tampered)
    assert np.allclose(priors[0].preference, again[0].preference)  # ... fold 0's prior does not change
    assert not np.allclose(priors[1].preference, again[1].preference)  # while the others' priors see them
    assert len(priors) == FOLDS


def test_em_recovers_the_population_from_logs():
    rng = np.random.default_rng(1)
    population = [population_preferences(CATALOG, s) for s in range(300)]
    logs = np.stack([simulate_user(BayesianLearner(CATALOG), p, 60, rng).counts for p in population])
    prior = fit_prior(CATALOG, logs)
    modes = {e: CATALOG.index(b) for e, (b, _) in paper_best("simulation").items()}
    for e in EMOTIONS:
        assert int(np.argmax(prior.preference[e])) == modes[e]
        assert prior.preference[e, modes[e]] == pytest.approx(P_MODE, abs=0.1)
    assert prior.likelihoods.accept_preferred == pytest.approx(ACCEPT_PREFERRED, abs=0.07)
    assert prior.likelihoods.accept_other == pytest.approx(ACCEPT_OTHER, abs=0.07)


def test_learner_and_prior_round_trip(tmp_path):
    learner = BayesianLearner(CATALOG)
    for e, b, ok, after in [(0, 1, True, Emotion.HAPPINESS), (3, 2, False, None), (1, 4, True, Emotion.NEUTRAL)]:
        learner.learn(Emotion(e), b, ok, after)
    again = BayesianLearner.from_json(learner.to_json(), CATALOG)
    assert np.allclose(again.beliefs(), learner.beliefs()) and again.proposals == 3
    model = load_model(BayesModel(learner).to_document(), CATALOG, get_preset("online"), np.random.default_rng())
    assert model.kind == "bayes" and np.allclose(model.values(), learner.values())
    prior = fit_prior(CATALOG, learner.counts[None])
    prior.save(tmp_path / "prior.json")
    loaded = PopulationPrior.load(tmp_path / "prior.json")
    assert np.allclose(loaded.preference, prior.preference, atol=1e-6) and loaded.likelihoods == prior.likelihoods


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(format="other"), "field 'format'"),
        (lambda d: d.update(version=9), "field 'version'"),
        (lambda d: d.update(preference=[[0.5] * 7] * 5), "summing to 1"),
        (lambda d: d.update(preference=[[1.0]] * 5), "expected shape 5x7"),
        (lambda d: d["likelihoods"].update(accept_other=1.5), "strictly between 0 and 1"),
        (lambda d: d.pop("likelihoods"), "likelihoods"),
    ],
)
def test_inconsistent_prior_files_are_refused(tmp_path, change, message):
    document = json.loads(fit_prior(CATALOG, np.ones((1, 5, 7, 6))).to_json())
    change(document)
    path = tmp_path / "prior.json"
    path.write_text(json.dumps(document))
    with pytest.raises(DataFileError, match=message):
        PopulationPrior.load(path)


def test_bad_learner_inputs():
    with pytest.raises(ConfigError, match="no interactions to fit"):
        fit_prior(CATALOG, np.zeros((3, 5, 7, 6)))
    with pytest.raises(ConfigError, match="unknown learner 'magic'"):
        new_model("magic", CATALOG, get_preset("online"), np.random.default_rng())
    with pytest.raises(ConfigError, match="forgetting must be in"):
        BayesianLearner(CATALOG, forgetting=0.0)
    real = load_catalog("real")
    with pytest.raises(DataFileError, match="does not fit catalog 'real'"):
        BayesianLearner(real, fit_prior(CATALOG, np.ones((1, 5, 7, 6))))
    with pytest.raises(ConfigError, match="likelihood accept_preferred"):
        Likelihoods(1.0, 0.3, 0.8, 0.1, 0.9, 0.5)


def test_counts_from_a_log():
    class Row:
        def __init__(self, user_id, emotion_before, behavior, accepted, emotion_after):
            self.user_id, self.emotion_before, self.behavior = user_id, emotion_before, behavior
            self.accepted, self.emotion_after = accepted, emotion_after

    rows = [
        Row("a", "anger", "eating", True, "happiness"),
        Row("a", "anger", "eating", False, "anger"),
        Row("b", "sadness", "rehabilitation", True, None),
        Row("b", "neutral", "flying", True, "happiness"),
    ]
    counts = counts_from_log(rows, CATALOG)
    assert counts.shape == (2, 5, 7, 6)
    assert counts[0, 0, 0].tolist() == [1, 1, 1, 0, 0, 0]
    assert counts[1, 3, 2].tolist() == [1, 0, 0, 0, 0, 0] and counts[1].sum() == 1  # unknown behavior skipped


def test_the_benchmark_is_reproducible_and_ranks_the_learners():
    first, second = report(run_benchmark(25, 40, seed=3)), report(run_benchmark(25, 40, seed=3))
    assert first == second
    assert report(run_benchmark(25, 40, seed=4)) != first
    assert set(first) == {"random", "paper_q", "bayes", "bayes_prior", "bayes_oracle"}
    assert first["bayes_prior"]["nonpreferred_at_40"] < first["random"]["nonpreferred_at_40"]
    with pytest.raises(ConfigError, match="--users must be at least 5"):
        run_benchmark(2, 10)
    with pytest.raises(ConfigError, match="--proposals must be at least 1"):
        run_benchmark(10, 0)


def test_random_learner_is_uniform():
    rng = np.random.default_rng(0)
    picks = [RandomLearner(CATALOG).choose(Emotion.ANGER, rng) for _ in range(7000)]
    assert np.bincount(picks, minlength=7).min() > 850
