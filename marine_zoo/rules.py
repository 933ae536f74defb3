"""The world's rules, each written once, over Python floats.

The single env (`marine_zoo.env`) calls these functions as they are: a handful of ships a step, where
plain floats beat numpy's per-call overhead. The batched env (`marine_zoo.vector`) steps thousands of
worlds through compiled loops (`marine_zoo.kernels`) that call the same functions, compiled by numba
from this source (the functions marked `rule` are registered with numba there), so the two envs cannot
drift apart. A rule uses only arithmetic, comparisons, ``min`` / ``max`` / ``abs``, `math` and other
rules, which numba compiles to the same bits as Python (``sqrt``, ``cos``, ``sin`` and ``atan2`` are the
same libm calls, and no fast-math; tests/test_vector.py holds the two envs to the same bits step for
step). Distances are ``sqrt(dx * dx + dy * dy)``, not ``hypot``.
"""

from __future__ import annotations

import math

TAU = 2 * math.pi
INF = math.inf

#: every function marked `rule`, in the order marked (`marine_zoo.kernels` registers them with numba)
RULES: list = []


def rule(f):
    """Mark ``f`` as a rule the compiled batch calls; ``f`` itself is returned unchanged."""
    RULES.append(f)
    return f


@rule
def clip(v, lo, hi):
    return min(max(v, lo), hi)


# ---------------------------------------------------------------------------------------------- starts
#: the edges a learning target of a random start may start at, by the index drawn (``rng.integers(3)``)
LEARNING_EDGES = ("left", "right", "top")
#: learning targets spawn this far inside their start edge, in the middle 60% of it: at a fraction of its
#: length drawn uniform in LEARNING_SPAWN_ALONG
LEARNING_SPAWN_INSET = 15.0
LEARNING_SPAWN_ALONG = (0.2, 0.8)
#: the heading into the area from the top edge: -pi / 2 wrapped into [0, TAU), as headings are
_INTO_FROM_TOP = -math.pi / 2 % TAU


@rule
def edge_spawn(edge, along, width, height):
    """A learning target's start on the edge LEARNING_EDGES[edge], ``along`` (a fraction) of its length:
    (x, y, its heading into the area)."""
    if edge == 0:
        return LEARNING_SPAWN_INSET, along * height, 0.0
    if edge == 1:
        return width - LEARNING_SPAWN_INSET, along * height, math.pi
    return along * width, height - LEARNING_SPAWN_INSET, _INTO_FROM_TOP


# ---------------------------------------------------------------------------------------------- motion
@rule
def follow(speed, turn, heading, cmd_v, cmd_w, speed_gain, turn_gain):
    """One step of a ship's dynamics: a first-order lag of speed and turn rate towards the command (gain 1
    follows at once, the small ship), then the heading turns."""
    speed = speed + speed_gain * (cmd_v - speed)
    turn = turn + turn_gain * (cmd_w - turn)
    return speed, turn, (heading + turn) % TAU


@rule
def inside(x, y, r, width, height):
    """Whether a ship of radius r at (x, y) lies wholly inside the area (no reflection due)."""
    return r <= x <= width - r and r <= y <= height - r


@rule
def fold(x, lo, hi):
    """``x`` mirrored at ``lo`` and ``hi`` as often as it takes to lie between them, in closed form:
    (folded x, whether it was mirrored an odd number of times). The middle when ``hi <= lo``."""
    span = hi - lo
    if span <= 0.0:
        return 0.5 * (lo + hi), False
    u = (x - lo) % (2.0 * span)  # in [0, 2 span): an even number of mirrorings below span, odd above
    if u > span:
        return lo + (2.0 * span - u), True
    return lo + u, False


@rule
def mirror_back(x, y, heading, r, width, height):
    """A ship of radius r that crossed the boundary (not `inside`), mirrored back inside: (x, y, heading).
    Each axis it crossed flips its position about the wall and its heading's component along it.

    One mirroring is all a ship inside the area meets in one step at the allowed speeds and radii
    (`marine_zoo.spec.MAX_SHIP_SPEED`); where it would not land inside (a smaller area, a ship started on
    the wall), the position is `fold`-ed in, mirrored as many times as it takes."""
    x, hx = mirror_axis(x, math.cos(heading), r, width)
    y, hy = mirror_axis(y, math.sin(heading), r, height)
    return x, y, math.atan2(hy, hx) % TAU


@rule
def mirror_axis(p, h, r, extent):
    """`mirror_back` along one axis: position ``p`` and heading component ``h`` of a ship of radius r in
    [0, extent], mirrored about the wall it crossed (or `fold`-ed in), unchanged if it crossed neither."""
    if r <= p <= extent - r:
        return p, h
    m = 2 * r - p if p < r else 2 * (extent - r) - p
    if r <= m <= extent - r:
        return m, -h
    p, odd = fold(p, r, extent - r)
    return p, -h if odd else h


def reflect(x: float, y: float, heading: float, r: float, width: float, height: float):
    """Mirror a ship of radius r that crossed the boundary back inside: (x, y, new heading), or
    (x, y, None) when it is inside."""
    if inside(x, y, r, width, height):
        return x, y, None  # as nearly every ship nearly every step: no trigonometry
    return mirror_back(x, y, heading, r, width, height)


@rule
def goal_axis(goal):
    """The ``goal`` edge as (axis, sign): it lies along axis 0 (x) or 1 (y), at coordinate 0 (sign -1) or
    at the area's size (sign +1)."""
    if goal == "top":
        return 1, 1
    if goal == "bottom":
        return 1, -1
    if goal == "right":
        return 0, 1
    return 0, -1


#: each goal edge's (axis, sign) (`goal_axis`)
GOAL_AXES = {goal: goal_axis(goal) for goal in ("top", "bottom", "right", "left")}


@rule
def edge_distance(x, y, axis, sign, width, height):
    """The distance in px from (x, y) to the edge (axis, sign) of `goal_axis`, along its axis."""
    if axis == 0:
        return width - x if sign > 0 else x
    return height - y if sign > 0 else y


@rule
def edge_remaining(x, y, axis, sign, width, height):
    """`remaining` to the edge (axis, sign) of `goal_axis`: the goal by number, not by name (a numpy ufunc
    takes no strings: `marine_zoo.kernels`' rules over arrays)."""
    return edge_distance(x, y, axis, sign, width, height) / (width if axis == 0 else height)


@rule
def remaining(x, y, goal, width, height):
    """The remaining distance to the ``goal`` edge (`GOAL_AXES`), as a fraction of the area's size along
    that axis."""
    axis, sign = goal_axis(goal)
    return edge_remaining(x, y, axis, sign, width, height)


@rule
def straight_run(x, y, goal, goal_fraction, width, height, max_speed):
    """The steps a straight run at ``max_speed`` needs from (x, y) into the ``goal`` edge's band (depth
    ``goal_fraction`` of the area's size along its axis), at least 1: the efficiency yardstick."""
    axis, _ = goal_axis(goal)
    to_goal = (remaining(x, y, goal, width, height) - goal_fraction) * (width if axis == 0 else height)
    return max(1, math.ceil(to_goal / max_speed))


@rule
def deviation(x, y, goal, width, height):
    """x_dev of Eq. 10 generalised: |lateral / size - 1/2| across the ship's goal direction."""
    if goal == "top" or goal == "bottom":
        return abs(x / width - 0.5)
    return abs(y / height - 0.5)


@rule
def out_of_bounds(x, y, width, height):
    """Whether a ship's centre has left the area."""
    return x < 0.0 or x > width or y < 0.0 or y > height


# -------------------------------------------------------------------------------------------- contacts
@rule
def swept_gap(x0, y0, x1, y1, reach):
    """min |p0 + t (p1 - p0)| - reach over t in [0, 1]: the closest edge-to-edge approach of a pair whose
    relative position moves from p0 to p1 during a step (<= 0: they touched)."""
    dx, dy = x1 - x0, y1 - y0
    dd = dx * dx + dy * dy
    t = 0.0 if dd == 0.0 else clip(-(x0 * dx + y0 * dy) / dd, 0.0, 1.0)
    cx, cy = x0 + t * dx, y0 + t * dy
    return math.sqrt(cx * cx + cy * cy) - reach


@rule
def closest_point_of_approach(dx, dy, dvx, dvy, reach):
    """(TCPA in steps, DCPA edge to edge in px) of relative position (dx, dy) and velocity (dvx, dvy):
    t* = -(p . v) / (v . v) (0 when v = 0), DCPA = |p + v max(t*, 0)| - reach."""
    vv = dvx * dvx + dvy * dvy
    t = 0.0 if vv == 0.0 else -(dx * dvx + dy * dvy) / vv
    ahead = max(t, 0.0)
    ex, ey = dx + dvx * ahead, dy + dvy * ahead
    return t, math.sqrt(ex * ex + ey * ey) - reach


@rule
def wall_time(x, v, lo, hi):
    """Steps until a point at x moving at v along one axis reaches lo or hi (inf if it does not move)."""
    if v > 0.0:
        return max(hi - x, 0.0) / v
    if v < 0.0:
        return min(lo - x, 0.0) / v
    return INF


#: the most wall hits `reflected_cpa` folds a path at; the piece after the last runs on straight. Within the
#: kinematics observation's default 20-step horizon no allowed speed and radius meets more than 16
#: (`marine_zoo.spec.MAX_SHIP_SPEED`, `MAX_RADIUS`), so the bound only ever cuts longer horizons short.
MAX_FOLDS = 32


@rule
def reflected_cpa(sx, sy, svx, svy, sr, x, y, vx, vy, r, width, height, horizon):
    """`closest_point_of_approach` of a ship at (sx, sy) with velocity (svx, svy) and radius sr (straight
    on) and an object at (x, y) moving at (vx, vy) that mirrors off the walls of a width x height area
    (its centre stays in [r, size - r]): the path is cut at each wall hit within ``horizon`` steps, at most
    `MAX_FOLDS` of them, and the closest approach is the least over the pieces (the last one runs on
    unbounded). Equal to the straight-line result when no wall is met in time. The cost is bounded
    whatever the speed, radius and horizon."""
    reach = r + sr
    px, py = x - sx, y - sy  # relative position at the start of the piece
    tx, ty = wall_time(x, vx, r, width - r), wall_time(y, vy, r, height - r)
    t0, best_t, best_d = 0.0, 0.0, INF
    folds = 0
    while True:
        end = min(tx, ty)  # steps to the next wall hit
        last = t0 + end >= horizon or folds >= MAX_FOLDS
        dvx, dvy = vx - svx, vy - svy
        t, d = closest_point_of_approach(px, py, dvx, dvy, reach)
        px, py = px + dvx * end, py + dvy * end
        if not last and t > end:  # the wall comes first: the piece's closest point is its end
            t, d = end, math.sqrt(px * px + py * py) - reach
        if d < best_d:
            best_t, best_d = (t if t0 == 0.0 else t0 + max(t, 0.0)), d
        if last:
            return best_t, best_d
        t0, tx, ty = t0 + end, tx - end, ty - end
        folds += 1
        if tx <= 0.0:  # a bounce: the velocity flips, the next hit is a crossing of the area away
            vx, tx = -vx, (width - 2 * r) / abs(vx)
        if ty <= 0.0:
            vy, ty = -vy, (height - 2 * r) / abs(vy)


# ---------------------------------------------------------------------------------------------- events
#: a step's event codes (`event_code`); index 0, no event, is None
EVENTS = (None, "collision", "goal", "out_of_bounds")
NO_EVENT, COLLISION, GOAL, OUT_OF_BOUNDS = range(4)


@rule
def event_code(gap, remaining, goal_fraction, out):
    """The step's event of an agent (an index into `EVENTS`): a collision (its closest approach during
    the step ``gap`` <= 0) before the goal (``remaining`` <= its goal band) before leaving the area."""
    if gap <= 0.0:
        return COLLISION
    if remaining <= goal_fraction:
        return GOAL
    return OUT_OF_BOUNDS if out else NO_EVENT


# --------------------------------------------------------------------------------------------- rewards
@rule
def shaped_terms(remaining, deviation, w_g, w_dev, k_g, b_g, k_dev, b_dev) -> tuple:
    """Eq. 10's two interim terms (goal, deviation): -w_g r_g and -w_dev r_dev
    (`marine_zoo.rewards.EnhancedReward`)."""
    r_g = clip(k_g * remaining + b_g, -1.0, 1.0)
    r_dev = clip(k_dev * deviation + b_dev, 0.0, 0.5)
    return -w_g * r_g, -w_dev * r_dev
