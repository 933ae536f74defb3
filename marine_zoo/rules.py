"""The world's rules, each written once, over Python floats or numpy arrays alike.

The single env (`marine_zoo.env`) steps a handful of ships, where Python floats beat numpy's per-call
overhead; the batched env (`marine_zoo.vector`) steps thousands of worlds at once as numpy arrays. Both
call the functions here, so the two cannot drift apart: each takes ``xp``, the operations to use,
`FLOATS` (the default) or `ARRAYS`. Only arithmetic operators and ``xp``'s few operations appear in
them, and each operation gives the same bits on a float as on an array element (``sqrt``, ``cos`` and
``sin`` are correctly rounded or the same libm call; ``atan2`` is always `math.atan2`: numpy's differs
in the last bit for about one input in eight, measured here). Distances are ``sqrt(dx * dx + dy * dy)``,
not ``hypot``, for the same reason.

A ``where`` evaluates both branches, so every division here has a safe denominator.
"""

from __future__ import annotations

import math

import numpy as np

TAU = 2 * math.pi
INF = math.inf


class FLOATS:
    """Operations on Python floats and bools."""

    sqrt, cos, sin, atan2, abs = math.sqrt, math.cos, math.sin, math.atan2, abs
    maximum, minimum = max, min

    @staticmethod
    def where(condition, a, b):
        return a if condition else b

    @staticmethod
    def clip(v, lo, hi):
        return min(max(v, lo), hi)

    @staticmethod
    def logical_not(condition):
        return not condition

    @staticmethod
    def any(condition) -> bool:
        return bool(condition)


class ARRAYS:
    """The same operations on numpy arrays, element by element."""

    sqrt, cos, sin, abs = np.sqrt, np.cos, np.sin, np.abs
    maximum, minimum, where, clip, logical_not, any = (
        np.maximum, np.minimum, np.where, np.clip, np.logical_not, np.any,
    )  # fmt: skip
    _atan2 = np.frompyfunc(math.atan2, 2, 1)

    @staticmethod
    def atan2(y, x):
        return ARRAYS._atan2(y, x).astype(np.float64)


# ---------------------------------------------------------------------------------------------- motion
def follow(speed, turn, heading, cmd_v, cmd_w, speed_gain, turn_gain):
    """One step of a ship's dynamics: a first-order lag of speed and turn rate towards the command (gain 1
    follows at once, the small ship), then the heading turns. Arithmetic only, so it needs no ``xp``."""
    speed = speed + speed_gain * (cmd_v - speed)
    turn = turn + turn_gain * (cmd_w - turn)
    return speed, turn, (heading + turn) % TAU


def inside(x, y, r, width, height):
    """Whether a ship of radius r at (x, y) lies wholly inside the area (no reflection due)."""
    return (r <= x) & (x <= width - r) & (r <= y) & (y <= height - r)


def mirror_back(x, y, heading, r, width, height, xp=FLOATS):
    """A ship of radius r that crossed the boundary (not `inside`), mirrored back inside: (x, y, heading).
    Each axis it crossed flips its position about the wall and its heading's component along it."""
    lo_x, hi_x, lo_y, hi_y = x < r, x > width - r, y < r, y > height - r
    x = xp.where(lo_x, 2 * r - x, xp.where(hi_x, 2 * (width - r) - x, x))
    y = xp.where(lo_y, 2 * r - y, xp.where(hi_y, 2 * (height - r) - y, y))
    hx, hy = xp.cos(heading), xp.sin(heading)
    hx = xp.where(lo_x | hi_x, -hx, hx)
    hy = xp.where(lo_y | hi_y, -hy, hy)
    return x, y, xp.atan2(hy, hx) % TAU


def reflect(x: float, y: float, heading: float, r: float, width: float, height: float):
    """Mirror a ship of radius r that crossed the boundary back inside: (x, y, new heading), or
    (x, y, None) when it is inside (floats; arrays take `inside` and `mirror_back` on the crossed ones)."""
    if inside(x, y, r, width, height):
        return x, y, None  # as nearly every ship nearly every step: no trigonometry
    return mirror_back(x, y, heading, r, width, height)


#: Goal edges as (axis, sign): the edge lies at coordinate 0 (sign -1) or the area's size (sign +1).
GOAL_AXES = {"top": (1, 1), "bottom": (1, -1), "right": (0, 1), "left": (0, -1)}


def remaining(x, y, goal: str, width, height):
    """The remaining distance to the ``goal`` edge, as a fraction of the area's size along that axis."""
    axis, sign = GOAL_AXES[goal]
    v, size = (x, width) if axis == 0 else (y, height)
    return (size - v) / size if sign > 0 else v / size


def deviation(x, y, goal: str, width, height, xp=FLOATS):
    """x_dev of Eq. 10 generalised: |lateral / size - 1/2| across the ship's goal direction."""
    if GOAL_AXES[goal][0] == 1:
        return xp.abs(x / width - 0.5)
    return xp.abs(y / height - 0.5)


def out_of_bounds(x, y, width, height):
    """Whether a ship's centre has left the area."""
    return (x < 0.0) | (x > width) | (y < 0.0) | (y > height)


# -------------------------------------------------------------------------------------------- contacts
def swept_gap(x0, y0, x1, y1, reach, xp=FLOATS):
    """min |p0 + t (p1 - p0)| - reach over t in [0, 1]: the closest edge-to-edge approach of a pair whose
    relative position moves from p0 to p1 during a step (<= 0: they touched)."""
    dx, dy = x1 - x0, y1 - y0
    dd = dx * dx + dy * dy
    still = dd == 0.0
    t = xp.where(still, 0.0, xp.clip(-(x0 * dx + y0 * dy) / xp.where(still, 1.0, dd), 0.0, 1.0))
    cx, cy = x0 + t * dx, y0 + t * dy
    return xp.sqrt(cx * cx + cy * cy) - reach


def closest_point_of_approach(dx, dy, dvx, dvy, reach, xp=FLOATS):
    """(TCPA in steps, DCPA edge to edge in px) of relative position (dx, dy) and velocity (dvx, dvy):
    t* = -(p . v) / (v . v) (0 when v = 0), DCPA = |p + v max(t*, 0)| - reach."""
    vv = dvx * dvx + dvy * dvy
    still = vv == 0.0
    t = xp.where(still, 0.0, -(dx * dvx + dy * dvy) / xp.where(still, 1.0, vv))
    ahead = xp.maximum(t, 0.0)
    ex, ey = dx + dvx * ahead, dy + dvy * ahead
    return t, xp.sqrt(ex * ex + ey * ey) - reach


def wall_time(x, v, lo, hi, xp=FLOATS):
    """Steps until a point at x moving at v along one axis reaches lo or hi (inf if it does not move)."""
    safe = xp.where(v == 0.0, 1.0, v)
    return xp.where(
        v > 0.0, xp.maximum(hi - x, 0.0) / safe, xp.where(v < 0.0, xp.minimum(lo - x, 0.0) / safe, INF)
    )


def wall_first(px, py, dvx, dvy, reach, t, d, end, last, xp=FLOATS):
    """One straight piece of a folded path: its closest approach (t, d) from `closest_point_of_approach`,
    or its end when the wall comes first (the piece is not the last and t* lies beyond the wall hit)."""
    first = xp.logical_not(last) & (t > end)
    ex, ey = px + dvx * end, py + dvy * end
    return xp.where(first, end, t), xp.where(first, xp.sqrt(ex * ex + ey * ey) - reach, d), ex, ey


def bounce(v, time_left, size, r, xp=FLOATS):
    """An axis's velocity and steps to its next wall hit once ``time_left`` to this one has run out: the
    velocity flips, and the next hit is a crossing of the area away."""
    hit = time_left <= 0.0
    flipped = xp.where(hit, -v, v)
    return flipped, xp.where(hit, (size - 2 * r) / xp.where(v == 0.0, 1.0, xp.abs(v)), time_left)


def reflected_cpa(sx, sy, svx, svy, sr, x, y, vx, vy, r, width, height, horizon, xp=FLOATS):
    """`closest_point_of_approach` of a ship at (sx, sy) with velocity (svx, svy) and radius sr (straight
    on) and an object at (x, y) moving at (vx, vy) that mirrors off the walls of a width x height area
    (its centre stays in [r, size - r]): the path is cut at each wall hit within ``horizon`` steps, and the
    closest approach is the least over the pieces (the last one runs on unbounded). Equal to the
    straight-line result when no wall is met in time.

    Floats walk the pieces one by one and stop at the last, with the piece rules (`wall_first`,
    `bounce`) written out inline: a ship's few rows pay for every call, and this is the single env's
    costliest feature. Arrays walk every lane's pieces together through those rules, masking the lanes
    that are done. tests/test_observations.py holds the two walks to the same bits on random cases, and
    tests/test_vector.py the whole batched env to the single one."""
    reach = r + sr
    px, py = x - sx, y - sy  # relative position at the start of the piece
    tx, ty = wall_time(x, vx, r, width - r, xp), wall_time(y, vy, r, height - r, xp)
    if xp is FLOATS:
        t0, best = 0.0, None
        while True:
            end = min(tx, ty)  # steps to the next wall hit
            last = t0 + end >= horizon
            dvx, dvy = vx - svx, vy - svy
            t, d = closest_point_of_approach(px, py, dvx, dvy, reach)
            px, py = px + dvx * end, py + dvy * end
            if not last and t > end:  # `wall_first`
                t, d = end, math.sqrt(px * px + py * py) - reach
            if best is None or d < best[1]:
                best = (t if t0 == 0.0 else t0 + max(t, 0.0), d)
            if last:
                return best
            t0, tx, ty = t0 + end, tx - end, ty - end
            if tx <= 0.0:  # `bounce`
                vx, tx = -vx, (width - 2 * r) / abs(vx)
            if ty <= 0.0:
                vy, ty = -vy, (height - 2 * r) / abs(vy)
    t0, best_t, best_d, active = 0.0 * x, 0.0 * x, INF + 0.0 * x, True
    while True:
        end = xp.minimum(tx, ty)
        last = t0 + end >= horizon
        dvx, dvy = vx - svx, vy - svy
        t, d = closest_point_of_approach(px, py, dvx, dvy, reach, xp)
        t, d, px, py = wall_first(px, py, dvx, dvy, reach, t, d, end, last, xp)
        better = active & (d < best_d)
        best_t = xp.where(better, xp.where(t0 == 0.0, t, t0 + xp.maximum(t, 0.0)), best_t)
        best_d = xp.where(better, d, best_d)
        active = active & xp.logical_not(last)
        if not xp.any(active):
            return best_t, best_d
        t0, tx, ty = t0 + end, tx - end, ty - end
        (vx, tx), (vy, ty) = bounce(vx, tx, width, r, xp), bounce(vy, ty, height, r, xp)


# ---------------------------------------------------------------------------------------------- events
#: a step's event codes (`event_code`); index 0, no event, is None
EVENTS = (None, "collision", "goal", "out_of_bounds")
NO_EVENT, COLLISION, GOAL, OUT_OF_BOUNDS = range(4)


def event_code(gap, remaining, goal_fraction, out, xp=FLOATS):
    """The step's event of an agent (an index into `EVENTS`): a collision (its closest approach during
    the step ``gap`` <= 0) before the goal (``remaining`` <= its goal band) before leaving the area."""
    return xp.where(
        gap <= 0.0,
        COLLISION,
        xp.where(remaining <= goal_fraction, GOAL, xp.where(out, OUT_OF_BOUNDS, NO_EVENT)),
    )
