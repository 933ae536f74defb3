"""COLREG encounters: collision risk and the situation between two ships, and per-episode compliance.

:func:`encounter` takes any two ship states (anything with ``x``, ``y``, ``heading``, ``speed`` and
``radius``: a world ``Ship``, a snapshot's ``ShipState`` or a hand-made :class:`Vessel`) and returns, from
the first ship's point of view:

==============  ==========================================================================================
``bearing``     relative bearing of the other ship, degrees clockwise from the bow, in [0, 360): 90 is
                abeam to starboard, 270 abeam to port (the maritime convention, unlike the world's
                counter-clockwise headings)
``tcpa``        time to the closest point of approach, steps, if both keep their velocity (< 0: passed)
``dcpa``        distance at that point, edge to edge, px (<= 0: they would touch)
``range``       distance now, edge to edge, px
``situation``   one of :data:`SITUATIONS`; ``"none"`` unless there is a risk of collision
==============  ==========================================================================================

There is a risk of collision when the ships close (0 < TCPA <= ``tcpa``) to a DCPA <= ``dcpa`` (the gate
of :class:`Thresholds`). Then, in the order of the Rules:

1. ``overtaking`` (Rule 13): this ship comes up from more than 22.5 deg abaft the other's beam, i.e. it
   lies at a relative bearing of 112.5-247.5 deg from the other ship;
2. ``being overtaken`` (Rule 13): the other ship lies 112.5-247.5 deg from this ship's bow;
3. ``head-on`` (Rule 14): the other ship nearly dead ahead (within ``head_on_bearing``) on a nearly
   reciprocal course (within ``head_on_course`` of 180 deg);
4. ``crossing give-way`` (Rule 15): the other ship on this ship's starboard side (bearing < 180);
5. ``crossing stand-on`` (Rule 17): the other ship on its port side.

Distances are edge to edge, like ``min_distance`` and the kinematics observation's DCPA; ships of radius
0 give the field's centre-to-centre figures. Where the thresholds come from: docs/imazu.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from marine_zoo.rules import closest_point_of_approach, rule
from marine_zoo.spec import MAX_TURN

SITUATIONS = ("head-on", "crossing give-way", "crossing stand-on", "overtaking", "being overtaken", "none")
#: short codes, as NTNU's colav-simulator names them (give-way GW, stand-on SO)
CODES = {"head-on": "HO", "crossing give-way": "CRGW", "crossing stand-on": "CRSO",
         "overtaking": "OTGW", "being overtaken": "OTSO", "none": "-"}  # fmt: skip
#: the situations' indices, as `classify` returns them
HEAD_ON, CROSSING_GIVE_WAY, CROSSING_STAND_ON, OVERTAKING, BEING_OVERTAKEN, NONE = range(len(SITUATIONS))
#: this ship must keep out of the way (Rules 13-15; `gives_way`)
GIVE_WAY = ("head-on", "crossing give-way", "overtaking")
#: ... and turn to starboard to do it (Rules 14 and 15; an overtaking ship may pass on either side)
STARBOARD = ("head-on", "crossing give-way")
#: this ship must keep its course and speed (Rule 17)
STAND_ON = ("crossing stand-on", "being overtaken")


@dataclass(frozen=True)
class Thresholds:
    """Angles in degrees, distances in px (edge to edge), times in steps. Sources in docs/imazu.md."""

    #: head-on: the other ship within this of dead ahead ...
    head_on_bearing: float = 6.0
    #: ... on a course within this of reciprocal
    head_on_course: float = 6.0
    #: overtaking sector: more than 22.5 deg abaft the beam, bearings [abaft_beam, 360 - abaft_beam]
    abaft_beam: float = 112.5
    #: risk of collision: DCPA at most this ...
    dcpa: float = 30.0
    #: ... within this many steps
    tcpa: float = 20.0
    #: compliance: a course change above this is a manoeuvre, at most this keeps course
    course_change: float = 5.0
    #: compliance: a relative speed change above this is a manoeuvre (Rule 17 keeps course and speed)
    speed_change: float = 0.2

    @property
    def gate(self) -> tuple[float, float, float, float, float]:
        """What `classify` reads: head_on_bearing, head_on_course, abaft_beam, dcpa, tcpa."""
        return self.head_on_bearing, self.head_on_course, self.abaft_beam, self.dcpa, self.tcpa


THRESHOLDS = Thresholds()


class Vessel(NamedTuple):
    """A ship state for :func:`encounter`: world frame, heading in radians counter-clockwise from east."""

    x: float
    y: float
    heading: float
    speed: float
    radius: float = 0.0


class Encounter(NamedTuple):
    """What :func:`encounter` returns (the module's table)."""

    bearing: float
    tcpa: float
    dcpa: float
    range: float
    situation: str


@rule
def clockwise_degrees(angle):
    """A clockwise angle in radians as degrees in [0, 360)."""
    return math.degrees(angle) % 360.0


@rule
def classify(dx, dy, own_heading, own_speed, other_heading, other_speed, reach, gate):
    """The encounter of a ship with another ``(dx, dy)`` from it, edge to edge at ``reach`` (the sum of
    their radii), from the first ship's bridge: (bearing, tcpa, dcpa, the situation's index into
    `SITUATIONS`). ``gate``: `Thresholds.gate`. One rule for `encounter` and the compiled ``colreg``
    traffic (`marine_zoo.kernels`)."""
    head_on_bearing, head_on_course, aft, dcpa_gate, tcpa_gate = gate
    dvx = other_speed * math.cos(other_heading) - own_speed * math.cos(own_heading)
    dvy = other_speed * math.sin(other_heading) - own_speed * math.sin(own_heading)
    tcpa, dcpa = closest_point_of_approach(dx, dy, dvx, dvy, reach)
    direction = math.atan2(dy, dx)
    bearing = clockwise_degrees(own_heading - direction)  # clockwise from own's bow
    if not (0.0 < tcpa <= tcpa_gate and dcpa <= dcpa_gate):
        return bearing, tcpa, dcpa, NONE
    if aft <= clockwise_degrees(other_heading - direction - math.pi) <= 360.0 - aft:
        return bearing, tcpa, dcpa, OVERTAKING
    if aft <= bearing <= 360.0 - aft:
        return bearing, tcpa, dcpa, BEING_OVERTAKEN
    if (
        min(bearing, 360.0 - bearing) <= head_on_bearing
        and abs(clockwise_degrees(own_heading - other_heading) - 180.0) <= head_on_course
    ):
        return bearing, tcpa, dcpa, HEAD_ON
    return bearing, tcpa, dcpa, CROSSING_GIVE_WAY if bearing < 180.0 else CROSSING_STAND_ON


@rule
def gives_way(code):
    """Whether a ship in situation ``code`` (an index into `SITUATIONS`) must keep out of the way
    (`GIVE_WAY`)."""
    return code == HEAD_ON or code == CROSSING_GIVE_WAY or code == OVERTAKING


def encounter(own, other, thresholds: Thresholds = THRESHOLDS) -> Encounter:
    """The encounter of ``own`` with ``other`` from ``own``'s bridge (see the module's table)."""
    dx, dy = other.x - own.x, other.y - own.y
    reach = own.radius + other.radius
    bearing, tcpa, dcpa, code = classify(
        dx, dy, own.heading, own.speed, other.heading, other.speed, reach, thresholds.gate
    )
    return Encounter(bearing, tcpa, dcpa, math.hypot(dx, dy) - reach, SITUATIONS[code])


def port_turn(turn: float, encounters) -> float:
    """The ``colreg`` reward's penalty: the port part of a turn rate (rad/step, counter-clockwise
    positive) over the largest action's, when any of ``encounters`` calls for a starboard turn
    (head-on or crossing give-way); else 0."""
    if turn <= 0.0 or not any(e.situation in STARBOARD for e in encounters):
        return 0.0
    return min(turn / MAX_TURN, 1.0)


class _TargetLog:
    """One other ship's encounter, from the first step with a risk of collision until it has passed."""

    __slots__ = ("situation", "first_risk", "course", "speed", "open", "starboard", "port", "manoeuvre_step",
                 "min_distance")  # fmt: skip

    def __init__(self) -> None:
        self.situation, self.first_risk, self.open = "none", None, False
        self.starboard = self.port = 0.0  # largest course changes to each side (deg)
        self.manoeuvre_step = None
        self.min_distance = math.inf


class ComplianceLog:
    """Per-episode COLREG compliance of one ship with every other ship it meets.

    ``update(step, ship, encounters)`` after every step (and at the start, step 0) with the ship's
    :func:`encounter` with each other ship and the closest approach during the step (``{name: (encounter,
    gap)}``). An encounter opens at its first risk of collision (its situation then is the one judged) and
    closes once the other ship has passed its closest point of approach (TCPA <= 0) or left. While it is
    open the ship's course is compared with its course at first risk. ``result()`` gives per ship:

    =====================  ===============================================================================
    ``situation``          the situation at first risk (``"none"``: never at risk)
    ``first_risk``         the step of the first risk (None: never)
    ``min_distance``       closest approach over the episode, edge to edge, px
    ``course_change``      the largest course change while the encounter was open, degrees, starboard
                           positive
    ``manoeuvre``          ``"starboard"``, ``"port"`` or ``"none"`` (no course change above the threshold)
    ``manoeuvre_step``     the first step of the encounter with a manoeuvre (course or speed), or None
    ``starboard``          head-on and crossing give-way: the manoeuvre was to starboard (Rules 14-15)
    ``kept_course``        crossing stand-on and being overtaken: course and speed kept (Rule 17)
    ``compliant``          ``starboard`` or ``kept_course``, whichever applies; None for other situations
    =====================  ===============================================================================

    and for the episode ``first_manoeuvre`` (the first step the ship's course or speed left its start
    values) and ``score``, the share of judged encounters that were compliant (None when none was judged).
    """

    def __init__(self, ship, thresholds: Thresholds = THRESHOLDS) -> None:
        self.thresholds = thresholds
        self.start = (ship.heading, ship.speed)
        self.first_manoeuvre = None
        self.targets: dict[str, _TargetLog] = {}

    def _manoeuvred(self, ship, course: float, speed: float) -> tuple[float, bool]:
        """The ship's course change from ``course`` (degrees, starboard positive), and whether it has
        manoeuvred from (course, speed)."""
        change = (math.degrees(course - ship.heading) + 180.0) % 360.0 - 180.0
        speed_changed = speed > 0.0 and abs(ship.speed - speed) > self.thresholds.speed_change * speed
        return change, abs(change) > self.thresholds.course_change or speed_changed

    def update(self, step: int, ship, encounters: dict) -> None:
        """Log step ``step``: ``ship`` now and ``{name: (encounter, gap)}`` for every other ship."""
        if self.first_manoeuvre is None and self._manoeuvred(ship, *self.start)[1]:
            self.first_manoeuvre = step
        for name, (e, gap) in encounters.items():
            log = self.targets.get(name)
            if log is None:
                log = self.targets[name] = _TargetLog()
            log.min_distance = min(log.min_distance, gap)
            if log.first_risk is None and e.situation != "none":
                log.situation, log.first_risk, log.open = e.situation, step, True
                log.course, log.speed = ship.heading, ship.speed
            if not log.open:
                continue
            change, manoeuvre = self._manoeuvred(ship, log.course, log.speed)
            log.starboard, log.port = max(log.starboard, change), max(log.port, -change)
            if manoeuvre and log.manoeuvre_step is None:
                log.manoeuvre_step = step
            log.open = e.tcpa > 0.0
        for name in self.targets.keys() - encounters.keys():
            self.targets[name].open = False  # the other ship left the water

    def result(self) -> dict:
        """The episode's compliance so far (the class's table)."""
        t = self.thresholds
        targets, judged = {}, []
        for name, log in self.targets.items():
            change = log.starboard if log.starboard >= log.port else -log.port
            side = "none" if abs(change) <= t.course_change else ("starboard" if change > 0 else "port")
            starboard = side == "starboard" if log.situation in STARBOARD else None
            kept = log.manoeuvre_step is None if log.situation in STAND_ON else None
            compliant = starboard if starboard is not None else kept
            if compliant is not None:
                judged.append(compliant)
            targets[name] = {
                "situation": log.situation,
                "first_risk": log.first_risk,
                "min_distance": log.min_distance,
                "course_change": change,
                "manoeuvre": side,
                "manoeuvre_step": log.manoeuvre_step,
                "starboard": starboard,
                "kept_course": kept,
                "compliant": compliant,
            }
        score = sum(judged) / len(judged) if judged else None
        return {"targets": targets, "first_manoeuvre": self.first_manoeuvre, "score": score}
