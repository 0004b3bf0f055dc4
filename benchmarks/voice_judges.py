"""What the decision rule changes, replayed from one saved run: pocketsphinx's check, and the yes threshold.

``benchmarks/voice_consent.py --judges net --save samples.csv`` keeps, for every sample, what was heard and the
words pocketsphinx decoded. Under ``net+sphinx`` a yes of the classifier stands only where those words agree (none,
"yes", or one word pocketsphinx often hears a yes as) or the classifier is surer than ``--sure-yes`` (each value
given is counted) and pocketsphinx heard no rival: ``voice.sphinx_allows_yes``, the rule ``YesNoRecognizer.hear``
applies. This counts, on the same samples, the yeses and false accepts each rule keeps, without decoding
everything again. A sample of several utterances (saved joined by "|") is a yes where one of them was heard as yes
and its own words agree (the saved probability is the sample's highest: exact for one utterance).

``--yes-threshold`` also counts each rule at these thresholds of the classifier's p(yes) (each one, with each sure
yes). Only thresholds at or above the one the run was saved with can be replayed: save the run with a copy of the
model whose threshold is lower (``hredm voice threshold``). Choose a threshold on the voices thresholds are chosen
on (``--half held``), never on the test halves.

Run: .venv/bin/python benchmarks/voice_judges.py samples.csv [more.csv ...] [--sure-yes P ...]
     [--yes-threshold T ...]
"""

from __future__ import annotations

import argparse
import csv
import sys

from hredm.voice.hearing import VoiceSettings, sphinx_allows_yes


def p_yes(row: dict[str, str]) -> float:
    return float(row["p_yes"]) if row["p_yes"] else 0.0


def yes_under_both(row: dict[str, str], sure_yes: float, threshold: float = 0.0) -> bool:
    """The row's sample is a yes under ``net+sphinx``: one utterance the classifier took for yes (at ``threshold``
    or above), and pocketsphinx's words let it stand."""
    heard, words = row["heard"].split("|"), row["words"].split("|")
    p = p_yes(row)
    return p >= threshold and any(
        h == "yes" and sphinx_allows_yes(w, p, sure_yes) for h, w in zip(heard, words, strict=True)
    )


def yes_by_net(row: dict[str, str], threshold: float = 0.0) -> bool:
    return "yes" in row["heard"].split("|") and p_yes(row) >= threshold


def saved_threshold(rows: list[dict[str, str]]) -> float:
    """The model's yes threshold the run was saved with (for runs saved before it was kept, the lowest p(yes)
    taken for a yes: the threshold was at most that, and replays below it are refused)."""
    if rows and rows[0].get("yes_threshold"):
        return float(rows[0]["yes_threshold"])
    return min((p_yes(r) for r in rows if "yes" in r["heard"].split("|")), default=1.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("csv", nargs="+", help="CSVs written by voice_consent.py --save (judges net)")
    parser.add_argument("--sure-yes", type=float, nargs="+", default=[1.0, VoiceSettings.sure_yes])
    parser.add_argument("--yes-threshold", type=float, nargs="+", default=[0.0],
                        help="the classifier's yes thresholds to count (0: the run's own)")  # fmt: skip
    args = parser.parse_args()
    for path in args.csv:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        lowest = saved_threshold(rows)
        if any(0 < t < lowest - 1e-6 for t in args.yes_threshold):
            sys.exit(f"{path}: saved with a yes threshold of {lowest:.4f}: lower ones cannot be replayed; save the "
                     "run with a copy of the model whose threshold is lower (hredm voice threshold)")  # fmt: skip
        yes = [r for r in rows if r["truth"] == "yes"]
        others = [r for r in rows if r["truth"] != "yes"]
        print(f"{path}: {len(yes)} yes samples, {len(others)} others")
        for t in args.yes_threshold:
            name = "" if t == 0 else f"threshold {t:<6g} "
            recall = sum(yes_by_net(r, t) for r in yes)
            accepted = [r for r in others if yes_by_net(r, t)]
            print(f"  {name}net                        yes {recall / len(yes):.3f} ({recall})  false accepts "
                  f"{len(accepted) / len(others):.4f} ({len(accepted)})")  # fmt: skip
            for sure in args.sure_yes:
                kept = [r for r in accepted if yes_under_both(r, sure, t)]
                both = sum(yes_under_both(r, sure, t) for r in yes)
                print(
                    f"  {name}net+sphinx, sure yes {sure:<5g} yes {both / len(yes):.3f} ({both})  false accepts "
                    f"{len(kept) / len(others):.4f} ({len(kept)}): "
                    f"{', '.join(sorted({r['text'] for r in kept})) or 'none'}"
                )


if __name__ == "__main__":
    main()
