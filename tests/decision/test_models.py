"""The registry of learners: each kind of decision model is made, stored and read back through it alone."""

import json

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.models import (
    KINDS,
    LEARNERS,
    LearnerKind,
    encode_model,
    learner_kind,
    load_model,
    new_model,
    register,
    stored_table,
)
from hredm.decision.qlearning import get_preset
from hredm.decision.qtable import QTable
from hredm.emotions import EMOTIONS, Emotion
from hredm.errors import ConfigError, DataFileError
from hredm.memory.store import Interaction, Memory

CATALOG = load_catalog("simulation")
ONLINE = get_preset("online")


def test_the_built_in_kinds_round_trip_through_their_documents():
    assert KINDS == ("paper_q", "bayes") and tuple(LEARNERS) == KINDS
    for name in KINDS:
        model = new_model(name, CATALOG, ONLINE, np.random.default_rng(0))
        model.learn(Emotion.ANGER, 2, True, Emotion.HAPPINESS)
        encoded = encode_model(model)
        assert (encoded.kind, encoded.catalog) == (name, CATALOG.name)
        again = load_model(encoded.document, CATALOG, ONLINE, np.random.default_rng(1))
        assert again.kind == name and np.allclose(again.values(), model.values())
        assert np.allclose(stored_table(encoded.document, CATALOG).values, model.values())


def test_a_bare_q_table_is_a_paper_q_model_and_keeps_its_hyperparameters():
    table = QTable.from_array(CATALOG, np.arange(35.0).reshape(5, 7), hyperparameters={"alpha": 0.3})
    encoded = encode_model(table)
    assert encoded.kind == "paper_q" and stored_table(encoded.document, CATALOG).hyperparameters == {"alpha": 0.3}


def test_unknown_kinds_and_documents_are_refused_with_their_names():
    with pytest.raises(ConfigError, match="unknown learner 'magic'; expected one of paper_q, bayes"):
        new_model("magic", CATALOG, ONLINE, np.random.default_rng(0))
    with pytest.raises(ConfigError, match="unknown learner 'magic'"):
        learner_kind("magic")
    with pytest.raises(DataFileError, match="not a stored decision model"):
        load_model("[1, 2", CATALOG, ONLINE, np.random.default_rng(0), "m.json")
    with pytest.raises(DataFileError, match="unknown model format 'other.thing'"):
        stored_table(json.dumps({"format": "other.thing"}), CATALOG, "m.json")
    other = encode_model(new_model("paper_q", load_catalog("real"), ONLINE, np.random.default_rng(0)))
    with pytest.raises(DataFileError, match="m.json"):
        load_model(other.document, CATALOG, ONLINE, np.random.default_rng(0), "m.json")  # another catalog's
    with pytest.raises(ConfigError, match="registered already"):
        register(LEARNERS["bayes"])
    assert tuple(LEARNERS) == KINDS  # the refused one changed nothing


class FirstModel:
    """A learner of the test's own: always the first behavior; it counts what it learned from."""

    kind = "first"

    def __init__(self, catalog, seen=0):
        self.catalog, self.seen = catalog, seen

    def choose(self, emotion, rng, excluded=None):
        return 1 if excluded == 0 else 0

    def learn(self, emotion, action, accepted, after):
        self.seen += 1
        return None

    def values(self):
        values = np.zeros((len(EMOTIONS), len(self.catalog)))
        values[:, 0] = self.seen
        return values

    def to_document(self):
        return json.dumps({"format": "test.first", "seen": self.seen})


@pytest.fixture
def first_learner():
    kind = register(
        LearnerKind(
            "first",
            "test.first",
            create=lambda catalog, config, rng, prior: FirstModel(catalog),
            restore=lambda document, catalog, config, rng, source: FirstModel(catalog, json.loads(document)["seen"]),
        )
    )
    yield kind
    del LEARNERS["first"]


def test_a_learner_registered_once_is_known_to_the_memory_and_the_api(first_learner, tmp_path):
    from hredm.service.schemas import NewUser, UserChange

    memory = Memory(tmp_path / "m.db")
    try:
        user = memory.create_user("Ann", learner="first")
        model = new_model(user.learner, CATALOG, ONLINE, np.random.default_rng(0))
        model.learn(Emotion.ANGER, 0, True, Emotion.HAPPINESS)
        memory.record(
            Interaction(user.id, None, "anger", 0.9, "eating", True, "click", True, "succeeded", "happiness", None),
            model,
        )
        stored = memory.stored_model(user.id, CATALOG)
        assert stored is not None and stored.kind == "first" and stored.version == 1
        again = load_model(stored.document, CATALOG, ONLINE, np.random.default_rng(0))
        assert isinstance(again, FirstModel) and again.seen == 1
        table, version = memory.model(user.id, CATALOG)
        assert version == 1 and table.values[:, 0].tolist() == [1.0] * 5
        assert memory.update_user(user.id, learner="bayes").learner == "bayes"
    finally:
        memory.close()
    assert NewUser(display_name="Bob", learner="first").learner == "first"
    assert "first" in NewUser.model_json_schema()["properties"]["learner"]["enum"]
    assert UserChange(learner="first").learner == "first"


def test_the_api_refuses_a_learner_nobody_registered():
    from pydantic import ValidationError

    from hredm.service.schemas import NewUser

    with pytest.raises(ValidationError, match="unknown learner 'first'; expected one of paper_q, bayes"):
        NewUser(display_name="Bob", learner="first")
