"""The physical world: every ship's state in the kernels' arrays (`marine_zoo.kernels`, one world of one),
mirrored in small ``Ship`` objects, and a pymunk space for the static shapes.

A world starts as the batched env's worlds start (`marine_zoo.kernels`' `start_world`). A circle world
(circle obstacles only; scripted ships ``constant``, ``random_walk`` or ``colreg``: `command_source`) then
steps as they step too: one compiled call a step (`step_world`) steers and moves every ship, judges each
agent's step (its closest approach, what it came closest to, its event) and writes each agent's kinematics
observation rows, and the ``Ship`` objects that observations, rewards and the renderer read are written back
from the arrays (for a handful of objects, Python floats beat numpy's per-call overhead); setting their
fields changes nothing in the world. Ship 0 is the own ship; ships 1.. are the target ships in placement
order.

Any other world (polygons or segments, a behaviour the kernels do not know) steps through pymunk:
its ships are pymunk bodies, their ``Ship`` objects the state. From `BATCH_SHIPS` ships on, velocities go
to pymunk and positions come back in one `pymunk.batch` call each. Static obstacles of every shape
(circles, convex polygons, segments) are shapes on the space's static body, held in pymunk's spatial
index.

Collisions are exact: pymunk has no continuous collision detection, so every step each agent's closest
approach to every other object over the step's straight-line motion is found, and a touch at any moment
inside the step counts. Against ships (both move) and circle obstacles it is solved in closed form (the
form the world always used, so circle tasks give the same results to the bit). Against polygons and
segments pymunk answers: its swept-circle query (``segment_query`` with the ship's radius, from the
previous to the new position) finds a touch at any speed, and its point queries give the distance.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pymunk

from marine_zoo import kernels
from marine_zoo.behaviors import Behavior, Colreg, RandomWalk, make_behavior
from marine_zoo.kernels import OBSTACLE_FIELDS, SHIP_FIELDS
from marine_zoo.rules import (
    GOAL_AXES,
    deviation,
    event_code,
    follow,
    out_of_bounds,
    reflect,
    remaining,
    swept_gap,
)
from marine_zoo.spec import DYNAMICS, ObstacleShape, Placement, ShipPlacement

OWN = "own_ship"
# pymunk categories: ships and circle obstacles (judged in closed form) and the other static shapes, so a
# query can ask for the latter alone (a shape's default category, every bit, would match any mask).
_CLOSED_FORM, _SHAPES = 0b01, 0b10
_CLOSED_FORM_FILTER = pymunk.ShapeFilter(categories=_CLOSED_FORM)
_SHAPES_FILTER = pymunk.ShapeFilter(categories=_SHAPES)
#: a query filter that sees the polygons and segments only
SHAPES_ONLY = pymunk.ShapeFilter(mask=_SHAPES)
#: From this many live ships on, a pymunk world's step sets every velocity and reads every position back
#: through `pymunk.batch`, one call each way, rather than body by body (about 2 us a body through pymunk's
#: attribute checks): measured here, the batched step is as fast at 2-3 ships and 1.3x to 2x faster from 4
#: to 12. Both move the same floats (tests/test_scale.py runs a world both ways).
BATCH_SHIPS = 4
try:  # pymunk calls its batch module experimental: without it (or with another API) worlds step body by body
    from pymunk.batch import BodyFields, Buffer, get_space_bodies, set_space_bodies

    _VELOCITY, _POSITION, _BODY_ID = BodyFields.VELOCITY, BodyFields.POSITION, BodyFields.BODY_ID
except (ImportError, AttributeError):  # pragma: no cover
    BATCH_SHIPS = math.inf
#: the ``Ship`` fields written back from the kernels' arrays, in `SHIP_FIELDS` order (its first ones)
_MIRRORED = ("x", "y", "prev_x", "prev_y", "heading", "speed", "turn", "vx", "vy")
#: a placement's fields as the kernels' arrays hold them, and those a ship taken out of the water zeroes
_PLACED = [SHIP_FIELDS.index(k) for k in ("x", "y", "heading", "speed", "radius")]
_STOPPED = [SHIP_FIELDS.index(k) for k in ("speed", "vx", "vy")]


def object_names(n_ships: int, n_obstacles: int) -> list[str]:
    """Every object's name by the kernels' index (`marine_zoo.kernels._contact`): the own ship, the target
    ships, then the obstacles (the names ``info["hit"]`` gives)."""
    targets = [f"target_{k}" for k in range(n_ships - 1)]
    return [OWN, *targets, *(f"obstacle_{j}" for j in range(n_obstacles))]


class Ship:
    """One ship's kinematic state (plain floats: a handful of ships is faster in Python than numpy): a
    compiled world's written back after every step, a pymunk world's own."""

    __slots__ = (
        "index", "name", "x", "y", "prev_x", "prev_y", "heading", "speed", "turn", "vx", "vy", "radius",
        "cmd_v", "cmd_w", "speed_gain", "turn_gain", "behavior", "goal", "goal_fraction", "alive", "body",
        "slot",
    )  # fmt: skip

    def __init__(self, index: int, name: str, p: ShipPlacement, state: list[float]) -> None:
        """Ship ``index`` of placement ``p``, its kinematic state (`_MIRRORED`) ``state``."""
        self.index, self.name = index, name
        for field, value in zip(_MIRRORED, state, strict=True):
            setattr(self, field, value)
        self.radius = float(p.radius)
        self.cmd_v, self.cmd_w = self.speed, 0.0
        self.speed_gain, self.turn_gain = DYNAMICS[p.dynamics].gains()
        self.behavior = None if p.behavior is None else make_behavior(p.behavior, p.boundary)
        self.goal = p.goal
        self.goal_fraction = 0.0  # the goal band's depth over the area's size along the goal axis (by World)
        self.alive = True
        self.body = None  # its pymunk body, in a world stepped through pymunk
        self.slot = 0  # its record in the space's native body order (`World._order_bodies`)


class Obstacle:
    """A static obstacle. ``kind``, ``vertices`` and ``edge_radius`` are its `ObstacleShape`'s kind,
    vertices and radius; ``x``, ``y``, ``radius`` are its bounding circle (a circle's own), so code that
    reads every obstacle as a circle stays on the safe side; ``shape`` is its pymunk shape."""

    __slots__ = ("index", "name", "kind", "vertices", "edge_radius", "x", "y", "radius", "shape")

    def __init__(self, index: int, name: str, spec: ObstacleShape, shape: pymunk.Shape) -> None:
        self.index, self.name = index, name
        self.kind, self.vertices, self.edge_radius = spec.kind, spec.vertices, spec.radius
        self.x, self.y, self.radius = spec.bounds()
        self.shape = shape


def add_static(space: pymunk.Space, spec: ObstacleShape) -> pymunk.Shape:
    """``spec`` as a pymunk shape on the space's static body, added to the space: indexed at once, so
    queries see it with no step (a shape outside a space answers them wrongly). It is a sensor: contacts
    are the world's to judge, not pymunk's solver's."""
    body = space.static_body
    if spec.kind == "circle":
        shape = pymunk.Circle(body, spec.radius, offset=spec.vertices[0])
    elif spec.kind == "polygon":
        shape = pymunk.Poly(body, spec.vertices)
    else:
        shape = pymunk.Segment(body, *spec.vertices, spec.radius)
    shape.sensor = True
    if spec.kind != "circle":
        shape.filter = _SHAPES_FILTER
    space.add(shape)
    return shape


#: how a compiled world steers a scripted ship, by its behaviour's ``command``: at its cruise, by the
#: command asked of it before the step (a random walk reads no ship), or by the ``colreg`` decision in the
#: step. A behaviour with any other ``command`` steps through pymunk.
_SOURCES = {
    Behavior.command: kernels.CRUISE,
    RandomWalk.command: kernels.GIVEN,
    Colreg.command: kernels.COLREG,
}


def command_source(behavior) -> int | None:
    """Where a compiled world takes a ship's commands from (`marine_zoo.kernels.CRUISE`, ``GIVEN``,
    ``COLREG``); an agent's (``behavior`` None) are given by the env. None: it cannot step compiled."""
    return kernels.GIVEN if behavior is None else _SOURCES.get(type(behavior).command)


class World:
    """Bodies, their kinematic state, and the per-step physics (dynamics, motion, reflection, contacts)."""

    def __init__(self, width: float, height: float, goal_band: float) -> None:
        self.width, self.height, self.goal_band = float(width), float(height), float(goal_band)
        self.size = (self.width, self.height)

    def load(self, placement: Placement, np_random) -> None:
        """Start the placement's ships (`kernels.start_world`) and build a pymunk space of its obstacles."""
        placed = [placement.own, *placement.targets]
        n = len(placed)
        self._state = np.zeros((len(SHIP_FIELDS), 1, n))
        self._state[_PLACED, 0] = np.array(
            [(*p.position, p.heading, p.speed, p.radius) for p in placed], dtype=np.float64
        ).T
        self._alive = np.ones((1, n), dtype=bool)
        kernels.start_world(self._state, self._alive)
        names = object_names(n, len(placement.obstacles))
        state = self._state[: len(_MIRRORED), 0].T.tolist()
        self.ships = [Ship(i, names[i], p, state[i]) for i, p in enumerate(placed)]
        self.space = pymunk.Space()  # no gravity: ships are driven by their commanded velocity
        self.obstacles = [
            Obstacle(k, names[n + k], o, add_static(self.space, o)) for k, o in enumerate(placement.obstacles)
        ]
        #: the circle obstacles (closed-form contacts, numpy lidar) and the rest (pymunk queries)
        self.circles = [o for o in self.obstacles if o.kind == "circle"]
        self.shapes = [o for o in self.obstacles if o.kind != "circle"]
        for s in self.ships:
            if s.goal is not None:
                s.goal_fraction = self.goal_band / self.size[GOAL_AXES[s.goal][0]]
        self.n_ships = len(self.ships)
        self.np_random = np_random
        self.live = list(self.ships)
        #: whether the world steps compiled (`step_world`); else through pymunk
        sources = [command_source(s.behavior) for s in self.ships]
        self.compiled = not self.shapes and None not in sources
        for s in self.ships:
            if s.behavior is not None:
                s.behavior.reset(self, s)
        if self.compiled:
            self._compile(sources)
        else:
            self._add_bodies()

    def _compile(self, sources: list[int]) -> None:
        """The arrays `kernels.step_world` reads and writes besides the ships' state; ``sources``: each
        ship's `command_source`."""
        n = self.n_ships
        self._circles = np.zeros((len(OBSTACLE_FIELDS), 1, len(self.circles)))  # C order: one compiled type
        for o in self.circles:
            self._circles[:, 0, o.index] = o.x, o.y, o.radius
        self._gains = np.array([(s.speed_gain, s.turn_gain) for s in self.ships], np.float64).T.copy()
        self._commands = np.zeros((2, n))
        boundary = [
            kernels.AGENT if s.behavior is None else kernels.REFLECT if s.behavior.reflects else kernels.LEAVE
            for s in self.ships
        ]
        goals = [kernels.GOALS.index(s.goal or "left") for s in self.ships]  # none: "left" (`kernels.GOALS`)
        self._kinds = np.array([boundary, goals, sources], np.int64)
        # colreg ships' course change so far, alteration (rad) and largest turn rate; whom each gives way to
        self._traffic = np.array(
            [
                (0.0, math.radians(b.alteration), b.max_turn) if isinstance(b, Colreg) else (0.0, 0.0, 0.0)
                for b in (s.behavior for s in self.ships)
            ]
        ).T.copy()
        self._giving = np.zeros((n, n), dtype=bool)
        self._fractions = np.array([s.goal_fraction for s in self.ships])
        self._outcomes, self._codes = np.zeros((3, n)), np.zeros((2, n), np.int64)
        self._frame = np.array([self.width, self.height, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0])
        #: the kinematics rows of each live agent after every step (`observe_with`), by ship index
        self.rows = np.zeros((n, 0), np.float32)
        self.observer = None
        self._rows_current = False  # a removal leaves the rows written before it
        self._objects = self.ships + self.obstacles  # by the kernels' index (`outcome`)
        self._agents = [s for s in self.ships if s.behavior is None]
        self._asked = [s for s in self.ships if s.behavior is not None and sources[s.index] == kernels.GIVEN]
        self._leavers = [s for s in self.ships if s.behavior is not None and not s.behavior.reflects]

    def _add_bodies(self) -> None:
        """Every ship as a pymunk body, for a world stepped through pymunk."""
        hulls = []
        for s in self.ships:
            s.body = pymunk.Body(1.0, float("inf"))  # dynamic, so pymunk integrates its velocity
            s.body.position = (s.x, s.y)
            shape = pymunk.Circle(s.body, s.radius)
            shape.sensor = True  # contacts are ours to judge exactly (see closest_approach)
            self.space.add(s.body, shape)
            hulls.append(shape)
        if self.shapes:  # keep ships and circles out of SHAPES_ONLY queries (a world of circles makes none)
            for shape in hulls + [o.shape for o in self.circles]:
                shape.filter = _CLOSED_FORM_FILTER
        self._order_bodies()

    def observe_with(self, observer) -> None:
        """Write ``observer``'s kinematics rows (a `KinematicsObservation`: its K and scales) into `rows`
        from now on, each live agent's after every step; now, every live ship's."""
        self.observer = observer
        self._frame[2:] = (observer.k, *observer.scales)
        self.rows = np.zeros((self.n_ships, observer.space.shape[0]), np.float32)
        self._compiled_step(False)
        self._rows_current = True

    def kinematics(self, observer, s: Ship) -> np.ndarray:
        """Ship s's kinematics observation now by ``observer``: the row the last step wrote, or written now
        (`observe_with`) where that one is not s's (another observer's, a scripted ship's, from before a
        removal)."""
        if observer is not self.observer or not self._rows_current or s.behavior is not None:
            self.observe_with(observer)
        return self.rows[s.index].copy()

    def _compiled_step(self, moving: bool) -> None:
        kernels.step_world(
            moving, self._state, self._alive, self._circles, self._gains, self._commands, self._kinds,
            self._fractions, self._traffic, self._giving, self._frame, self.rows, self._outcomes, self._codes,
        )  # fmt: skip

    def _order_bodies(self) -> None:
        """Where each live ship's record lies in `pymunk.batch`'s buffers (the space's native body order,
        which a removal reshuffles), for a world stepped in bulk (`BATCH_SHIPS`)."""
        self._batch = len(self.live) >= BATCH_SHIPS
        if not self._batch:
            return
        ids = Buffer()
        get_space_bodies(self.space, _BODY_ID, ids)
        slot = {b: k for k, b in enumerate(memoryview(ids.int_buf()).cast("P"))}
        for s in self.live:
            s.slot = 2 * slot[s.body.id]
        # The velocities set in bulk, in native order; any other body (the static one) keeps (0, 0).
        self._velocities = [0.0] * (2 * len(slot))
        self._velocity_array = np.zeros(len(self._velocities))
        self._velocity_buffer = Buffer()
        self._velocity_buffer.set_float_buf(self._velocity_array)
        self._position_buffer = Buffer()

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """Advance one decision step: dynamics, motion, boundary reflection (or removal of a scripted ship
        whose behaviour does not reflect, once its centre is outside), and in a compiled world each agent's
        outcome (`outcome`) and kinematics rows.

        Agents' ``cmd_v``/``cmd_w`` are set by the env before the call; scripted ships ask their behaviour
        (in a compiled world a ``constant`` ship keeps its cruise and a ``colreg`` one decides in the step:
        `command_source`).
        """
        if not self.compiled:
            self._step_pymunk()
            return
        commands = self._commands
        for s in self._agents:
            commands[0, s.index], commands[1, s.index] = s.cmd_v, s.cmd_w
        for s in self._asked:  # in ship order, so random walkers draw as they draw stepping through pymunk
            commands[0, s.index], commands[1, s.index] = s.behavior.command(self, s)
        self._compiled_step(True)
        state = self._state[: len(_MIRRORED), 0].T.tolist()
        for s in self.live:
            s.x, s.y, s.prev_x, s.prev_y, s.heading, s.speed, s.turn, s.vx, s.vy = state[s.index]
        for s in self._leavers:
            if s.alive and not self._alive[0, s.index]:
                self.remove(s)  # it left the water at the edge
        self._rows_current = self.observer is not None  # written with the leavers gone already

    def _step_pymunk(self) -> None:
        batch = self._batch
        velocities = self._velocities if batch else None
        for s in self.live:
            if s.behavior is not None:
                s.cmd_v, s.cmd_w = s.behavior.command(self, s)
            s.speed, s.turn, s.heading = follow(
                s.speed, s.turn, s.heading, s.cmd_v, s.cmd_w, s.speed_gain, s.turn_gain
            )
            s.vx, s.vy = s.speed * math.cos(s.heading), s.speed * math.sin(s.heading)
            s.prev_x, s.prev_y = s.x, s.y
            if batch:
                velocities[s.slot], velocities[s.slot + 1] = s.vx, s.vy
            else:
                s.body.velocity = (s.vx, s.vy)
        if batch:
            self._velocity_array[:] = velocities
            set_space_bodies(self.space, _VELOCITY, self._velocity_buffer)
        self.space.step(1.0)
        if batch:
            self._position_buffer.clear()
            get_space_bodies(self.space, _POSITION, self._position_buffer)
            positions = memoryview(self._position_buffer.float_buf()).cast("d").tolist()
        leaving = []
        for s in self.live:
            if batch:
                s.x, s.y = positions[s.slot], positions[s.slot + 1]
            else:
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
        self.live = [t for t in self.ships if t.alive]
        if self.compiled:
            self._alive[0, s.index] = False
            self._rows_current = False
            self._state[_STOPPED, 0, s.index] = 0.0
            self._agents = [t for t in self._agents if t.alive]
            self._asked = [t for t in self._asked if t.alive]
        else:
            self.space.remove(s.body, *s.body.shapes)
            self._order_bodies()

    def outcome(self, s: Ship) -> tuple[float, Ship | Obstacle | None, float, float, int]:
        """How agent s's last step ended: (its closest approach to any other live object, that object,
        its remaining distance and deviation (`remaining`, `deviation`), its event code
        (`marine_zoo.rules.event_code`)): in a compiled world as the step judged it
        (`marine_zoo.kernels._outcome`)."""
        if self.compiled:
            gap, rem, dev = self._outcomes[:, s.index].tolist()
            hit, event = self._codes[:, s.index].tolist()
            return gap, self._objects[hit] if hit >= 0 else None, rem, dev, event
        gap, what = self.closest_approach(s)
        rem = self.remaining(s)
        return gap, what, rem, self.deviation(s), event_code(gap, rem, s.goal_fraction, self.out_of_bounds(s))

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
        obstacles = tuple(
            ObstacleState(o.index, o.x, o.y, o.radius, o.kind, o.vertices, o.edge_radius)
            for o in self.obstacles
        )
        return WorldSnapshot(self.width, self.height, self.goal_band, ships, obstacles)

    # ------------------------------------------------------------------ queries
    def closest_approach(self, s: Ship) -> tuple[float, Ship | Obstacle | None]:
        """Smallest edge-to-edge distance from ship s to any other live object during the last step.

        Returns (distance, what); distance <= 0 is a collision. Motion within a step is a straight line,
        so each pair's closest approach is solved in closed form (ships, circle obstacles) or found by
        pymunk's queries (polygons, segments: `_closest_shape`): no tunnelling at any speed.
        """
        best, what = math.inf, None
        for o in self.live:
            if o is not s:
                gap = swept_gap(
                    s.prev_x - o.prev_x, s.prev_y - o.prev_y, s.x - o.x, s.y - o.y, s.radius + o.radius
                )
                if gap < best:
                    best, what = gap, o
        for o in self.circles:
            gap = swept_gap(s.prev_x - o.x, s.prev_y - o.y, s.x - o.x, s.y - o.y, s.radius + o.radius)
            if gap < best:
                best, what = gap, o
        if self.shapes:
            best, what = self._closest_shape(s, best, what)
        return best, what

    def _closest_shape(self, s: Ship, best: float, what):
        """`closest_approach` carried on over the polygons and segments: (best, what) updated.

        While apart, the gap is exact: the distance from a straight path to a convex shape is least at
        an end of the path or at the foot of a corner of the shape on it (the closest pair of two convex
        sets has a corner of one of them), so pymunk's point distances at those few points give it. A
        path that crosses the shape between those points (a fast ship through a thin pier) is caught by
        pymunk's swept-circle query and reads as a touch, gap 0.
        """
        x0, y0, r = s.prev_x, s.prev_y, s.radius
        dx, dy = s.x - x0, s.y - y0
        dd = dx * dx + dy * dy
        travel = math.sqrt(dd)
        start, end = (x0, y0), (s.x, s.y)
        for o in self.shapes:
            query = o.shape.point_query
            gap = query(end).distance - r
            if gap - travel >= best:
                continue  # no point of the path is more than `travel` closer than its end: not the nearest
            gap = min(gap, query(start).distance - r)
            if dd > 0.0:
                for vx, vy in o.vertices:
                    t = ((vx - x0) * dx + (vy - y0) * dy) / dd
                    if 0.0 < t < 1.0:
                        gap = min(gap, query((x0 + t * dx, y0 + t * dy)).distance - r)
            if gap > 0.0 and o.shape.segment_query(start, end, r) is not None:
                gap = 0.0
            if gap < best:
                best, what = gap, o
        return best, what

    def shape_hit(self, start, end) -> float:
        """How far along the ray from ``start`` to ``end`` it first meets a polygon or segment, as a
        fraction of its length (1.0 if it meets none; 0.0 from inside one, where pymunk reports a hit at
        once). One ray query through pymunk's static index."""
        hit = self.space.segment_query_first(start, end, 0.0, SHAPES_ONLY)
        return 1.0 if hit is None else hit.alpha

    def remaining(self, s: Ship) -> float:
        """The remaining distance to the goal edge, as a fraction of the area's size along that axis."""
        return remaining(s.x, s.y, s.goal, self.width, self.height)

    def deviation(self, s: Ship) -> float:
        """x_dev of Eq. 10 generalised: |lateral / size - 1/2| across the ship's goal direction."""
        return deviation(s.x, s.y, s.goal, self.width, self.height)

    def out_of_bounds(self, s: Ship) -> bool:
        return out_of_bounds(s.x, s.y, self.width, self.height)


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
    """One static obstacle in a `WorldSnapshot`. ``x``, ``y``, ``radius``: its bounding circle (a circle's
    own), so a reader that takes every obstacle for a circle stays on the safe side. The shape itself:
    ``kind`` (one of `marine_zoo.spec.OBSTACLE_KINDS`), ``vertices`` and ``edge_radius``, the convex hull of
    the vertices grown by edge_radius (`marine_zoo.spec.ObstacleShape`: a circle's centre and radius, a
    polygon's counter-clockwise corners and 0, a segment's ends and half-width). The defaults keep records
    made by hand with the first four fields alone valid circles."""

    index: int
    x: float
    y: float
    radius: float
    kind: str = "circle"
    vertices: tuple[tuple[float, float], ...] = ()
    edge_radius: float = 0.0


class WorldSnapshot(NamedTuple):
    """A read-only copy of the world's state: ``ships[0]`` is the own ship, then the target ships."""

    width: float
    height: float
    goal_band: float
    ships: tuple[ShipState, ...]
    obstacles: tuple[ObstacleState, ...]


def _squared_distance(px, py, ax, ay, ex, ey, ee):
    """Squared distance from points p to segments a -> a + e (``ee`` = e . e, 1 where e = 0), numpy."""
    t = np.minimum(np.maximum(((px - ax) * ex + (py - ay) * ey) / ee, 0.0), 1.0)
    dx, dy = px - ax - t * ex, py - ay - t * ey
    return dx * dx + dy * dy


def capsule_gaps(x0, y0, x1, y1, ax, ay, bx, by, reach):
    """The numpy swept gap of circles moving from (x0, y0) to (x1, y1) to static segments a-b: the
    distance between each path and each segment, less ``reach`` (the circle's radius plus the segment's
    half-width), over broadcast arrays. A polygon is the segments of its edges (a path from outside
    cannot reach its inside without crossing one). Paths that cross a segment have distance 0; the
    others' nearest pair has an end of one of the two (the planner's twin of `World._closest_shape`,
    which a test holds to the same gaps)."""
    px, py, ex, ey = x1 - x0, y1 - y0, bx - ax, by - ay
    pp, ee = px * px + py * py, ex * ex + ey * ey
    pp = np.where(pp == 0.0, 1.0, pp)  # a path that does not move: its ends are one point
    # The path crosses the segment when each one's ends lie strictly on either side of the other's line.
    crossing = ((px * (ay - y0) - py * (ax - x0)) * (px * (by - y0) - py * (bx - x0)) < 0.0) & (
        (ex * (y0 - ay) - ey * (x0 - ax)) * (ex * (y1 - ay) - ey * (x1 - ax)) < 0.0
    )
    squared = np.minimum(
        np.minimum(
            _squared_distance(x0, y0, ax, ay, ex, ey, ee), _squared_distance(x1, y1, ax, ay, ex, ey, ee)
        ),
        np.minimum(
            _squared_distance(ax, ay, x0, y0, px, py, pp), _squared_distance(bx, by, x0, y0, px, py, pp)
        ),
    )
    return np.where(crossing, 0.0, np.sqrt(squared)) - reach
