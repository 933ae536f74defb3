"""Scripted target-ship behaviours, keyed by name.

A behaviour turns the world's state into a (v, omega) command for one ship each step. Add one by
subclassing :class:`Behavior` and registering it in :data:`BEHAVIORS`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from marine_zoo.colreg import THRESHOLDS, classify, gives_way
from marine_zoo.rules import rule
from marine_zoo.spec import BOUNDARIES, check_choice

if TYPE_CHECKING:
    from marine_zoo.world import Ship, World


class Behavior:
    """Base class: keep the ship's start speed and heading."""

    #: the behaviour's name in :data:`BEHAVIORS` (what scenarios and snapshots call it)
    name = "constant"

    #: mirror the ship back inside when it crosses the boundary; False: it leaves the water there (the
    #: world removes it). Set per ship from its placement's ``boundary`` by :func:`make_behavior`.
    reflects = True

    def reset(self, world: World, ship: Ship) -> None:
        self.speed = ship.speed

    def command(self, world: World, ship: Ship) -> tuple[float, float]:
        return self.speed, 0.0

    def expected_command(self, ship: Ship) -> tuple[float, float]:
        """The behaviour's own model of its coming commands, for a planner: the mean command, with no
        draw from the world's random generator."""
        return self.speed, 0.0


class Constant(Behavior):
    """Constant velocity (the paper's moving obstacles), reflecting off the boundary or leaving there."""


class RandomWalk(Behavior):
    """Constant speed with a turn rate drawn uniformly from [-max_turn, max_turn] each step (expected:
    straight on)."""

    name = "random_walk"
    max_turn = 0.1

    def command(self, world: World, ship: Ship) -> tuple[float, float]:
        return self.speed, float(world.np_random.uniform(-self.max_turn, self.max_turn))


class Colreg(Behavior):
    """Rule-aware traffic (COLREG Rules 13-17). It keeps its course and speed while it stands on. When it
    must keep out of the way of any ship at risk of collision (`marine_zoo.colreg.GIVE_WAY`: head-on,
    crossing give-way, overtaking), it turns to starboard by ``alteration`` degrees at ``max_turn``
    rad/step, a change large enough to be readily apparent (Rule 8), and holds it until every ship it gives
    way to has passed its closest point of approach (TCPA <= 0) or left; then it turns back to its course.
    Its speed stays the same. Expected: straight on at its current heading.

    A circle world steps it compiled (`marine_zoo.world.command_source`): there the step decides by the same
    rules (`marine_zoo.kernels._colreg_turn`) on the world's arrays, and ``turned`` / ``giving_way`` here
    keep their start values."""

    name = "colreg"
    max_turn = 0.1
    alteration = 30.0

    def reset(self, world: World, ship: Ship) -> None:
        super().reset(world, ship)
        self.turned = 0.0  # course change commanded so far (rad, counter-clockwise positive)
        self.giving_way: set[int] = set()  # indices of the ships it keeps out of the way of

    def command(self, world: World, ship: Ship) -> tuple[float, float]:
        keep = set()
        for other in world.live:
            if other is not ship:  # as `marine_zoo.colreg.encounter` classifies it
                _, tcpa, _, code = classify(
                    other.x - ship.x, other.y - ship.y, ship.heading, ship.speed, other.heading, other.speed,
                    ship.radius + other.radius, THRESHOLDS.gate,
                )  # fmt: skip
                if gives_way(code) or (other.index in self.giving_way and tcpa > 0.0):
                    keep.add(other.index)
        self.giving_way = keep
        omega = starboard_turn(bool(keep), self.turned, math.radians(self.alteration), self.max_turn)
        self.turned += omega
        return self.speed, omega


@rule
def starboard_turn(giving_way, turned, alteration, max_turn):
    """A ``colreg`` ship's turn rate: towards ``alteration`` (rad) to starboard while it is ``giving_way``,
    back to its course after, at most ``max_turn``; ``turned`` is the course change it has commanded so far.
    Counting its own commands, not its heading, keeps its course through a reflection at a wall. One rule
    for `Colreg.command` and the compiled traffic (`marine_zoo.kernels`)."""
    goal = -alteration if giving_way else 0.0
    return min(max(goal - turned, -max_turn), max_turn)


BEHAVIORS: dict[str, type[Behavior]] = {cls.name: cls for cls in (Constant, RandomWalk, Colreg)}


def make_behavior(name: str, boundary: str = "reflect") -> Behavior:
    """A fresh behaviour by name; ``boundary`` (one of ``BOUNDARIES``) says whether its ship reflects off
    the area's edge or leaves the water there."""
    check_choice("behavior", name, tuple(BEHAVIORS))
    check_choice("boundary", boundary, BOUNDARIES)
    behavior = BEHAVIORS[name]()
    behavior.reflects = boundary == "reflect"
    return behavior
