"""Task specifications: what a task puts in the water, and the paper's constants.

Units are the paper's pixels (px); one env step is one decision. World frame: origin bottom-left,
+x east, +y north (towards the own ship's goal); headings in radians, counter-clockwise from east.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from marine_zoo.validation import check_choice, check_finite, check_positive_int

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

#: Capacity of the global `state()` vector; a task may not hold more.
MAX_SHIPS = 8
MAX_OBSTACLES = 8

EDGES = ("top", "bottom", "left", "right")
#: what a scripted ship does at the area's edge: mirror back inside, or leave the water (it is removed)
BOUNDARIES = ("reflect", "leave")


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

    def __post_init__(self) -> None:
        check_choice("dynamics", self.dynamics, tuple(DYNAMICS))
        check_choice("target_boundary", self.target_boundary, BOUNDARIES)
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                check_finite(f"TaskSpec.{f.name}", v, 0.0)
        check_positive_int("TaskSpec.max_cycles", self.max_cycles)
        if 1 + self.n_targets > MAX_SHIPS or self.n_obstacles > MAX_OBSTACLES:
            raise ValueError(
                f"task {self.name!r} holds {self.n_targets} targets and {self.n_obstacles} obstacles; "
                f"at most {MAX_SHIPS - 1} targets and {MAX_OBSTACLES} obstacles are allowed"
            )

    @property
    def features(self) -> tuple[int, int, int]:
        """(OD, NO, VD): obstacle dynamics (2 if anything moves), number of objects, vehicle dynamics."""
        od = 2 if self.n_targets > 0 else 1
        return od, self.n_obstacles + self.n_targets, DYNAMICS[self.dynamics].vd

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
    large = {f"{k}Large": v.replace(name=f"{k}Large", dynamics="large") for k, v in base.items()}
    return {**base, **large}


#: The paper's Figure 7 tasks A-D and their large-own-ship twins.
TASKS: dict[str, TaskSpec] = _paper_tasks()

#: Tasks whose episodes are fixed encounter situations, not random placements (kept apart from TASKS,
#: the paper's complexity cube). ``Imazu``: the 22 situations of `marine_zoo.scenarios.imazu`, chosen
#: with the env's ``imazu_case``; the own ship starts under way at 10 px/step, targets sail at 10 px/step
#: and leave the water at the edge.
BENCHMARK_TASKS: dict[str, TaskSpec] = {
    "Imazu": TaskSpec(
        "Imazu",
        n_targets=3,
        target_speed=10.0,
        target_boundary="leave",
        own_start=(200.0, 50.0),
        own_speed=10.0,
    ),
}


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
    """Every object of one episode: the own ship, target ships, static obstacles ((x, y), r)."""

    own: ShipPlacement
    targets: list[ShipPlacement] = field(default_factory=list)
    obstacles: list[tuple[tuple[float, float], float]] = field(default_factory=list)
