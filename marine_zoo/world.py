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
        self.behavior = None if p.behavior is None else make_behavior(p.behavior)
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
        """Advance one decision step: dynamics, motion through pymunk, boundary reflection.

        Agents' ``cmd_v``/``cmd_w`` are set by the env before the call; scripted ships ask their behaviour.
        """
        for s in self.live:
            if s.behavior is not None:
                s.cmd_v, s.cmd_w = s.behavior.command(self, s)
            # First-order lag towards the command (gain 1 = immediate, the small ship).
            s.speed += s.speed_gain * (s.cmd_v - s.speed)
            s.turn += s.turn_gain * (s.cmd_w - s.turn)
            s.heading = (s.heading + s.turn) % TAU
            s.vx, s.vy = s.speed * math.cos(s.heading), s.speed * math.sin(s.heading)
            s.prev_x, s.prev_y = s.x, s.y
            s.body.velocity = (s.vx, s.vy)
        # (pymunk.batch's bulk get/set was measured no faster for a handful of bodies.)
        self.space.step(1.0)
        for s in self.live:
            s.x, s.y = s.body.position
            if s.behavior is not None and s.behavior.reflects:
                self._reflect(s)

    def _reflect(self, s: Ship) -> None:
        """Mirror a scripted ship that crossed the boundary back inside, turning its heading."""
        r, moved = s.radius, False
        hx, hy = math.cos(s.heading), math.sin(s.heading)
        if s.x < r or s.x > self.width - r:
            s.x = 2 * r - s.x if s.x < r else 2 * (self.width - r) - s.x
            hx, moved = -hx, True
        if s.y < r or s.y > self.height - r:
            s.y = 2 * r - s.y if s.y < r else 2 * (self.height - r) - s.y
            hy, moved = -hy, True
        if moved:
            s.heading = math.atan2(hy, hx) % TAU
            s.body.position = (s.x, s.y)

    def remove(self, s: Ship) -> None:
        """Take a ship out of the water (a learning target that finished)."""
        s.alive = False
        s.speed = s.vx = s.vy = 0.0
        self.space.remove(s.body, *s.body.shapes)
        self.live = [t for t in self.ships if t.alive]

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


def _swept_gap(x0: float, y0: float, x1: float, y1: float, reach: float) -> float:
    """min |p0 + t (p1 - p0)| - reach over t in [0, 1]: the closest edge-to-edge approach of a pair."""
    dx, dy = x1 - x0, y1 - y0
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0.0 else min(max(-(x0 * dx + y0 * dy) / dd, 0.0), 1.0)
    cx, cy = x0 + t * dx, y0 + t * dy
    return math.sqrt(cx * cx + cy * cy) - reach
