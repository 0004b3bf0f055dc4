"""What pocketsphinx's check would change: the classifier alone against ``net+sphinx``, from one saved run.

``benchmarks/voice_consent.py --save samples.csv`` (with the default judges, ``net``) keeps, for every sample,
what was heard and the words pocketsphinx decoded. Under ``net+sphinx`` a yes of the classifier stands only where
those words agree (none, "yes", or one word pocketsphinx often hears a yes as: ``voice.YES_LIKE``), as
``YesNoRecognizer.hear`` rules. This counts, on the same samples, the yeses and false accepts each rule keeps, so
the two are compared without decoding everything twice. A sample of several utterances (saved joined by "|") is
a yes where one of them was heard as yes and its own words agree.

Run: .venv/bin/python benchmarks/voice_judges.py samples.csv [more.csv ...]
"""

from __future__ import annotations

import argparse
import csv

from hredm.interaction.voice import FILLERS, YES_LIKE


def sphinx_agrees(words: str) -> bool:
    """pocketsphinx's best path allows a yes: no word, "yes", or one yes-like word (noise models aside)."""
    spoken = [w for w in words.split() if w not in FILLERS]
    return not spoken or spoken == ["yes"] or (len(spoken) == 1 and spoken[0] in YES_LIKE)


def yes_under_both(row: dict[str, str]) -> bool:
    """The row's sample is a yes under ``net+sphinx``: one utterance the classifier took for yes, its words agreeing."""
    heard, words = row["heard"].split("|"), row["words"].split("|")
    return any(h == "yes" and sphinx_agrees(w) for h, w in zip(heard, words, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("csv", nargs="+", help="CSVs written by voice_consent.py --save (judges net)")
    args = parser.parse_args()
    for path in args.csv:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
        yes = [r for r in rows if r["truth"] == "yes"]
        accepted = [r for r in rows if r["truth"] != "yes" and "yes" in r["heard"].split("|")]
        kept = [r for r in accepted if yes_under_both(r)]
        print(f"{path}: {len(yes)} yes samples, {len(rows) - len(yes)} others")
        print(f"  net         yes {sum('yes' in r['heard'].split('|') for r in yes)}  false accepts {len(accepted)}")
        both = sum(yes_under_both(r) for r in yes)
        print(f"  net+sphinx  yes {both}  false accepts {len(kept)}")
        dropped = sorted({r["text"] for r in accepted if r not in kept})
        print(f"  false accepts the check would drop: {', '.join(dropped) or 'none'}")


if __name__ == "__main__":
    main()
