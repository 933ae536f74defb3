"""The `random` and `straight` reference policies on every task, on DESIGN's evaluation seeds.

A learned policy is only interesting where it beats these. Run:

    .venv/bin/python benchmarks/reference_policies.py --episodes 500
"""

from __future__ import annotations

import argparse

import gymnasium as gym

import marine_zoo
from agents.evaluation import evaluate, format_table
from agents.policies import reference_policies


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", default=",".join(marine_zoo.TASKS))
    args = parser.parse_args()
    for task in args.tasks.split(","):
        env = gym.make(f"marine_zoo/Task{task}-v0")
        results = {
            name: evaluate(policy, env, args.episodes, args.seed)
            for name, policy in reference_policies(env.action_space, args.seed).items()
        }
        print(f"## Task {task} {marine_zoo.TASKS[task].features}\n\n{format_table(results)}\n", flush=True)


if __name__ == "__main__":
    main()
