"""A fixed workload for instruction counters: N random-action steps of the single own-ship env on Task D.

    valgrind --tool=callgrind --callgrind-out-file=/dev/null .venv/bin/python benchmarks/fixed_steps.py 5000

Run it with N = 0 too and subtract: what is left is N steps' instructions, the same count whatever else the
machine does (docs/benchmarks.md, "The single env after the rules went back to plain floats").
"""

import sys

import gymnasium as gym
import numpy as np

import marine_zoo  # noqa: F401  (registers the ids)

env = gym.make("marine_zoo/TaskD-v0")
env.reset(seed=0)
for action in np.random.default_rng(0).integers(0, 7, int(sys.argv[1])).tolist():
    _, _, terminated, truncated, _ = env.step(action)
    if terminated or truncated:
        env.reset()
