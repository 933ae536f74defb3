"""Multi-ship learning benchmark: ships that learn together on Task D (docs/multi-agent.md).

One process trains one seed: `agents.learn_parallel` with the ``cpu`` preset on Task D with 2 learning
targets (3 ships, each with its own goal edge; ``end_on_own_done=False``), one shared network, one torch
thread. Then the greedy evaluation on seeds 0..episodes-1 beside every ship sailing straight, and the own
ship's policy among the task's scripted traffic (`agents.evaluate_multi_with_references`). Writes
``OUT/LABEL-sSEED.json``: the settings, the training curve (every ``--curve-every`` steps: all-ships and
per-ship success over the last 100 episodes), the evaluation and the wall times. A run whose JSON exists is
skipped; ``--run-dir`` keeps its checkpoint, so a killed run resumes where it stopped.

    # the issue's target: 3 training seeds, one process each
    for s in 0 1 2; do .venv/bin/python benchmarks/multi_agent.py --steps 300000 --seed $s \\
        --out docs/results/multi_agent --run-dir runs/multi_agent & done; wait
    .venv/bin/python benchmarks/multi_agent.py --report docs/results/multi_agent

``--report DIR`` prints the table over seeds (means with 95% t intervals) and checks the target: per-ship
success >= 0.85, all-ships success >= 0.70, and both at least 20 points above every ship sailing straight.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import deque
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import parse_overrides  # noqa: E402  (after the path)

#: the issue's target, over >= 3 training seeds
TARGET = {"per_ship_success": 0.85, "all_ships_success": 0.70, "margin_over_straight": 0.20}


def train_one(args: argparse.Namespace) -> dict:
    import torch

    torch.set_num_threads(1)
    from agents import DQNConfig, ParallelLearner, evaluate_multi_with_references, format_multi_table
    from agents.multi import multi_ship_env

    config = DQNConfig.preset(args.preset).replace(**parse_overrides(args.set))

    def env(k: int = args.learning_targets):
        return multi_ship_env(args.task, k, obs_type=args.obs)

    par = env()
    run_dir = Path(args.run_dir) / f"{args.label}-s{args.seed}" if args.run_dir else None
    if run_dir is not None and (run_dir / "checkpoint.pt").is_file():
        learner = ParallelLearner.load(run_dir, par, device="cpu")
        print(f"resuming {run_dir} at step {learner.step:,}", flush=True)
    else:
        learner = ParallelLearner.create(par, args.share, config, seed=args.seed, device="cpu")
    curve, recent = [], deque(maxlen=100)

    def track(learner, row):  # the training curve: success over the last 100 episodes, sampled
        recent.append((row["success"], row["ship_success"]))
        if learner.step // args.curve_every > (curve[-1][0] // args.curve_every if curve else 0):
            n = len(recent)
            curve.append([learner.step, sum(a for a, _ in recent) / n, sum(s for _, s in recent) / n])

    start = time.perf_counter()
    learner.learn(par, args.steps, run_dir=run_dir, callback=track, progress=args.progress)
    train_seconds = time.perf_counter() - start
    start = time.perf_counter()
    results = evaluate_multi_with_references(learner, env(), args.episodes, seed=0, scripted_env=env(0))
    eval_seconds = time.perf_counter() - start
    print(format_multi_table(results), flush=True)
    if run_dir is not None:
        learner.save_policies(run_dir)
    return {
        **{
            k: getattr(args, k)
            for k in ("label", "task", "learning_targets", "share", "seed", "steps", "obs")
        },
        "preset": args.preset,
        "overrides": parse_overrides(args.set),
        "train_seconds": round(train_seconds, 1),
        "eval_seconds": round(eval_seconds, 1),
        "transitions": {name: n.step for name, n in learner.networks.items()},
        "updates": {name: n.updates for name, n in learner.networks.items()},
        "episodes_trained": learner.episode,
        "curve": curve,  # [step, all-ships success, per-ship success] over the last 100 training episodes
        "evaluation": {name: r.to_dict() for name, r in results.items()},
    }


def report(folder: Path) -> str:
    from agents.stats import mean_interval
    from benchmarks.common import markdown_table

    groups: dict[str, list[dict]] = {}
    for f in sorted(folder.glob("*.json")):
        r = json.loads(f.read_text())
        groups.setdefault(r["label"], []).append(r)
    rows, verdicts = [], []
    for label, runs in groups.items():
        runs.sort(key=lambda r: r["seed"])

        def figure(policy: str, key: str, runs=runs) -> list[float]:
            return [r["evaluation"][policy][key]["value"] for r in runs]

        def cell(values: list[float]) -> str:
            if len(values) < 2:
                return f"{values[0]:.3f}"
            mean, lo, hi = mean_interval(values, bounds=(0.0, 1.0))
            return f"{mean:.3f} [{lo:.3f}, {hi:.3f}]"

        per, every = figure("agent", "per_ship_success"), figure("agent", "all_ships_success")
        per_straight, every_straight = (
            figure("straight", "per_ship_success"),
            figure("straight", "all_ships_success"),
        )
        scripted = figure("agent, scripted traffic", "per_ship_success")
        rows.append([
            label, f"{runs[0]['steps']:,}", " / ".join(str(r["seed"]) for r in runs),
            " / ".join(f"{v:.3f}" for v in per), cell(per),
            " / ".join(f"{v:.3f}" for v in every), cell(every),
            f"{per_straight[0]:.3f}", f"{every_straight[0]:.3f}", cell(scripted),
            cell(figure("agent", "ship_collision_rate")),
            " / ".join(f"{r['train_seconds'] / 60:.0f}" for r in runs),
        ])  # fmt: skip
        m_per, m_every = sum(per) / len(per), sum(every) / len(every)
        gain_per, gain_every = m_per - per_straight[0], m_every - every_straight[0]
        checks = [
            (f"per-ship success {m_per:.3f} >= {TARGET['per_ship_success']}",
             m_per >= TARGET["per_ship_success"]),
            (f"all-ships success {m_every:.3f} >= {TARGET['all_ships_success']}",
             m_every >= TARGET["all_ships_success"]),
            (f"per-ship gain over straight {gain_per:+.3f}", gain_per >= TARGET["margin_over_straight"]),
            (f"all-ships gain over straight {gain_every:+.3f}", gain_every >= TARGET["margin_over_straight"]),
            (f"{len(runs)} training seeds (>= 3)", len(runs) >= 3),
        ]  # fmt: skip
        verdicts.append(f"{label}: " + "; ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in checks))
    header = ["label", "steps", "seeds", "per-ship success per seed", "per-ship mean [95%]",
              "all-ships per seed", "all-ships mean [95%]", "straight per-ship", "straight all-ships",
              "own ship, scripted traffic", "ship-ship collision", "train min"]  # fmt: skip
    return markdown_table(header, rows) + "\n\n" + "\n".join(verdicts)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300_000, help="env steps of training (default 300000)")
    p.add_argument("--seed", type=int, default=0, help="the training seed")
    p.add_argument("--task", default="D")
    p.add_argument("--learning-targets", type=int, default=2)
    p.add_argument("--share", default="all", choices=("all", "own_vs_targets"))
    p.add_argument("--obs", default="kinematics")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--set", nargs="*", default=[], help="DQNConfig overrides, key=value (Python literals)")
    p.add_argument("--label", default="shared")
    p.add_argument("--episodes", type=int, default=500, help="evaluation episodes, seeds 0..N-1")
    p.add_argument("--curve-every", type=int, default=10_000)
    p.add_argument("--out", type=Path, default=Path("docs/results/multi_agent"))
    p.add_argument("--run-dir", help="keep checkpoints under RUN_DIR/LABEL-sSEED (resumable)")
    p.add_argument("--progress", action="store_true", help="show the progress line")
    p.add_argument("--report", type=Path, metavar="DIR", help="print the table of DIR's results and stop")
    args = p.parse_args()
    if args.report:
        print(report(args.report))
        return
    path = args.out / f"{args.label}-s{args.seed}.json"
    if path.is_file():
        print(f"{path} exists: skipped")
        return
    result = train_one(args)
    args.out.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, path)
    e = result["evaluation"]["agent"]
    per, every = e["per_ship_success"]["value"], e["all_ships_success"]["value"]
    print(f"{path}: per-ship {per:.3f}, all ships {every:.3f}, train {result['train_seconds']:.0f} s")


if __name__ == "__main__":
    main()
