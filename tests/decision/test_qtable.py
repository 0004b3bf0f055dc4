import json

import numpy as np
import pytest

from hredm.catalogs import load_catalog
from hredm.decision.qtable import QTable
from hredm.emotions import Emotion
from hredm.errors import DataFileError


@pytest.fixture
def table():
    catalog = load_catalog("simulation")
    values = np.arange(35, dtype=float).reshape(5, 7) / 100
    return QTable.from_array(catalog, values, hyperparameters={"episodes": 100}, seed=3, user_model={"name": "u"})


def test_json_round_trip(tmp_path, table):
    path = table.save(tmp_path / "q.json")
    loaded = QTable.load(path, load_catalog("simulation"))
    np.testing.assert_array_equal(loaded.values, table.values)
    assert (loaded.catalog, loaded.behaviors, loaded.seed) == (table.catalog, table.behaviors, 3)
    assert loaded.hyperparameters == {"episodes": 100} and loaded.user_model == {"name": "u"}
    document = json.loads(path.read_text())
    assert document["format"] == "hredm.qtable" and document["version"] == 1
    assert document["emotions"] == ["anger", "happiness", "neutral", "sadness", "surprise"]


def test_csv_is_laid_out_as_fig_9(table):
    lines = table.to_csv().splitlines()
    assert lines[0] == "behavior,anger,happiness,neutral,sadness,surprise"
    assert len(lines) == 8
    assert lines[1].startswith("eating,0.000000,0.070000,")


def test_best_behaviors(table):
    assert table.best_behavior(Emotion.ANGER) == "career_training"
    assert table.value(Emotion.HAPPINESS, "eating") == pytest.approx(0.07)


def test_missing_file(tmp_path):
    with pytest.raises(DataFileError, match="not found"):
        QTable.load(tmp_path / "none.json")


def test_corrupt_file(tmp_path):
    path = tmp_path / "q.json"
    path.write_text('{"format": "hredm.qtable", "vers')
    with pytest.raises(DataFileError, match="not a readable Q-table"):
        QTable.load(path)


def test_binary_garbage(tmp_path):
    path = tmp_path / "q.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(DataFileError, match="not a readable Q-table"):
        QTable.load(path)


def test_another_catalog(tmp_path, table):
    path = table.save(tmp_path / "q.json")
    with pytest.raises(DataFileError, match="catalog 'simulation'.*not catalog 'real'"):
        QTable.load(path, load_catalog("real"))


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"format": "other"}, "field 'format'"),
        ({"version": 7}, "field 'version': expected 1, got 7"),
        ({"emotions": ["anger"]}, "field 'emotions'"),
        ({"behaviors": "eating"}, "field 'behaviors'"),
        ({"values": [[1, 2]]}, "expected shape 5x7"),
        ({"values": "high"}, "field 'values'"),
        ({"values": [[float("nan")] * 7] * 5}, "finite"),
        ({"catalog": ""}, "field 'catalog'"),
    ],
)
def test_inconsistent_files(tmp_path, table, change, problem):
    document = {**json.loads(table.to_json()), **change}
    path = tmp_path / "q.json"
    path.write_text(json.dumps(document))
    with pytest.raises(DataFileError, match=problem):
        QTable.load(path)
