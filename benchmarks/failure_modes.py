"""Where a trained own ship still fails: the event, the step, and whether the ship it hit had just bounced.

For each checkpoint, plays the protocol's greedy episodes (seeds 0..N-1) and counts the failures by event,
their median step, how many came in the first 8 steps, and how many collisions were with a target ship that
reflected off the boundary in the 8 steps before (TCPA/DCPA in the observation assume straight motion).
It also says how the ship steers: the share of steps on the one full-speed action (straight ahead; every
turn is at half speed, so a ship that weaves reaches the goal later and spends longer among the targets),
the turn reversals an episode (a turn to one side after the last turn to the other), the mean goal time, and
the median spread of the Q-values over the actions (how much the network thinks the choice matters; the
reward scale's units).
Run:

    .venv/bin/python benchmarks/failure_modes.py runs/agents/cpu-D-s0.pt --task D --episodes 500
    .venv/bin/python benchmarks/failure_modes.py runs/pixels/stages/D/final.pt --task D --obs pixels
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import torch

import marine_zoo  # noqa: F401  (registers the ids)
from agents import DQNAgent
from marine_zoo.spec import ACTIONS

RECENT = 8


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoints", nargs="+")
    p.add_argument("--task", default="D")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--obs", default="kinematics", help="what the checkpoints observe (default: kinematics)")
    args = p.parse_args()
    torch.set_num_threads(1)
    env = gym.make(f"marine_zoo/Task{args.task}-v0", obs_type=args.obs)
    for path in args.checkpoints:
        agent = DQNAgent.load(path, env=env, device="cpu")
        failures, steps_taken, straight, reversals, goal_times, spreads = [], 0, 0, 0, [], []
        for seed in range(args.episodes):
            obs, _ = env.reset(seed=seed)
            headings, done, side = [], False, 0
            while not done:
                headings.append([s.heading for s in env.unwrapped.snapshot().ships])
                q = agent.q_values(agent.inputs([obs]))[0]
                action = int(q.argmax())  # what agent.predict(obs) plays
                spreads.append(float(q.max() - q.min()))
                turn = int(np.sign(ACTIONS[action, 1]))
                straight += turn == 0
                reversals += turn != 0 and side != 0 and turn != side
                side = turn or side
                steps_taken += 1
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            if info["event"] == "goal":
                goal_times.append(info["steps"])
            else:
                hit = info["hit"] or ""
                ship = int(hit.split("_")[1]) + 1 if hit.startswith("target") else None
                turned = ship is not None and np.ptp([h[ship] for h in headings[-RECENT:]]) > 1e-9
                failures.append((info["event"], info["steps"], turned))
        events = {e: sum(f[0] == e for f in failures) for e in ("collision", "out_of_bounds", "truncated")}
        steps = [f[1] for f in failures]
        median = np.median(steps) if steps else float("nan")
        early, bounced = sum(s <= RECENT for s in steps), sum(f[2] for f in failures)
        print(
            f"{path}: {len(failures)} failures in {args.episodes} episodes {events}; "
            f"median step {median:.0f}; "
            f"{early} in the first {RECENT} steps; {bounced} with a target that bounced in the last {RECENT}"
        )
        goal_time = np.mean(goal_times) if goal_times else float("nan")
        print(
            f"{path}: straight ahead on {straight / steps_taken:.1%} of {steps_taken} steps; "
            f"{reversals / args.episodes:.2f} turn reversals an episode; goal time {goal_time:.1f}; "
            f"median spread of its Q-values over the actions {np.median(spreads):.3f}"
        )


if __name__ == "__main__":
    main()
