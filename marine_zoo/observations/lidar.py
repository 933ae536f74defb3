"""``lidar``: N rays of normalised range to the nearest obstacle, ship or wall, then the own state.

========================  =====================================================================
Layout (float32, [-1, 1])  ``n_rays`` ranges, then the 8 own-state features (``OWN_FEATURES``).
                           Ray k leaves the ship's centre at ``heading + 2 pi k / n_rays``: ray 0
                           straight ahead, counter-clockwise. Its value is the distance to the
                           first surface it meets (another ship, an obstacle of any shape, or the
                           area's edge) over ``max_range``, clipped to [0, 1]; 0 when the ship's
                           centre is inside an obstacle or outside the area.
========================  =====================================================================

Intersections are exact. Circles and walls (ray-circle by the quadratic, ray-wall by the slab distance)
are intersected with numpy, all rays and circles at once, which is faster than a pymunk query per ray.
Polygons and segments, where a world has any, are then met by pymunk's ray queries
(``segment_query_first`` with radius 0 through the static index), each ray cut at its nearer hit. A
pymunk query costs a few microseconds of Python whether it hits or not, so only the rays that reach a
shape's bounding circle before their surface so far are asked (the same numpy ray-circle test).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from marine_zoo.observations.base import OWN_FEATURES, ObservationType, mirror_own_state, own_state, register
from marine_zoo.validation import check_finite, check_positive_int

#: the most rays a lidar observation may have
MAX_RAYS = 4096
#: default sensor reach in px: half the 400 px area, 10 steps of a 20 px/step target ship
DEFAULT_MAX_RANGE = 200.0


@register("lidar")
class LidarObservation(ObservationType):
    OPTIONS = ("n_rays", "max_range")

    def __init__(
        self, width: float, height: float, n_rays: int = 32, max_range: float = DEFAULT_MAX_RANGE
    ) -> None:
        super().__init__(width, height)
        self.n_rays = check_positive_int("n_rays", n_rays)
        if self.n_rays > MAX_RAYS:  # each ray costs every step
            raise ValueError(f"n_rays must be an int in 1..{MAX_RAYS}, got {n_rays!r}")
        self.max_range = float(check_finite("max_range (px)", max_range, 0.0, lo_open=True))
        #: each ray's angle in the ship's frame (radians, counter-clockwise from ahead)
        self.angles = 2 * np.pi * np.arange(self.n_rays) / self.n_rays
        # Row 0's cosine is each ray's x component, row 1's (shifted a quarter turn) its y component. The
        # cosine of a float is never exactly 0, so no ray is ever exactly parallel to a wall.
        self._phases = np.stack([self.angles, self.angles - np.pi / 2])
        self._size = np.array([[self.width], [self.height]])
        self.space = spaces.Box(-1.0, 1.0, shape=(self.n_rays + len(OWN_FEATURES),), dtype=np.float32)
        self._obstacles = self._bounds = np.zeros((0, 3))
        self._obstacles_of = None

    def reset(self, world) -> None:
        # Obstacles do not move: gather their circles (and the other shapes' bounding circles) once per
        # episode.
        self._obstacles = _circles(world.circles)
        self._bounds = _circles(world.shapes)
        self._obstacles_of = world

    def ranges(self, world, ship) -> np.ndarray:
        """Distance (px, not clipped) along each ray to the first surface."""
        if world is not self._obstacles_of:
            self.reset(world)
        if not (0.0 <= ship.x <= self.width and 0.0 <= ship.y <= self.height):
            return np.zeros(self.n_rays)  # outside the area: every ray starts beyond a wall
        d = np.cos(self._phases + ship.heading)  # (2, rays): unit directions
        inv = 1.0 / d
        p = np.array([[ship.x], [ship.y]])
        # Walls: per axis, the edge ahead is the one at a positive distance along the ray.
        t = np.maximum((self._size - p) * inv, -p * inv).min(axis=0)
        ships = [(o.x, o.y, o.radius) for o in world.live if o is not ship]
        circles = np.concatenate([self._obstacles, np.array(ships)]) if ships else self._obstacles
        if len(circles):
            t = np.minimum(t, _circle_hits(d, p, circles))
        if len(self._bounds):
            t = self._cut_at_shapes(world, d, p, t)
        return t

    def _cut_at_shapes(self, world, d: np.ndarray, p: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Each ray's range cut at the first polygon or segment on it, asked of pymunk up to the surface
        found so far (`World.shape_hit`), for the rays that reach a shape's bounding circle before it."""
        ends = d * t + p
        start = (p[0, 0], p[1, 0])
        t = t.copy()
        for k in np.flatnonzero(_circle_hits(d, p, self._bounds) < t):
            t[k] *= world.shape_hit(start, (ends[0, k], ends[1, k]))
        return t

    def mirror(self, obs: np.ndarray) -> None:
        # ray k (counter-clockwise from ahead) becomes ray -k
        obs[..., : self.n_rays] = obs[..., (-np.arange(self.n_rays)) % self.n_rays]
        mirror_own_state(obs[..., self.n_rays :])

    def observe(self, world, ship) -> np.ndarray:
        out = np.empty(self.space.shape, dtype=np.float32)
        out[: self.n_rays] = np.minimum(self.ranges(world, ship) / self.max_range, 1.0)
        out[self.n_rays :] = own_state(world, ship)
        return out


def _circles(obstacles) -> np.ndarray:
    """The (x, y, radius) rows of obstacles' (bounding) circles, (n, 3)."""
    return np.array([(o.x, o.y, o.radius) for o in obstacles], dtype=np.float64).reshape(-1, 3)


def _circle_hits(d: np.ndarray, p: np.ndarray, circles: np.ndarray) -> np.ndarray:
    """Per ray (unit directions ``d``, (2, rays), from the point ``p``, (2, 1)), the distance to the first
    of ``circles`` ((n, 3): x, y, r) it meets: inf if none, 0 from inside one."""
    # |p + t d - c|^2 = r^2  ->  t = b -/+ sqrt(b^2 - (|c - p|^2 - r^2)), with b = d . (c - p)
    rel = circles[:, :2].T - p  # (2, circles)
    b = d.T @ rel  # (rays, circles)
    disc = b * b - ((rel * rel).sum(axis=0) - circles[:, 2] ** 2)
    root = np.sqrt(np.maximum(disc, 0.0))
    # A hit needs a real root ahead; from inside a circle the near root is negative: range 0.
    hit = (disc >= 0.0) & (b + root >= 0.0)
    return np.where(hit, np.maximum(b - root, 0.0), np.inf).min(axis=1)
