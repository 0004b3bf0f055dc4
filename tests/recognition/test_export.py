import numpy as np
import onnx
import pytest
import torch

from hredm.errors import ConfigError, DataFileError
from hredm.recognition.export import METADATA_KEY, export_onnx, read_metadata
from hredm.recognition.recognizer import EmotionRecognizer
from hredm.recognition.train import load_checkpoint, model_from_checkpoint, predict_logits
from tests.helpers import pattern_images


def test_onnx_is_one_file_with_metadata(tiny_onnx):
    assert [p.name for p in tiny_onnx.parent.iterdir()] == ["tiny.onnx"]
    metadata = read_metadata(tiny_onnx)
    assert metadata["class_names"] == ["anger", "happiness", "neutral", "sadness", "surprise"]
    assert metadata["input"]["size"] == 32 and metadata["preprocessing"]["mean"] == 0.5
    assert metadata["training_data"]["source"] == "generated bands"
    assert metadata["validation"]["n"] == 96 and 0 <= metadata["validation"]["accuracy"] <= 1


def test_onnx_agrees_with_pytorch(tiny_run, tiny_onnx):
    images, _ = pattern_images(9, seed=3)
    model, config = model_from_checkpoint(load_checkpoint(tiny_run / "best.pt"))
    expected = torch.softmax(torch.from_numpy(predict_logits(model, images, config.preprocessing, bf16=False)), 1)
    got = EmotionRecognizer(tiny_onnx).predict_gray(images, batch_size=4)
    np.testing.assert_allclose(got, expected.numpy(), atol=1e-5)
    np.testing.assert_allclose(got.sum(axis=1), 1.0, atol=1e-5)


def test_recognizer_accepts_any_crop_and_rejects_bad_shapes(tiny_onnx):
    recognizer = EmotionRecognizer(tiny_onnx, threads=1)
    rng = np.random.default_rng(0)
    faces = [
        rng.integers(0, 255, (30, 40), dtype=np.uint8),
        rng.integers(0, 255, (100, 90, 3), dtype=np.uint8),
        rng.random((64, 64, 4)),
        rng.integers(0, 255, (48, 48, 1), dtype=np.uint8),
    ]
    assert recognizer.predict(faces).shape == (4, 5)
    assert recognizer.predict([]).shape == (0, 5)
    prediction = recognizer.predict_one(faces[0])
    assert prediction.probabilities[prediction.emotion.label] == pytest.approx(prediction.confidence)
    for bad in (np.zeros((5,)), np.zeros((8, 8, 2)), np.zeros((0, 10))):
        with pytest.raises(ConfigError, match="a face image must be"):
            recognizer.predict([bad])


def test_corrupt_and_foreign_models(tmp_path, tiny_onnx):
    broken = tmp_path / "broken.onnx"
    broken.write_bytes(tiny_onnx.read_bytes()[:5000])
    for load in (EmotionRecognizer, read_metadata):
        with pytest.raises(DataFileError, match="not a readable ONNX model"):
            load(broken)
    proto = onnx.load(str(tiny_onnx))
    for prop in proto.metadata_props:
        if prop.key == METADATA_KEY:
            prop.value = prop.value.replace('"class_names": ["anger"', '"class_names": ["angry", "disgust"')
    seven = tmp_path / "seven.onnx"
    onnx.save(proto, str(seven))
    with pytest.raises(DataFileError, match="differ from"):
        EmotionRecognizer(seven)
    del proto.metadata_props[:]
    bare = tmp_path / "bare.onnx"
    onnx.save(proto, str(bare))
    with pytest.raises(DataFileError, match="no hredm metadata"):
        EmotionRecognizer(bare)
    with pytest.raises(DataFileError, match="emotion model not found"):
        EmotionRecognizer(tmp_path / "none.onnx")


def test_export_of_a_corrupt_checkpoint_writes_nothing(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(DataFileError):
        export_onnx(bad, tmp_path / "out.onnx")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.pt"]
