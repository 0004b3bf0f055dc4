"""The tone step of the training split and the one preprocessing shared by training, evaluation and inference."""

import json

import cv2
import numpy as np
import pytest
import torch

from hredm.errors import ConfigError
from hredm.recognition.augment import AugmentConfig, augment, equalize_batch
from hredm.recognition.preprocess import Preprocessing, fer2013_equalize, normalize, prepare, to_gray_square
from hredm.recognition.train import TrainConfig, resize_batch, to_input, update_ema
from tests.helpers import tiny_config

TONED = Preprocessing(tone="fer2013-equalize")


def face(seed=0, size=48):
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:size, :size]
    base = 90 + 40 * np.sin(xx / 5) + 30 * np.cos(yy / 7)  # a low-contrast image, like a dim camera crop
    return np.clip(base + rng.normal(0, 6, (size, size)), 0, 255).astype(np.uint8)


def test_the_tone_step_is_the_training_splits_function():
    gray = face()
    expected = cv2.equalizeHist(cv2.convertScaleAbs(gray, alpha=1.2))
    assert np.array_equal(fer2013_equalize(gray), expected)
    toned = prepare(gray[None], TONED)[0]
    assert np.array_equal(toned, expected) and toned.dtype == np.uint8
    assert toned.min() == 0 and toned.max() == 255  # equalised: the full range, whatever the lighting


def test_training_and_inference_preprocessing_give_identical_arrays():
    gray = to_gray_square(face(size=80), TONED.size)[None]
    inference = normalize(gray, TONED)  # what EmotionRecognizer feeds onnxruntime
    training = to_input(torch.from_numpy(prepare(gray, TONED)).float().div_(255)[:, None], TONED)  # predict_logits
    assert inference.shape == (1, 3, 64, 64)
    np.testing.assert_array_equal(inference, training.numpy())


@pytest.mark.parametrize("kind", ["uint8 gray", "float gray", "uint8 colour", "float colour", "gray with a channel"])
def test_the_tone_step_on_uint8_and_float_grayscale_and_colour(kind):
    gray = face(size=64)
    image = {
        "uint8 gray": gray,
        "float gray": gray.astype(np.float32) / 255,
        "uint8 colour": np.repeat(gray[:, :, None], 3, axis=2),
        "float colour": np.repeat(gray[:, :, None], 3, axis=2).astype(np.float64) / 255,
        "gray with a channel": gray[:, :, None],
    }[kind]
    reference = normalize(gray[None], TONED)
    got = normalize(to_gray_square(image, 64)[None], TONED)
    np.testing.assert_allclose(got, reference, atol=2 / 255 / 0.5)  # float → uint8 rounds by at most one level


def test_a_model_without_the_step_loads_as_before_and_an_unknown_step_is_refused():
    old = Preprocessing.from_dict({"size": 64, "channels": 3, "mean": 0.5, "std": 0.5, "blur_sigma": 4.5})
    assert old.tone is None and old.blur_sigma == 4.5
    assert Preprocessing.from_dict(json.loads(json.dumps(TONED.to_dict()))) == TONED
    with pytest.raises(ConfigError, match="unknown tone step 'sepia'"):
        Preprocessing(tone="sepia")
    legacy = TrainConfig.from_dict({**tiny_config().to_dict(), "low_res_size": 24, "ema_decay": 0.9})
    assert legacy.low_res_size == 24
    stored = tiny_config().to_dict()
    del stored["low_res_size"], stored["ema_decay"]  # a recipe stored before these existed
    assert TrainConfig.from_dict(stored).low_res_size is None and TrainConfig.from_dict(stored).ema_decay == 0


def test_the_low_resolution_schedule_and_the_warp_that_resamples():
    config = TrainConfig(epochs=10, full_res_epochs=3)
    assert [config.size_at(e) for e in range(10)] == [48] * 7 + [64] * 3
    assert TrainConfig(epochs=10, low_res_size=None).size_at(0) == 64
    with pytest.raises(ConfigError, match="low-resolution size"):
        TrainConfig(low_res_size=80)
    images = torch.rand(4, 1, 64, 64)
    out = augment(images, AugmentConfig(), torch.Generator().manual_seed(0), size=48)
    assert out.shape == (4, 1, 48, 48) and out.min() >= 0 and out.max() <= 1
    identity = AugmentConfig(flip=0, min_scale=1.0, max_shift=0, max_rotation=0, brightness=0, contrast=0)
    same = augment(images, identity, torch.Generator().manual_seed(0), size=48)
    torch.testing.assert_close(same, resize_batch(images, 48), atol=1e-5, rtol=0)  # evaluation resamples alike


def test_random_erasing_keeps_shape_and_range_and_erases_some():
    images = torch.full((64, 1, 48, 48), 0.5)
    out = augment(images, AugmentConfig(erase=1.0, flip=0, brightness=0, contrast=0), torch.Generator().manual_seed(1))
    assert out.shape == images.shape and out.min() >= 0 and out.max() <= 1
    changed = ((out - 0.5).abs() > 0.01).flatten(1).float().mean(1)
    assert (changed > 0.01).all() and (changed < 0.35).all()


def test_the_batch_tone_step_is_opencvs_exactly():
    rng = np.random.default_rng(3)
    noise, flat = rng.integers(0, 256, (64, 64)).astype(np.uint8), np.full((64, 64), 100, np.uint8)
    grays = [face(0, 64), face(1, 64), noise, flat]
    out = equalize_batch(torch.from_numpy(np.stack(grays))[:, None].float() / 255)
    for gray, toned in zip(grays, out, strict=True):
        assert np.array_equal((toned[0] * 255).round().numpy().astype(np.uint8), fer2013_equalize(gray))


def test_relighting_brightens_one_side_and_is_toned_again():
    images = torch.from_numpy(np.stack([fer2013_equalize(face(s, 64)) for s in range(32)]))[:, None].float() / 255
    plain = AugmentConfig(flip=0, min_scale=1.0, max_shift=0, max_rotation=0, brightness=0, contrast=0)
    unlit = augment(images, plain, torch.Generator().manual_seed(0), retone=equalize_batch)
    torch.testing.assert_close(unlit, images, atol=1e-5, rtol=0)  # relight 0: not toned again
    relit_config = AugmentConfig(**{**plain.to_dict(), "relight": 1.0, "gain": 0.0, "ramp": 0.5})
    relit = augment(images, relit_config, torch.Generator().manual_seed(0))
    # Without the tone step: one half of each face brighter than the other by the ramp (up to 50 % at the edge).
    halves = [
        (r[0, :, 32:].mean() - r[0, :, :32].mean()).abs() + (r[0, 32:].mean() - r[0, :32].mean()).abs() for r in relit
    ]
    assert max(halves) > 0.1 and min(halves) >= 0
    toned = augment(images, relit_config, torch.Generator().manual_seed(0), retone=equalize_batch)
    for face_ in toned:  # equalised again: the whole range is used, as a camera crop's is at inference
        assert face_.min() == 0 and face_.max() == 1
        assert abs(float(face_.mean()) - 0.5) < 0.1
    half_config = AugmentConfig(**{**relit_config.to_dict(), "relight": 0.5})
    half = augment(images, half_config, torch.Generator().manual_seed(1))
    changed = int(((half - images).abs() > 1e-3).flatten(1).any(1).sum())
    assert 4 < changed < 28  # about half of 32


def test_the_average_of_the_weights():
    from torch import nn

    model, average = nn.Linear(2, 2), nn.Linear(2, 2)
    with torch.no_grad():
        model.weight.fill_(1.0)
        average.weight.fill_(0.0)
    update_ema(average, model, decay=0.9)
    torch.testing.assert_close(average.weight, torch.full((2, 2), 0.1))
