import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.paper import paper_best
from hredm.decision.users import USER_PRESETS, UserModel, get_user, load_user, user_from_dict
from hredm.emotions import EMOTIONS, GOAL, Emotion
from hredm.errors import ConfigError, DataFileError


@pytest.mark.parametrize("name", ["paper-sim", "paper-real"])
def test_presets_have_the_papers_preferences(name):
    user = get_user(name)
    best = paper_best(user.catalog)
    assert {e: user.preferred(e) for e in EMOTIONS} == {e: b for e, (b, _) in best.items()}


@pytest.mark.parametrize("name", list(USER_PRESETS))
def test_transition_matrix_is_a_distribution(name):
    user = get_user(name)
    matrix = user.transition_matrix(load_catalog(user.catalog))
    assert matrix.shape == (5, len(load_catalog(user.catalog)), 5)
    assert np.all(matrix >= 0)
    np.testing.assert_allclose(matrix.sum(axis=2), 1.0)


def test_transition_probabilities_follow_the_documented_model():
    user = get_user("paper-sim")
    catalog = load_catalog("simulation")
    matrix = user.transition_matrix(catalog)
    hygiene, eating = catalog.index("cleaning_personal_hygiene"), catalog.index("eating")
    social = catalog.index("active_social_interaction")
    # Preferred: happy with p_happy_by_rank[0], else the emotion stays.
    assert matrix[Emotion.ANGER, hygiene, GOAL] == pytest.approx(0.8)
    assert matrix[Emotion.ANGER, hygiene, Emotion.ANGER] == pytest.approx(0.2)
    # Other behavior: stays with p_stay_other, else one of the three other non-happy emotions; never happy.
    assert matrix[Emotion.ANGER, eating, Emotion.ANGER] == pytest.approx(0.7)
    assert matrix[Emotion.ANGER, eating, GOAL] == 0.0
    assert matrix[Emotion.ANGER, eating, Emotion.SADNESS] == pytest.approx(0.1)
    # Happy: the preferred behavior keeps them happy, another one turns them neutral.
    assert matrix[GOAL, social, GOAL] == pytest.approx(0.8)
    assert matrix[GOAL, eating, Emotion.NEUTRAL] == pytest.approx(1.0)


def test_ranking_gives_second_choices_a_chance():
    base = get_user("paper-sim")
    user = UserModel(
        name="ranked",
        catalog="simulation",
        p_happy_by_rank=(0.9, 0.4),
        preferences={**base.preferences, Emotion.SADNESS: ("psychological_counseling", "eating")},
    )
    catalog = load_catalog("simulation")
    matrix = user.transition_matrix(catalog)
    assert matrix[Emotion.SADNESS, catalog.index("eating"), GOAL] == pytest.approx(0.4)
    assert user.acceptance(catalog)[Emotion.SADNESS, catalog.index("eating")] == pytest.approx(0.9)


def test_acceptance():
    user = get_user("paper-real")
    catalog = load_catalog("real")
    accept = user.acceptance(catalog)
    assert accept[Emotion.SURPRISE, catalog.index("drinking_water")] == 0.9
    assert accept[Emotion.SURPRISE, catalog.index("comforting")] == 0.3


def test_user_for_another_catalog():
    with pytest.raises(ConfigError, match="defined for catalog 'simulation', not 'real'"):
        get_user("paper-sim").transition_matrix(load_catalog("real"))


def test_unknown_user():
    with pytest.raises(ConfigError, match="unknown user 'bob'.*paper-sim, paper-real"):
        load_user("bob")


@pytest.mark.parametrize("field", ["p_stay_other", "accept_preferred", "accept_other", "p_keep_happy_other"])
def test_probabilities_checked(field):
    base = get_user("paper-sim")
    with pytest.raises(ConfigError, match=f"{field} must be a probability"):
        UserModel(name="x", catalog="simulation", preferences=base.preferences, **{field: 1.5})


def test_missing_preference():
    with pytest.raises(ConfigError, match="no preferred behavior for surprise"):
        UserModel(name="x", catalog="simulation", preferences={e: ("eating",) for e in EMOTIONS[:4]})


def test_user_model_file_round_trip(tmp_path):
    import yaml

    path = tmp_path / "user.yaml"
    path.write_text(yaml.safe_dump(get_user("paper-real").to_dict()))
    loaded = load_user(str(path))
    assert loaded == get_user("paper-real")


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        ([1, 2], "expected a mapping"),
        ({"name": "x", "catalog": "real"}, "field 'preferences'"),
        ({"name": "x", "catalog": "real", "preferences": {"fear": "comforting"}}, "unknown emotion 'fear'"),
        ({"name": "x", "catalog": "real", "preferences": {"anger": 3}}, "preferences.anger"),
        ({"name": "x", "catalog": "real", "preferences": {"anger": "comforting"}}, "no preferred behavior"),
        (
            {
                "name": "x",
                "catalog": "real",
                "accept_other": "high",
                "preferences": {e.label: "comforting" for e in EMOTIONS},
            },
            "field 'accept_other'",
        ),
    ],
)
def test_malformed_user_model(data, problem):
    with pytest.raises(DataFileError, match=problem):
        user_from_dict(data, "user.yaml")


def test_explicit_transitions_replace_the_rules(tmp_path):
    import yaml

    document = get_user("paper-sim").to_dict()
    document["transitions"] = {"sadness": {"eating": {"neutral": 0.5, "happiness": 0.25, "sadness": 0.25}}}
    path = tmp_path / "user.yaml"
    path.write_text(yaml.safe_dump(document))
    user = load_user(str(path))
    catalog = load_catalog("simulation")
    matrix = user.transition_matrix(catalog)
    np.testing.assert_allclose(matrix[Emotion.SADNESS, catalog.index("eating")], [0, 0.25, 0.5, 0.25, 0])
    np.testing.assert_allclose(matrix.sum(axis=2), 1.0)
    assert user_from_dict(user.to_dict()) == user


@pytest.mark.parametrize(
    ("transitions", "problem"),
    [
        ({"sadness": {"eating": {"neutral": 0.5}}}, "transitions.sadness.eating must sum to 1, got 0.5"),
        ({"sadness": {"eating": {"neutral": 1.5, "anger": -0.5}}}, "must be a probability"),
        ({"fear": {"eating": {"neutral": 1.0}}}, "unknown emotion 'fear'"),
        ({"sadness": {"eating": "often"}}, "transitions.sadness.eating"),
    ],
)
def test_bad_explicit_transitions(transitions, problem):
    document = {**get_user("paper-sim").to_dict(), "transitions": transitions}
    with pytest.raises(DataFileError, match=problem):
        user_from_dict(document, "user.yaml")


def test_explicit_transitions_must_name_catalog_behaviors():
    base = get_user("paper-sim")
    user = UserModel(
        name="x",
        catalog="simulation",
        preferences=base.preferences,
        transitions={Emotion.ANGER: {"dancing": {Emotion.ANGER: 1.0}}},
    )
    with pytest.raises(ConfigError, match="behavior 'dancing' named for anger is not in catalog"):
        user.transition_matrix(load_catalog("simulation"))
