"""One policy on every sea it can observe (issue 27, "One policy for every sea"): the paper's tasks A-D, their
Large twins, Coast, an empty sea, the 22 Imazu situations and Task D with learning targets, the policy
sailing every learning ship. Writes OUT/every-sea.json and prints the table; the target is >= 0.95 on each.

    .venv/bin/python benchmarks/every_sea.py zoo:D --episodes 200 --out docs/results/generalist/zoo-D
    .venv/bin/python benchmarks/every_sea.py runs/generalist-s0 --seas A,D,Imazu

POLICY is a checkpoint file, a run directory (a curriculum run's final stage is its last policy) or
``zoo:NAME``. Each sea's score is its success rate:

| sea | what is played | success |
|---|---|---|
| A-D, ALarge-DLarge, Coast | the evaluation protocol (`agents.evaluate`), seeds 0..episodes-1 | goal reached |
| Empty | `TaskSpec("Empty")`: no obstacle, no target, the tasks' start and goal | goal reached |
| Imazu | the 22 cases once each (`marine-zoo benchmark imazu`'s episodes, constant traffic) | cases solved / 22 |
| Multi | Task D, its 2 targets learning ships sailed by the policy (`agents.multi.multi_ship_env`) | per-ship success |

Beside the policy on every sea but Multi: the planner and straight on the same episodes (Multi: every ship
sailing straight), so a score reads against what a privileged search and doing nothing achieve.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

SEAS = ("A", "B", "C", "D", "ALarge", "BLarge", "CLarge", "DLarge", "Coast", "Empty", "Imazu", "Multi")
TARGET = 0.95


def sea_spec(sea: str):
    """The task a sea is played on: a name the env knows, or the empty sea's TaskSpec."""
    from marine_zoo.spec import TaskSpec

    return TaskSpec("Empty") if sea == "Empty" else sea


def protocol(policy, sea: str, env_kwargs: dict, episodes: int) -> dict:
    """The evaluation protocol on one task, the planner and straight beside it on the same seeds."""
    from agents.evaluation import evaluate_with_references
    from marine_zoo import OwnShipEnv

    env = OwnShipEnv(task=sea_spec(sea), **env_kwargs)
    results = evaluate_with_references(policy, env, episodes, seed=0, name="policy")
    return {name: _scores(r) for name, r in results.items() if name != "random"}


def imazu(policy, env_kwargs: dict) -> dict:
    """The 22 Imazu cases, one greedy episode each (the benchmark's), for the policy, planner and straight."""
    from curriculum.commands.benchmark import play
    from marine_zoo.scenarios import IMAZU_CASES, imazu as imazu_case

    out = {}
    for name, agent in (("policy", policy), ("planner", None), ("straight", None)):
        args = argparse.Namespace(policy=name, seed=0)
        kwargs = {**env_kwargs, "task": "Imazu"}
        ends = [play(imazu_case(c), agent, args, kwargs, None, c, f"Imazu case {c}")["event"]
                for c in IMAZU_CASES]  # fmt: skip
        solved = [c for c, e in zip(IMAZU_CASES, ends) if e == "goal"]
        out[name] = {"success": len(solved) / len(ends), "solved": len(solved), "cases": len(ends),
                     "failed": {c: e for c, e in zip(IMAZU_CASES, ends) if e != "goal"}}  # fmt: skip
    return out


def multi(policy, env_kwargs: dict, episodes: int) -> dict:
    """Task D with 2 learning targets, every ship sailed by the policy, beside every ship sailing straight."""
    from agents.multi import multi_ship_env
    from agents.multi_evaluation import evaluate_multi_with_references

    env = multi_ship_env("D", 2, **env_kwargs)
    results = evaluate_multi_with_references(policy, env, episodes, seed=0, name="policy")
    return {name: {"success": r.per_ship_success.value, "lo": r.per_ship_success.lo,
                   "hi": r.per_ship_success.hi, "all_ships": r.all_ships_success.value}
            for name, r in results.items()}  # fmt: skip


def _scores(result) -> dict:
    s = result.success_rate
    return {"success": s.value, "lo": s.lo, "hi": s.hi, "efficiency": result.efficiency.value}


def every_sea(policy, env_kwargs: dict, seas=SEAS, episodes: int = 200, progress=print) -> dict:
    """{sea: {"policy": {...}, reference: {...}}, ...} for the seas asked (module docstring)."""
    results = {}
    for sea in seas:
        started = time.monotonic()
        if sea == "Imazu":
            results[sea] = imazu(policy, env_kwargs)
        elif sea == "Multi":
            results[sea] = multi(policy, env_kwargs, episodes)
        else:
            results[sea] = protocol(policy, sea, env_kwargs, episodes)
        progress(f"{sea}: {results[sea]['policy']['success']:.3f} ({time.monotonic() - started:.0f} s)")
    return results


def format_table(results: dict) -> str:
    lines = ["| sea | policy | planner | straight | >= 0.95 |", "|---|---|---|---|---|"]
    for sea, r in results.items():
        cells = []
        for name in ("policy", "planner", "straight"):
            x = r.get(name)
            if x is None:
                cells.append("")
            elif sea == "Imazu":
                cells.append(f"{x['solved']}/{x['cases']}")
            else:
                cells.append(f"{x['success']:.3f} [{x['lo']:.3f}, {x['hi']:.3f}]")
        ok = "yes" if r["policy"]["success"] >= TARGET else "**no**"
        lines.append(f"| {sea} | " + " | ".join(cells) + f" | {ok} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from agents import DQNAgent
    from curriculum.commands import checkpoint_argument
    from marine_zoo import OwnShipEnv
    from marine_zoo.fileio import write_json
    from marine_zoo.validation import check_choice

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", help="a checkpoint file, run directory or zoo:NAME")
    p.add_argument("--seas", default=",".join(SEAS), help=f"comma-separated, of {', '.join(SEAS)}")
    p.add_argument("--episodes", type=int, default=200, help="episodes per sea (Imazu: its 22 cases)")
    p.add_argument("--out", type=Path, default=None, help="write OUT/every-sea.json")
    args = p.parse_args(argv)
    seas = [s.strip() for s in args.seas.split(",")]
    for s in seas:
        check_choice("--seas sea", s, SEAS)
    import torch

    torch.set_num_threads(1)
    checkpoint = checkpoint_argument(args.policy, "POLICY")
    trained = checkpoint.trained
    env_kwargs = {"obs_type": trained.get("obs", "kinematics"), "reward": trained.get("reward", "typical")}
    policy = DQNAgent.load(checkpoint.path, env=OwnShipEnv(task="D", **env_kwargs), device="cpu")
    results = every_sea(policy, env_kwargs, seas, args.episodes)
    print(f"\n{args.policy} on every sea ({args.episodes} episodes a sea; Imazu: its 22 cases)\n")
    print(format_table(results))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        write_json(args.out / "every-sea.json", {"policy": args.policy, "episodes": args.episodes,
                                                  "target": TARGET, "seas": results})  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
