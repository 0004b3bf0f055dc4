import csv
import itertools

import numpy as np
import pytest
import torch

from hredm.errors import ConfigError, DataFileError, OutputExistsError
from hredm.recognition.augment import AugmentConfig, augment
from hredm.recognition.train import TrainConfig, learning_rate_at, load_checkpoint, train
from tests.helpers import tiny_config


def test_tiny_training_lowers_the_loss(tiny_run):
    with (tiny_run / "metrics.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2
    assert float(rows[-1]["train_loss"]) < float(rows[0]["train_loss"])
    assert (tiny_run / "curve.png").read_bytes()[:4] == b"\x89PNG"
    state = load_checkpoint(tiny_run / "best.pt")
    assert state["data"] == "generated bands" and state["config"]["model"] == "se_resnet_small"


def test_resume_continues_and_interruption_keeps_a_valid_checkpoint(tmp_path, pattern_dataset):
    config = tiny_config(epochs=3, batch_size=32)
    calls = {"n": 0}

    def interrupt_in_second_epoch(done, total):
        calls["n"] += 1
        if calls["n"] == total + 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(config, pattern_dataset, pattern_dataset, tmp_path, progress=interrupt_in_second_epoch)
    state = load_checkpoint(tmp_path / "last.pt")
    assert len(state["history"]) == 1
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    history = train(config, pattern_dataset, pattern_dataset, tmp_path, resume=True)
    assert [h.epoch for h in history] == [1, 2, 3]
    with pytest.raises(OutputExistsError, match="--resume"):
        train(config, pattern_dataset, pattern_dataset, tmp_path)


def test_augmentation_keeps_shape_and_range():
    images = torch.rand(8, 1, 64, 64)
    out = augment(images, AugmentConfig(), torch.Generator().manual_seed(0))
    assert out.shape == images.shape and out.min() >= 0 and out.max() <= 1
    assert not torch.allclose(out, images)
    same = augment(images, AugmentConfig(), torch.Generator().manual_seed(0))
    assert torch.equal(out, same)
    flip_only = AugmentConfig(flip=1.0, min_scale=1.0, max_shift=0, max_rotation=0, brightness=0, contrast=0)
    flipped = augment(images, flip_only, torch.Generator().manual_seed(0))
    torch.testing.assert_close(flipped, images.flip(-1), atol=1e-5, rtol=0)


def test_learning_rate_schedule():
    rates = [learning_rate_at(s, 100, 10, 1e-3) for s in range(100)]
    assert rates[9] == pytest.approx(1e-3) and rates[0] == pytest.approx(1e-4)
    assert rates[-1] < 1e-5 and all(a >= b for a, b in itertools.pairwise(rates[9:]))


@pytest.mark.parametrize(
    ("overrides", "problem"),
    [
        ({"epochs": 0}, "epochs must be at least 1"),
        ({"batch_size": 1}, "batch size"),
        ({"model": "vgg"}, "unknown model"),
        ({"learning_rate": 3.0}, "learning rate"),
    ],
)
def test_config_validation(overrides, problem):
    with pytest.raises(ConfigError, match=problem):
        TrainConfig(**overrides)


def test_corrupt_and_foreign_checkpoints(tmp_path, tiny_run):
    broken = tmp_path / "broken.pt"
    broken.write_bytes((tiny_run / "best.pt").read_bytes()[:1000])
    with pytest.raises(DataFileError, match="not a readable checkpoint"):
        load_checkpoint(broken)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": np.zeros(3).tolist()}, foreign)
    with pytest.raises(DataFileError, match="not an hredm emotion checkpoint"):
        load_checkpoint(foreign)
    other_classes = tmp_path / "seven.pt"
    state = load_checkpoint(tiny_run / "best.pt")
    torch.save(
        {**state, "class_names": ["angry", "disgust", "fear", "happy", "sad", "surprise", "neutral"]}, other_classes
    )
    with pytest.raises(DataFileError, match="differ from"):
        load_checkpoint(other_classes)
    with pytest.raises(DataFileError, match="checkpoint not found"):
        load_checkpoint(tmp_path / "none.pt")
