"""The default curriculum over several seeds: per-stage success beside the references, and transfer
against scratch with 95% intervals over the seeds.

Each run directory comes from ``marine-zoo curriculum run CONFIG --seed S --out DIR`` with
``scratch_baseline = true``. Prints Markdown and, with ``--out``, copies each run's summary.json and
writes the transfer reports as JSON there (small files, for docs/results/). Run:

    .venv/bin/python benchmarks/curriculum_seeds.py runs/curriculum-s0 runs/curriculum-s1 runs/curriculum-s2
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents.stats import difference_interval, mean_interval  # noqa: E402
from agents.transfer_metrics import curve_from_metrics, transfer_report  # noqa: E402
from benchmarks.common import markdown_table  # noqa: E402


def interval(values: list[float]) -> str:
    mean, lo, hi = mean_interval(values, bounds=(0.0, 1.0))  # success rates
    return f"{mean:.3f} [{lo:.3f}, {hi:.3f}]"


def successes(records: list[dict], policy: str) -> list[float]:
    return [r["evaluation"][policy]["success_rate"]["value"] for r in records]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, help="copy summaries and write transfer.json here")
    args = p.parse_args()
    states = [json.loads((d / "state.json").read_text())["stages"] for d in args.runs]
    tasks = list(states[0])
    rows, reports = [], {}
    for task in tasks:
        recs = [s[task] for s in states]
        agent = successes(recs, "agent")
        stage = recs[0]["stage"]
        row = [
            task, stage["expert"] or "-", {1: "L-Path1", 2: "L-Path2", 3: "L-Path3"}[stage["path"]],
            f"{recs[0]['steps']:,}", " / ".join(f"{v:.3f}" for v in agent), interval(agent),
            interval(successes(recs, "straight")), interval(successes(recs, "planner")),
            " / ".join(f"{r['collapse']:+.3f}" for r in recs),
            " / ".join("yes" if r["mastered"] else "no" for r in recs),
        ]  # fmt: skip
        if all("baseline" in r for r in recs):
            scratch = [r["baseline"]["evaluation"]["agent"]["success_rate"]["value"] for r in recs]
            d, lo, hi = difference_interval(agent, scratch)
            row += [interval(scratch), f"{d:+.3f} [{lo:+.3f}, {hi:+.3f}]"]
            stage_dirs = [d / "stages" / task for d in args.runs]
            reports[task] = transfer_report(
                [curve_from_metrics(s) for s in stage_dirs],
                [curve_from_metrics(s.parent / f"{task}-scratch") for s in stage_dirs],
                threshold=0.9,
            )
        else:
            row += ["-", "-"]
        rows.append(row)
    header = ["task", "expert", "path", "steps", "success per seed", "mean [95% over seeds]", "straight",
              "planner", "collapse", "mastered", "scratch", "transfer - scratch"]  # fmt: skip
    print(markdown_table(header, rows))
    for task, report in reports.items():
        print(
            f"\n### {task}: transfer against scratch (training curves, success over the last 100 episodes)\n"
        )
        print(report.table())
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        for d in args.runs:
            shutil.copy(d / "summary.json", args.out / f"summary-{d.name}.json")
        (args.out / "transfer.json").write_text(
            json.dumps({t: r.to_dict() for t, r in reports.items()}, indent=1)
        )


if __name__ == "__main__":
    main()
