"""The cpu preset on standard Gymnasium tasks outside marine-zoo: it must learn them too.

Trains ``DQNConfig.cpu()`` unchanged (mirror augmentation does nothing here: these envs declare no
symmetry) and evaluates 100 greedy episodes, beside a random policy on the same seeds. Run:

    .venv/bin/python benchmarks/generality.py --env CartPole-v1 --steps 50000 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agents import DQNAgent, DQNConfig, RandomPolicy  # noqa: E402


def mean_return(policy, env, episodes: int, seed: int) -> float:
    total = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done, ret = False, 0.0
        while not done:
            obs, r, terminated, truncated, _ = env.step(policy.predict(obs, deterministic=True))
            ret += float(r)
            done = terminated or truncated
        total.append(ret)
    return float(np.mean(total))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="CartPole-v1")
    p.add_argument("--steps", type=int, default=50_000)
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--out", type=Path, help="write the results as JSON here")
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = []
    for seed in args.seeds:
        env = gym.make(args.env)
        agent = DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu(), seed=seed, device="cpu")
        agent.learn(env, args.steps, progress=False)
        learned = mean_return(agent, gym.make(args.env), args.episodes, 0)
        rows.append({"seed": seed, "return": learned})
        print(
            f"{args.env} seed {seed}: mean greedy return {learned:.1f} over {args.episodes} episodes",
            flush=True,
        )
    random = mean_return(
        RandomPolicy(gym.make(args.env).action_space, 0), gym.make(args.env), args.episodes, 0
    )
    print(f"{args.env} random policy: {random:.1f}")
    if args.out:
        args.out.write_text(
            json.dumps({"env": args.env, "steps": args.steps, "runs": rows, "random": random})
        )


if __name__ == "__main__":
    main()
