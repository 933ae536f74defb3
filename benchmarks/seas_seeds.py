"""One policy's seas over training seeds, and two settings paired by seed: the table of
docs/results/generalist/README.md.

Each file is what ``marine-zoo benchmark seas POLICY --out DIR`` writes (DIR/seas.json), one per training
seed, given in the seeds' order. Per sea: the success per seed (Imazu: cases solved of 22), the mean with its
95% t interval over the seeds, the planner's and straight's; with ``--against``, the first setting minus the
second, paired by seed, with its t interval (docs/case-studies.md's paired intervals). Prints Markdown.

    .venv/bin/python benchmarks/seas_seeds.py docs/results/generalist/seas-enc-s{0,1,2}.json \\
        --against docs/results/generalist/seas-s{0,1,2}.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.stats import mean_interval  # noqa: E402
from benchmarks.common import markdown_table  # noqa: E402
from curriculum.seas import SEAS  # noqa: E402


def score(sea: str, result: dict) -> float:
    """A sea's success of one policy: cases solved for Imazu, per-ship success for Multi, else success."""
    return float(result["solved"] if sea == "Imazu" else result["success"])


def per_seed(files: list[Path]) -> dict[str, list[float]]:
    """Per sea, the policy's score in each file, in the files' order."""
    seas = [json.loads(f.read_text())["seas"] for f in files]
    return {sea: [score(sea, s[sea]["policy"]) for s in seas] for sea in SEAS if all(sea in s for s in seas)}


def _interval(values: list[float], sea: str, difference: bool = False) -> str:
    """The mean and its t interval, clipped to what the score can be (a rate in [0, 1], 0-22 cases)."""
    digits, top = (1, 22.0) if sea == "Imazu" else (3, 1.0)
    mean, lo, hi = mean_interval(values, bounds=(-top if difference else 0.0, top))
    return f"{mean:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def table(files: list[Path], against: list[Path] | None = None) -> str:
    first = json.loads(files[0].read_text())["seas"]
    scores = per_seed(files)
    other = per_seed(against) if against else {}
    if against and len(against) != len(files):
        raise SystemExit(f"--against needs one file per seed: {len(files)} files, {len(against)} against")
    header = ["sea", "per seed", "mean [95% t]", "planner / straight"]
    if against:
        header += ["against: per seed", "paired difference [95% t]"]
    rows = []
    for sea, values in scores.items():
        refs = first[sea]
        digits = 0 if sea == "Imazu" else 3
        references = " / ".join(
            f"{score(sea, refs[who]):.{digits}f}" if who in refs else "-" for who in ("planner", "straight")
        )
        row = [sea, " / ".join(f"{v:.{digits}f}" for v in values), _interval(values, sea), references]
        if against:
            theirs = other[sea]
            row += [" / ".join(f"{v:.{digits}f}" for v in theirs),
                    _interval([a - b for a, b in zip(values, theirs)], sea, difference=True)]  # fmt: skip
        rows.append(row)
    return markdown_table(header, rows)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("files", nargs="+", type=Path, help="seas.json files, one per training seed")
    parser.add_argument(
        "--against", nargs="+", type=Path, help="the other setting's files, the same seeds in order"
    )
    args = parser.parse_args(argv)
    print(table(args.files, args.against))


if __name__ == "__main__":
    main()
