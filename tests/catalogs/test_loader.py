import pytest

from hredm.catalogs import available_catalogs, load_catalog
from hredm.errors import ConfigError, DataFileError


def test_shipped_catalogs_follow_table_5():
    assert available_catalogs() == ["real", "simulation"]
    simulation = load_catalog("simulation")
    assert simulation.ids == (
        "eating",
        "cleaning_personal_hygiene",
        "rehabilitation",
        "psychological_counseling",
        "active_social_interaction",
        "physical_condition_assessment",
        "career_training",
    )
    real = load_catalog("real")
    assert real.ids == (
        "staying_away_temporarily",
        "eating_snacks",
        "drinking_water",
        "going_out_for_a_walk",
        "comforting",
        "playing_music",
    )
    for behavior in (*simulation.behaviors, *real.behaviors):
        assert behavior.proposal.endswith("?") and behavior.name
    assert real.behavior("drinking_water").proposal == "Would you like some water?"


def test_user_catalog_file(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text(
        "name: mine\nbehaviors:\n"
        "  - {id: tea, name: Tea, proposal: 'Tea?'}\n"
        "  - {id: walk, name: Walk, proposal: 'A walk?'}\n"
    )
    catalog = load_catalog(path)
    assert catalog.name == "mine" and catalog.ids == ("tea", "walk") and catalog.index("walk") == 1


def test_unknown_catalog():
    with pytest.raises(ConfigError, match="unknown catalog 'kitchen'.*real, simulation"):
        load_catalog("kitchen")


def test_missing_catalog_file(tmp_path):
    with pytest.raises(DataFileError, match="not found"):
        load_catalog(tmp_path / "nope.yaml")


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("name: [unclosed", "not valid YAML"),
        ("- just a list", "expected a mapping"),
        ("behaviors: []", "field 'name'"),
        ("name: x\nbehaviors: [{id: a, name: A, proposal: 'A?'}]", "at least 2 behaviors"),
        (
            "name: x\nbehaviors: [{id: a, name: A, proposal: 'A?'}, {id: a, name: B, proposal: 'B?'}]",
            "duplicate id 'a'",
        ),
        ("name: x\nbehaviors: [{id: a, name: A, proposal: 'A?'}, {id: b, name: B}]", "behaviors\\[1\\].proposal"),
        (
            "name: x\nbehaviors: [{id: Bad Id, name: A, proposal: 'A?'}, {id: b, name: B, proposal: 'B?'}]",
            "behaviors\\[0\\].id': expected lower_snake_case",
        ),
        ("name: x\nbehaviors: [3, {id: b, name: B, proposal: 'B?'}]", "behaviors\\[0\\]': expected a mapping"),
    ],
)
def test_malformed_catalog_names_file_and_field(tmp_path, text, problem):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(DataFileError, match=problem) as info:
        load_catalog(path)
    assert str(path) in str(info.value)


def test_unknown_behavior_id():
    with pytest.raises(ConfigError, match="no behavior 'dancing'"):
        load_catalog("real").index("dancing")
