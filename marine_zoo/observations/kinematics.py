"""``kinematics``: own state plus the K nearest objects, in the observing ship's frame (the CPU default).

========================  =====================================================================
Layout (float32, [-1, 1])  8 own-state features (see ``OWN_FEATURES``), then K rows of 9
                           (``OBJECT_FEATURES``): presence, forward / lateral offset (over the
                           area's diagonal), forward / lateral relative velocity (over
                           ``velocity_scale``), radius (over ``radius_scale``), moving flag,
                           TCPA (over ``tcpa_scale``) and DCPA (over ``dcpa_scale``). Rows are
                           nearest first (edge to edge) and zero-padded.
========================  =====================================================================

TCPA and DCPA are the time to and the edge-to-edge distance at the closest point of approach if both
keep their current velocity: t* = -(p . v) / (v . v) for relative position p and velocity v (0 when
v = 0); DCPA is |p + v max(t*, 0)| - (r_ship + r_object), negative when the two would touch. They are
the collision-risk measures of the maritime field and linear in what a learner needs to weigh.

A scripted ship that mirrors off the boundary does not keep its velocity: its path over the next
``tcpa_scale`` steps is folded at each wall it meets (the world's own reflection rule, in closed form),
and the approach is the closest over the straight pieces of that path (the last piece runs on
unbounded). Without this, a target about to bounce back reads as one sailing away.

A polygon or segment obstacle reads as the disc that touches it at its nearest point to the ship
(pymunk's ``point_query``) from the inside: its radius is the shape's bounding radius capped at
``radius_scale`` (a coast reads as the largest obstacle the row can show, a small rock as a small one),
its centre lies that far behind the nearest point along the surface normal. The row's gap, offsets and
TCPA/DCPA are then those of that disc: its edge-to-edge gap is the exact distance to the shape, and it
follows the surface near the nearest point. Circle obstacles read as themselves.

A circle world (`marine_zoo.world.World.compiled`) writes its agents' rows in its compiled step
(`marine_zoo.kernels._observe`, the rules below, the batched env's own procedure); `nearest` and `_features`
observe the worlds that step through pymunk.
"""

from __future__ import annotations

import heapq
import math
from operator import itemgetter

import numpy as np
from gymnasium import spaces

from marine_zoo.observations.base import (
    OWN_FEATURES,
    OWN_MIRROR_OFFSET,
    OWN_MIRROR_SCALE,
    ObservationType,
    own_state,
    register,
)
from marine_zoo.rules import clip, closest_point_of_approach, reflected_cpa, rule
from marine_zoo.validation import check_choice, check_finite, check_positive_int

_gap = itemgetter(0)

#: the most object rows a kinematics observation may have
MAX_K_NEAREST = 256
OBJECT_FEATURES = ("present", "dx", "dy", "dvx", "dvy", "radius", "moving", "tcpa", "dcpa")
#: under the mirror, lateral offset and lateral relative velocity change sign; the rest stay
OBJECT_MIRROR_SCALE = np.array([1, 1, -1, 1, -1, 1, 1, 1, 1], np.float32)


@register("kinematics")
class KinematicsObservation(ObservationType):
    OPTIONS = ("k_nearest", "velocity_scale", "radius_scale", "tcpa_scale", "dcpa_scale")

    def __init__(
        self,
        width: float,
        height: float,
        k_nearest: int = 4,
        velocity_scale: float = 40.0,
        radius_scale: float = 50.0,
        tcpa_scale: float = 20.0,
        dcpa_scale: float = 100.0,
    ) -> None:
        super().__init__(width, height)
        self.k = check_positive_int("k_nearest", k_nearest)
        if self.k > MAX_K_NEAREST:  # the observation's length grows with it: 10**9 rows would fill the memory
            raise ValueError(f"k_nearest must be an int in 1..{MAX_K_NEAREST}, got {k_nearest!r}")
        scales = {"velocity_scale": velocity_scale, "radius_scale": radius_scale,
                  "tcpa_scale": tcpa_scale, "dcpa_scale": dcpa_scale}  # fmt: skip
        for name, value in scales.items():
            check_finite(name, value, 0.0, lo_open=True)
        self.diag = float(np.hypot(width, height))
        self.velocity_scale, self.radius_scale = float(velocity_scale), float(radius_scale)
        self.tcpa_scale, self.dcpa_scale = float(tcpa_scale), float(dcpa_scale)
        #: `object_row`'s scales
        self.scales = (self.diag, self.velocity_scale, self.radius_scale, self.tcpa_scale, self.dcpa_scale)
        n = len(OWN_FEATURES) + self.k * len(OBJECT_FEATURES)
        self.space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self._mirror_scale = np.concatenate([OWN_MIRROR_SCALE, np.tile(OBJECT_MIRROR_SCALE, self.k)])
        self._mirror_offset = np.concatenate([OWN_MIRROR_OFFSET, np.zeros(n - len(OWN_FEATURES), np.float32)])

    def mirror(self, obs: np.ndarray) -> None:
        obs *= self._mirror_scale
        obs += self._mirror_offset

    def reset(self, world) -> None:
        if world.compiled:  # its steps write the rows (`marine_zoo.kernels._observe`)
            world.observe_with(self)

    def observe(self, world, ship) -> np.ndarray:
        if world.compiled:
            return world.kinematics(self, ship)
        values = own_state(world, ship)
        h = ship.heading
        c, s = math.cos(h), math.sin(h)
        for _, o in self.nearest(world, ship):
            values.extend(self._features(world, ship, *o, c, s))
        out = np.zeros(self.space.shape, dtype=np.float32)
        out[: len(values)] = values
        return out

    def nearest(self, world, ship) -> list[tuple[float, tuple]]:
        """The K objects nearest to ``ship``, nearest first, as (gap edge to edge, (x, y, vx, vy, radius,
        moving, reflects)): other live ships, circle obstacles, then the discs that stand for polygons and
        segments; among equal gaps, in that order.

        Only the gaps are worked out for every object (one hypot each); the rows' other features, the
        costly part (TCPA/DCPA on folded paths), for the K chosen alone. So a step costs about the same
        with 50 targets in the water as with 5, past a pass over the gaps."""
        sx, sy = ship.x, ship.y
        objects = []  # (gap, (x, y, vx, vy, r, moving, reflects)); `center_gap` is the gap's rule
        for o in world.live:
            if o is not ship:
                reflects = o.behavior is not None and o.behavior.reflects
                gap = center_gap(o.x - sx, o.y - sy, o.radius)
                objects.append((gap, (o.x, o.y, o.vx, o.vy, o.radius, 1.0, reflects)))
        for o in world.circles:
            gap = center_gap(o.x - sx, o.y - sy, o.radius)
            objects.append((gap, (o.x, o.y, 0.0, 0.0, o.radius, 0.0, False)))
        for o in world.shapes:
            nearest = o.shape.point_query((sx, sy))
            (px, py), (nx, ny) = nearest.point, nearest.gradient  # the gradient: the outward unit normal
            r = min(o.radius, self.radius_scale)
            x, y = px - r * nx, py - r * ny
            objects.append((center_gap(x - sx, y - sy, r), (x, y, 0.0, 0.0, r, 0.0, False)))
        # Stable: equal gaps keep the order above. nsmallest is sorted()[:k], in O(n log k).
        if len(objects) > self.k:
            objects = heapq.nsmallest(self.k, objects, key=_gap)
        else:
            objects.sort(key=_gap)
        return objects

    def _features(self, world, ship, x, y, vx, vy, r, moving, reflects, c, s):
        dx, dy = x - ship.x, y - ship.y
        dvx, dvy = vx - ship.vx, vy - ship.vy
        if reflects:
            tcpa, dcpa = reflected_cpa(
                ship.x, ship.y, ship.vx, ship.vy, ship.radius, x, y, vx, vy, r,
                world.width, world.height, self.tcpa_scale,
            )  # fmt: skip
        else:
            tcpa, dcpa = closest_point_of_approach(dx, dy, dvx, dvy, r + ship.radius)
        return (1.0, *object_row(dx, dy, dvx, dvy, r, moving, tcpa, dcpa, c, s, *self.scales))


#: the frames `turn_rows` turns a row's offsets and relative velocities into
ROW_FRAMES = ("ship", "goal")


def turn_rows(rows, source: str, target: str):
    """Kinematics rows (N, 8 + 9 K; numpy or torch) with each object's offset and relative velocity turned
    from frame ``source`` into frame ``target`` (`ROW_FRAMES`): "ship", the observing ship's (forward,
    left: the observation's), or "goal", its goal frame (for the own ship, the world's axes, east and north,
    as a north-up frame shows them), by the own-state heading (``cos_heading``, ``sin_heading``, in the
    goal frame). A new array; the rest of each row is copied. In the goal frame, offsets and velocities are
    linear in what a frame shows; in the ship's frame they are products of it with the heading."""
    check_choice("turn_rows source", source, ROW_FRAMES)
    check_choice("turn_rows target", target, ROW_FRAMES)
    out = rows * 1
    if source == target:
        return out
    c, s = rows[:, OWN_FEATURES.index("cos_heading")], rows[:, OWN_FEATURES.index("sin_heading")]
    sign = 1.0 if target == "goal" else -1.0  # the inverse of a turn by the heading: by minus the heading
    own, width, dx = len(OWN_FEATURES), len(OBJECT_FEATURES), OBJECT_FEATURES.index("dx")
    for k in range((rows.shape[1] - own) // width):
        for first in (dx, OBJECT_FEATURES.index("dvx")):  # (dx, dy), then (dvx, dvy)
            i = own + k * width + first
            a, b = rows[:, i], rows[:, i + 1]
            out[:, i], out[:, i + 1] = c * a - sign * s * b, sign * s * a + c * b
    return out


@rule
def object_row(dx, dy, dvx, dvy, r, moving, tcpa, dcpa, c, s, diag, vs, rs, ts, ds) -> tuple:
    """A row's features after ``present``, from the object's offset, relative velocity, radius, moving
    flag, TCPA and DCPA, the observing ship's heading (cos c, sin s) and the scales
    (`KinematicsObservation.scales`)."""
    return (
        clip((c * dx + s * dy) / diag, -1.0, 1.0),  # forward (within [-1, 1] while both are in the area)
        clip((c * dy - s * dx) / diag, -1.0, 1.0),  # left
        clip((c * dvx + s * dvy) / vs, -1.0, 1.0),
        clip((c * dvy - s * dvx) / vs, -1.0, 1.0),
        min(r / rs, 1.0),
        moving,
        clip(tcpa / ts, -1.0, 1.0),
        clip(dcpa / ds, -1.0, 1.0),
    )


@rule
def center_gap(dx, dy, r):
    """The edge-to-edge gap the nearest-first order sorts by: the distance from the observing ship's
    centre to the object's, less the object's radius (the ship's own is the same for all)."""
    return math.sqrt(dx * dx + dy * dy) - r
