"""Observation types: small classes behind a name-keyed factory (HighwayEnv style).

An observation type is built once per env with its options, owns its cached ``space``, and turns the
world's numpy state into one agent's observation with ``observe(world, ship)``. Every task gets the same
space for the same options, so a network trained on one task fits every other.
"""

from __future__ import annotations

import importlib
import math

import numpy as np
from gymnasium import spaces

from marine_zoo.rules import clip, deviation, remaining, rule
from marine_zoo.spec import MAX_SPEED, MAX_TURN, check_choice
from marine_zoo.validation import check_options

#: own-state features shared by the vector observations
OWN_FEATURES = ("x", "y", "cos_heading", "sin_heading", "speed", "turn_rate", "goal_distance", "x_dev")
#: how each own-state feature maps under the mirror x -> W - x (heading theta -> pi - theta): f -> s f + o
OWN_MIRROR_SCALE = np.array([-1, 1, -1, 1, 1, -1, 1, 1], np.float32)
OWN_MIRROR_OFFSET = np.array([1, 0, 0, 0, 0, 0, 0, 0], np.float32)


class ObservationType:
    """Base class. Subclasses set ``space`` in ``__init__`` and implement ``observe``."""

    space: spaces.Space

    def __init__(self, width: float, height: float) -> None:
        self.width, self.height = float(width), float(height)

    def observe(self, world, ship) -> np.ndarray:
        raise NotImplementedError

    def reset(self, world) -> None:
        """Called after every reset, before the first observe (for stateful or cached types)."""

    def mirror(self, obs: np.ndarray) -> None:
        """Turn observations, in place, into those of the mirrored world (x -> W - x, every heading
        theta -> pi - theta). ``obs`` holds any number of observations along its leading axes (a batch,
        a frame stack); the last axes are this type's. The world's rules are mirror-symmetric, so a
        learner may train on mirrored transitions too (``DQNConfig.mirror_augment``)."""
        raise NotImplementedError(f"{type(self).__name__} defines no mirror")


def mirror_own_state(obs: np.ndarray) -> None:
    """Mirror the own-state features in the last axis of ``obs``, in place."""
    obs *= OWN_MIRROR_SCALE
    obs += OWN_MIRROR_OFFSET


def pose(world, ship, speed_scale: float = MAX_SPEED) -> tuple:
    """Position over the area, heading as cos/sin, speed over ``speed_scale``, turn rate: each in [-1, 1]."""
    h = ship.heading
    return pose_features(ship.x, ship.y, math.cos(h), math.sin(h), ship.speed, ship.turn,
                         world.width, world.height, speed_scale)  # fmt: skip


@rule
def pose_features(x, y, c, s, speed, turn, width, height, speed_scale=MAX_SPEED) -> tuple:
    """`pose` from a ship's fields (heading as its cos c and sin s)."""
    return (
        clip(x / width, 0.0, 1.0),
        clip(y / height, 0.0, 1.0),
        c,
        s,
        min(speed / speed_scale, 1.0),
        clip(turn / MAX_TURN, -1.0, 1.0),
    )


@rule
def goal_frame(goal, x, y, c, s) -> tuple:
    """Position (over the area, in [0, 1]) and heading (cos, sin) turned so that ``goal``'s edge is the top.

    A rotation, never a reflection: turn rate, port and starboard keep their sign. For the own ship
    (goal ``"top"``) it is the identity, so a learning target that sails from the left edge to the right
    one sees what the own ship sees sailing from the bottom to the top.
    """
    if goal == "top":
        return x, y, c, s
    if goal == "bottom":  # half a turn
        return 1.0 - x, 1.0 - y, -c, -s
    if goal == "right":  # a quarter turn counter-clockwise: east becomes north
        return 1.0 - y, x, -s, c
    return y, 1.0 - x, s, -c  # "left": a quarter turn clockwise


@rule
def own_features(x, y, c, s, speed, turn, goal, width, height) -> tuple:
    """The own-state features (OWN_FEATURES) of a ship with goal edge ``goal``, each in [-1, 1], in its
    goal frame (`goal_frame`)."""
    px, py, pc, ps, v, w = pose_features(x, y, c, s, speed, turn, width, height)
    fx, fy, fc, fs = goal_frame(goal, px, py, pc, ps)
    g = clip(remaining(x, y, goal, width, height), -1.0, 1.0)
    return fx, fy, fc, fs, v, w, g, min(deviation(x, y, goal, width, height), 1.0)


def own_state(world, ship) -> list[float]:
    """The ship's own-state features (OWN_FEATURES), each in [-1, 1], in its goal frame."""
    h = ship.heading
    return list(own_features(ship.x, ship.y, math.cos(h), math.sin(h), ship.speed, ship.turn, ship.goal,
                             world.width, world.height))  # fmt: skip


OBSERVATIONS: dict[str, type[ObservationType]] = {}


def register(name: str):
    """Class decorator adding an observation type to the factory."""

    def deco(cls):
        OBSERVATIONS[name] = cls
        return cls

    return deco


#: built-in types whose module loads on first use (pixels pulls in OpenCV; vector observations never need it)
LAZY_TYPES = {"pixels": "marine_zoo.observations.pixels"}


def observation_names() -> tuple[str, ...]:
    """Every observation type's name, registered or built in (for CLI choices)."""
    return (*OBSERVATIONS, *(n for n in LAZY_TYPES if n not in OBSERVATIONS))


def make_observation(name: str, width: float, height: float, options: dict | None = None) -> ObservationType:
    """Build observation type ``name``; unknown names or options raise ValueError naming them."""
    check_choice("obs_type", name, observation_names())
    if name not in OBSERVATIONS:
        importlib.import_module(LAZY_TYPES[name])
    cls = OBSERVATIONS[name]
    options = check_options(f"obs_options for obs_type {name!r}", options)
    allowed = getattr(cls, "OPTIONS", ())
    bad = sorted(set(options) - set(allowed))
    if bad:
        raise ValueError(f"unknown option(s) {bad} for obs_type {name!r}; allowed: {sorted(allowed)}")
    return cls(width, height, **options)
