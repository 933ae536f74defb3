"""``kinematics``: own state plus the K nearest objects, in the observing ship's frame (the CPU default).

========================  =====================================================================
Layout (float32, [-1, 1])  8 own-state features (see ``OWN_FEATURES``), then K rows of 7:
                           presence, forward / lateral offset (over the area's diagonal),
                           forward / lateral relative velocity (over ``velocity_scale``),
                           radius (over ``radius_scale``), moving flag. Rows are nearest first
                           (edge to edge) and zero-padded.
========================  =====================================================================
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from marine_zoo.observations.base import OWN_FEATURES, ObservationType, own_state, register

OBJECT_FEATURES = ("present", "dx", "dy", "dvx", "dvy", "radius", "moving")


@register("kinematics")
class KinematicsObservation(ObservationType):
    OPTIONS = ("k_nearest", "velocity_scale", "radius_scale")

    def __init__(
        self,
        width: float,
        height: float,
        k_nearest: int = 4,
        velocity_scale: float = 40.0,
        radius_scale: float = 50.0,
    ) -> None:
        super().__init__(width, height)
        if int(k_nearest) != k_nearest or k_nearest < 1:
            raise ValueError(f"k_nearest must be a positive integer, got {k_nearest!r}")
        if velocity_scale <= 0 or radius_scale <= 0:
            raise ValueError(f"scales must be > 0, got {velocity_scale!r}, {radius_scale!r}")
        self.k = int(k_nearest)
        self.diag = float(np.hypot(width, height))
        self.velocity_scale, self.radius_scale = float(velocity_scale), float(radius_scale)
        n = len(OWN_FEATURES) + self.k * len(OBJECT_FEATURES)
        self.space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)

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
        vs = self.velocity_scale
        return gap, (
            1.0,
            (c * dx + s * dy) / self.diag,  # forward
            (c * dy - s * dx) / self.diag,  # left
            min(max((c * dvx + s * dvy) / vs, -1.0), 1.0),
            min(max((c * dvy - s * dvx) / vs, -1.0), 1.0),
            min(r / self.radius_scale, 1.0),
            moving,
        )
