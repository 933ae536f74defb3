"""Placements: random ones sampled from a TaskSpec, and explicit scenarios parsed and validated.

A scenario is a dict in the DESIGN format::

    {"own_ship":  {"position": [200, 30], "heading": 1.5708, "radius": 10, "dynamics": "small"},
     "obstacles": [{"position": [200, 200], "radius": 20},
                   {"shape": "polygon", "vertices": [[40, 300], [90, 300], [70, 340]]},
                   {"shape": "segment", "a": [250, 150], "b": [390, 150], "radius": 4}],
     "targets":   [{"position": [20, 250], "heading": 0.0, "speed": 20, "radius": 10,
                    "behavior": "constant", "boundary": "reflect"}]}

An obstacle without ``shape`` is a circle. The first ``learning_targets`` targets become agents: their
``behavior`` is ignored and their ``goal`` edge defaults to the edge opposite the one they start nearest to.

Overlap at the start is judged with the shapes' own geometry (pymunk's point queries for polygons and
segments): no ship may touch anything, and circle obstacles may not touch each other; polygons
and segments may touch or overlap other obstacles (a pier runs out from the shore it joins).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pymunk

from marine_zoo import kernels, pcg64
from marine_zoo.behaviors import BEHAVIORS
from marine_zoo.encounters import sample_encounters
from marine_zoo.kernels import MAX_TRIES, OBSTACLE_FIELDS, SHIP_FIELDS
from marine_zoo.rules import LEARNING_EDGES, LEARNING_SPAWN_ALONG, edge_spawn
from marine_zoo.spec import (
    BOUNDARIES,
    DYNAMICS,
    EDGES,
    MAX_POLYGON_VERTICES,
    MAX_RADIUS,
    MAX_SHIP_SPEED,
    OBSTACLE_KINDS,
    OPPOSITE,
    ObstacleShape,
    Placement,
    ShipPlacement,
    TaskSpec,
    finite_point,
)
from marine_zoo.validation import InputTypeError, check_choice, check_point, check_real
from marine_zoo.world import add_static

_FIELDS = {
    "own_ship": ({"position"}, {"heading", "radius", "dynamics", "speed"}),
    "obstacles": ({"position", "radius"}, {"shape"}),  # a circle
    "targets": ({"position", "heading", "speed", "radius"}, {"behavior", "goal", "dynamics", "boundary"}),
}
#: the fields of the obstacles of other shapes: (required, optional)
_SHAPE_FIELDS = {"polygon": ({"shape", "vertices"}, set()), "segment": ({"shape", "a", "b"}, {"radius"})}


def sample_placement(task: TaskSpec, learning_targets: int, rng: np.random.Generator) -> Placement:
    """A random placement of the task: obstacles and targets rejection-sampled, no overlaps (the first
    ``learning_targets`` targets on an edge, `marine_zoo.rules.edge_spawn`); an encounter task's
    (``task.encounters``) drawn by `marine_zoo.encounters`. ``rng`` is left where the draws end.

    A circle world (circle obstacles only, sampled or fixed) is placed by the batched env's compiled
    procedure (`marine_zoo.kernels`, `_sample_circles`): world i of a batch seeded s places what this places
    with ``np.random.default_rng(s + i)``. The numpy procedure here serves only what that one cannot: fixed
    polygons and segments (pymunk's point queries) and generators other than PCG64. It draws the same
    numbers by the same rules.
    """
    if task.encounters:
        return sample_encounters(task, learning_targets, rng)
    own = ShipPlacement(
        task.own_start, task.own_heading, task.own_speed, task.own_radius, task.dynamics, None, "top"
    )
    learning = min(learning_targets, task.n_targets)
    fixed = list(task.fixed_obstacles)
    land, circles = [], np.empty((3, 0))  # the fixed polygons and segments; the fixed circles' x, y, r
    if fixed:
        land = [shape for _, shape in _shapes_of(fixed)]
        circles = np.array([(*o.vertices[0], o.radius) for o in fixed if o.kind == "circle"]).reshape(-1, 3).T
        if not _clear(own.position, own.radius, 0.0, *circles, land):
            raise ValueError(f"task {task.name!r}: a fixed obstacle overlaps the own ship's start")
    if isinstance(getattr(rng, "bit_generator", None), np.random.PCG64) and not land:
        return _sample_circles(task, own, learning, rng)
    # Every circle placed so far (fixed circles, the own ship, then each one sampled), as columns x, y, r
    placed = circles.shape[1]
    cx, cy, cr = np.empty((3, placed + 1 + task.n_obstacles + task.n_targets))
    cx[:placed], cy[:placed], cr[:placed] = circles

    def add(p, r: float) -> None:
        nonlocal placed
        cx[placed], cy[placed], cr[placed] = p[0], p[1], r
        placed += 1

    def free(p: np.ndarray, r: float, clearance: float = 0.0) -> bool:
        return _clear(p, r, clearance, cx[:placed], cy[:placed], cr[:placed], land)

    add(own.position, own.radius)
    obstacles = fixed
    x0, x1, y0, y1 = task.obstacle_region
    r = task.obstacle_radius
    for _ in range(task.n_obstacles):
        p = _rejection(
            lambda: _uniform_point(rng, x0, x1, y0, y1),
            lambda p: (
                free(p, r, task.spawn_clearance)
                and p[1] + r + task.spawn_clearance <= task.height - task.goal_band
            ),
            "obstacle",
            task,
        )
        add(p, r)
        obstacles.append(ObstacleShape.circle((float(p[0]), float(p[1])), r))

    targets = []
    rt = task.target_radius
    start = np.asarray(task.own_start)
    for i in range(task.n_targets):
        if i < learning:
            e = int(rng.integers(len(LEARNING_EDGES)))
            spawn = _rejection(
                lambda e=e: edge_spawn(e, rng.uniform(*LEARNING_SPAWN_ALONG), task.width, task.height),
                lambda p: free(p[:2], rt),
                "target",
                task,
            )
            p, heading, goal = spawn[:2], float(spawn[2]), OPPOSITE[LEARNING_EDGES[e]]
            ship = ShipPlacement((float(p[0]), float(p[1])), heading, 0.0, rt, "small", None, goal)
        else:
            p = _rejection(
                lambda: _uniform_point(rng, rt, task.width - rt, rt, task.height - rt),
                lambda p: free(p, rt) and np.hypot(*(p - start)) >= task.target_min_start_distance,
                "target",
                task,
            )
            heading = float(rng.uniform(0.0, 2 * math.pi))
            ship = ShipPlacement(
                (float(p[0]), float(p[1])),
                heading,
                task.target_speed,
                rt,
                "small",
                task.target_behavior,
                boundary=task.target_boundary,
            )
        add(p, rt)
        targets.append(ship)
    return Placement(own, targets, obstacles)


def _sample_circles(task: TaskSpec, own: ShipPlacement, learning: int, rng: np.random.Generator) -> Placement:
    """`sample_placement` of a circle world with ``learning`` learning targets, by `marine_zoo.kernels`'s
    `_sample` (one world) drawing from ``rng``'s PCG64 stream, which goes on where those draws end."""
    fixed = task.fixed_obstacles
    s, f, o = 1 + task.n_targets, len(fixed), task.n_obstacles
    ships, obstacles = np.zeros((len(SHIP_FIELDS), 1, s)), np.zeros((len(OBSTACLE_FIELDS), 1, f + o))
    for k, circle in enumerate(fixed):  # the given obstacles, which `_sample` places around
        obstacles[:, 0, k] = *circle.vertices[0], circle.radius
    placed, edges = np.empty((3, s + f + o)), np.empty(learning, np.int64)
    states = pcg64.from_state(rng.bit_generator.state)[None]
    failed = kernels.sample_world(states, ships, obstacles, placed, edges, tuple(kernels.starts(task)))
    rng.bit_generator.state = pcg64.to_state(states[0])
    if failed >= 0:
        _refuse("obstacle" if failed < f + o else "target", task)
    ox, oy, _ = obstacles[:, 0, f:].tolist()
    r = task.obstacle_radius
    circles = list(fixed) + [ObstacleShape.circle((x, y), r) for x, y in zip(ox, oy, strict=True)]
    x, y, h = (ships[SHIP_FIELDS.index(k), 0, 1:].tolist() for k in ("x", "y", "heading"))
    starts = list(zip(zip(x, y, strict=True), h, strict=True))
    rt, behavior, boundary = task.target_radius, task.target_behavior, task.target_boundary
    targets = [
        ShipPlacement(p, heading, 0.0, rt, "small", None, OPPOSITE[LEARNING_EDGES[e]])
        for (p, heading), e in zip(starts, edges.tolist())  # zip stops at the learning ones
    ]
    targets += [
        ShipPlacement(p, heading, task.target_speed, rt, "small", behavior, boundary=boundary)
        for p, heading in starts[learning:]
    ]
    return Placement(own, targets, circles)


def _shapes_of(obstacles: list[ObstacleShape]) -> list[tuple[int, pymunk.Shape]]:
    """(index, pymunk shape) of every polygon and segment among ``obstacles``, in a space of their own so
    that their point queries answer."""
    shaped = [(k, o) for k, o in enumerate(obstacles) if o.kind != "circle"]
    if not shaped:
        return []  # no space to build (a reset of a circle task pays nothing)
    space = pymunk.Space()
    return [(k, add_static(space, o)) for k, o in shaped]


def _uniform_point(rng: np.random.Generator, x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    """A point uniform in [x0, x1) x [y0, y1): the numbers and the generator's state after it are those of
    ``rng.uniform((x0, y0), (x1, y1))`` (x then y, each ``low + (high - low) * u``), drawn as two scalars,
    which costs a tenth of the array call (dense tasks draw one per try)."""
    return np.array((rng.uniform(x0, x1), rng.uniform(y0, y1)))


def _clear(p, r: float, clearance: float, cx, cy, cr, land) -> bool:
    """Whether a circle of radius r at p keeps ``clearance`` from the circles (columns ``cx``, ``cy``,
    ``cr``), tested in one numpy pass (dense tasks sample tens of circles, each after several tries), and
    from the shapes ``land`` (pymunk's point queries)."""
    return bool((np.hypot(p[0] - cx, p[1] - cy) > (r + cr) + clearance).all()) and all(
        shape.point_query(tuple(p)).distance > r + clearance for shape in land
    )


def _rejection(draw, ok, what: str, task: TaskSpec) -> np.ndarray:
    for _ in range(MAX_TRIES):
        p = np.asarray(draw(), dtype=np.float64)
        if ok(p):
            return p
    _refuse(what, task)


def _refuse(what: str, task: TaskSpec):
    raise ValueError(f"could not place a {what} in task {task.name!r} without overlap; enlarge its region")


def _nearest_edge(p: tuple[float, float], task: TaskSpec) -> str:
    x, y = p
    d = {"left": x, "right": task.width - x, "bottom": y, "top": task.height - y}
    return min(d, key=d.get)


def to_scenario(placement: Placement) -> dict:
    """The scenario dict of a placement (`sample_placement`'s, say), which `parse_scenario` turns back into
    the same placement: a random start saved, replayed, or given to another env."""

    def ship(p: ShipPlacement) -> dict:
        out = {"position": list(p.position), "heading": p.heading, "speed": p.speed, "radius": p.radius,
               "dynamics": p.dynamics}  # fmt: skip
        if p.behavior is not None:
            out.update(behavior=p.behavior, boundary=p.boundary)
        elif p is not placement.own:
            out["goal"] = p.goal
        return out

    def obstacle(o: ObstacleShape) -> dict:
        if o.kind == "circle":
            return {"position": list(o.vertices[0]), "radius": o.radius}
        if o.kind == "polygon":
            return {"shape": "polygon", "vertices": [list(v) for v in o.vertices]}
        return {"shape": "segment", "a": list(o.vertices[0]), "b": list(o.vertices[1]), "radius": o.radius}

    return {
        "own_ship": ship(placement.own),
        "targets": [ship(t) for t in placement.targets],
        "obstacles": [obstacle(o) for o in placement.obstacles],
    }


def parse_scenario(
    scenario: Mapping, task: TaskSpec, learning_targets: int, state_slots: tuple[int, int] | None = None
) -> Placement:
    """Validate an explicit scenario and turn it into a Placement (ValueError naming what is wrong).

    ``state_slots``: the (ship, obstacle) slots of the env's global state (`TaskSpec.state_slots` of the
    task the env was made with; by default ``task``'s own). A scenario that holds more is refused: its
    extra objects would be missing from ``state()``.
    """
    if not isinstance(scenario, Mapping):
        raise InputTypeError(f"scenario must be a dict, got {type(scenario).__name__}")
    _check_keys("scenario", scenario, {"own_ship"}, {"obstacles", "targets"})
    o = _check_object("own_ship", scenario["own_ship"], task)
    own = ShipPlacement(
        o["position"],
        float(o.get("heading", task.own_heading)),
        float(o.get("speed", task.own_speed)),
        float(o.get("radius", task.own_radius)),
        o.get("dynamics", task.dynamics),
        None,
        "top",
    )
    obstacles = [
        _check_obstacle(f"obstacles[{k}]", ob, task) for k, ob in enumerate(_list(scenario, "obstacles"))
    ]
    targets = []
    raw_targets = _list(scenario, "targets")
    check_capacity("the scenario", len(raw_targets), len(obstacles), state_slots or task.state_slots)
    if learning_targets > len(raw_targets):
        raise ValueError(
            f"learning_targets={learning_targets} but the scenario has {len(raw_targets)} targets; "
            f"allowed: 0..{len(raw_targets)}"
        )
    for k, t in enumerate(raw_targets):
        t = _check_object(f"targets[{k}]", t, task)
        learning = k < learning_targets
        if "goal" in t:  # checked on every target, as its other fields are (a scripted one ignores it)
            check_choice(f"targets[{k}].goal", t["goal"], EDGES)
        goal = t.get("goal", OPPOSITE[_nearest_edge(t["position"], task)]) if learning else None
        targets.append(
            ShipPlacement(
                t["position"],
                float(t["heading"]),
                float(t["speed"]),
                float(t["radius"]),
                t.get("dynamics", "small"),
                None if learning else t.get("behavior", task.target_behavior),
                goal,
                t.get("boundary", task.target_boundary),
            )
        )
    placement = Placement(own, targets, obstacles)
    _check_overlap(placement)
    return placement


def check_capacity(what: str, n_targets: int, n_obstacles: int, state_slots: tuple[int, int]) -> None:
    """Refuse ``what`` (a scenario, a task) holding more targets or obstacles than an env's global state
    has slots for (``state_slots``: ships, obstacles), naming both."""
    ships, obstacles = state_slots
    if 1 + n_targets > ships or n_obstacles > obstacles:
        raise ValueError(
            f"{what} holds {n_targets} targets and {n_obstacles} obstacles; at most {ships - 1} targets and "
            f"{obstacles} obstacles fit this env (its state() has {ships} ship and {obstacles} obstacle "
            "slots, sized by the task it was made with); make the env with a task that holds as many"
        )


def _list(scenario: Mapping, group: str) -> list:
    """The scenario's ``group`` ("targets", "obstacles"): a list or tuple, empty when it is absent."""
    items = scenario.get(group, [])
    if not isinstance(items, (list, tuple)):
        raise InputTypeError(f"scenario {group} must be a list of dicts, got {items!r}")
    return list(items)


def _check_keys(where: str, obj: Mapping, required: set, optional: set) -> None:
    missing = sorted(required - set(obj))
    if missing:
        raise ValueError(f"{where} is missing field(s) {missing}; required: {sorted(required)}")
    unknown = sorted(set(obj) - required - optional, key=repr)
    if unknown:
        raise ValueError(f"{where} has unknown field(s) {unknown}; allowed: {sorted(required | optional)}")


def _check_obstacle(where: str, obj, task: TaskSpec) -> ObstacleShape:
    """An obstacle dict as an `ObstacleShape` (ValueError naming ``where`` and the bad value)."""
    if not isinstance(obj, Mapping):
        raise InputTypeError(f"{where} must be a dict, got {obj!r}")
    kind = obj.get("shape", "circle")
    check_choice(f"{where}.shape", kind, OBSTACLE_KINDS)
    if kind == "circle":
        obj = _check_object(where, obj, task)
        return ObstacleShape.circle(obj["position"], float(obj["radius"]))
    _check_keys(where, obj, *_SHAPE_FIELDS[kind])
    # each point's type named by its field here; the shape's own checks (a point outside the area,
    # too few corners, a dent) follow in its words
    try:
        if kind == "polygon":
            raw = obj["vertices"]
            if not isinstance(raw, (list, tuple)) or len(raw) > MAX_POLYGON_VERTICES:
                error = ValueError if isinstance(raw, (list, tuple)) else InputTypeError
                raise error(
                    f"{where}.vertices must be a list of 3 to {MAX_POLYGON_VERTICES} points [x, y], "
                    f"got {raw!r}"
                )
            corners = [finite_point(f"{where}.vertices[{i}]", v) for i, v in enumerate(raw)]
            shape = ObstacleShape.polygon(corners)
        else:
            a, b = (finite_point(f"{where}.{end}", obj[end]) for end in ("a", "b"))
            radius = check_real(f"{where}.radius", obj.get("radius", 0.0), 0.0, MAX_RADIUS, unit="px")
            shape = ObstacleShape.segment(a, b, radius)
    except ValueError as e:
        if where in str(e):
            raise
        raise type(e)(f"{where}: {e}") from None
    shape.check_inside(where, task.width, task.height)
    return shape


def _check_object(where: str, obj, task: TaskSpec) -> dict:
    if not isinstance(obj, Mapping):
        raise InputTypeError(f"{where} must be a dict, got {obj!r}")
    group = where.split("[")[0]
    _check_keys(where, obj, *_FIELDS[group])
    out = dict(obj)
    # Every number is a real number (not a bool or a string) in its range (`marine_zoo.spec`'s
    # MAX_SHIP_SPEED and MAX_RADIUS, the area): NaN or infinite values would put NaN into observations,
    # and a ship faster than the area is wide would leave it.
    out["position"] = check_point(f"{where}.position", obj["position"], task.width, task.height)
    if "heading" in obj:
        out["heading"] = check_real(f"{where}.heading", obj["heading"])
    if "speed" in obj:
        out["speed"] = check_real(f"{where}.speed", obj["speed"], 0.0, MAX_SHIP_SPEED, unit="px/step")
    if "radius" in obj:
        out["radius"] = check_real(f"{where}.radius", obj["radius"], 0.0, MAX_RADIUS, lo_open=True, unit="px")
    if "dynamics" in obj:
        check_choice(f"{where}.dynamics", obj["dynamics"], tuple(DYNAMICS))
    if "behavior" in obj:
        check_choice(f"{where}.behavior", obj["behavior"], tuple(BEHAVIORS))
    if "boundary" in obj:
        check_choice(f"{where}.boundary", obj["boundary"], BOUNDARIES)
    return out


def _check_overlap(p: Placement) -> None:
    ships = [("own_ship", p.own.position, p.own.radius)]
    ships += [(f"targets[{k}]", t.position, t.radius) for k, t in enumerate(p.targets)]
    named = ships + [
        (f"obstacles[{k}]", o.vertices[0], o.radius) for k, o in enumerate(p.obstacles) if o.kind == "circle"
    ]
    n = len(named)
    pairs = ((a, b) for a in range(n) for b in range(a + 1, n))
    if n > 16:
        # A dense scenario has thousands of pairs: numpy sifts them all at once, with a little slack, and the
        # pairs it keeps are judged as always, with math.dist, in the same order (the first overlap is named).
        xy = np.array([position for _, position, _ in named], dtype=np.float64)
        reach = np.array([radius for _, _, radius in named], dtype=np.float64)
        near = (
            np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1)) <= reach[:, None] + reach + 1e-6
        )
        pairs = zip(*np.nonzero(np.triu(near, 1)), strict=True)
    for a, b in pairs:
        (na, pa, ra), (nb, pb, rb) = named[a], named[b]
        if math.dist(pa, pb) <= ra + rb:
            raise ValueError(f"scenario objects {na} and {nb} overlap at the start")
    for k, shape in _shapes_of(p.obstacles):
        for name, position, r in ships:
            if shape.point_query(position).distance <= r:
                raise ValueError(f"scenario objects {name} and obstacles[{k}] overlap at the start")
