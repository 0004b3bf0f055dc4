"""A run that starts from an exported model: the unfolded network computes what the ONNX model computes."""

import numpy as np
import onnxruntime as ort
import pytest
import torch

from hredm.errors import ConfigError, DataFileError
from hredm.recognition.network import build_model
from hredm.recognition.preprocess import Preprocessing
from hredm.recognition.train import TrainConfig, load_checkpoint, to_input, train
from hredm.recognition.warm_start import load_exported_weights
from tests.helpers import TINY_SIZE, tiny_config


def inputs(dataset, prep):
    return to_input(torch.from_numpy(dataset.images).float().div_(255)[:, None], prep)


def test_the_unfolded_network_computes_the_exported_models_function(tiny_onnx, pattern_dataset):
    prep = tiny_config().preprocessing
    x = inputs(pattern_dataset, prep)
    model = build_model("se_resnet_small")
    load_exported_weights(model, tiny_onnx, x)
    session = ort.InferenceSession(str(tiny_onnx), providers=["CPUExecutionProvider"])
    expected = session.run(None, {session.get_inputs()[0].name: x.numpy()})[0]
    with torch.no_grad():
        got = torch.softmax(model.eval()(x), 1).numpy()  # the tiny export is uncalibrated: temperature 1
    np.testing.assert_allclose(got, expected, atol=1e-4)
    # On a training batch the batch norms see the statistics they were given: nearly the same function.
    with torch.no_grad():
        batch = torch.softmax(model.train()(x), 1).numpy()
    assert np.abs(batch - expected).max() < 0.05


def test_a_run_from_an_exported_model_starts_where_it_ended(tmp_path, tiny_onnx, tiny_run, pattern_dataset):
    start = load_checkpoint(tiny_run / "best.pt")["history"][-1]
    config = tiny_config(epochs=1, batch_size=16, learning_rate=1e-9, init=str(tiny_onnx))
    history = train(config, pattern_dataset, pattern_dataset, tmp_path)
    # A learning rate of ~0: the first epoch scores what the exported weights scored, not chance.
    assert history[0].val_accuracy == pytest.approx(start["val_accuracy"], abs=0.05)
    assert load_checkpoint(tmp_path / "last.pt")["config"]["init"] == str(tiny_onnx)


def test_an_init_that_is_not_a_model_of_this_network_is_refused_before_training(tmp_path, tiny_onnx, pattern_dataset):
    not_onnx = tmp_path / "notes.onnx"
    not_onnx.write_text("hello")
    for path, problem in ((not_onnx, "not a readable ONNX model"), (tmp_path / "none.onnx", "not a readable")):
        with pytest.raises(DataFileError, match=problem):
            train(tiny_config(init=str(path)), pattern_dataset, pattern_dataset, tmp_path / "run")
    with pytest.raises(DataFileError, match="not se_resnet50"):
        config = tiny_config(model="se_resnet50", init=str(tiny_onnx))
        train(config, pattern_dataset, pattern_dataset, tmp_path / "run2")
    assert not (tmp_path / "run" / "last.pt").exists() and not (tmp_path / "run2" / "last.pt").exists()


def test_a_run_may_teach_an_exported_model_another_tone_step_but_not_another_input(
    tmp_path, tiny_onnx, pattern_dataset
):
    toned = Preprocessing(size=TINY_SIZE, tone="fer2013-equalize")  # the tiny export has no tone step
    config = tiny_config(epochs=1, batch_size=16, init=str(tiny_onnx), preprocessing=toned)
    train(config, pattern_dataset, pattern_dataset, tmp_path / "toned")
    assert load_checkpoint(tmp_path / "toned" / "last.pt")["config"]["preprocessing"]["tone"] == "fer2013-equalize"
    wider = Preprocessing(size=TINY_SIZE, mean=0.4)
    with pytest.raises(DataFileError, match="preprocesses as"):
        train(tiny_config(init=str(tiny_onnx), preprocessing=wider), pattern_dataset, pattern_dataset, tmp_path / "w")
    assert not (tmp_path / "w" / "last.pt").exists()


def test_the_full_size_epochs_can_have_a_cosine_of_their_own():
    config = TrainConfig(epochs=10, full_res_epochs=2, learning_rate=1e-3, full_res_learning_rate=4e-4)
    rates = [config.learning_rate_at(step, 10) for step in range(100)]
    assert rates[9] == pytest.approx(1e-3)  # warm-up over the first epoch
    assert rates[79] < 1e-6  # the first cosine ends with epoch 8
    assert rates[80] == pytest.approx(4e-4) and rates[-1] < 2e-5  # then a second one, from its own peak
    single = TrainConfig(epochs=10, full_res_epochs=2, learning_rate=1e-3)
    assert single.learning_rate_at(80, 10) > 5e-5  # without it, one cosine over the whole run


def test_a_second_cosine_is_refused_where_it_cannot_apply():
    with pytest.raises(ConfigError, match="between 1 and epochs - 1 full-size epochs, got 0 of 10"):
        TrainConfig(epochs=10, full_res_epochs=0, full_res_learning_rate=4e-4)
    with pytest.raises(ConfigError, match="needs a low-resolution size"):
        TrainConfig(epochs=10, full_res_epochs=2, low_res_size=None, full_res_learning_rate=4e-4)
    with pytest.raises(ConfigError, match="the warm-up must end before the full-size epochs begin"):
        TrainConfig(epochs=3, full_res_epochs=2, warmup_epochs=2, full_res_learning_rate=4e-4)


def test_a_run_in_its_full_size_epochs_is_not_lengthened(tmp_path, pattern_dataset):
    config = tiny_config(epochs=2, batch_size=32, low_res_size=16, full_res_epochs=1)
    train(config, pattern_dataset, pattern_dataset, tmp_path)
    before = (tmp_path / "last.pt").read_bytes()
    with pytest.raises(ConfigError, match="has begun its full-size epochs; lengthening it to 4"):
        train(tiny_config(epochs=4), pattern_dataset, pattern_dataset, tmp_path, resume=True)
    assert (tmp_path / "last.pt").read_bytes() == before


def test_an_export_whose_graph_computes_something_else_is_refused(tmp_path, tiny_onnx, pattern_dataset):
    import onnx

    x = inputs(pattern_dataset, tiny_config().preprocessing)
    proto = onnx.load(str(tiny_onnx))
    next(n for n in proto.graph.node if n.op_type == "Relu").op_type = "Sigmoid"  # same weights, another function
    changed = tmp_path / "changed.onnx"
    onnx.save(proto, str(changed))
    with pytest.raises(DataFileError, match="compute another function"):
        load_exported_weights(build_model("se_resnet_small"), changed, x)
    proto = onnx.load(str(tiny_onnx))
    proto.graph.node[0].op_type = "BatchNormalization"
    foreign = tmp_path / "foreign.onnx"
    onnx.save(proto, str(foreign))
    with pytest.raises(DataFileError, match="has a BatchNormalization node"):
        load_exported_weights(build_model("se_resnet_small"), foreign, x)
