"""Reference policies every learned result is reported beside: `random`, `straight` and `planner`.

They share the learners' interface, ``predict(obs, deterministic=True) -> int``; `straight` and `planner`
also act for several episodes at once, ``predict_batch(observations, envs) -> actions``, the evaluation's
batched protocol. `random` and `straight`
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
    """A uniformly random action each step, from its own seeded generator.

    The one generator runs on from each episode into the next (episode i's first draw follows the last
    of episode i - 1), so an evaluation plays its episodes one at a time: it has no ``predict_batch``."""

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
    #: its actions need no env: evaluation may play it on the batched env (`agents.evaluation.run_episodes`)
    observes_only = True

    def predict(self, obs, deterministic: bool = True) -> int:
        return STRAIGHT_ACTION

    def predict_batch(self, observations, envs) -> list[int]:
        """a4 for each of several episodes at once (`agents.evaluate`'s episodes in flight)."""
        return [STRAIGHT_ACTION] * len(observations)


def reference_policies(env, seed: int = 0) -> dict:
    """``{"random": ..., "straight": ..., "planner": ...}`` for ``env``, the references of every
    evaluation table (the planner is bound to ``env`` and reads its state)."""
    return {
        "random": RandomPolicy(env.action_space, seed),
        "straight": StraightPolicy(),
        "planner": PlannerPolicy(env),
    }
