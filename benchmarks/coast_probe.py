"""Can PQN learn Coast from kinematics, and with which reward? PQN from scratch on a mix of Coast's single
envs and Task D's batched worlds (`marine_zoo.mixed_vector_env`), evaluated greedily on both (seeds 0..N-1).

    OUT=docs/results/generalist/coast
    .venv/bin/python benchmarks/coast_probe.py --reward typical --seeds 0 1 2 --out $OUT
    .venv/bin/python benchmarks/coast_probe.py --reward enhanced --seeds 0 1 2 --out $OUT

Writes ``OUT/coast-REWARD-sSEED.json`` per run (skipped where it exists, so a sweep resumes): the budget, the
training time, and each task's success, collision, truncation and efficiency rates with their intervals; then
prints a table of every run in OUT. The discount is the generalist's (0.97).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import torch

import marine_zoo
from agents import DQNAgent, DQNConfig, evaluate
from agents.stats import Estimate, plain
from marine_zoo.fileio import write_json

TASKS = ("Coast", "D")
RATES = ("success_rate", "collision_rate", "truncation_rate", "efficiency")


def probe(reward: str, seed: int, steps: int, worlds: int, episodes: int) -> dict:
    """Train one PQN run on ``worlds`` worlds of each task and evaluate it on each."""
    torch.set_num_threads(1)
    parts = dict.fromkeys(TASKS, worlds)
    envs = marine_zoo.mixed_vector_env(parts, autoreset_mode="same_step", reward=reward)
    config = DQNConfig.pqn().replace(gamma=0.97, num_envs=envs.num_envs)
    agent = DQNAgent(envs.single_observation_space, envs.single_action_space, config, seed=seed, device="cpu")
    start = time.perf_counter()
    agent.learn(envs, steps, progress=False)
    seconds = time.perf_counter() - start
    scores = {}
    for task in TASKS:
        result = evaluate(agent, marine_zoo.OwnShipEnv(task=task, reward=reward), episodes=episodes, seed=0)
        scores[task] = {k: plain(dataclasses.asdict(getattr(result, k))) for k in RATES}
    return {"reward": reward, "seed": seed, "steps": agent.step, "worlds_each": worlds, "gamma": 0.97,
            "train_seconds": round(seconds, 1), "episodes": episodes, "final": scores}  # fmt: skip


def table(out: Path) -> str:
    """Every run in ``out``, and per reward the mean over its seeds with a 95% t interval."""
    runs = [json.loads(p.read_text()) for p in sorted(out.glob("coast-*.json"))]
    header = "| reward | seed | steps | Coast success | Coast truncated | D success | train s |"
    rows = [header, "|---" * 7 + "|"]
    columns = (("Coast", "success_rate"), ("Coast", "truncation_rate"), ("D", "success_rate"))

    def rate(r, task, key):
        return r["final"][task][key]["value"]

    for r in runs:
        cells = " | ".join(f"{rate(r, *c):.3f}" for c in columns)
        rows.append(f"| {r['reward']} | {r['seed']} | {r['steps']:,} | {cells} | {r['train_seconds']:.0f} |")
    for reward in dict.fromkeys(r["reward"] for r in runs):
        mine = [r for r in runs if r["reward"] == reward]
        means = [Estimate.mean([rate(r, *c) for r in mine], 0.0, 1.0) for c in columns]
        cells = " | ".join(f"{m.value:.3f} [{m.lo:.3f}, {m.hi:.3f}]" for m in means)
        rows.append(f"| {reward} | mean of {len(mine)} | | {cells} | |")
    return "\n".join(rows)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reward", default="typical", choices=("typical", "enhanced"))
    parser.add_argument("--seeds", type=int, nargs="*", default=[0], help="none: only print the table of OUT")
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps of all worlds together")
    parser.add_argument("--worlds", type=int, default=16, help="worlds of each task")
    parser.add_argument("--episodes", type=int, default=200, help="evaluation episodes a task")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        path = args.out / f"coast-{args.reward}-s{seed}.json"
        if not path.exists():
            result = probe(args.reward, seed, args.steps, args.worlds, args.episodes)
            write_json(path, result)
    print(table(args.out))


if __name__ == "__main__":
    main()
