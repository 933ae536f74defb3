"""Scripted target-ship behaviours, keyed by name.

A behaviour turns the world's state into a (v, omega) command for one ship each step. Add one by
subclassing :class:`Behavior` and registering it in :data:`BEHAVIORS`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from marine_zoo.spec import check_choice

if TYPE_CHECKING:
    from marine_zoo.world import Ship, World


class Behavior:
    """Base class: keep the ship's start speed and heading."""

    #: the behaviour's name in :data:`BEHAVIORS` (what scenarios and snapshots call it)
    name = "constant"

    #: mirror the ship back inside when it crosses the boundary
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
    """Constant velocity, reflecting off the boundary (the paper's moving obstacles)."""


class RandomWalk(Behavior):
    """Constant speed with a turn rate drawn uniformly from [-max_turn, max_turn] each step (expected:
    straight on)."""

    name = "random_walk"
    max_turn = 0.1

    def command(self, world: World, ship: Ship) -> tuple[float, float]:
        return self.speed, float(world.np_random.uniform(-self.max_turn, self.max_turn))


BEHAVIORS: dict[str, type[Behavior]] = {cls.name: cls for cls in (Constant, RandomWalk)}


def make_behavior(name: str) -> Behavior:
    check_choice("behavior", name, tuple(BEHAVIORS))
    return BEHAVIORS[name]()
