"""Questionnaire files and the validation of answers against them."""

import pytest

from hredm.errors import ConfigError, DataFileError
from hredm.studies.questionnaire import default_questionnaire, load_questionnaire, parse_questionnaire


@pytest.fixture
def answers():
    q = default_questionnaire()
    return {i.id: 4 for i in q.items if i.scale} | {"comment": "  friendly robot  "}


def test_the_shipped_questionnaire_has_the_papers_item_and_two_godspeed_scales(answers):
    q = default_questionnaire()
    assert q.item("satisfaction").scale == (1, 5)
    groups = [i.group for i in q.items if i.group]
    assert groups.count("likeability") == 5 and groups.count("perceived_intelligence") == 5
    clean = q.validate(answers)
    assert clean["comment"] == "friendly robot" and clean["satisfaction"] == 4
    del answers["comment"]
    assert "comment" not in q.validate(answers)  # not required


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"satisfaction": None}, "item 'satisfaction' is not answered"),
        ({"satisfaction": 6}, "expected a whole number from 1 to 5, got 6"),
        ({"satisfaction": 0}, "from 1 to 5, got 0"),
        ({"satisfaction": 2.5}, "got 2.5"),
        ({"satisfaction": True}, "got True"),
        ({"satisfaction": "3"}, "got '3'"),
        ({"like_9": 3}, "unknown item 'like_9'"),
        ({"comment": "x" * 2001}, "at most 2000 characters"),
    ],
)
def test_a_wrong_answer_sheet_is_refused_naming_the_item(answers, change, message):
    answers.update(change)
    answers = {k: v for k, v in answers.items() if v is not None}
    with pytest.raises(ConfigError, match=message):
        default_questionnaire().validate(answers)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("items: []", "non-empty list 'items'"),
        ("name: q\nitems: [{id: a, text: t}]", "exactly one of 'scale' and 'free_text'"),
        ("name: q\nitems: [{id: a, text: t, scale: [5, 1]}]", "'scale' must be \\[lowest, highest\\]"),
        ("name: q\nitems: [{id: a, text: t, scale: [1, 5]}, {id: a, text: u, scale: [1, 5]}]", "used twice"),
        ("name: q\nitems: [{id: A-1, text: t, scale: [1, 5]}]", "'id' must be lower-case"),
        ("name: q\nitems: [{id: a, text: t, scale: [1, 5], colour: red}]", "unknown field"),
        ("name: q\nitems: [{id: a, text: t, free_text: 0}]", "'free_text' must be a length"),
        ("{unclosed", "not a YAML file"),
    ],
)
def test_a_malformed_questionnaire_file_is_a_clear_error(tmp_path, text, message):
    path = tmp_path / "q.yaml"
    path.write_text(text)
    with pytest.raises(DataFileError, match=message):
        load_questionnaire(path)
    with pytest.raises(DataFileError, match="not found"):
        load_questionnaire(tmp_path / "nope.yaml")


def test_hostile_questionnaires_and_answers_are_refused_clearly():
    from hredm.studies.questionnaire import MAX_ITEMS

    many = {"name": "q", "items": [{"id": f"q{k}", "text": "?", "scale": [1, 5]} for k in range(MAX_ITEMS + 1)]}
    with pytest.raises(DataFileError, match=f"at most {MAX_ITEMS} items"):
        parse_questionnaire(many)
    item = {"id": "a", "text": "A?", "scale": [1, 5]}
    for raw, message in [
        ({"name": "q", "items": [item], "colour": "red"}, "unknown field"),
        ({"name": "q\x1b[31m", "items": [item]}, "'name' must be a text"),
        ({"name": "q", "version": 2**70, "items": [item]}, "'version' must be a whole number from 1"),
        ({"name": "q", "items": [{**item, "text": "x" * 501}]}, "'text' must be a text of 1 to 500"),
        ({"name": "q", "items": [{**item, "anchors": ["a\x00", "b"]}]}, "'anchors' must be two texts"),
        ({"name": "q", "items": [{**item, "scale": [-(10**30), 10**30]}]}, "from -100 to 100"),
    ]:
        with pytest.raises(DataFileError, match=message):
            parse_questionnaire(raw)
    sheet = parse_questionnaire(
        {"name": "q", "items": [item, {"id": "why", "text": "Why?", "free_text": 20, "required": False}]}
    )
    assert sheet.validate({"a": 3.0}) == {"a": 3}  # JSON's 3.0 is the whole number 3
    with pytest.raises(ConfigError, match="got 10000000000000000000000000000000000000"):
        sheet.validate({"a": 10**60})  # echoed cut short
    with pytest.raises(ConfigError, match="'why': expected a text, got int"):
        sheet.validate({"a": 3, "why": 5})
    with pytest.raises(ConfigError, match="must not contain control characters"):
        sheet.validate({"a": 3, "why": "a\x00b"})
    assert sheet.validate({"a": 3, "why": "two\nlines"}) == {"a": 3, "why": "two\nlines"}
