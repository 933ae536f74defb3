"""The same sweep on the local process pool and on Ray: wall time of each, and whether they agree.

A small copy-expert sweep (Task B, L-Path1 and L-Path2 from an A expert per seed) is run twice from scratch,
once per backend, with the same number of workers, into fresh directories under ``--out``. Both must give
the same results row for row (each trial is deterministic given its seed on one machine); the wall times
include starting the pool or the Ray instance, the experts, the trials, the references and the figures.
Run (about 5 minutes on a free 2-core machine):

    .venv/bin/python benchmarks/sweep_backends.py --json docs/results/sweep-backends.json
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from curriculum import sweep

CONFIG = {
    "name": "backends (copy expert, reduced)",
    "seeds": [0, 1],
    "eval_episodes": 200,
    "base": {"task": "B", "expert": "A", "expert_steps": 10000, "steps": 10000},
    "grid": {"path": [1, 2]},
}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("runs/sweep-backends"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", type=Path, help="also write the figures here")
    args = p.parse_args()
    config = sweep.SweepConfig.from_dict(CONFIG)
    report = {"config": CONFIG, "workers": args.workers, "backends": {}}
    rows = {}
    for backend in sweep.BACKENDS:
        out = args.out / backend
        shutil.rmtree(out, ignore_errors=True)
        start = time.perf_counter()
        rows[backend] = sweep.run(config, out, backend, args.workers)
        wall = time.perf_counter() - start
        trials = len(config.settings) * len(config.seeds) + len(config.seeds)  # and one expert per seed
        report["backends"][backend] = {"wall_s": round(wall, 1), "trainings": trials}
        print(f"{backend}: {trials} trainings in {wall:.1f} s", flush=True)

    def result(row: dict) -> dict:  # everything but the timing
        return {k: v for k, v in row.items() if k != "wall_s"}

    report["same_results"] = [result(r) for r in rows["local"]] == [result(r) for r in rows["ray"]]
    walls = [report["backends"][b]["wall_s"] for b in ("ray", "local")]
    report["ray_over_local"] = round(walls[0] / walls[1], 3)
    print(json.dumps(report, indent=1))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
