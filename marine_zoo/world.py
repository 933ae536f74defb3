"""The physical world: a pymunk space holding every ship and obstacle, with their state as plain floats.

pymunk owns the bodies and integrates their motion; each ship's state is mirrored in a small ``Ship``
object that observations, rewards and the renderer read (for a handful of objects, Python floats beat
numpy's per-call overhead). Ship 0 is the own ship; ships 1.. are the target ships in placement order.
Collisions are exact: pymunk has no continuous collision detection, so every step each agent's closest
approach to every other object is solved in closed form over the step's straight-line motion, and a
touch at any moment inside the step counts.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pymunk

from marine_zoo.behaviors import make_behavior
from marine_zoo.spec import DYNAMICS, Placement, ShipPlacement

TAU = 2 * math.pi
#: Goal edges as (axis, sign): the edge lies at coordinate 0 (sign -1) or the area's size (sign +1).
GOAL_AXES = {"top": (1, 1), "bottom": (1, -1), "right": (0, 1), "left": (0, -1)}


class Ship:
    """One ship's kinematic state (plain floats: a handful of ships is faster in Python than numpy)."""

    __slots__ = (
        "index", "x", "y", "prev_x", "prev_y", "heading", "speed", "turn", "vx", "vy", "radius",
        "cmd_v", "cmd_w", "speed_gain", "turn_gain", "behavior", "goal", "goal_fraction", "alive", "body",
    )  # fmt: skip

    def __init__(self, index: int, p: ShipPlacement) -> None:
        self.index = index
        self.x, self.y = float(p.position[0]), float(p.position[1])
        self.prev_x, self.prev_y = self.x, self.y
        self.heading = float(p.heading) % TAU
        self.speed, self.turn = float(p.speed), 0.0
        self.vx, self.vy = self.speed * math.cos(self.heading), self.speed * math.sin(self.heading)
        self.radius = float(p.radius)
        self.cmd_v, self.cmd_w = self.speed, 0.0
        self.speed_gain, self.turn_gain = DYNAMICS[p.dynamics].gains()
        self.behavior = None if p.behavior is None else make_behavior(p.behavior, p.boundary)
        self.goal = p.goal
        self.goal_fraction = 0.0  # the goal band's depth over the area's size along the goal axis (by World)
        self.alive = True
        self.body = pymunk.Body(1.0, float("inf"))  # dynamic, so pymunk integrates its velocity
        self.body.position = (self.x, self.y)


class Obstacle:
    __slots__ = ("index", "x", "y", "radius")

    def __init__(self, index: int, position, radius: float) -> None:
        self.index = index
        self.x, self.y, self.radius = float(position[0]), float(position[1]), float(radius)


class World:
    """Bodies, their kinematic state, and the per-step physics (dynamics, motion, reflection, contacts)."""

    def __init__(self, width: float, height: float, goal_band: float) -> None:
        self.width, self.height, self.goal_band = float(width), float(height), float(goal_band)
        self.size = (self.width, self.height)

    def load(self, placement: Placement, np_random) -> None:
        """Build a fresh pymunk space holding the placement's objects."""
        self.space = pymunk.Space()  # no gravity: ships are driven by their commanded velocity
        self.ships = [Ship(i, p) for i, p in enumerate([placement.own, *placement.targets])]
        self.obstacles = [Obstacle(k, pos, r) for k, (pos, r) in enumerate(placement.obstacles)]
        for s in self.ships:
            shape = pymunk.Circle(s.body, s.radius)
            shape.sensor = True  # contacts are ours to judge exactly (see closest_approach)
            self.space.add(s.body, shape)
        for o in self.obstacles:
            shape = pymunk.Circle(self.space.static_body, o.radius, offset=(o.x, o.y))
            shape.sensor = True
            self.space.add(shape)
        for s in self.ships:
            if s.goal is not None:
                s.goal_fraction = self.goal_band / self.size[GOAL_AXES[s.goal][0]]
        self.n_ships = len(self.ships)
        self.np_random = np_random
        self.live = list(self.ships)
        for s in self.ships:
            if s.behavior is not None:
                s.behavior.reset(self, s)

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance one decision step: dynamics, motion through pymunk, boundary reflection (or removal of
        a scripted ship whose behaviour does not reflect, once its centre is outside).

        Agents' ``cmd_v``/``cmd_w`` are set by the env before the call; scripted ships ask their behaviour.
        """
        for s in self.live:
            if s.behavior is not None:
                s.cmd_v, s.cmd_w = s.behavior.command(self, s)
            s.speed, s.turn, s.heading = follow(
                s.speed, s.turn, s.heading, s.cmd_v, s.cmd_w, s.speed_gain, s.turn_gain
            )
            s.vx, s.vy = s.speed * math.cos(s.heading), s.speed * math.sin(s.heading)
            s.prev_x, s.prev_y = s.x, s.y
            s.body.velocity = (s.vx, s.vy)
        # (pymunk.batch's bulk get/set was measured no faster for a handful of bodies.)
        self.space.step(1.0)
        leaving = []
        for s in self.live:
            s.x, s.y = s.body.position
            if s.behavior is not None and s.behavior.reflects:
                self._reflect(s)
            elif s.behavior is not None and self.out_of_bounds(s):
                leaving.append(s)  # a scripted ship that does not reflect leaves the water at the edge
        for s in leaving:
            self.remove(s)

    def _reflect(self, s: Ship) -> None:
        x, y, heading = reflect(s.x, s.y, s.heading, s.radius, self.width, self.height)
        if heading is not None:
            s.x, s.y, s.heading = x, y, heading
            # the velocity it will sail with next, so observations after a bounce do not show the old one
            s.vx, s.vy = s.speed * math.cos(heading), s.speed * math.sin(heading)
            s.body.position = (s.x, s.y)

    def remove(self, s: Ship) -> None:
        """Take a ship out of the water (a learning target that finished, a scripted ship that left)."""
        s.alive = False
        s.speed = s.vx = s.vy = 0.0
        self.space.remove(s.body, *s.body.shapes)
        self.live = [t for t in self.ships if t.alive]

    def snapshot(self) -> WorldSnapshot:
        """Every ship's and obstacle's state now, as immutable records (a planner's view of the world)."""
        ships = tuple(
            ShipState(
                s.index, s.alive, s.x, s.y, s.heading, s.speed, s.turn, s.vx, s.vy, s.radius,
                s.speed_gain, s.turn_gain, s.goal,
                None if s.behavior is None else s.behavior.name,
                None if s.behavior is None else s.behavior.expected_command(s),
                s.behavior is not None and s.behavior.reflects,
            )
            for s in self.ships
        )  # fmt: skip
        obstacles = tuple(ObstacleState(o.index, o.x, o.y, o.radius) for o in self.obstacles)
        return WorldSnapshot(self.width, self.height, self.goal_band, ships, obstacles)

    # ------------------------------------------------------------------ queries
    def closest_approach(self, s: Ship) -> tuple[float, Ship | Obstacle | None]:
        """Smallest edge-to-edge distance from ship s to any other live object during the last step.

        Returns (distance, what); distance <= 0 is a collision. Motion within a step is a straight line,
        so each pair's closest approach is solved in closed form: no tunnelling at any speed.
        """
        best, what = math.inf, None
        for o in self.live:
            if o is not s:
                gap = _swept_gap(
                    s.prev_x - o.prev_x, s.prev_y - o.prev_y, s.x - o.x, s.y - o.y, s.radius + o.radius
                )
                if gap < best:
                    best, what = gap, o
        for o in self.obstacles:
            gap = _swept_gap(s.prev_x - o.x, s.prev_y - o.y, s.x - o.x, s.y - o.y, s.radius + o.radius)
            if gap < best:
                best, what = gap, o
        return best, what

    def remaining(self, s: Ship) -> float:
        """The remaining distance to the goal edge, as a fraction of the area's size along that axis."""
        axis, sign = GOAL_AXES[s.goal]
        x, size = (s.x, self.width) if axis == 0 else (s.y, self.height)
        return (size - x) / size if sign > 0 else x / size

    def deviation(self, s: Ship) -> float:
        """x_dev of Eq. 10 generalised: |lateral / size - 1/2| across the ship's goal direction."""
        if GOAL_AXES[s.goal][0] == 1:
            return abs(s.x / self.width - 0.5)
        return abs(s.y / self.height - 0.5)

    def goal_distance(self, s: Ship) -> float:
        """Pixels from the ship's centre to its goal band (<= 0 once inside it)."""
        return (self.remaining(s) - s.goal_fraction) * self.size[GOAL_AXES[s.goal][0]]

    def out_of_bounds(self, s: Ship) -> bool:
        return not (0.0 <= s.x <= self.width and 0.0 <= s.y <= self.height)


class ShipState(NamedTuple):
    """One ship in a `WorldSnapshot`. ``expected_command`` is a scripted ship's behaviour's own model of
    its next (v, omega) commands (None for an agent); ``reflects``: it mirrors off the boundary."""

    index: int
    alive: bool
    x: float
    y: float
    heading: float
    speed: float
    turn: float
    vx: float
    vy: float
    radius: float
    speed_gain: float
    turn_gain: float
    goal: str | None
    behavior: str | None
    expected_command: tuple[float, float] | None
    reflects: bool


class ObstacleState(NamedTuple):
    index: int
    x: float
    y: float
    radius: float


class WorldSnapshot(NamedTuple):
    """A read-only copy of the world's state: ``ships[0]`` is the own ship, then the target ships."""

    width: float
    height: float
    goal_band: float
    ships: tuple[ShipState, ...]
    obstacles: tuple[ObstacleState, ...]


def follow(speed, turn, heading, cmd_v, cmd_w, speed_gain, turn_gain):
    """One step of a ship's dynamics: a first-order lag of speed and turn rate towards the command (gain 1
    follows at once, the small ship), then the heading turns. Works on floats and on numpy arrays alike,
    so the world and the planner share this one rule."""
    speed = speed + speed_gain * (cmd_v - speed)
    turn = turn + turn_gain * (cmd_w - turn)
    return speed, turn, (heading + turn) % TAU


def reflect(x: float, y: float, heading: float, r: float, width: float, height: float):
    """Mirror a ship of radius r that crossed the boundary back inside: (x, y, new heading), or
    (x, y, None) when it is inside."""
    moved = False
    hx, hy = math.cos(heading), math.sin(heading)
    if x < r or x > width - r:
        x = 2 * r - x if x < r else 2 * (width - r) - x
        hx, moved = -hx, True
    if y < r or y > height - r:
        y = 2 * r - y if y < r else 2 * (height - r) - y
        hy, moved = -hy, True
    return x, y, (math.atan2(hy, hx) % TAU if moved else None)


def swept_gaps(x0, y0, x1, y1, reach):
    """The numpy twin of `_swept_gap` over arrays (the planner tests many motions at once); a test
    checks that both give the same gaps."""
    dx, dy = x1 - x0, y1 - y0
    dd = dx * dx + dy * dy
    safe = np.where(dd == 0.0, 1.0, dd)
    t = np.where(dd == 0.0, 0.0, np.clip(-(x0 * dx + y0 * dy) / safe, 0.0, 1.0))
    cx, cy = x0 + t * dx, y0 + t * dy
    return np.sqrt(cx * cx + cy * cy) - reach


def _swept_gap(x0: float, y0: float, x1: float, y1: float, reach: float) -> float:
    """min |p0 + t (p1 - p0)| - reach over t in [0, 1]: the closest edge-to-edge approach of a pair."""
    dx, dy = x1 - x0, y1 - y0
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0.0 else min(max(-(x0 * dx + y0 * dy) / dd, 0.0), 1.0)
    cx, cy = x0 + t * dx, y0 + t * dy
    return math.sqrt(cx * cx + cy * cy) - reach
