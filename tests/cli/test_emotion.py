"""``hredm emotion``: train, evaluate, export, predict end to end, and their bad inputs."""

import json

import numpy as np
import pytest
from PIL import Image

from hredm.recognition.export import read_metadata
from hredm.recognition.train import load_checkpoint
from tests.conftest import snapshot
from tests.helpers import pattern_images, write_folder


@pytest.fixture
def labelled_folder(tmp_path):
    """Generated band images written as an image folder with alias class names."""
    images, labels = pattern_images(25, seed=4)
    names = ["angry", "happy", "neutral", "sad", "surprise"]
    for i, (image, label) in enumerate(zip(images, labels, strict=True)):
        folder = tmp_path / "faces" / names[label]
        folder.mkdir(parents=True, exist_ok=True)
        Image.fromarray(image).save(folder / f"{i}.png")
    (tmp_path / "faces" / "happy" / "broken.png").write_bytes(b"\x89PNG not really")
    return tmp_path / "faces"


def test_evaluate_json(cli, tiny_onnx, labelled_folder, tmp_path):
    result = cli(
        "emotion", "evaluate", "--data", labelled_folder, "--model", tiny_onnx, "--json", "--out", tmp_path / "report"
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["n"] == 25 and report["skipped"] == {"unreadable": 1}
    assert set(report["per_class"]) == {"anger", "happiness", "neutral", "sadness", "surprise"}
    assert 0 <= report["accuracy"] <= 1 and 0 <= report["macro_f1"] <= 1
    assert sum(map(sum, report["confusion"]["matrix"])) == 25
    assert (tmp_path / "report" / "confusion.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "report" / "report.json").read_text())["n"] == 25


def test_evaluate_text(cli, tiny_onnx, labelled_folder):
    result = cli("emotion", "evaluate", "--data", labelled_folder, "--model", tiny_onnx, "--flip")
    assert result.exit_code == 0, result.output
    assert "macro-F1" in result.stdout and "true \\ predicted" in result.stdout and "1 unreadable" in result.stdout


def test_predict(cli, tiny_onnx, tmp_path):
    paths = []
    for i, shape in enumerate([(48, 48), (120, 90, 3)]):
        path = tmp_path / f"face{i}.png"
        Image.fromarray(np.random.default_rng(i).integers(0, 255, shape, dtype=np.uint8)).save(path)
        paths.append(path)
    result = cli("emotion", "predict", *paths, "--model", tiny_onnx, "--json")
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [line["image"] for line in lines] == [str(p) for p in paths]
    for line in lines:
        assert sum(line["probabilities"].values()) == pytest.approx(1, abs=1e-3)
        assert line["emotion"] == max(line["probabilities"], key=line["probabilities"].get)


def test_export_and_train_resume(cli, tmp_path):
    data = tmp_path / "data"
    images, labels = pattern_images(40, seed=1, size=48)
    names = ["angry", "happy", "neutral", "sad", "surprise"]
    for split in ("train", "val"):
        for i, (image, label) in enumerate(zip(images, labels, strict=True)):
            folder = data / split / names[label]
            folder.mkdir(parents=True, exist_ok=True)
            Image.fromarray(image if split == "train" else 255 - image).save(folder / f"{i}.png")
    run = tmp_path / "run"
    args = (
        "emotion",
        "train",
        "--data",
        data,
        "--out",
        run,
        "--model",
        "se_resnet_small",
        "--batch-size",
        "16",
        "--threads",
        "2",
    )
    untoned = cli(*args, "--epochs", "1", "--tone", "none", "--out", tmp_path / "untoned")
    assert untoned.exit_code == 0, untoned.output
    assert load_checkpoint(tmp_path / "untoned" / "last.pt")["config"]["preprocessing"]["tone"] is None
    first = cli(*args, "--epochs", "1")
    assert first.exit_code == 0, first.output
    assert "train: 40 images" in first.stdout and "epoch   1" in first.stdout
    refused = cli(*args, "--epochs", "2")
    assert refused.exit_code == 1 and "--resume" in refused.stderr
    resumed = cli(*args, "--epochs", "2", "--resume")
    assert resumed.exit_code == 0 and "epoch   2" in resumed.stdout and "epoch   1" not in resumed.stdout
    onnx_path = tmp_path / "model.onnx"
    exported = cli("emotion", "export", "--checkpoint", run / "best.pt", "--out", onnx_path)
    assert exported.exit_code == 0, exported.output
    metadata = read_metadata(onnx_path)
    assert metadata["architecture"] == "se_resnet_small" and metadata["best_epoch"] in (1, 2)
    assert metadata["epochs_trained"] == metadata["best_epoch"]  # best.pt is the state at its epoch
    assert metadata["preprocessing"]["tone"] == "fer2013-equalize" and metadata["preprocessing"]["blur_sigma"] == 0
    assert metadata["training_data"]["source"] == str(data) and metadata["calibration"] is None
    calibrated = tmp_path / "calibrated.onnx"
    args = ("emotion", "export", "--checkpoint", run / "best.pt", "--out", calibrated, "--calibrate", data / "val")
    exported = cli(*args)
    assert exported.exit_code == 0 and "calibration on 40 faces: temperature" in exported.stdout, exported.output
    calibration = read_metadata(calibrated)["calibration"]
    assert calibration["temperature"] > 0 and calibration["faces"] == 40
    bad = cli(*args[:-2], "--calibrate", data / "val", "--precision", "1.5")
    assert bad.exit_code == 1 and "--precision must be in (0, 1)" in bad.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["evaluate", "--data", "{tmp}/none", "--model", "{onnx}"], "data folder not found"),
        (["evaluate", "--data", "{tmp}", "--model", "{tmp}/none.onnx"], "emotion model not found"),
        (["predict", "{tmp}/none.jpg", "--model", "{onnx}"], "image not found"),
        (["predict", "{tmp}/notes.txt", "--model", "{onnx}"], "not a readable image"),
        (["export", "--checkpoint", "{tmp}/notes.txt", "--out", "{tmp}/m.onnx"], "not a readable checkpoint"),
        (["export", "--checkpoint", "{tmp}/notes.txt", "--out", "{tmp}/m.txt"], "--out must name a .onnx file"),
        (["train", "--data", "{tmp}", "--out", "{tmp}/run"], "expected a training and a validation split"),
        (["train", "--data", "{tmp}", "--out", "{tmp}/run", "--epochs", "0"], "epochs must be at least 1"),
        (["train", "--data", "{tmp}", "--out", "{tmp}/run", "--model", "vgg"], "unknown model 'vgg'"),
        (["train", "--data", "{tmp}", "--out", "{tmp}/run", "--tone", "sepia"], "unknown tone step 'sepia'"),
    ],
)
def test_bad_input(cli, tmp_path, tiny_onnx, args, message):
    (tmp_path / "notes.txt").write_text("not an image, not a checkpoint")
    before = snapshot(tmp_path)
    result = cli("emotion", *[a.format(tmp=tmp_path, onnx=tiny_onnx) for a in args])
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith("error: ") and message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert snapshot(tmp_path) == before


def test_evaluate_folder_without_known_classes(cli, tiny_onnx, tmp_path):
    write_folder(tmp_path / "odd", {"fear": 2, "disgust": 1})
    result = cli("emotion", "evaluate", "--data", tmp_path / "odd", "--model", tiny_onnx)
    assert result.exit_code == 1 and "no class folder of the five emotions (found: disgust, fear)" in result.stderr


def write_votes_root(root, n=40):
    """A FER2013-like root of band images named by row, with ferplus.csv: votes mostly agree with the label."""
    from hredm.recognition.data import FERPLUS_COLUMNS

    images, labels = pattern_images(n, seed=2, size=48)
    names = ["angry", "happy", "neutral", "sad", "surprise"]
    columns = {"angry": "anger", "happy": "happiness", "neutral": "neutral", "sad": "sadness", "surprise": "surprise"}
    rows = []
    for split, usage, offset in (("train", "Training", 0), ("val", "PublicTest", 1000)):
        for i, (image, label) in enumerate(zip(images, labels, strict=True)):
            row, name = offset + i, names[label]
            folder = root / split / name
            folder.mkdir(parents=True, exist_ok=True)
            Image.fromarray(image if split == "train" else 255 - image).save(folder / f"{usage}_{row}.png")
            votes = dict.fromkeys(FERPLUS_COLUMNS, 0) | {columns[name]: 7, "neutral": 3 if name != "neutral" else 10}
            rows.append([row, usage, f"{split}/{name}/{usage}_{row}.png", name, f"fer{row}.png", *votes.values()])
    with (root / "ferplus.csv").open("w") as handle:
        handle.write("row,usage,path,fer2013_class,ferplus_name," + ",".join(FERPLUS_COLUMNS) + "\n")
        handle.writelines(",".join(map(str, r)) + "\n" for r in rows)
    return root


def test_train_on_votes_then_export_calibrated_on_them_and_evaluate_against_both(cli, tmp_path):
    data = write_votes_root(tmp_path / "data")
    run = tmp_path / "run"
    args = ["emotion", "train", "--data", data, "--out", run, "--model", "se_resnet_small", "--batch-size", "16"]
    trained = cli(*args, "--epochs", "1", "--labels", "blend", "--vote-weight", "0.7", "--mixup", "0.4")
    assert trained.exit_code == 0, trained.output
    assert "FER+ " in trained.stdout  # every epoch is scored against both label sets
    onnx_path = tmp_path / "model.onnx"
    exported = cli(
        "emotion", "export", "--checkpoint", run / "best.pt", "--out", onnx_path, "--calibrate", data / "val"
    )
    assert exported.exit_code == 0, exported.output
    metadata = read_metadata(onnx_path)
    assert metadata["recipe"]["labels"] == "blend" and metadata["recipe"]["vote_weight"] == 0.7
    assert metadata["calibration"]["fitted_on"].endswith("(ferplus labels)")
    for labels in ("fer2013", "ferplus"):
        result = cli("emotion", "evaluate", "--data", data / "val", "--model", onnx_path, "--labels", labels, "--json")
        assert result.exit_code == 0, result.output
        document = json.loads(result.stdout)
        assert document["labels"] == labels and document["n"] == 40
    assert "agreement" in document and document["agreement"]["faces_with_majority"] == 40
    shifted = tmp_path / "shifted.onnx"
    export = ("emotion", "export", "--checkpoint", run / "best.pt", "--out", shifted, "--prior-shift", "0.5")
    exported = cli(*export, "--calibrate", data / "val")
    assert exported.exit_code == 0, exported.output
    assert read_metadata(shifted)["prior_shift"] == 0.5 and read_metadata(onnx_path)["prior_shift"] == 0.0
    refused = cli("emotion", "export", "--checkpoint", run / "best.pt", "--out", shifted, "--prior-shift", "nan")
    assert refused.exit_code == 1 and "--prior-shift must be in [-10, 10]" in refused.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "--labels", "votes"], "unknown labels 'votes'"),
        (["train", "--labels", "blend", "--vote-weight", "1.5"], "vote weight must be in [0, 1]"),
        (["train", "--labels", "ferplus", "--mixup", "-1"], "mixup must be in [0, 10]"),
        (["train", "--labels", "ferplus", "--no-votes"], "needs FER+ votes: no ferplus.csv beside train/ and val/"),
        (["evaluate", "--labels", "ferplus", "--no-votes"], "FER+ labels need ferplus.csv"),
        (["evaluate", "--labels", "people"], "unknown labels 'people'"),
        (["evaluate", "--prior-shift", "11"], "prior shift must be a number in [-10, 10]"),
    ],
)
def test_bad_label_options(cli, tmp_path, args, message):
    data = write_votes_root(tmp_path / "data", n=20)
    if "--no-votes" in args:
        args.remove("--no-votes")
        (data / "ferplus.csv").unlink()
    before = snapshot(tmp_path)
    if args[0] == "train":
        args = [*args, "--data", data, "--out", tmp_path / "run", "--model", "se_resnet_small"]
    else:
        args = [*args, "--data", data / "val"]
    result = cli("emotion", *args)
    assert result.exit_code == 1, result.output
    assert result.stderr.startswith("error: ") and message in result.stderr, result.stderr
    assert snapshot(tmp_path) == before
