"""FER+'s ten votes per face: joined to the images by row, learned as distributions, evaluated against."""

import csv
import re

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from PIL import Image

from hredm.errors import ConfigError, DataFileError
from hredm.recognition import preprocess
from hredm.recognition.data import (
    FERPLUS_COLUMNS,
    FaceDataset,
    ferplus_majority,
    for_training,
    load_splits,
    training_targets,
)
from hredm.recognition.evaluate import evaluate_folder
from hredm.recognition.preprocess import Preprocessing
from hredm.recognition.recognizer import EmotionRecognizer, shift_prior
from tests.conftest import snapshot
from tests.helpers import FER_ROOT, pattern_images, tiny_config

HEADER = ["row", "usage", "path", "fer2013_class", "ferplus_name", *FERPLUS_COLUMNS]


def votes(**counts: int) -> list[int]:
    return [counts.get(name, 0) for name in FERPLUS_COLUMNS]


# (split, FER2013 class, row, votes): every face a different random image.
FACES = [
    ("train", "happy", 0, votes(happiness=9, neutral=1)),
    ("train", "sad", 1, votes(neutral=6, sadness=4)),  # FER2013 says sad, most people neutral
    ("train", "angry", 2, votes(anger=3, disgust=5, fear=2)),  # mostly outside the five
    ("train", "neutral", 3, votes(NF=10)),  # FER+ removed it: not a face
    ("train", "surprise", 4, votes(surprise=7, fear=3)),
    ("val", "happy", 10, votes(happiness=10)),
    ("val", "sad", 11, votes(neutral=5, sadness=5)),  # a tie: no majority
    ("val", "angry", 12, votes(anger=2, contempt=6, neutral=2)),  # majority outside the five
    ("val", "neutral", 13, votes(neutral=8, sadness=2)),
]


def write_fer_root(root, faces=FACES, rows=None):
    """A tiny FER2013 root: train/ and val/ image folders named by row, and ferplus.csv (``rows``: its rows)."""
    rng = np.random.default_rng(0)
    lines = []
    for split, fer_class, row, counts in faces:
        usage = "Training" if split == "train" else "PublicTest"
        folder = root / split / fer_class
        folder.mkdir(parents=True, exist_ok=True)
        Image.fromarray(rng.integers(0, 255, (48, 48), dtype=np.uint8)).save(folder / f"{usage}_{row}.png")
        name = "" if counts[FERPLUS_COLUMNS.index("NF")] == 10 else f"fer{row:07d}.png"
        lines.append([row, usage, f"{split}/{fer_class}/{usage}_{row}.png", fer_class, name, *counts])
    with (root / "ferplus.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(HEADER)
        writer.writerows(rows if rows is not None else lines)
    return lines


def test_votes_join_each_image_by_its_row(tmp_path):
    write_fer_root(tmp_path)
    train, val = load_splits(tmp_path, 32)
    by_name = {
        src.rsplit("/", 1)[-1]: v
        for src, v in zip(train.sources + val.sources, [*train.votes, *val.votes], strict=True)
    }
    for split, _, row, counts in FACES:
        usage = "Training" if split == "train" else "PublicTest"
        assert list(by_name[f"{usage}_{row}.png"]) == counts


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda rows: rows[1:], "does not match the images (1 of 5): Training_0.png: row 0 missing"),
        (lambda rows: [[r[0], "PrivateTest", *r[2:]] if r[0] == 1 else r for r in rows], "row 1 is PrivateTest"),
        (lambda rows: [[*r[:3], "fear", *r[4:]] if r[0] == 4 else r for r in rows], "row 4 is fear in the CSV"),
        (lambda rows: [[*r[:5], -1, *r[6:]] if r[0] == 0 else r for r in rows], "must be non-negative"),
        (lambda rows: [[*r[:5], "x", *r[6:]] if r[0] == 0 else r for r in rows], "must be integers"),
        (lambda rows: [[*r[:5], *[0] * 10] if r[0] == 0 else r for r in rows], "at least one vote"),
        (lambda rows: [*rows, rows[0]], "row 0 appears twice"),
    ],
)
def test_a_csv_that_does_not_match_the_folder_is_refused(tmp_path, change, message):
    lines = write_fer_root(tmp_path)
    write_fer_root(tmp_path, rows=change(lines))
    before = snapshot(tmp_path)
    with pytest.raises(DataFileError, match=re.escape(message)) as error:
        load_splits(tmp_path, 32)
    assert "ferplus.csv" in str(error.value)
    assert snapshot(tmp_path) == before  # nothing written or changed


def test_a_csv_without_its_columns_is_refused(tmp_path):
    write_fer_root(tmp_path)
    (tmp_path / "ferplus.csv").write_text("row,usage\n0,Training\n")
    with pytest.raises(DataFileError, match="missing column"):
        load_splits(tmp_path, 32)


def test_training_drops_removed_faces_and_those_voted_mostly_outside_the_five(tmp_path):
    write_fer_root(tmp_path)
    train, _ = load_splits(tmp_path, 32)
    assert len(for_training(train, "fer2013")) == 5  # FER2013's labels: every face
    kept = for_training(train, "ferplus")
    assert len(kept) == 3
    assert kept.skipped["removed by FER+"] == 1 and kept.skipped["FER+ votes mostly outside the five"] == 1
    with pytest.raises(ConfigError, match="unknown labels 'votes'"):
        for_training(train, "votes")


def test_targets_are_the_votes_the_label_or_a_blend():
    labels = np.array([3])  # FER2013: sadness
    data = FaceDataset(np.zeros((1, 8, 8), np.uint8), labels, ["x"], votes=np.array([votes(neutral=6, sadness=4)]))
    assert training_targets(data, "fer2013").tolist() == [[0, 0, 0, 1, 0]]
    assert training_targets(data, "ferplus") == pytest.approx(np.array([[0, 0, 0.6, 0.4, 0]]))
    assert training_targets(data, "blend", 0.25) == pytest.approx(np.array([[0, 0, 0.15, 0.85, 0]]))


def test_soft_label_loss_equals_hard_label_loss_on_one_hot_votes():
    logits = torch.randn(16, 5, generator=torch.Generator().manual_seed(0))
    hard = torch.randint(0, 5, (16,), generator=torch.Generator().manual_seed(1))
    one_hot = F.one_hot(hard, 5).float()
    for smoothing in (0.0, 0.1):
        soft = F.cross_entropy(logits, one_hot, label_smoothing=smoothing)
        assert float(soft) == pytest.approx(float(F.cross_entropy(logits, hard, label_smoothing=smoothing)), abs=1e-6)


def test_the_majority_leaves_out_ties_and_majorities_outside_the_five():
    table = np.array([votes(happiness=9, neutral=1), votes(neutral=5, sadness=5), votes(contempt=6, anger=4)])
    majority, ties, outside = ferplus_majority(table)
    assert majority.tolist() == [1, -1, -1] and (ties, outside) == (1, 1)


def test_evaluation_against_both_label_sets(tmp_path):
    write_fer_root(tmp_path)
    recognizer = EmotionRecognizer()
    fer = evaluate_folder(tmp_path / "val", recognizer, "fer2013")
    plus = evaluate_folder(tmp_path / "val", recognizer, "ferplus")
    assert fer.report.n == 4 and plus.report.n == 2  # the tie and the contempt face are left out …
    assert plus.skipped["FER+ tie at the top"] == 1 and plus.skipped["FER+ majority outside the five"] == 1  # … counted
    _, val = load_splits(tmp_path, recognizer.preprocessing.size)
    probabilities = recognizer.predict_gray(val.images)
    by_row = {int(s.rsplit("_", 1)[-1][:-4]): p for s, p in zip(val.sources, probabilities, strict=True)}
    # Rows 10 (happiness) and 13 (neutral, though FER2013 said neutral too) are the faces with a majority.
    right = int(by_row[10].argmax() == 1) + int(by_row[13].argmax() == 2)
    assert plus.report.accuracy == right / 2
    expected = np.mean([by_row[10][1], by_row[13][2]])
    assert plus.agreement["mean_majority_probability"] == pytest.approx(expected, abs=1e-4)
    assert plus.agreement["cross_entropy_to_votes"] > 0 and plus.agreement["faces_with_votes"] == 4
    with pytest.raises(DataFileError, match="FER\\+ labels need ferplus.csv"):
        (tmp_path / "ferplus.csv").unlink()
        evaluate_folder(tmp_path / "val", recognizer, "ferplus")


def test_the_tone_step_is_applied_once_in_training_and_at_inference(tmp_path, monkeypatch):
    from hredm.recognition.train import train

    calls = []
    real = preprocess.TONES["fer2013-equalize"]
    monkeypatch.setitem(preprocess.TONES, "fer2013-equalize", lambda gray: calls.append(1) or real(gray))
    images, labels = pattern_images(40)
    train_set, val_set = FaceDataset(images, labels, ["t"] * 40), FaceDataset(images[:8], labels[:8], ["v"] * 8)
    config = tiny_config(
        epochs=1, batch_size=8, ema_decay=0.0, preprocessing=Preprocessing(32, tone="fer2013-equalize")
    )
    train(config, train_set, val_set, tmp_path / "run", force=True)
    # Each training image once (original pixels), and each validation image once at the one evaluation.
    assert len(calls) == 40 + 8
    calls.clear()
    recognizer = EmotionRecognizer()
    assert recognizer.preprocessing.tone == "fer2013-equalize"
    recognizer.predict_gray(np.stack([real(img) * 0 + img for img in pattern_images(3, size=64)[0]]))
    assert len(calls) == 3  # once per face at inference


def test_the_prior_knob_moves_probability_towards_fer2013s_prior():
    even = np.full((1, 5), 0.2, np.float32)
    shifted = shift_prior(even, 1.0)
    assert shifted.sum() == pytest.approx(1.0) and shifted[0].argmax() == 0  # anger: FER2013 says it most often
    assert shift_prior(even, -1.0)[0].argmax() == 2  # neutral: FER+'s votes say it most often
    with pytest.raises(ConfigError, match="prior shift must be a number in \\[-10, 10\\]"):
        EmotionRecognizer(prior_shift=float("nan"))


@pytest.mark.skipif(not (FER_ROOT / "ferplus.csv").is_file(), reason="the FER2013 copy with FER+ votes is not here")
def test_the_real_votes_join_the_real_folders():
    train, val = load_splits(FER_ROOT, 48)
    assert train.votes is not None and val.votes is not None and len(val) == 3036
    majority, ties, outside = ferplus_majority(val.votes)
    assert (majority >= 0).sum() + ties + outside == len(val)
