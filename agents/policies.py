"""Reference policies every learned result is reported beside: `random` and `straight`.

They share the learners' interface, ``predict(obs, deterministic=True) -> int``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from marine_zoo.spec import STRAIGHT_ACTION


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


def reference_policies(action_space: spaces.Discrete, seed: int = 0) -> dict:
    """``{"random": ..., "straight": ...}``, the two references of every evaluation table."""
    return {"random": RandomPolicy(action_space, seed), "straight": StraightPolicy()}
