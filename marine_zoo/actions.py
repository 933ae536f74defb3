"""Action types behind a name-keyed factory: Table 1's ``discrete`` actions or a ``continuous`` (v, omega)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from marine_zoo.spec import ACTIONS, MAX_SPEED, MAX_TURN, check_choice
from marine_zoo.validation import InputTypeError

#: the types a discrete action may have (bools are refused apart: they are ints to Python and numpy)
_REAL = (int, float, np.integer, np.floating)


class DiscreteActions:
    """``Discrete(7)``: index i is the paper's a(i+1); index 3 is a4, full ahead at 10 px/step."""

    def __init__(self) -> None:
        self.space = spaces.Discrete(len(ACTIONS))
        self._commands = [(float(v), float(w)) for v, w in ACTIONS]  # Python floats: cheaper in the step
        #: the action of the mirrored ship: the same speed, the opposite turn (Table 1 is symmetric)
        self.mirror = np.array([int(np.flatnonzero((ACTIONS == (v, -w)).all(axis=1))[0]) for v, w in ACTIONS])

    def command(self, action, agent: str) -> tuple[float, float]:
        """The (v, omega) of ``action``: an int in 0..6 (a Python or numpy int, a 0-d integer array, or a
        float with an integral value). A value outside raises ValueError; a bool, None, a string, a list
        or any other type `InputTypeError` (a TypeError and a ValueError), each naming it and the agent."""
        if type(action) is int and 0 <= action < len(self._commands):  # the common case, first
            return self._commands[action]
        n, given = len(ACTIONS), action
        if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iuf":
            action = action[()]
        if isinstance(action, bool | np.bool_) or not isinstance(action, _REAL):
            raise InputTypeError(
                f"action {given!r} for {agent!r} is outside Discrete({n}): use 0..{n - 1} (an int), "
                f"got a {type(given).__name__}"
            )
        if not (0 <= action < n and action == int(action)):  # NaN and the infinities fail the first
            raise ValueError(f"action {given!r} for {agent!r} is outside Discrete({n}): use 0..{n - 1}")
        return self._commands[int(action)]


class ContinuousActions:
    """``Box([0, -0.35], [10, 0.35])``: a commanded (v px/step, omega rad/step)."""

    def __init__(self) -> None:
        self.space = spaces.Box(
            np.array([0.0, -MAX_TURN], dtype=np.float32), np.array([MAX_SPEED, MAX_TURN], dtype=np.float32)
        )

    def command(self, action, agent: str) -> tuple[float, float]:
        """``action`` as a float64 (v, omega): two real numbers (a list, a tuple or an array) in the box.
        Outside it, ValueError; a string, None, a bool or any other type `InputTypeError`, naming it."""
        wanted = f"v in [0, {MAX_SPEED:g}], omega in [{-MAX_TURN:g}, {MAX_TURN:g}]"
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError):  # ragged nesting
            raw = np.asarray(None)
        if raw.dtype.kind not in "iuf" or raw.shape != (2,):
            error = ValueError if raw.dtype.kind in "iuf" else InputTypeError
            raise error(
                f"action {action!r} for {agent!r} is outside the continuous space: two numbers [v, omega], "
                f"{wanted}"
            )
        a = raw.astype(np.float64)
        with np.errstate(over="ignore"):  # 1e300 is outside the box, and no float32
            inside = np.all(np.isfinite(a)) and self.space.contains(a.astype(np.float32))
        if not inside:
            raise ValueError(f"action {action!r} for {agent!r} is outside the continuous space: {wanted}")
        return float(a[0]), float(a[1])  # Python floats, as the discrete commands: the step's arithmetic


ACTION_TYPES = {"discrete": DiscreteActions, "continuous": ContinuousActions}


def make_actions(name: str):
    check_choice("action_type", name, tuple(ACTION_TYPES))
    return ACTION_TYPES[name]()
