"""What pocketsphinx's check changes: the classifier alone against ``net+sphinx``, from one saved run.

``benchmarks/voice_consent.py --judges net --save samples.csv`` keeps, for every sample, what was heard and the
words pocketsphinx decoded. Under ``net+sphinx`` a yes of the classifier stands only where those words agree (none,
"yes", or one word pocketsphinx often hears a yes as) or the classifier is surer than ``--sure-yes`` (each value
given is counted) and pocketsphinx heard no rival: ``voice.sphinx_allows_yes``, the rule ``YesNoRecognizer.hear``
applies. This counts, on the same samples, the yeses and false accepts each rule keeps, without decoding
everything again. A sample of several utterances (saved joined by "|") is a yes where one of them was heard as yes
and its own words agree.

Run: .venv/bin/python benchmarks/voice_judges.py samples.csv [more.csv ...] [--sure-yes P ...]
"""

from __future__ import annotations

import argparse
import csv

from hredm.interaction.voice import VoiceSettings, sphinx_allows_yes


def yes_under_both(row: dict[str, str], sure_yes: float) -> bool:
    """The row's sample is a yes under ``net+sphinx``: one utterance the classifier took for yes, and pocketsphinx's
    words let it stand (the saved probability is the sample's highest: exact for one utterance)."""
    heard, words = row["heard"].split("|"), row["words"].split("|")
    p_yes = float(row["p_yes"]) if row["p_yes"] else 0.0
    return any(h == "yes" and sphinx_allows_yes(w, p_yes, sure_yes) for h, w in zip(heard, words, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("csv", nargs="+", help="CSVs written by voice_consent.py --save (judges net)")
    parser.add_argument("--sure-yes", type=float, nargs="+", default=[1.0, VoiceSettings.sure_yes])
    args = parser.parse_args()
    for path in args.csv:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        yes = [r for r in rows if r["truth"] == "yes"]
        accepted = [r for r in rows if r["truth"] != "yes" and "yes" in r["heard"].split("|")]
        others = len(rows) - len(yes)
        print(f"{path}: {len(yes)} yes samples, {others} others")
        recall = sum("yes" in r["heard"].split("|") for r in yes)
        print(f"  net                        yes {recall / len(yes):.3f} ({recall})  false accepts "
              f"{len(accepted) / others:.4f} ({len(accepted)})")  # fmt: skip
        for sure in args.sure_yes:
            kept = [r for r in accepted if yes_under_both(r, sure)]
            both = sum(yes_under_both(r, sure) for r in yes)
            print(
                f"  net+sphinx, sure yes {sure:<5g} yes {both / len(yes):.3f} ({both})  false accepts "
                f"{len(kept) / others:.4f} ({len(kept)}): {', '.join(sorted({r['text'] for r in kept})) or 'none'}"
            )


if __name__ == "__main__":
    main()
