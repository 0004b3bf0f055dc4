"""Studies in the memory, on both backends: enrolment, orders, answers once each, deletion."""

import threading

import pytest

from hredm.errors import ConfigError, ConflictError, NotFoundError
from hredm.memory.store import Memory
from hredm.studies.design import between_group, within_order
from hredm.studies.store import StudyStore

ANSWERS = {"satisfaction": 3, **{f"like_{i}": 3 for i in range(1, 6)}, **{f"intel_{i}": 3 for i in range(1, 6)}}


@pytest.fixture
def store(memory_target):
    memory = Memory(memory_target)
    yield StudyStore(memory)
    memory.close()


def test_a_study_round_trips_and_participants_follow_the_design(store):
    study = store.create("Pilot", ["hredm", "random", "bayes"], episodes=2, max_proposals=5, seed=4)
    assert store.study(study.id) == study and store.studies() == [study]
    assert sorted(study.labels.values()) == ["A", "B", "C"]
    people = [store.enroll(study.id, consent=True) for _ in range(6)]
    assert [p.number for p in people] == [1, 2, 3, 4, 5, 6] and people[2].pseudonym == "P03"
    assert [list(p.conditions) for p in people] == [within_order(k, list(study.conditions), 4) for k in range(6)]
    for position in range(3):  # a balanced Latin square of 3 (6 rows): each condition twice in each position
        assert sorted(p.conditions[position] for p in people) == sorted(list(study.conditions) * 2)
    assert store.participants(study.id) == people
    assert store.memory.user(people[0].user_id).display_name == f"{study.id} P01"
    with pytest.raises(ConfigError, match="only after consenting"):
        store.enroll(study.id, consent=False)
    assert len(store.participants(study.id)) == 6


def test_between_subject_groups_stay_balanced_at_every_size():
    for size in range(1, 13):
        groups = [between_group(k, ["a", "b", "c"], seed=9) for k in range(size)]
        counts = [groups.count(c) for c in "abc"]
        assert max(counts) - min(counts) <= 1, (size, groups)
    assert [between_group(k, ["a", "b"], 1) for k in range(8)] == [between_group(k, ["a", "b"], 1) for k in range(8)]


def test_answers_once_per_condition_in_order(store):
    study = store.create("Pilot", ["hredm", "random"], episodes=1, seed=2)
    person = store.enroll(study.id, consent=True)
    first, second = person.conditions
    with pytest.raises(ConflictError, match="has not run all its 1 episodes"):
        store.answer(person.user_id, study.labels[first], ANSWERS)
    session = store.memory.start_session(person.user_id, "simulation", study_condition=first)
    store.complete_session(session)
    store.memory.end_session(session)
    with pytest.raises(ConflictError, match=f"to answer now is {study.labels[first]}"):
        store.answer(person.user_id, study.labels[second], ANSWERS)
    with pytest.raises(ConfigError, match="'satisfaction': expected a whole number from 1 to 5"):
        store.answer(person.user_id, study.labels[first], {**ANSWERS, "satisfaction": 2.5})
    assert store.answers(study.id) == []  # nothing kept of a wrong sheet
    assert store.answer(person.user_id, study.labels[first], ANSWERS)["satisfaction"] == 3
    with pytest.raises(ConflictError):
        store.answer(person.user_id, study.labels[first], ANSWERS)
    step = store.current(person.user_id)
    assert step is not None and step.condition == second and not step.completed
    [sheet] = store.answers(study.id)
    assert sheet["participant"] == "P01" and sheet["condition"] == first and sheet["position"] == 1


def test_enrolment_at_once_numbers_everyone_once(store):
    study = store.create("Busy", ["hredm", "random"], seed=1)
    errors = []

    def enroll():
        try:
            for _ in range(5):
                store.enroll(study.id, consent=True)
        except Exception as exc:
            errors.append(exc)

    threads = [threading.Thread(target=enroll) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert [p.number for p in store.participants(study.id)] == list(range(1, 21))


def test_deleting_a_participant_or_a_study_deletes_their_data(store):
    study = store.create("Pilot", ["hredm", "random"], episodes=1, seed=2)
    kept, gone = store.enroll(study.id, consent=True), store.enroll(study.id, consent=True)
    for person in (kept, gone):
        session = store.memory.start_session(person.user_id, "simulation", study_condition=person.conditions[0])
        store.complete_session(session)
        store.memory.end_session(session)
        store.answer(person.user_id, study.labels[person.conditions[0]], ANSWERS)
    store.delete_participant(gone.user_id)
    with pytest.raises(NotFoundError):
        store.participant(gone.user_id)
    with pytest.raises(NotFoundError):
        store.memory.user(gone.user_id)
    assert [a["participant"] for a in store.answers(study.id)] == ["P01"]
    assert store.memory.count("sessions", gone.user_id) == 0 and store.memory.count("sessions", kept.user_id) == 1
    other = store.create("Other", ["random"], seed=3)
    bystander = store.enroll(other.id, consent=True)
    store.delete(study.id)
    with pytest.raises(NotFoundError, match="no study"):
        store.study(study.id)
    assert [u.id for u in store.memory.users()] == [bystander.user_id]


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"conditions": ["hredm", "telepathy"]}, "unknown condition 'telepathy'"),
        ({"conditions": ["random"] * 2}, "distinct"),
        ({"conditions": ["hredm"] * 7}, "1 to 6 conditions"),
        ({"design": "crossover"}, "unknown design 'crossover'"),
        ({"episodes": 0}, "episodes must be 1 to 50"),
        ({"max_proposals": 101}, "proposals 1 to 100"),
        ({"name": " \t"}, "1 to 80 characters"),
        ({"name": "a\x00b"}, "no control or format characters"),
        ({"seed": -1}, "seed must be"),
    ],
)
def test_a_wrong_study_is_refused_and_nothing_is_stored(store, fields, message):
    args = {"name": "Pilot", "conditions": ["hredm", "random"], **fields}
    with pytest.raises(ConfigError, match=message):
        store.create(args.pop("name"), args.pop("conditions"), **args)
    assert store.studies() == []


def test_no_condition_proposes_again_what_was_just_declined():
    import numpy as np

    from hredm.catalogs import load_catalog
    from hredm.decision.qlearning import get_preset
    from hredm.emotions import Emotion
    from hredm.studies.conditions import condition_model, condition_names

    catalog, rng = load_catalog("simulation"), np.random.default_rng(0)
    for name in condition_names():  # a random model that broke the rule would give itself away in a blinded study
        model = condition_model(name, catalog, get_preset("online"), rng)
        assert all(model.choose(Emotion(1), rng, excluded=3) != 3 for _ in range(500)), name


def test_a_questionnaire_that_cannot_be_compared_or_answered_is_refused(store):
    from hredm.studies.questionnaire import parse_questionnaire

    texts_only = parse_questionnaire({"name": "q", "items": [{"id": "why", "text": "Why?", "free_text": 10}]})
    with pytest.raises(ConfigError, match="needs a required scale item"):
        store.create("Pilot", ["hredm", "random"], questionnaire=texts_only)
    optional = parse_questionnaire(
        {"name": "q", "items": [{"id": "satisfaction", "text": "How?", "scale": [1, 5], "required": False}]}
    )
    with pytest.raises(ConfigError, match="needs a required scale item"):
        store.create("Pilot", ["hredm", "random"], questionnaire=optional)
    with pytest.raises(ConfigError, match="no control or format characters"):
        store.create("S\u202egnp.exe", ["hredm", "random"])
    assert store.studies() == []


def test_enrolment_keeps_the_services_user_limit(store):
    from hredm.errors import CapacityError

    study = store.create("Pilot", ["hredm", "random"], seed=1)
    store.enroll(study.id, consent=True, max_users=2)
    store.enroll(study.id, consent=True, max_users=2)
    with pytest.raises(CapacityError, match="2 users are stored"):
        store.enroll(study.id, consent=True, max_users=2)
    assert len(store.participants(study.id)) == 2
