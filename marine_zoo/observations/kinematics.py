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
"""

from __future__ import annotations

import math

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

OBJECT_FEATURES = ("present", "dx", "dy", "dvx", "dvy", "radius", "moving", "tcpa", "dcpa")
#: under the mirror, lateral offset and lateral relative velocity change sign; the rest stay
OBJECT_MIRROR_SCALE = np.array([1, 1, -1, 1, -1, 1, 1, 1, 1], np.float32)


def closest_point_of_approach(dx: float, dy: float, dvx: float, dvy: float, reach: float):
    """(TCPA in steps, DCPA edge to edge in px) of relative position (dx, dy) and velocity (dvx, dvy)."""
    vv = dvx * dvx + dvy * dvy
    t = 0.0 if vv == 0.0 else -(dx * dvx + dy * dvy) / vv
    ahead = max(t, 0.0)
    return t, math.hypot(dx + dvx * ahead, dy + dvy * ahead) - reach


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
        if int(k_nearest) != k_nearest or k_nearest < 1:
            raise ValueError(f"k_nearest must be a positive integer, got {k_nearest!r}")
        scales = {"velocity_scale": velocity_scale, "radius_scale": radius_scale,
                  "tcpa_scale": tcpa_scale, "dcpa_scale": dcpa_scale}  # fmt: skip
        for name, value in scales.items():
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        self.k = int(k_nearest)
        self.diag = float(np.hypot(width, height))
        self.velocity_scale, self.radius_scale = float(velocity_scale), float(radius_scale)
        self.tcpa_scale, self.dcpa_scale = float(tcpa_scale), float(dcpa_scale)
        n = len(OWN_FEATURES) + self.k * len(OBJECT_FEATURES)
        self.space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self._mirror_scale = np.concatenate([OWN_MIRROR_SCALE, np.tile(OBJECT_MIRROR_SCALE, self.k)])
        self._mirror_offset = np.concatenate([OWN_MIRROR_OFFSET, np.zeros(n - len(OWN_FEATURES), np.float32)])

    def mirror(self, obs: np.ndarray) -> None:
        obs *= self._mirror_scale
        obs += self._mirror_offset

    def observe(self, world, ship) -> np.ndarray:
        h = ship.heading
        c, s = math.cos(h), math.sin(h)
        rows = []  # (gap, features) per other object
        for o in world.live:
            if o is not ship:
                rows.append(self._row(ship, o.x, o.y, o.vx, o.vy, o.radius, 1.0, c, s))
        for o in world.obstacles:
            rows.append(self._row(ship, o.x, o.y, 0.0, 0.0, o.radius, 0.0, c, s))
        rows.sort(key=lambda r: r[0])
        values = own_state(world, ship)
        for _, feats in rows[: self.k]:
            values.extend(feats)
        out = np.zeros(self.space.shape, dtype=np.float32)
        out[: len(values)] = values
        return out

    def _row(self, ship, x, y, vx, vy, r, moving, c, s):
        dx, dy = x - ship.x, y - ship.y
        dvx, dvy = vx - ship.vx, vy - ship.vy
        gap = math.hypot(dx, dy) - r
        tcpa, dcpa = closest_point_of_approach(dx, dy, dvx, dvy, r + ship.radius)
        vs = self.velocity_scale
        return gap, (
            1.0,
            (c * dx + s * dy) / self.diag,  # forward
            (c * dy - s * dx) / self.diag,  # left
            min(max((c * dvx + s * dvy) / vs, -1.0), 1.0),
            min(max((c * dvy - s * dvx) / vs, -1.0), 1.0),
            min(r / self.radius_scale, 1.0),
            moving,
            min(max(tcpa / self.tcpa_scale, -1.0), 1.0),
            min(max(dcpa / self.dcpa_scale, -1.0), 1.0),
        )
