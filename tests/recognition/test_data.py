import csv

import numpy as np
import pytest
from PIL import Image

from hredm.errors import DataFileError
from hredm.recognition.data import load_fer_csv, load_image_folder, load_splits
from tests.helpers import FER_ROOT, write_folder


def test_image_folder_maps_aliases_and_counts_skips(tmp_path):
    root = write_folder(tmp_path / "set", {"happy": 3, "Anger": 2, "sad": 2, "fear": 4, "surprised": 1})
    (root / "neutral").mkdir()
    Image.fromarray(np.random.default_rng(1).integers(0, 255, (90, 70, 3), dtype=np.uint8)).save(
        root / "neutral" / "colour.jpg"
    )
    (root / "happy" / "notes.txt").write_text("not an image")
    (root / "happy" / "broken.jpg").write_bytes(b"\xff\xd8\xff garbage")
    Image.fromarray(np.full((48, 48), 128, np.uint8)).save(root / "sad" / "blank.png")
    data = load_image_folder(root)
    assert data.images.shape == (9, 64, 64) and data.images.dtype == np.uint8
    assert data.class_counts() == {"anger": 2, "happiness": 3, "neutral": 1, "sadness": 2, "surprise": 1}
    assert data.skipped == {"class fear": 4, "not an image": 1, "unreadable": 1, "blank": 1}


def test_duplicates_kept_once_and_conflicts_dropped(tmp_path):
    root = write_folder(tmp_path / "set", {"happy": 2, "sad": 2})
    same = root / "happy" / "happy_0.png"
    (root / "happy" / "copy.png").write_bytes(same.read_bytes())
    (root / "sad" / "conflict.png").write_bytes((root / "happy" / "happy_1.png").read_bytes())
    data = load_image_folder(root)
    assert data.skipped["duplicate"] == 1 and data.skipped["conflicting duplicate"] == 2
    assert data.class_counts()["happiness"] == 1 and data.class_counts()["sadness"] == 2
    assert len(load_image_folder(root, dedupe=False)) == 6


def test_splits_drop_training_copies_of_validation_images(tmp_path):
    write_folder(tmp_path / "train", {"happy": 3, "sad": 3})
    write_folder(tmp_path / "val", {"happy": 2}, seed=5)
    leaked = tmp_path / "val" / "happy" / "leak.png"
    leaked.write_bytes((tmp_path / "train" / "happy" / "happy_0.png").read_bytes())
    train, val = load_splits(tmp_path)
    assert len(train) == 5 and train.skipped["in validation"] == 1 and len(val) == 3


def test_fer_csv(tmp_path):
    rng = np.random.default_rng(0)
    path = tmp_path / "fer2013.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["emotion", "pixels", "Usage"])
        for label, usage in [(0, "Training"), (3, "Training"), (2, "Training"), (6, "PublicTest"), (5, "Training")]:
            writer.writerow([label, " ".join(map(str, rng.integers(0, 255, 48 * 48))), usage])
        writer.writerow([4, "1 2 3", "Training"])  # not a square image
        writer.writerow([4, " ".join(["7"] * 2304), "Training"])  # blank placeholder
    data = load_fer_csv(path, usage="Training")
    assert data.class_counts() == {"anger": 1, "happiness": 1, "neutral": 0, "sadness": 0, "surprise": 1}
    assert data.skipped == {"class fear": 1, "unreadable": 1, "blank": 1}
    assert len(load_fer_csv(path)) == 4


@pytest.mark.parametrize(
    ("setup", "problem"),
    [
        (lambda p: None, "data folder not found"),
        (lambda p: p.mkdir(), "no class folder of the five emotions \\(found: none\\)"),
        (lambda p: (p / "fear").mkdir(parents=True), "no class folder of the five emotions \\(found: fear\\)"),
        (lambda p: (p / "happy").mkdir(parents=True), "no readable face image"),
    ],
)
def test_bad_folders(tmp_path, setup, problem):
    root = tmp_path / "data"
    setup(root)
    with pytest.raises(DataFileError, match=problem):
        load_image_folder(root)


def test_bad_split_root(tmp_path):
    write_folder(tmp_path / "train", {"happy": 1})
    with pytest.raises(DataFileError, match="expected a training and a validation split"):
        load_splits(tmp_path)


def test_bad_csv(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(DataFileError, match="expected the columns emotion,pixels"):
        load_fer_csv(path)
    with pytest.raises(DataFileError, match="CSV file not found"):
        load_fer_csv(tmp_path / "none.csv")


@pytest.mark.skipif(not FER_ROOT.is_dir(), reason="FER2013 copy in ../shared not present")
def test_real_fer2013_validation_split():
    data = load_image_folder(FER_ROOT / "val", dedupe=False)
    assert len(data) + data.skipped["blank"] == 3037  # the five classes of PublicTest
    assert data.skipped["class fear"] == 496 and data.skipped["class disgust"] == 56
