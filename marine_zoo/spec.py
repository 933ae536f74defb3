"""Task specifications: what a task puts in the water, and the paper's constants.

Units are the paper's pixels (px); one env step is one decision. World frame: origin bottom-left,
+x east, +y north (towards the own ship's goal); headings in radians, counter-clockwise from east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from marine_zoo.validation import (
    InputTypeError,
    check_choice,
    check_finite,
    check_non_negative_int,
    check_point,
    check_positive_int,
    is_real,
)

WIDTH = 400.0
HEIGHT = 400.0

#: Table 1 of the paper: action a(i+1) is row i, as (v px/step, omega rad/step).
ACTIONS = np.array(
    [[5.0, 0.35], [5.0, 0.2], [5.0, 0.1], [10.0, 0.0], [5.0, -0.1], [5.0, -0.2], [5.0, -0.35]],
    dtype=np.float64,
)
MAX_SPEED = float(ACTIONS[:, 0].max())  # the own ship's top speed, 10 px/step
MAX_TURN = float(np.abs(ACTIONS[:, 1]).max())  # 0.35 rad/step
STRAIGHT_ACTION = 3  # a4: full ahead

#: The ranges of the physical inputs (scenarios, `TaskSpec` fields, obstacle shapes); a value outside one is
#: refused with a ValueError naming it and the range (docs/reliability.md, "Inputs and the environments").
#: A ship's speed, px/step: 10 times the own ship's top speed, 5 times the paper's target ships', a quarter
#: of the 400 px area per step. With radii up to `MAX_RADIUS`, speed + 3 radius <= 400, so a ship inside
#: the 400 x 400 area that crosses a wall in one step is back inside after one mirroring.
MAX_SHIP_SPEED = 100.0
#: A ship's or circle obstacle's radius, and a segment's half-width, px: (0, 100] (a segment's from 0), half
#: the area at most across; the paper's ships are 10 and its obstacles 20.
MAX_RADIUS = 100.0
#: A task's area, px on each side (the paper's: 400 x 400).
AREA_RANGE = (100.0, 2000.0)
#: A polygon obstacle's corners, at most (a step walks them in Python: `World._closest_shape`).
MAX_POLYGON_VERTICES = 64

#: The global `state()` vector's fewest ship and obstacle slots: an env's state holds this many, or its task's
#: own counts where they are more (`TaskSpec.state_slots`), so tasks within these share one state layout.
STATE_SHIPS = 8
STATE_OBSTACLES = 8

EDGES = ("top", "bottom", "left", "right")
OPPOSITE = {"top": "bottom", "bottom": "top", "left": "right", "right": "left"}
#: the shapes a static obstacle may have (`ObstacleShape.kind`)
OBSTACLE_KINDS = ("circle", "polygon", "segment")
#: what a scripted ship does at the area's edge: mirror back inside, or leave the water (it is removed)
BOUNDARIES = ("reflect", "leave")
#: the COLREG situations an encounter task draws (`TaskSpec.encounters`): `marine_zoo.colreg.SITUATIONS` but
#: ``"none"``, written here because colreg imports this module (tests/test_encounters.py holds them equal)
ENCOUNTER_TYPES = ("head-on", "crossing give-way", "crossing stand-on", "overtaking", "being overtaken")


def finite_point(name: str, value) -> tuple[float, float]:
    """``value`` as an (x, y) pair of finite floats, else a ValueError naming ``name`` and the value (an
    `InputTypeError` for a wrong type: strings and bools are not coordinates)."""
    try:
        pair = not isinstance(value, (str, bytes)) and len(value) == 2
    except TypeError:  # no length
        pair = False
    if not pair or not (is_real(value[0]) and is_real(value[1])):
        raise InputTypeError(f"{name} must be a point [x, y] of finite numbers, got {value!r}")
    x, y = float(value[0]), float(value[1])
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be a point [x, y] of finite numbers, got {value!r}")
    return x, y


def _check_at_most(name: str, radius: float) -> None:
    if radius > MAX_RADIUS:
        raise ValueError(f"{name} must be at most {MAX_RADIUS:g} px, got {radius!r}")


def _counter_clockwise(vertices: tuple[tuple[float, float], ...], raw) -> tuple[tuple[float, float], ...]:
    """The corners of a convex polygon in counter-clockwise order, or a ValueError naming ``raw``.

    Every corner must turn the same way, and the turns must add up to one full turn: that refuses
    dents, three corners on a line (a zero turn, repeated points included) and self-crossing stars. pymunk
    would take the convex hull of such input without a word, and the shape would not be the one asked for.
    """
    crosses, turning = [], 0.0
    for i in range(len(vertices)):
        (x0, y0), (x1, y1), (x2, y2) = vertices[i - 1], vertices[i], vertices[(i + 1) % len(vertices)]
        ex, ey, fx, fy = x1 - x0, y1 - y0, x2 - x1, y2 - y1
        cross = ex * fy - ey * fx
        crosses.append(cross)
        turning += math.atan2(cross, ex * fx + ey * fy)
    if all(c > 0.0 for c in crosses) and abs(turning - 2 * math.pi) < 1e-6:
        return vertices
    if all(c < 0.0 for c in crosses) and abs(turning + 2 * math.pi) < 1e-6:
        return vertices[::-1]
    raise ValueError(
        f"polygon vertices {raw!r} are not a convex polygon; allowed: its corners in order around it "
        "(either way), every one turning the same way, no three on a line"
    )


@dataclass(frozen=True)
class ObstacleShape:
    """A static obstacle: the convex hull of ``vertices`` grown by ``radius`` px (world frame).

    ===========  ===========================================  ================================
    ``kind``     ``vertices``                                  ``radius``
    ===========  ===========================================  ================================
    ``circle``   its centre (one point)                        its radius, > 0
    ``polygon``  >= 3 corners of a convex polygon, stored       0 (sharp corners)
                 counter-clockwise (clockwise input is turned)
    ``segment``  its two ends, distinct (a pier, a coastline)   half its width, >= 0
    ===========  ===========================================  ================================

    Build one with :meth:`circle`, :meth:`polygon` or :meth:`segment`. A bad shape (unknown kind, a
    polygon with fewer than 3 corners or one that is not convex, a zero-length segment, NaN or infinite
    numbers) raises ValueError naming the value.
    """

    kind: str
    vertices: tuple[tuple[float, float], ...]
    radius: float = 0.0

    def __post_init__(self) -> None:
        check_choice("obstacle shape", self.kind, OBSTACLE_KINDS)
        raw = self.vertices
        if isinstance(raw, str) or not hasattr(raw, "__len__"):
            raise InputTypeError(f"{self.kind} vertices must be a list of points [x, y], got {raw!r}")
        if self.kind == "polygon" and len(raw) > MAX_POLYGON_VERTICES:
            raise ValueError(
                f"polygon vertices must be 3 to {MAX_POLYGON_VERTICES} points [x, y], got {len(raw)}"
            )
        name = {"circle": "circle position", "polygon": "polygon vertex", "segment": "segment end"}[self.kind]
        vertices = tuple(finite_point(name, v) for v in raw)
        if self.kind == "circle":
            check_finite("circle radius", self.radius, 0.0, lo_open=True)
            _check_at_most("circle radius", self.radius)
            if len(vertices) != 1:
                raise ValueError(f"a circle has one centre, got vertices {raw!r}")
        elif self.kind == "polygon":
            if len(vertices) < 3:
                raise ValueError(f"polygon vertices {raw!r} must be at least 3 points [x, y], got {len(raw)}")
            if self.radius != 0.0:
                raise ValueError(f"a polygon has sharp corners (radius 0), got radius {self.radius!r}")
            vertices = _counter_clockwise(vertices, raw)
        else:
            if len(vertices) != 2:
                raise ValueError(f"a segment has two ends a and b, got vertices {raw!r}")
            if vertices[0] == vertices[1]:
                raise ValueError(
                    f"segment ends a {raw[0]!r} and b {raw[1]!r} coincide; a segment needs two distinct ends"
                )
            check_finite("segment radius", self.radius, 0.0)
            _check_at_most("segment radius", self.radius)
        object.__setattr__(self, "vertices", vertices)
        object.__setattr__(self, "radius", float(self.radius))

    @classmethod
    def circle(cls, position, radius: float) -> ObstacleShape:
        return cls("circle", (position,), radius)

    @classmethod
    def polygon(cls, vertices) -> ObstacleShape:
        return cls("polygon", vertices)

    @classmethod
    def segment(cls, a, b, radius: float = 0.0) -> ObstacleShape:
        return cls("segment", (a, b), radius)

    def bounds(self) -> tuple[float, float, float]:
        """(x, y, r): the centre of the shape's bounding box and the smallest radius about it that holds
        the whole shape (a circle's own centre and radius)."""
        if self.kind == "circle":
            return (*self.vertices[0], self.radius)
        xs, ys = [v[0] for v in self.vertices], [v[1] for v in self.vertices]
        cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
        return cx, cy, max(math.hypot(x - cx, y - cy) for x, y in self.vertices) + self.radius

    def check_inside(self, where: str, width: float, height: float) -> None:
        """Refuse a shape with a vertex (a circle: its centre) outside the ``width`` x ``height`` area."""
        for x, y in self.vertices:
            if not (0.0 <= x <= width and 0.0 <= y <= height):
                what = "position" if self.kind == "circle" else "vertex"
                raise ValueError(
                    f"{where} {what} {[x, y]} is outside the area; allowed: x in [0, {width:g}], "
                    f"y in [0, {height:g}]"
                )


@dataclass(frozen=True)
class Dynamics:
    """How a ship follows its commanded (v, omega).

    ``tau_*`` are first-order lag time constants in steps: each step the actual value moves a fraction
    ``1 - exp(-1 / tau)`` of the way to the command. ``tau = 0`` follows the command at once.
    """

    name: str
    vd: int  # the metric's vehicle-dynamics value
    tau_speed: float = 0.0
    tau_turn: float = 0.0

    def gains(self) -> tuple[float, float]:
        def gain(tau: float) -> float:
            return 1.0 if tau <= 0 else 1.0 - math.exp(-1.0 / tau)

        return gain(self.tau_speed), gain(self.tau_turn)


DYNAMICS = {
    "small": Dynamics("small", vd=1),
    # A large ship: about 5 steps to reach its commanded speed, 4 to settle its turn rate.
    "large": Dynamics("large", vd=2, tau_speed=5.0, tau_turn=4.0),
}


@dataclass(frozen=True)
class TaskSpec:
    """One collision-avoidance task: counts, sizes, speeds, spawn regions, dynamics, behaviours.

    Regions are ``(x_min, x_max, y_min, y_max)`` for object centres. Every field has the DESIGN default.
    ``fixed_obstacles`` are static obstacles of any shape (`ObstacleShape`: a coastline, piers, islands)
    placed the same in every episode; the ``n_obstacles`` random circles are sampled around them.
    ``encounters``, when not empty, makes an encounter task (`marine_zoo.encounters`): each start holds 1 to
    ``n_targets`` targets, each in a COLREG situation drawn uniformly from these names (of
    `ENCOUNTER_TYPES`) and aimed at the own ship, which must be under way (``own_speed`` > 0); no obstacles.
    Its targets' speeds and starts come from that module's ranges (``target_speed`` and
    ``target_min_start_distance`` do not apply); ``target_behavior`` and ``target_boundary`` do.
    """

    name: str
    n_obstacles: int = 0
    obstacle_radius: float = 20.0
    obstacle_region: tuple[float, float, float, float] = (140.0, 260.0, 140.0, 260.0)
    n_targets: int = 0
    target_radius: float = 10.0
    target_speed: float = 20.0
    target_behavior: str = "constant"
    #: what scripted target ships do at the area's edge (one of BOUNDARIES)
    target_boundary: str = "reflect"
    #: scripted target ships start at least this far (centre to centre) from the own ship's start
    target_min_start_distance: float = 80.0
    own_start: tuple[float, float] = (200.0, 30.0)
    own_heading: float = math.pi / 2
    own_radius: float = 10.0
    own_speed: float = 0.0
    dynamics: str = "small"
    goal_band: float = 20.0
    #: obstacles keep this clearance (edge to edge) from the own ship's start and the goal band
    spawn_clearance: float = 10.0
    max_cycles: int = 500
    width: float = WIDTH
    height: float = HEIGHT
    fixed_obstacles: tuple[ObstacleShape, ...] = ()
    encounters: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_choice("dynamics", self.dynamics, tuple(DYNAMICS))
        check_choice("target_boundary", self.target_boundary, BOUNDARIES)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                check_finite(f"TaskSpec.{f.name}", v, 0.0)
        # the physical ranges (`MAX_SHIP_SPEED`, `MAX_RADIUS`, `AREA_RANGE`), as a scenario's
        for name in ("width", "height"):
            check_finite(f"TaskSpec.{name} (px)", getattr(self, name), *AREA_RANGE)
        for name in ("own_speed", "target_speed"):
            check_finite(f"TaskSpec.{name} (px/step)", getattr(self, name), 0.0, MAX_SHIP_SPEED)
        for name in ("own_radius", "target_radius", "obstacle_radius"):
            check_finite(f"TaskSpec.{name} (px)", getattr(self, name), 0.0, MAX_RADIUS, lo_open=True)
        check_finite("TaskSpec.goal_band (px)", self.goal_band, 0.0, self.height)
        check_point("TaskSpec.own_start", self.own_start, self.width, self.height)
        region = self.obstacle_region
        if isinstance(region, (str, bytes)) or not hasattr(region, "__len__") or len(region) != 4:
            raise InputTypeError(
                f"TaskSpec.obstacle_region must be (x_min, x_max, y_min, y_max), got {region!r}"
            )
        for corner, xy in (("x_min, y_min", region[0::2]), ("x_max, y_max", region[1::2])):
            check_point(f"TaskSpec.obstacle_region ({corner})", xy, self.width, self.height)
        if not (region[0] <= region[1] and region[2] <= region[3]):
            raise ValueError(
                f"TaskSpec.obstacle_region {region!r} is empty; allowed: x_min <= x_max and y_min <= y_max"
            )
        check_positive_int("TaskSpec.max_cycles", self.max_cycles)
        check_non_negative_int("TaskSpec.n_obstacles", self.n_obstacles)  # counts size the state() layout
        check_non_negative_int("TaskSpec.n_targets", self.n_targets)
        if isinstance(self.fixed_obstacles, (str, bytes)) or not hasattr(self.fixed_obstacles, "__iter__"):
            raise ValueError(
                f"TaskSpec.fixed_obstacles must be a tuple of ObstacleShape, got {self.fixed_obstacles!r}"
            )
        object.__setattr__(self, "fixed_obstacles", tuple(self.fixed_obstacles))  # a list would not hash
        for k, shape in enumerate(self.fixed_obstacles):
            if not isinstance(shape, ObstacleShape):
                raise ValueError(f"TaskSpec.fixed_obstacles[{k}] must be an ObstacleShape, got {shape!r}")
            shape.check_inside(f"TaskSpec.fixed_obstacles[{k}]", self.width, self.height)
        self._check_encounters()

    def _check_encounters(self) -> None:
        situations = self.encounters
        if isinstance(situations, (str, bytes)) or not hasattr(situations, "__iter__"):
            raise InputTypeError(
                f"TaskSpec.encounters must be a tuple of situation names, got {situations!r}; allowed names: "
                f"{', '.join(map(repr, ENCOUNTER_TYPES))}"
            )
        object.__setattr__(self, "encounters", tuple(situations))  # a list would not hash
        for name in self.encounters:
            check_choice("TaskSpec.encounters situation", name, ENCOUNTER_TYPES)
        if len(set(self.encounters)) != len(self.encounters):
            raise ValueError(
                f"TaskSpec.encounters {self.encounters!r} names a situation twice; each is drawn uniformly, "
                "so name each at most once"
            )
        if not self.encounters:
            return
        if self.n_targets < 1 or self.n_obstacles or self.fixed_obstacles:
            raise ValueError(
                f"an encounter task (TaskSpec.encounters {self.encounters!r}) places target ships only: it "
                f"needs n_targets >= 1 and no obstacles, got n_targets={self.n_targets}, "
                f"n_obstacles={self.n_obstacles} and {len(self.fixed_obstacles)} fixed obstacles"
            )
        if self.own_speed <= 0.0:
            raise ValueError(
                "an encounter task aims its targets at the own ship's track, so the own ship starts under "
                f"way: own_speed must be > 0 px/step, got {self.own_speed!r}"
            )

    @property
    def features(self) -> tuple[int, int, int]:
        """(OD, NO, VD): obstacle dynamics (2 if anything moves), number of objects (random and fixed
        obstacles, each fixed shape one, and target ships), vehicle dynamics."""
        od = 2 if self.n_targets > 0 else 1
        return od, self.n_obstacles + len(self.fixed_obstacles) + self.n_targets, DYNAMICS[self.dynamics].vd

    @property
    def state_slots(self) -> tuple[int, int]:
        """(ship slots, obstacle slots) of the global ``state()`` of an env made for this task: the own
        ship and the targets, the random and fixed obstacles, each at least `STATE_SHIPS` /
        `STATE_OBSTACLES`. An env keeps the slots of the task it was made with; a scenario or a later task
        must fit them."""
        n_obstacles = self.n_obstacles + len(self.fixed_obstacles)
        return max(STATE_SHIPS, 1 + self.n_targets), max(STATE_OBSTACLES, n_obstacles)

    def batch_refusal(self) -> str | None:
        """Why the batched env (`marine_zoo.vector`) cannot run this task, or None where it can: circle worlds
        with ``constant`` targets, from random starts or an encounter task's (drawn in Python). One test for
        every place that asks (the batched env, the Gymnasium ids' ``make_vec`` entry points, the tasks a
        curriculum can rehearse)."""
        name = repr(self.name)
        if self.fixed_obstacles:
            return f"task {name} has fixed obstacles (polygons, segments); the batched env has circles only"
        if self.n_targets and self.target_behavior != "constant":
            behavior = repr(self.target_behavior)
            return f"task {name}'s targets are {behavior}; the batched env runs 'constant' ones only"
        if self.name == "Imazu":
            return "task 'Imazu' starts from its encounter scenarios; use the single env"
        return None

    def replace(self, **changes) -> TaskSpec:
        """A copy with some fields changed (unknown fields raise ValueError)."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise ValueError(f"unknown TaskSpec field(s) {bad}; allowed: {sorted(known)}")
        return replace(self, **changes)


def _paper_tasks() -> dict[str, TaskSpec]:
    base = {
        "A": TaskSpec("A", n_obstacles=1, obstacle_region=(140.0, 260.0, 140.0, 260.0)),
        "B": TaskSpec("B", n_obstacles=2, obstacle_region=(80.0, 320.0, 100.0, 320.0)),
        "C": TaskSpec("C", n_targets=1),
        "D": TaskSpec("D", n_targets=2),
    }
    # The large ship needs about tau_speed steps to get under way; a target that starts within what it sails
    # meanwhile can make a start unavoidable (docs/tasks.md, "The planner"), so the twins keep targets that
    # much further off.
    lag = DYNAMICS["large"].tau_speed
    large = {
        f"{k}Large": v.replace(
            name=f"{k}Large",
            dynamics="large",
            target_min_start_distance=v.target_min_start_distance + v.target_speed * lag,
        )
        for k, v in base.items()
    }
    return {**base, **large}


#: The paper's Figure 7 tasks A-D and their large-own-ship twins.
TASKS: dict[str, TaskSpec] = _paper_tasks()

#: The ``Coast`` task's shores: a strait between two coasts of convex polygons, with a headland on the
#: east coast whose point (205, 240) lies across the straight line north from the own ship's start.
COASTLINE = tuple(
    ObstacleShape.polygon(corners)
    for corners in (
        [(0, 0), (70, 0), (90, 120), (0, 140)],
        [(0, 140), (90, 120), (115, 260), (0, 280)],
        [(0, 280), (115, 260), (100, 400), (0, 400)],
        [(320, 0), (400, 0), (400, 180), (300, 150)],
        [(300, 150), (400, 180), (400, 300), (205, 240)],
        [(205, 240), (400, 300), (400, 400), (290, 400)],
    )
)

#: Tasks kept apart from TASKS, the paper's complexity cube (so its A-D set and gym ids stay as they are).
#: ``Imazu``: the 22 encounter situations of `marine_zoo.scenarios.imazu`, chosen with the env's
#: ``imazu_case``; the own ship starts under way at 10 px/step, targets sail at 10 px/step and leave the
#: water at the edge. ``Coast``: the strait of :data:`COASTLINE` with 2 random islets (radius 20) in it;
#: every gap between islets, shores and the own ship's start is over 25 px (``spawn_clearance``), wider
#: than the own ship (20 px), so a way through always exists, but not straight ahead. ``Encounters``: a
#: training task of random COLREG encounters, 1-3 targets aimed at the own ship (`marine_zoo.encounters`,
#: which holds Imazu's cases out); the own ship starts under way at 10 px/step from (200, 100), with room
#: astern for a ship that overtakes it; targets leave the water at the edge (docs/tasks.md, "Encounters").
#: ``Empty``: open water, no obstacle and no target, the paper tasks' start and goal: what a policy meets
#: once traffic has passed (a policy that only ever saw objects may not sail on; docs/zoo.md, "Generalist").
BENCHMARK_TASKS: dict[str, TaskSpec] = {
    "Imazu": TaskSpec(
        "Imazu",
        n_targets=3,
        target_speed=10.0,
        target_boundary="leave",
        own_start=(200.0, 50.0),
        own_speed=10.0,
    ),
    "Encounters": TaskSpec(
        "Encounters",
        n_targets=3,
        target_boundary="leave",
        own_start=(200.0, 100.0),
        own_speed=10.0,
        encounters=ENCOUNTER_TYPES,
    ),
    "Empty": TaskSpec("Empty"),
    "Coast": TaskSpec(
        "Coast",
        n_obstacles=2,
        obstacle_region=(100.0, 300.0, 90.0, 330.0),
        spawn_clearance=25.0,
        fixed_obstacles=COASTLINE,
    ),
}


#: the named tasks the batched env runs (`TaskSpec.batch_refusal`): the paper's, their Large twins, Empty and
#: Encounters
BATCHED_TASKS = tuple(n for n, t in {**TASKS, **BENCHMARK_TASKS}.items() if t.batch_refusal() is None)

#: the tasks a policy can be trained, evaluated and recorded on by name (Imazu needs a case: `imazu_case`)
POLICY_TASKS = (*TASKS, "Empty", "Coast", "Encounters")


def get_task(task: str | TaskSpec) -> TaskSpec:
    """Resolve a task name from TASKS or BENCHMARK_TASKS (or pass a TaskSpec through)."""
    if isinstance(task, TaskSpec):
        return task
    known = {**TASKS, **BENCHMARK_TASKS}
    check_choice("task", task, tuple(known))
    return known[task]


@dataclass
class ShipPlacement:
    """One ship at the start of an episode. ``behavior`` is None for a learning agent."""

    position: tuple[float, float]
    heading: float
    speed: float
    radius: float
    dynamics: str = "small"
    behavior: str | None = "constant"
    goal: str | None = None  # the goal edge of an agent
    boundary: str = "reflect"  # a scripted ship's behaviour at the edge (one of BOUNDARIES)


@dataclass
class Placement:
    """Every object of one episode: the own ship, target ships, static obstacles."""

    own: ShipPlacement
    targets: list[ShipPlacement] = field(default_factory=list)
    obstacles: list[ObstacleShape] = field(default_factory=list)
