"""Traffic situations from the field's files (DNV's trafficgen, maritime-schema JSON) as scenarios.

>>> from marine_zoo.traffic_import import load_situation, load_situations
>>> env = marine_zoo.parallel_env(task="Imazu")
>>> env.reset(options={"scenario": load_situation("tests/data/trafficgen/traffic_situation_01.json")})
>>> [s.name for s in load_situations("tests/data/trafficgen")]   # a file, or every *.json of a folder

**The format.** A traffic situation is a JSON object with ``ownShip`` and ``targetShips`` (camelCase as
written; snake_case keys are read too), each ship ``{"static": ..., "initial": ..., "waypoints": [...]}``.
trafficgen (0.9: `trafficgen.types.TrafficSituation`, ``schemaVersion`` 0.2.0) writes positions as
``{"lat", "lon"}`` in the waypoints and each leg's speed as ``waypoints[i].leg.sog``, and drops
``position``, ``sog`` and ``cog`` from ``initial`` (it keeps ``heading`` and ``navStatus``); its ship length
is ``static.dimensions.length``. maritime-schema (0.0.7: `maritime_schema.types.caga.TrafficSituation`)
writes ``initial.position`` as ``{"latitude", "longitude"}``, ``initial.sog`` and ``initial.cog``,
waypoint speeds as ``waypoints[i].data.sog.value`` and the length as ``static.length``. Positions are
WGS-84 degrees, courses (``cog``, over ground) compass degrees (0 = north, clockwise), speeds (``sog``, over
ground) knots, lengths metres. A ship's start is ``initial.position``, else its first waypoint; its speed
``initial.sog``, else its first leg's; its course ``initial.cog``, else the bearing of its first leg
(waypoint 0 to 1), else ``initial.heading``. Neither format states the encounter type in the situation
file (trafficgen's is in its input, and in the title here): the env classifies every encounter itself
(`marine_zoo.colreg`).

**The conversion rule** (docs/traffic-import.md):

1. *Frame.* Every position goes to a flat north-east frame at the own ship's start (WGS-84, Fossen's
   ``llh2flat``, the projection trafficgen places its ships with), then is rotated about the own ship by
   its course so that the own ship sails up the screen: world heading pi/2 (north in the world). Ranges,
   relative bearings and courses relative to the own ship's are kept; nothing is mirrored.
2. *Speeds.* The own ship sails at the Imazu own speed, 10 px/step (a4, full ahead); every target's speed
   in px/step is 10 times its speed over the own ship's, so every speed ratio is kept (a target over
   `MAX_SHIP_SPEED` is clamped to it, with a warning in `Situation.warnings`). This fixes
   metres per px / seconds per step = own speed (m/s) / 10.
3. *Scale.* One step is ``t_meet / MEETING_STEPS`` seconds, ``t_meet`` the earliest time to the closest
   point of approach (TCPA) of the own ship with a target, both keeping course and speed: the first
   meeting comes after 15 steps, 150 px up the own ship's track, the Imazu cases' timing. Where the
   situation does not fit the area at that scale (a target would start within `START_MARGIN` of an edge),
   the scale shrinks until it does: the meeting comes sooner (`Situation.meeting_steps`), never later.
4. *Placement.* The own ship starts on the centre line, x = 200, at y = 50 (the Imazu start), higher only
   as far as a target astern needs to start inside the area (a ship overtaking it).
5. *Ships.* Every ship is a circle of the Imazu radius (10 px: one ship length is the 20 px that the
   COLREG thresholds and rule scores are scaled in), whatever its real size; targets keep course and
   speed (``behavior="constant"``, unless told) and leave the water at the edge, as in the Imazu cases.
   Later waypoints (a route) are not followed: the own ship's goal is the top edge, and a ship with more
   than one leg keeps its first (a warning says so).

What cannot be converted is refused with a ValueError naming the file and the field: no own ship, an own
ship not under way (no speed to scale), no target ship or none that approaches (every TCPA <= 0), a field
of the wrong type or range, ships that overlap at the start, or a situation so spread out that its first
meeting would come fewer than `MIN_MEETING_STEPS` steps after the start.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from marine_zoo.behaviors import BEHAVIORS
from marine_zoo.fileio import read_json
from marine_zoo.placements import parse_scenario
from marine_zoo.rules import closest_point_of_approach
from marine_zoo.scenarios import IMAZU_TASK, MEETING_STEPS
from marine_zoo.spec import MAX_SHIP_SPEED
from marine_zoo.validation import InputTypeError, check_choice, is_real

#: one knot, m/s
KNOT = 1852.0 / 3600.0
#: targets start at least this far inside every edge (px): their radius and as much again
START_MARGIN = 2 * IMAZU_TASK.target_radius
#: the fewest steps to the first meeting: Table 1's sharpest turn (0.35 rad/step) needs 5 steps to turn 90 deg
MIN_MEETING_STEPS = 5.0
# WGS-84, as trafficgen's flat-earth projection (`trafficgen.marine_system_simulator.llh2flat`)
_EARTH_RADIUS = 6378137.0
_FLATTENING = 1 / 298.257223563


@dataclass(frozen=True)
class Situation:
    """A converted traffic situation: the scenario dict and how it was made."""

    #: the file's name without .json (or ``"situation"`` for a dict)
    name: str
    #: the file's ``title`` (``""`` if none)
    title: str
    #: ``{"own_ship": ..., "targets": [...]}`` for ``reset(options={"scenario": ...})``
    scenario: dict
    #: per ship, own ship first: ``name``, ``sog`` (kn), ``cog`` (deg) and ``length`` (m, None if not given)
    ships: list[dict]
    metres_per_px: float
    seconds_per_step: float
    #: steps from the start to the first meeting (15 unless the scale shrank to fit)
    meeting_steps: float
    warnings: list[str] = field(default_factory=list)


def load_situation(source, behavior: str = "constant") -> dict:
    """The scenario dict of a traffic situation (a path to its JSON file, or the parsed dict): see
    `read_situation`."""
    return read_situation(source, behavior).scenario


def load_situations(path, behavior: str = "constant") -> list[Situation]:
    """Every traffic situation of ``path``: a JSON file, or a folder's ``*.json`` files (not its subfolders)
    in name order."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.glob("*.json") if p.is_file())
        if not files:
            raise ValueError(f"{str(path)!r} holds no traffic situation files (*.json)")
    elif path.is_file():
        files = [path]
    else:
        raise ValueError(f"{str(path)!r} is neither a traffic situation file (.json) nor a folder of them")
    return [read_situation(f, behavior) for f in files]


def read_situation(source, behavior: str = "constant") -> Situation:
    """Convert a traffic situation (a path to its JSON file, or the parsed dict) by the module's rule.

    Args:
        source: a trafficgen or maritime-schema traffic situation file, or its contents.
        behavior: the targets' behaviour (a name in ``marine_zoo.behaviors.BEHAVIORS``).

    Raises:
        ValueError: naming the file and the field that cannot be converted.
    """
    check_choice("behavior", behavior, tuple(BEHAVIORS))
    if isinstance(source, Mapping):
        where, name, data = "traffic situation", "situation", source
    else:
        where, name = repr(str(source)), Path(source).stem
        data = read_json(source, "traffic situation (a JSON object)")
    try:
        situation = _convert(data, name, behavior)
    except ValueError as e:
        raise type(e)(f"{where}: {e}") from None
    for note in situation.warnings:
        warnings.warn(f"{where}: {note}", stacklevel=2)
    return situation


def _convert(data: Mapping, name: str, behavior: str) -> Situation:
    own_data = _get(data, "ownShip")
    if own_data is None:
        raise ValueError("ownShip is missing: a traffic situation needs an own ship")
    targets_data = _get(data, "targetShips") or []
    if not isinstance(targets_data, list) or not targets_data:
        raise ValueError(f"targetShips must be a list of one ship or more, got {targets_data!r}")
    notes: list[str] = []
    own = _Ship.read("ownShip", own_data, None, notes)
    if own.sog <= 0.0:
        raise ValueError(
            f"ownShip sog is {own.sog:g} kn: the own ship must be under way (its speed sets the scale)"
        )
    targets = [_Ship.read(f"targetShips[{k}]", t, own.origin, notes) for k, t in enumerate(targets_data)]

    c0 = math.radians(own.cog)
    v_own = own.sog * KNOT
    ahead, right, tcpa = [], [], []
    for t in targets:  # metres ahead of and to starboard of the own ship, its course up (rule 1)
        ahead.append(t.north * math.cos(c0) + t.east * math.sin(c0))
        right.append(t.east * math.cos(c0) - t.north * math.sin(c0))
        dv_n = t.sog * KNOT * math.cos(math.radians(t.cog)) - v_own * math.cos(c0)
        dv_e = t.sog * KNOT * math.sin(math.radians(t.cog)) - v_own * math.sin(c0)
        tcpa.append(closest_point_of_approach(t.north, t.east, dv_n, dv_e, 0.0)[0])
    meeting = min((t for t in tcpa if t > 0.0), default=None)
    if meeting is None:
        raise ValueError(
            "no target ship approaches the own ship (every TCPA <= 0): there is no meeting to place"
        )

    # px per metre: the Imazu timing (rule 3), shrunk where a target would start outside; the own ship at
    # (200, y0), y0 >= 50 and raised only for targets astern (rule 4)
    task = IMAZU_TASK
    x_mid, y_start, margin = task.width / 2, task.own_start[1], START_MARGIN
    scale = MEETING_STEPS * task.own_speed / (v_own * meeting)
    far_side = max(abs(r) for r in right)
    top, bottom = max(0.0, *ahead), min(0.0, *ahead)
    if far_side > 0.0:
        scale = min(scale, (x_mid - margin) / far_side)
    if top > 0.0:
        scale = min(scale, (task.height - margin - y_start) / top)
    if top > bottom:
        scale = min(scale, (task.height - 2 * margin) / (top - bottom))
    y0 = max(y_start, margin - scale * bottom)
    seconds_per_step = task.own_speed / (v_own * scale)
    meeting_steps = meeting / seconds_per_step
    if meeting_steps < MIN_MEETING_STEPS:
        raise ValueError(
            f"the situation does not fit the {task.width:g} x {task.height:g} px area: its targets start "
            f"up to {max(far_side, top, -bottom) / 1852.0:.2f} NM from the own ship, so its first meeting "
            f"(TCPA {meeting / 60.0:.1f} min) would come {meeting_steps:.1f} steps after the start; allowed: "
            f"at least {MIN_MEETING_STEPS:g}"
        )

    placed = []
    for k, (t, a, r) in enumerate(zip(targets, ahead, right)):
        speed = task.own_speed * t.sog / own.sog  # rule 2
        if speed > MAX_SHIP_SPEED:
            notes.append(
                f"targetShips[{k}] sog {t.sog:g} kn is {speed:g} px/step: clamped to {MAX_SHIP_SPEED:g}"
            )
            speed = MAX_SHIP_SPEED
        heading = (math.pi / 2 - math.radians(t.cog - own.cog)) % (2 * math.pi)
        placed.append({"position": [x_mid + scale * r, y0 + scale * a], "heading": heading, "speed": speed,
                       "radius": task.target_radius, "behavior": behavior, "boundary": "leave"})  # fmt: skip
    own_ship = {
        "position": [x_mid, y0],
        "heading": math.pi / 2,
        "speed": task.own_speed,
        "radius": task.own_radius,
    }
    scenario = {"own_ship": own_ship, "targets": placed}
    try:
        parse_scenario(scenario, task, 0)  # ships that overlap at the start, more targets than an env holds
    except ValueError as e:
        raise type(e)(f"after conversion, {str(e).replace('targets[', 'targetShips[')}") from None
    return Situation(
        name=name,
        title=str(_get(data, "title") or ""),
        scenario=scenario,
        ships=[t.summary() for t in (own, *targets)],
        metres_per_px=1.0 / scale,
        seconds_per_step=seconds_per_step,
        meeting_steps=meeting_steps,
        warnings=notes,
    )


def _get(obj: Mapping, key: str):
    """``obj[key]`` by its camelCase name or its snake_case one (trafficgen reads both), else None."""
    if key in obj:
        return obj[key]
    return obj.get("".join(f"_{c.lower()}" if c.isupper() else c for c in key))


def _mapping(where: str, value) -> Mapping:
    if not isinstance(value, Mapping):
        raise InputTypeError(f"{where} must be a JSON object, got {value!r}")
    return value


def _number(where: str, value, lo: float, hi: float) -> float:
    if not is_real(value):
        raise InputTypeError(f"{where} must be a number, got {value!r}")
    if not lo <= value <= hi:  # NaN fails this too
        raise ValueError(f"{where} is {value!r}; allowed: {lo:g} to {hi:g}")
    return float(value)


@dataclass(frozen=True)
class _Ship:
    """One ship of the file: its start in metres north and east of ``origin`` (the own ship's start, (lat,
    lon) in radians), its sog (kn), cog (deg) and length (m)."""

    name: str
    origin: tuple[float, float]
    north: float
    east: float
    sog: float
    cog: float
    length: float | None

    @classmethod
    def read(cls, where: str, data, origin: tuple[float, float] | None, notes: list[str]) -> _Ship:
        """The ship ``data`` (``where``: its field, for errors); ``origin`` None: the own ship's start."""
        data = _mapping(where, data)
        initial = _mapping(f"{where}.initial", _get(data, "initial") or {})
        waypoints = _get(data, "waypoints") or []
        if not isinstance(waypoints, list):
            raise InputTypeError(f"{where}.waypoints must be a list, got {waypoints!r}")
        legs = [_mapping(f"{where}.waypoints[{i}]", w) for i, w in enumerate(waypoints[:2])]
        points = [
            _position(f"{where}.waypoints[{i}].position", w.get("position")) for i, w in enumerate(legs)
        ]
        if _get(initial, "position") is not None:
            start = _position(f"{where}.initial.position", _get(initial, "position"))
        elif points:
            start = points[0]
        else:
            raise ValueError(f"{where} has no position: neither initial.position nor waypoints[0].position")
        origin = origin or start
        north, east = _flat(start, origin)
        sog = cls._speed(where, initial, legs)
        if _get(initial, "cog") is not None:
            cog = _number(f"{where}.initial.cog", _get(initial, "cog"), 0.0, 360.0)
        elif len(points) == 2:
            (n0, e0), (n1, e1) = _flat(points[0], origin), _flat(points[1], origin)
            cog = math.degrees(math.atan2(e1 - e0, n1 - n0)) % 360.0
        elif _get(initial, "heading") is not None:
            cog = _number(f"{where}.initial.heading", _get(initial, "heading"), 0.0, 360.0)
        else:
            raise ValueError(f"{where} has no course: neither initial.cog, two waypoints nor initial.heading")
        if len(waypoints) > 2:
            notes.append(f"{where} has {len(waypoints)} waypoints: it keeps the course of its first leg")
        static = _mapping(f"{where}.static", _get(data, "static") or {})
        dimensions = _mapping(f"{where}.static.dimensions", _get(static, "dimensions") or {})
        length = dimensions.get("length", static.get("length"))
        if length is not None:
            named = "static.dimensions.length" if "length" in dimensions else "static.length"
            length = _number(f"{where}.{named}", length, 0.0, math.inf)
        return cls(str(static.get("name") or where), origin, north, east, sog, cog, length)

    @staticmethod
    def _speed(where: str, initial: Mapping, legs: list[Mapping]) -> float:
        """Knots: ``initial.sog``, else the first waypoint's leg speed (trafficgen's ``leg.sog``,
        maritime-schema's ``data.sog.value``)."""
        if _get(initial, "sog") is not None:
            return _number(f"{where}.initial.sog", _get(initial, "sog"), 0.0, math.inf)
        if legs:
            leg = _mapping(f"{where}.waypoints[0].leg", legs[0].get("leg") or {})
            if leg.get("sog") is not None:
                return _number(f"{where}.waypoints[0].leg.sog", leg["sog"], 0.0, math.inf)
            data = _mapping(f"{where}.waypoints[0].data", legs[0].get("data") or {})
            sog = _mapping(f"{where}.waypoints[0].data.sog", data.get("sog") or {})
            if sog.get("value") is not None:
                return _number(f"{where}.waypoints[0].data.sog.value", sog["value"], 0.0, math.inf)
        raise ValueError(f"{where} has no speed: neither initial.sog nor its first waypoint's leg sog")

    def summary(self) -> dict:
        return {"name": self.name, "sog": self.sog, "cog": self.cog, "length": self.length}


def _position(where: str, value) -> tuple[float, float]:
    """(lat, lon) in radians of ``{"lat", "lon"}`` (trafficgen) or ``{"latitude", "longitude"}``
    (maritime-schema), in degrees."""
    value = _mapping(where, value)
    keys = ("lat", "lon") if "lat" in value or "lon" in value else ("latitude", "longitude")
    if not all(k in value for k in keys):
        raise ValueError(f"{where} needs lat and lon (or latitude and longitude), got {dict(value)!r}")
    lat = _number(f"{where}.{keys[0]}", value[keys[0]], -90.0, 90.0)
    lon = _number(f"{where}.{keys[1]}", value[keys[1]], -180.0, 180.0)
    return math.radians(lat), math.radians(lon)


def _flat(point: tuple[float, float], origin: tuple[float, float]) -> tuple[float, float]:
    """(north, east) in metres of ``point`` from ``origin`` (both (lat, lon) in radians) on the flat earth
    tangent at ``origin``: WGS-84's meridian and prime-vertical radii there."""
    e2 = 2 * _FLATTENING - _FLATTENING**2
    s2 = math.sin(origin[0]) ** 2
    r_n = _EARTH_RADIUS / math.sqrt(1 - e2 * s2)
    r_m = r_n * (1 - e2) / (1 - e2 * s2)
    d_lon = (point[1] - origin[1] + math.pi) % (2 * math.pi) - math.pi  # across the antimeridian too
    return (point[0] - origin[0]) * r_m, d_lon * r_n * math.cos(origin[0])
