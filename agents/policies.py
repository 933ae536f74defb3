"""Reference policies every learned result is reported beside: `random`, `straight` and `planner`.

They share the learners' interface, ``predict(obs, deterministic=True) -> int``. `random` and `straight`
are the floor a learned policy must beat; the privileged `planner` (`agents.planner`) is the ceiling
it is judged against.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from agents.planner import PlannerPolicy
from marine_zoo.spec import STRAIGHT_ACTION

#: the names of the reference policies, in table order
REFERENCES = ("random", "straight", "planner")


class RandomPolicy:
    """A uniformly random action each step, from its own seeded generator."""

    name = "random"

    def __init__(self, action_space: spaces.Discrete, seed: int = 0):
        if not isinstance(action_space, spaces.Discrete):
            raise ValueError(f"RandomPolicy needs a Discrete action space, got {action_space!r}")
        self.n = int(action_space.n)
        self.rng = np.random.default_rng(seed)

    def predict(self, obs, deterministic: bool = True) -> int:
        return int(self.rng.integers(self.n))


class StraightPolicy:
    """Always a4, full ahead (action index 3): what a ship does that ignores every obstacle."""

    name = "straight"

    def predict(self, obs, deterministic: bool = True) -> int:
        return STRAIGHT_ACTION


def reference_policies(env, seed: int = 0) -> dict:
    """``{"random": ..., "straight": ..., "planner": ...}`` for ``env``, the references of every
    evaluation table (the planner is bound to ``env`` and reads its state)."""
    return {
        "random": RandomPolicy(env.action_space, seed),
        "straight": StraightPolicy(),
        "planner": PlannerPolicy(env),
    }
