"""Are the planner's failures avoidable? An exhaustive search over the first actions of each failed start.

For every evaluation episode the planner fails, every sequence of the first ``--prefix`` actions (7^prefix
of them, then steering towards the goal edge) is simulated with the planner's own world model; if none
reaches the goal, no policy avoids that start. Run:

    .venv/bin/python benchmarks/planner_check.py DLarge --episodes 500
"""

from __future__ import annotations

import argparse
import itertools

import gymnasium as gym
import numpy as np

import marine_zoo  # noqa: F401  (registers the ids)
from agents.planner import FAIL_COST, PlannerPolicy


def failures(env, planner, episodes: int, seed: int) -> list[tuple[int, str, int]]:
    out = []
    for s in range(seed, seed + episodes):
        obs, _ = env.reset(seed=s)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(planner.predict(obs))
            done = terminated or truncated
        if info["event"] != "goal":
            out.append((s, info["event"], info["steps"]))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("task")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--prefix", type=int, default=6, help="actions searched exhaustively (default: 6)")
    args = p.parse_args()
    env = gym.make(f"marine_zoo/Task{args.task}-v0")
    failed = failures(env, PlannerPolicy(env), args.episodes, args.seed)
    print(f"Task {args.task}: the planner fails {len(failed)} of {args.episodes} episodes")
    search = PlannerPolicy(env, horizon=50)
    prefixes = np.array(list(itertools.product(range(7), repeat=args.prefix)))
    search.plans = np.full((len(prefixes), search.horizon), -1, np.int64)
    search.plans[:, : args.prefix] = prefixes
    for s, event, steps in failed:
        env.reset(seed=s)
        snap = env.unwrapped.snapshot()
        costs = search.costs(snap, snap.ships[0])
        verdict = "unavoidable" if costs.min() >= FAIL_COST / 2 else "AVOIDABLE"
        print(f"  seed {s}: {event} at step {steps}; {len(prefixes):,} action prefixes: {verdict}")


if __name__ == "__main__":
    main()
