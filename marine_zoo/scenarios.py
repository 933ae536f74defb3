"""Built-in scenarios: the 22 encounter situations of Imazu (1987), the maritime field's standard test, and
a harbour entrance (:func:`harbour`: shores, breakwaters and a rock as polygons and segments).

(`marine_zoo.placements` parses and validates scenario dicts and samples random ones; this module
makes named ones.)

>>> from marine_zoo.scenarios import imazu
>>> env = marine_zoo.parallel_env(task="Imazu", imazu_case=5)        # or, on any task:
>>> env.reset(options={"scenario": imazu(5, behavior="colreg")})
>>> env.reset(options={"scenario": imazu(5, mirrored=True)})       # its mirror image (`mirror`)

Geometry, as in the open implementations, scaled to the 400 x 400 area: every ship reaches one meeting
point at one time if nobody manoeuvres. The own ship sails north at the Imazu task's speed (10 px/step)
from its start (200, 50), so it reaches the meeting point (200, 200) after ``MEETING_STEPS`` = 15 steps;
each target sails at the task's target speed (10 px/step) and starts 150 px before the point along its
heading; the slow, overtaken ship of some cases sails at ``SLOW_SPEED`` (7 px/step) from 105 px before it.
Targets leave the water at the edge (``"boundary": "leave"``).

The table is data: :data:`IMAZU_CASES` maps a case to its targets' compass headings (degrees, 0 = north,
clockwise, as the field writes them; ``"<deg>s"`` is the slow ship). Pass ``table=`` to :func:`imazu` to
swap a case (the open implementations disagree on cases 8, 12 and 22: docs/imazu.md).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping

from marine_zoo.behaviors import BEHAVIORS
from marine_zoo.spec import BENCHMARK_TASKS, OPPOSITE, check_choice
from marine_zoo.validation import InputTypeError, check_bool

#: Target headings of the 22 cases, from TUD_RL's MMG_Imazu.py (Sawada et al. 2021's table)
IMAZU_CASES: dict[int, tuple[float | str, ...]] = {
    1: (180,),
    2: (270,),
    3: ("0s",),
    4: (45,),
    5: (180, 270),
    6: (-10, -45),
    7: ("0s", -45),
    8: (180, 270),
    9: (-30, -90),
    10: (-90, 15),
    11: (90, -30),
    12: (180, -45, -10),
    13: (180, 10, 45),
    14: (-10, -45, -90),
    15: ("0s", -45, -90),
    16: (45, 90, -90),
    17: ("0s", 10, -45),
    18: (-135, -15, -30),
    19: (15, -15, -135),
    20: ("0s", -15, -90),
    21: (-15, 15, -90),
    22: ("0s", -45, -90),
}
MEETING_STEPS = 15
SLOW_SPEED = 7.0
#: the task whose own ship, target speed and radii the situations use
IMAZU_TASK = BENCHMARK_TASKS["Imazu"]


def _target(entry) -> tuple[float, bool]:
    """(compass heading in degrees, slow) of one table entry: a number, or ``"<deg>s"`` for the slow ship."""
    slow = isinstance(entry, str) and entry.endswith("s")
    try:
        return float(entry[:-1] if slow else entry), slow
    except (TypeError, ValueError):
        raise ValueError(
            f"Imazu table entry {entry!r} is not a heading; allowed: a number of degrees (0 = north, "
            "clockwise) or a string '<degrees>s' for the slow overtaken ship"
        ) from None


def imazu(
    case: int, behavior: str = "constant", table: Mapping[int, tuple] = IMAZU_CASES, mirrored: bool = False
) -> dict:
    """The scenario dict of Imazu case ``case`` (1..22 with the default ``table``).

    Args:
        case: the situation's number, a key of ``table``.
        behavior: the targets' behaviour (a name in ``marine_zoo.behaviors.BEHAVIORS``): ``constant``
            keeps course and speed, ``colreg`` gives way by the Rules.
        table: case -> target headings, in the format of :data:`IMAZU_CASES`.
        mirrored: the case's mirror image about the own ship's track (:func:`mirror`): every target
            that came from starboard comes from port, and the other way round.

    Returns:
        ``{"own_ship": {...}, "targets": [...]}`` for ``reset(options={"scenario": ...})``.
    """
    if type(case) is not int or case not in table:  # not a bool that equals 1
        raise ValueError(f"unknown Imazu case {case!r}; allowed: {', '.join(map(str, table))}")
    check_choice("behavior", behavior, tuple(BEHAVIORS))
    check_bool("mirrored", mirrored)
    task = IMAZU_TASK
    x0, y0 = task.own_start
    north = task.own_heading
    meet_x = x0 + MEETING_STEPS * task.own_speed * math.cos(north)
    meet_y = y0 + MEETING_STEPS * task.own_speed * math.sin(north)
    targets = []
    for entry in table[case]:
        compass, slow = _target(entry)
        heading = math.radians(90.0 - compass) % (2 * math.pi)  # the world's counter-clockwise from east
        speed = SLOW_SPEED if slow else task.target_speed
        back = MEETING_STEPS * speed
        position = [meet_x - back * math.cos(heading), meet_y - back * math.sin(heading)]
        targets.append({"position": position, "heading": heading, "speed": speed,
                        "radius": task.target_radius, "behavior": behavior, "boundary": "leave"})  # fmt: skip
    own = {"position": [x0, y0], "heading": north, "speed": task.own_speed, "radius": task.own_radius}
    scenario = {"own_ship": own, "targets": targets}
    return mirror(scenario) if mirrored else scenario


def mirror(scenario: Mapping) -> dict:
    """The mirror image of a scenario dict about the own ship's track: the north-south line through its
    start (x -> 2 x0 - x, every heading theta -> pi - theta, a learning target's goal edge left <-> right),
    a new dict. The world's rules are mirror-symmetric, so a policy that keeps the Rules meets in the
    mirror image the same situations with starboard and port exchanged: a crossing from starboard (give
    way) becomes one from port (stand on)."""
    if not isinstance(scenario, Mapping) or not isinstance(scenario.get("own_ship"), Mapping):
        raise InputTypeError(f"mirror needs a scenario dict with an own_ship, got {scenario!r}")
    x0 = scenario["own_ship"]["position"][0]
    mirrored = copy.deepcopy(dict(scenario))

    def point(p) -> list:
        return [2 * x0 - p[0], p[1]]

    for ship in [mirrored["own_ship"], *mirrored.get("targets", ())]:
        ship["position"] = point(ship["position"])
        if "heading" in ship:
            ship["heading"] = (math.pi - ship["heading"]) % (2 * math.pi)
        if ship.get("goal") in ("left", "right"):
            ship["goal"] = OPPOSITE[ship["goal"]]
    for obstacle in mirrored.get("obstacles", ()):
        for key in ("position", "a", "b"):
            if key in obstacle:
                obstacle[key] = point(obstacle[key])
        if "vertices" in obstacle:  # clockwise now: the parser turns it
            obstacle["vertices"] = [point(v) for v in obstacle["vertices"]]
    return mirrored


#: The harbour of :func:`harbour`: shores, breakwaters (the entrance between their heads is 60 px wide, its
#: centre at x = 270, east of the own ship's line north), a rock inside and a buoy off the entrance.
HARBOUR_OBSTACLES = (
    {"shape": "polygon", "vertices": [[0, 0], [30, 0], [50, 210], [0, 220]]},  # west shore
    {"shape": "polygon", "vertices": [[370, 0], [400, 0], [400, 220], [350, 210]]},  # east shore
    {"shape": "segment", "a": [45, 205], "b": [235, 215], "radius": 5},  # west breakwater
    {"shape": "segment", "a": [355, 205], "b": [305, 215], "radius": 5},  # east breakwater
    {"shape": "polygon", "vertices": [[110, 300], [160, 290], [145, 335]]},  # a rock inside
    {"position": [232, 120], "radius": 8},  # a buoy on the approach
)


def harbour(traffic: bool = True, behavior: str = "constant") -> dict:
    """The scenario dict of a harbour entrance: the own ship comes in from open water, through the gap
    between two breakwaters, to the goal band at the top (the inner harbour's quay).

    The own ship starts at (200, 30) heading north, on a line that meets the west breakwater: it must
    pass the buoy and turn for the entrance, whose centre lies 70 px east. With ``traffic``, a ship
    leaves the harbour down the middle of the entrance at 8 px/step and sails on out of the water
    (``"boundary": "leave"``), so the own ship must let it pass the narrows first.

    Args:
        traffic: add the outgoing ship.
        behavior: its behaviour (a name in ``marine_zoo.behaviors.BEHAVIORS``).

    Returns:
        ``{"own_ship": {...}, "obstacles": [...], "targets": [...]}`` for ``reset(options={"scenario": ...})``
        on any task (obstacles: :data:`HARBOUR_OBSTACLES`).
    """
    check_choice("behavior", behavior, tuple(BEHAVIORS))
    targets = []
    if traffic:
        targets.append({"position": [270, 330], "heading": 1.5 * math.pi, "speed": 8.0, "radius": 10.0,
                        "behavior": behavior, "boundary": "leave"})  # fmt: skip
    own = {"position": [200, 30], "heading": math.pi / 2, "radius": 10.0}
    return {"own_ship": own, "obstacles": copy.deepcopy(list(HARBOUR_OBSTACLES)), "targets": targets}
