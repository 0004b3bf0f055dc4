"""Two word models on the same voice samples: the yeses and false accepts of each, the samples only one gets
right, and McNemar's exact test of whether the difference is more than chance (the rule for shipping new weights).

Both CSVs come from ``benchmarks/voice_consent.py --save`` with the same arguments and seed (so the same samples,
in the same order), one with ``--model`` and one without (or with another ``--model``).

Run: .venv/bin/python benchmarks/voice_paired.py BASELINE.csv MODEL.csv
"""

from __future__ import annotations

import argparse
import csv
import sys

from scipy.stats import binomtest


def load(path: str) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def said_yes(row: dict[str, str]) -> bool:
    return "yes" in row["heard"].split("|")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", help="voice_consent.py --save of the baseline")
    parser.add_argument("model", help="the same run with the model compared")
    args = parser.parse_args()
    old, new = load(args.baseline), load(args.model)
    key = ("truth", "text", "voice", "speed", "pitch", "noise", "snr")
    if len(old) != len(new) or any([a[k] for k in key] != [b[k] for k in key] for a, b in zip(old, new, strict=True)):
        sys.exit("the two runs are not of the same samples: run voice_consent.py with the same arguments and seed")
    pairs = list(zip(old, new, strict=True))
    for name, wanted in (("yes recognised", True), ("false accept", False)):
        chosen = [(said_yes(a), said_yes(b)) for a, b in pairs if (a["truth"] == "yes") == wanted]
        n = len(chosen)
        k_old, k_new = sum(a for a, _ in chosen), sum(b for _, b in chosen)
        only_new, only_old = sum(b and not a for a, b in chosen), sum(a and not b for a, b in chosen)
        p = binomtest(only_new, only_new + only_old).pvalue if only_new + only_old else 1.0
        print(f"{name} ({n} samples): baseline {k_old / n:.4f} ({k_old}), model {k_new / n:.4f} ({k_new})")
        print(f"  yes only with the model {only_new}, only with the baseline {only_old}; McNemar exact p = {p:.3g}")
    levels = sorted({a["snr"] for a, _ in pairs if a["truth"] == "yes"}, key=lambda s: -float(s) if s else -1e9)
    for snr in levels:
        rows = [(a, b) for a, b in pairs if a["truth"] == "yes" and a["snr"] == snr]
        name = "no noise" if snr == "" else f"{snr} dB SNR"
        old_k, new_k = sum(said_yes(a) for a, _ in rows), sum(said_yes(b) for _, b in rows)
        print(f"  yes, {name:12s} baseline {old_k / len(rows):.3f}, model {new_k / len(rows):.3f} (of {len(rows)})")


if __name__ == "__main__":
    main()
