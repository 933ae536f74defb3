"""One policy on every sea it can observe (issue 27, "One policy for every sea"): the paper's tasks A-D, their
Large twins, Coast, an empty sea, the 22 Imazu situations and Task D with learning targets, the policy
sailing every learning ship. ``marine-zoo benchmark seas POLICY`` prints the table and writes
DIR/seas.json; the target is >= 0.95 on each, and every one of Imazu's 22 cases.

    marine-zoo benchmark seas zoo:generalist --episodes 500 --out seas
    marine-zoo benchmark seas runs/gen/stages/DLarge --seas A,D,Imazu

Each sea's score is its success rate:

| sea | what is played | success |
|---|---|---|
| A-D, ALarge-DLarge, Coast | the evaluation protocol (`agents.evaluate`), seeds 0..episodes-1 | goal |
| Empty | open water (`BENCHMARK_TASKS["Empty"]`): no obstacle or target, the tasks' start and goal | goal |
| Imazu | the 22 cases once each (`marine-zoo benchmark imazu`'s episodes, constant traffic) | cases solved |
| Multi | Task D, its 2 targets learning ships, every ship sailed by the policy (`multi_ship_env`) | a ship |

Beside the policy on every sea but Multi: the planner and straight on the same episodes (Multi: every ship
sailing straight), so a score reads against what a privileged search and doing nothing achieve. The zoo's
generalist documents its scores (agents/zoo/zoo.json, ``seas``), and ``marine-zoo zoo`` prints them.
"""

from __future__ import annotations

import argparse
import time

SEAS = ("A", "B", "C", "D", "ALarge", "BLarge", "CLarge", "DLarge", "Coast", "Empty", "Imazu", "Multi")
#: the success a generalist must reach on every sea (issue 27), and on Imazu all of its cases
TARGET = 0.95


def meets_target(sea: str, scores: dict) -> bool:
    return scores["solved"] == scores["cases"] if sea == "Imazu" else scores["success"] >= TARGET


def protocol(policy, sea: str, env_kwargs: dict, episodes: int) -> dict:
    """The evaluation protocol on one task, the planner and straight beside it on the same seeds."""
    from agents.evaluation import evaluate_with_references
    from marine_zoo import OwnShipEnv

    env = OwnShipEnv(task=sea, **env_kwargs)
    results = evaluate_with_references(policy, env, episodes, seed=0, name="policy")
    return {name: _scores(r) for name, r in results.items() if name != "random"}


def imazu(policy, env_kwargs: dict) -> dict:
    """The 22 Imazu cases, one greedy episode each (the benchmark's), for the policy, planner and straight."""
    from curriculum.judged_episode import play
    from marine_zoo.scenarios import IMAZU_CASES
    from marine_zoo.scenarios import imazu as imazu_case

    out = {}
    kwargs = {**env_kwargs, "task": "Imazu"}
    for name, who in (("policy", policy), ("planner", "planner"), ("straight", "straight")):
        ends = [play(imazu_case(c), who, kwargs)["event"] for c in IMAZU_CASES]
        solved = [c for c, e in zip(IMAZU_CASES, ends) if e == "goal"]
        out[name] = {"success": len(solved) / len(ends), "solved": len(solved), "cases": len(ends),
                     "failed": {c: e for c, e in zip(IMAZU_CASES, ends) if e != "goal"}}  # fmt: skip
    return out


def multi(policy, env_kwargs: dict, episodes: int, learning_targets: int = 2) -> dict:
    """Task D with ``learning_targets`` of its targets learning ships, every ship sailed by the policy, beside
    every ship sailing straight: per name the per-ship success with its interval and all-ships success."""
    from agents.multi import multi_ship_env
    from agents.multi_evaluation import evaluate_multi_with_references

    env = multi_ship_env("D", learning_targets, **env_kwargs)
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
    lines = ["| sea | policy | planner | straight | target met (>= 0.95; Imazu 22/22) |",
             "|---|---|---|---|---|"]
    # in SEAS' order (a results dict read back from JSON has its keys sorted)
    for sea, r in sorted(results.items(), key=lambda item: SEAS.index(item[0])):
        cells = []
        for name in ("policy", "planner", "straight"):
            x = r.get(name)
            if x is None:
                cells.append("")
            elif sea == "Imazu":
                cells.append(f"{x['solved']}/{x['cases']}")
            else:
                cells.append(f"{x['success']:.3f} [{x['lo']:.3f}, {x['hi']:.3f}]")
        ok = "yes" if meets_target(sea, r["policy"]) else "**no**"
        lines.append(f"| {sea} | " + " | ".join(cells) + f" | {ok} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """``marine-zoo benchmark seas``: the table, and DIR/seas.json with every sea's scores."""
    import torch

    from agents import DQNAgent
    from curriculum.commands import checkpoint_argument
    from marine_zoo import OwnShipEnv
    from marine_zoo.fileio import write_json
    from marine_zoo.validation import check_choice

    seas = [s.strip() for s in args.seas.split(",")]
    for s in seas:
        check_choice("--seas sea", s, SEAS)
    checkpoint = checkpoint_argument(args.policy, "POLICY")
    trained = checkpoint.trained
    env_kwargs = {"obs_type": args.obs or trained.get("obs", "kinematics"),
                  "reward": trained.get("reward", "typical")}  # fmt: skip
    torch.set_num_threads(1)
    policy = DQNAgent.load(checkpoint.path, env=OwnShipEnv(task="D", **env_kwargs), device="cpu")
    results = every_sea(policy, env_kwargs, seas, args.episodes)
    print(f"\n{args.policy} on every sea ({args.episodes} episodes a sea; Imazu: its 22 cases)\n")
    print(format_table(results))
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "seas.json", {"policy": args.policy, "episodes": args.episodes, "target": TARGET,
                                        "seas": results})  # fmt: skip
    print(f"\nwrote {args.out / 'seas.json'}")
    return 0
