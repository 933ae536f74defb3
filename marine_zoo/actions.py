"""Action types behind a name-keyed factory: Table 1's ``discrete`` actions or a ``continuous`` (v, omega)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from marine_zoo.spec import ACTIONS, MAX_SPEED, MAX_TURN, check_choice


class DiscreteActions:
    """``Discrete(7)``: index i is the paper's a(i+1); index 3 is a4, full ahead at 10 px/step."""

    def __init__(self) -> None:
        self.space = spaces.Discrete(len(ACTIONS))
        self._commands = [(float(v), float(w)) for v, w in ACTIONS]  # Python floats: cheaper in the step
        #: the action of the mirrored ship: the same speed, the opposite turn (Table 1 is symmetric)
        self.mirror = np.array([int(np.flatnonzero((ACTIONS == (v, -w)).all(axis=1))[0]) for v, w in ACTIONS])

    def command(self, action, agent: str) -> tuple[float, float]:
        try:
            a = int(action)
        except (TypeError, ValueError):
            a = None
        if a is None or a != action or not 0 <= a < len(ACTIONS):
            raise ValueError(f"action {action!r} for {agent!r} is outside Discrete({len(ACTIONS)}): use 0..6")
        return self._commands[a]


class ContinuousActions:
    """``Box([0, -0.35], [10, 0.35])``: a commanded (v px/step, omega rad/step)."""

    def __init__(self) -> None:
        self.space = spaces.Box(
            np.array([0.0, -MAX_TURN], dtype=np.float32), np.array([MAX_SPEED, MAX_TURN], dtype=np.float32)
        )

    def command(self, action, agent: str) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.all(np.isfinite(a)) or not self.space.contains(a.astype(np.float32)):
            raise ValueError(
                f"action {action!r} for {agent!r} is outside the continuous space: "
                f"v in [0, {MAX_SPEED:g}], omega in [{-MAX_TURN:g}, {MAX_TURN:g}]"
            )
        return a


ACTION_TYPES = {"discrete": DiscreteActions, "continuous": ContinuousActions}


def make_actions(name: str):
    check_choice("action_type", name, tuple(ACTION_TYPES))
    return ACTION_TYPES[name]()
