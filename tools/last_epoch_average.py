"""A run's ``last.pt`` as a checkpoint of its last epoch's average of the weights, evaluated on a validation
folder (as the trainer evaluates), for ``hredm emotion export`` when the best epoch is not the one to export
(run 5 in docs/recognition.md: its best epoch was the first, whose average still held mostly the starting
weights).

Run: .venv/bin/python tools/last_epoch_average.py runs/emotion-r5/last.pt runs/emotion-r5/average.pt \
         ../shared/data/fer2013/val
"""

from __future__ import annotations

import sys
from pathlib import Path

from hredm.recognition.data import load_image_folder
from hredm.recognition.network import build_model
from hredm.recognition.preprocess import Preprocessing
from hredm.recognition.train import evaluate_model, load_checkpoint, save_checkpoint


def main() -> None:
    last, out, val = (Path(a) for a in sys.argv[1:4])
    state = load_checkpoint(last)
    if state.get("ema") is None:
        raise SystemExit(f"{last} keeps no average of the weights")
    config = state["config"]
    model = build_model(config["model"], len(state["class_names"]))
    model.load_state_dict(state["ema"])
    prep = Preprocessing.from_dict(config["preprocessing"])
    _, report = evaluate_model(model, load_image_folder(val, prep.size, dedupe=False), prep, config["bf16"], prep.size)
    epoch = len(state["history"])
    print(f"epoch {epoch}'s average of the weights: accuracy {report.accuracy:.4f}, macro-F1 {report.macro_f1:.4f}")
    checkpoint = {**state, "model": model.state_dict(), "ema": None, "optimizer": None, "weights": "ema"}
    save_checkpoint(out, {**checkpoint, "epoch": epoch, "val_size": prep.size, "val_report": report.to_dict()})


if __name__ == "__main__":
    main()
