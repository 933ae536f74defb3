"""The batched env's compiled loops (`marine_zoo.vector`): each world's start, step and observation.

The loops run over worlds and objects and call the rules marked `marine_zoo.rules.rule` (in
`marine_zoo.rules`, `marine_zoo.observations.base` and `marine_zoo.observations.kinematics`), which numba
compiles from the very source the single env runs: one implementation of each rule. What is written here
is the bookkeeping the single env does with Python objects: which ships are alive, the K nearest in
order, rows of arrays.

State is the batched env's arrays, passed as they are: ``ships``, a tuple of (num_envs, ships) float
arrays in `SHIP_FIELDS` order (the own ship in column 0); ``alive`` beside it; ``obstacles``, a tuple of
(num_envs, obstacles) arrays x, y, radius; ``counters``, (num_envs,) arrays steps, straight steps and
least gap; the task's constants in `Constants`; ``states``, one `marine_zoo.pcg64` generator row per world
(random starts draw from world i's own stream, the numbers ``np.random.default_rng`` would draw).

numba compiles the loops on their first call (about 10 s) and keeps them in its disk cache (``__pycache__``
beside this file, or numba's cache directory), keyed by the package's source (`_cached_entry_points`):
later processes load them in a fraction of a second.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from marine_zoo import pcg64, rules
from marine_zoo.observations import base, kinematics
from marine_zoo.rules import (
    INF,
    NO_EVENT,
    TAU,
    closest_point_of_approach,
    deviation,
    event_code,
    follow,
    inside,
    mirror_back,
    out_of_bounds,
    reflected_cpa,
    remaining,
    shaped_terms,
    swept_gap,
)

#: numba's options for the loops and the rules: IEEE division (the rules' denominators are never 0, so this
#: only drops the zero check that Python semantics put on every division)
OPTIONS = {"error_model": "numpy"}
_jit = numba.njit(**OPTIONS)
for _rule in rules.RULES:  # every module that marks rules is imported above
    register_jitable(**OPTIONS)(_rule)

SHIP_FIELDS = ("x", "y", "px", "py", "heading", "speed", "turn", "vx", "vy", "cruise", "radius")
OBSTACLE_FIELDS = ("ox", "oy", "orad")
COUNTER_FIELDS = ("steps", "straight_steps", "min_distance")
#: a row of the kinematics observation: presence, then `object_row`'s eight features
_ROW = 1 + 8
#: draws per object before a random start gives up
MAX_TRIES = 10_000


class Starts(NamedTuple):
    """A task's random-start constants, as `_sample` reads them (`starts` builds them)."""

    width: float
    height: float
    own_start: tuple  # x, y, heading, speed, radius
    target_radius: float
    target_speed: float
    target_min_start_distance: float
    obstacle_radius: float
    obstacle_region: tuple  # x0, x1, y0, y1
    obstacle_top: float  # the goal band's lower edge: an obstacle's, plus clearance, stays below it
    spawn_clearance: float
    max_tries: int


#: A task's constants, as the loops read them (`MarineZooVectorEnv.constants` builds them): the world's, the
#: kinematics observation's (``observes``: whether the loops write it at all, which a pixel batch does not
#: need; ``scales``: `KinematicsObservation.scales`), then those of `Starts`, so that `_sample` reads
#: either. One flat tuple: numba types a nested one at each call, a cost on every step.
Constants = NamedTuple(
    "Constants",
    [("goal_fraction", float), ("reflects", bool), ("max_speed", float), ("observes", bool),
     ("k_nearest", int), ("scales", tuple), *Starts.__annotations__.items()],
)  # fmt: skip


def starts(task) -> Starts:
    """The random-start constants of a `TaskSpec` (floats, so that every task compiles to one type)."""
    t = task
    own = (*t.own_start, t.own_heading, t.own_speed, t.own_radius)
    return Starts(
        float(t.width), float(t.height), tuple(float(v) for v in own), float(t.target_radius),
        float(t.target_speed), float(t.target_min_start_distance), float(t.obstacle_radius),
        tuple(float(v) for v in t.obstacle_region), float(t.height - t.goal_band), float(t.spawn_clearance),
        MAX_TRIES,
    )  # fmt: skip


# --------------------------------------------------------------------------------------- one world
@_jit
def _start(i, ships, alive, counters, c):
    """The rest of world i's start from its positions, headings, speeds and radii (`World.load`)."""
    x, y, px, py, heading, speed, turn, vx, vy, cruise, _ = ships
    for k in range(x.shape[1]):
        h = heading[i, k] % TAU
        heading[i, k] = h
        vx[i, k], vy[i, k] = speed[i, k] * math.cos(h), speed[i, k] * math.sin(h)
        px[i, k], py[i, k] = x[i, k], y[i, k]
        turn[i, k] = 0.0
        cruise[i, k] = speed[i, k]  # a constant target's command (`behaviors.Behavior.reset`)
        alive[i, k] = True
    steps, straight_steps, min_distance = counters
    steps[i], min_distance[i] = 0, INF
    to_goal = (remaining(x[i, 0], y[i, 0], "top", c.width, c.height) - c.goal_fraction) * c.height
    straight_steps[i] = max(1, math.ceil(to_goal / c.max_speed))


@_jit
def _free(cx, cy, r, clearance, xs, ys, rs, n):
    """Whether a circle of radius r at (cx, cy) keeps ``clearance`` from the first n circles placed."""
    for j in range(n):
        dx, dy = cx - xs[j], cy - ys[j]
        if math.sqrt(dx * dx + dy * dy) <= r + rs[j] + clearance:
            return False
    return True


@_jit
def _draw(row, x0, x1, y0, y1, r, clearance, top, far, placed, n, c):
    """One object's place by rejection, drawn from the generator ``row``: (found, x, y), uniform in
    [x0, x1] x [y0, y1] until its edge plus ``clearance`` lies at most at ``top``, its centre at least
    ``far`` from the own ship's start, and it keeps ``clearance`` from the n circles placed."""
    sx, sy = c.own_start[0], c.own_start[1]
    xs, ys, rs = placed
    for _ in range(c.max_tries):
        cx = pcg64.uniform(row, x0, x1)
        cy = pcg64.uniform(row, y0, y1)
        dx, dy = cx - sx, cy - sy
        if (
            cy + r + clearance <= top
            and math.sqrt(dx * dx + dy * dy) >= far
            and _free(cx, cy, r, clearance, xs, ys, rs, n)
        ):
            return True, cx, cy
    return False, 0.0, 0.0


@_jit
def _sample(i, states, ships, obstacles, placed, c):
    """A random start for world i from its generator ``states[i]``, each object rejection-sampled:
    obstacles in their region, clear of the goal band, then targets anywhere, far enough from the own ship
    (x, y, then heading); nothing overlaps. The single env samples its circle worlds here too
    (`marine_zoo.placements.sample_placement`). ``c``: `Starts` or `Constants`; ``placed`` is scratch:
    (objects + 1,) arrays x, y, r. Returns the index of the first object that found no place (obstacles
    0.., then targets), or -1."""
    x, y, _, _, heading, speed, _, _, _, _, radius = ships
    ox, oy, orad = obstacles
    row = states[i]
    xs, ys, rs = placed
    sx, sy, sh, sv, sr = c.own_start
    xs[0], ys[0], rs[0] = sx, sy, sr
    n = 1
    x0, x1, y0, y1 = c.obstacle_region
    ro, rt = c.obstacle_radius, c.target_radius
    for k in range(ox.shape[1]):  # obstacles in their region, clear of the goal band
        ok, cx, cy = _draw(row, x0, x1, y0, y1, ro, c.spawn_clearance, c.obstacle_top, 0.0, placed, n, c)
        if not ok:
            return n - 1
        ox[i, k], oy[i, k], orad[i, k] = cx, cy, ro
        xs[n], ys[n], rs[n] = cx, cy, ro
        n += 1
    for k in range(1, x.shape[1]):  # targets anywhere, far enough from the own ship
        ok, cx, cy = _draw(row, rt, c.width - rt, rt, c.height - rt, rt, 0.0, INF,
                           c.target_min_start_distance, placed, n, c)  # fmt: skip
        if not ok:
            return n - 1
        x[i, k], y[i, k], heading[i, k] = cx, cy, pcg64.uniform(row, 0.0, TAU)
        speed[i, k], radius[i, k] = c.target_speed, rt
        xs[n], ys[n], rs[n] = cx, cy, rt
        n += 1
    x[i, 0], y[i, 0], heading[i, 0], speed[i, 0], radius[i, 0] = sx, sy, sh, sv, sr
    return -1


@_jit
def _move(i, cmd_v, cmd_w, ships, alive, gains, c):
    """Dynamics, motion and the boundary of world i (`World.step`): position plus velocity is pymunk's
    step (p + v dt, dt = 1, no forces), to the bit."""
    x, y, px, py, heading, speed, turn, vx, vy, cruise, radius = ships
    speed_gain, turn_gain = gains
    for k in range(x.shape[1]):
        if not alive[i, k]:
            continue  # a ship that left stays still (`World.remove`)
        v, w = (cmd_v, cmd_w) if k == 0 else (cruise[i, k], 0.0)
        s, t, h = follow(speed[i, k], turn[i, k], heading[i, k], v, w, speed_gain[k], turn_gain[k])
        svx, svy = s * math.cos(h), s * math.sin(h)
        px[i, k], py[i, k] = x[i, k], y[i, k]
        nx, ny = x[i, k] + svx, y[i, k] + svy
        if k > 0 and c.reflects and not inside(nx, ny, radius[i, k], c.width, c.height):
            nx, ny, h = mirror_back(nx, ny, h, radius[i, k], c.width, c.height)
            svx, svy = s * math.cos(h), s * math.sin(h)
        elif k > 0 and not c.reflects and out_of_bounds(nx, ny, c.width, c.height):
            alive[i, k] = False  # a target that does not reflect leaves the water at the edge
            s, svx, svy = 0.0, 0.0, 0.0
        x[i, k], y[i, k], heading[i, k], speed[i, k], turn[i, k] = nx, ny, h, s, t
        vx[i, k], vy[i, k] = svx, svy


@_jit
def _contact(i, ships, alive, obstacles):
    """The own ship's least edge-to-edge gap during world i's step to any live target or obstacle, and
    what (targets 0.., then obstacles from n_targets; first of equals: `World.closest_approach`)."""
    x, y, px, py, _, _, _, _, _, _, radius = ships
    ox, oy, orad = obstacles
    x0, y0, px0, py0, r0 = x[i, 0], y[i, 0], px[i, 0], py[i, 0], radius[i, 0]
    best, what = INF, -1
    for k in range(1, x.shape[1]):
        if alive[i, k]:
            gap = swept_gap(px0 - px[i, k], py0 - py[i, k], x0 - x[i, k], y0 - y[i, k], r0 + radius[i, k])
            if gap < best:
                best, what = gap, k - 1
    for j in range(ox.shape[1]):
        gap = swept_gap(px0 - ox[i, j], py0 - oy[i, j], x0 - ox[i, j], y0 - oy[i, j], r0 + orad[i, j])
        if gap < best:
            best, what = gap, x.shape[1] - 1 + j
    return best, what


@_jit
def _observe(i, obs, ships, alive, obstacles, c, near_gap, near):
    """World i's own-ship kinematics observation into ``obs[i]`` (`KinematicsObservation.observe`): own
    state, then the K nearest live objects (targets, then obstacles; among equal gaps in that order), each
    a row. ``near_gap`` / ``near`` are (K,) scratch."""
    x, y, _, _, heading, speed, turn, vx, vy, _, radius = ships
    ox, oy, orad = obstacles
    sx, sy, h = x[i, 0], y[i, 0], heading[i, 0]
    cs, sn = math.cos(h), math.sin(h)
    own = base.own_features(sx, sy, cs, sn, speed[i, 0], turn[i, 0], "top", c.width, c.height)
    for f in range(len(own)):
        obs[i, f] = own[f]
    nt, k, found = x.shape[1] - 1, c.k_nearest, 0
    for j in range(nt + ox.shape[1]):  # insertion into the nearest-first list: stable, O(n K)
        if j < nt:
            if not alive[i, j + 1]:
                continue
            gap = kinematics.center_gap(x[i, j + 1] - sx, y[i, j + 1] - sy, radius[i, j + 1])
        else:
            gap = kinematics.center_gap(ox[i, j - nt] - sx, oy[i, j - nt] - sy, orad[i, j - nt])
        if found == k and gap >= near_gap[k - 1]:
            continue
        p = min(found, k - 1)
        while p > 0 and near_gap[p - 1] > gap:
            near_gap[p], near[p] = near_gap[p - 1], near[p - 1]
            p -= 1
        near_gap[p], near[p] = gap, j
        found = min(found + 1, k)
    svx, svy, sr = vx[i, 0], vy[i, 0], radius[i, 0]
    start = len(own)
    for row in range(k):
        at = start + row * _ROW
        if row >= found:
            obs[i, at : at + _ROW] = 0.0
            continue
        j = near[row]
        if j < nt:
            bx, by, bvx, bvy, br, moving = (
                x[i, j + 1],
                y[i, j + 1],
                vx[i, j + 1],
                vy[i, j + 1],
                radius[i, j + 1],
                1.0,
            )
        else:
            bx, by, bvx, bvy, br, moving = ox[i, j - nt], oy[i, j - nt], 0.0, 0.0, orad[i, j - nt], 0.0
        dx, dy, dvx, dvy = bx - sx, by - sy, bvx - svx, bvy - svy
        if j < nt and c.reflects:
            tcpa, dcpa = reflected_cpa(
                sx, sy, svx, svy, sr, bx, by, bvx, bvy, br, c.width, c.height, c.scales[3]
            )
        else:
            tcpa, dcpa = closest_point_of_approach(dx, dy, dvx, dvy, br + sr)
        feats = kinematics.object_row(dx, dy, dvx, dvy, br, moving, tcpa, dcpa, cs, sn, *c.scales)
        obs[i, at] = 1.0
        for f in range(len(feats)):
            obs[i, at + 1 + f] = feats[f]


# ------------------------------------------------------------------------------------------ batches
@_jit
def _step_worlds(waiting, cmd_v, cmd_w, ships, alive, obstacles, gains, counters, c, states, obs, events,
                 hits, gaps, remain, dev):  # fmt: skip
    """One step of every world: those ``waiting`` (their episode ended at the last step) start anew
    instead (event NO_EVENT); every other moves, meets what it meets (``gaps``, ``hits``, ``events``,
    ``remain`` / ``dev`` for the reward) and counts the step. Then each is observed. Returns the first
    world whose new start found no place, or -1."""
    n, k = obs.shape[0], c.k_nearest
    near_gap, near = np.empty(k), np.empty(k, np.int64)
    m = alive.shape[1] + obstacles[0].shape[1]
    placed = (np.empty(m), np.empty(m), np.empty(m))
    steps, _, min_distance = counters
    x, y = ships[0], ships[1]
    failed = -1
    for i in range(n):
        if waiting[i]:
            if _sample(i, states, ships, obstacles, placed, c) >= 0 and failed < 0:
                failed = i
            _start(i, ships, alive, counters, c)
            events[i], hits[i], gaps[i] = NO_EVENT, -1, INF
        else:
            _move(i, cmd_v[i], cmd_w[i], ships, alive, gains, c)
            steps[i] += 1
            gap, hits[i] = _contact(i, ships, alive, obstacles)
            gaps[i], min_distance[i] = gap, min(min_distance[i], gap)
            rem = remaining(x[i, 0], y[i, 0], "top", c.width, c.height)
            remain[i], dev[i] = rem, deviation(x[i, 0], y[i, 0], "top", c.width, c.height)
            out = out_of_bounds(x[i, 0], y[i, 0], c.width, c.height)
            events[i] = event_code(gap, rem, c.goal_fraction, out)
        if c.observes:
            _observe(i, obs, ships, alive, obstacles, c, near_gap, near)
    return failed


@_jit
def _reset_worlds(idx, sample, ships, alive, obstacles, counters, c, states, obs):
    """Start worlds ``idx`` anew, from a random start (``sample``) or from the positions, headings, speeds
    and radii already in ``ships`` / ``obstacles`` (a scenario), and observe them. Returns the first
    world whose random start found no place, or -1."""
    near_gap, near = np.empty(c.k_nearest), np.empty(c.k_nearest, np.int64)
    m = alive.shape[1] + obstacles[0].shape[1]
    placed = (np.empty(m), np.empty(m), np.empty(m))
    failed = -1
    for i in idx:
        if sample and _sample(i, states, ships, obstacles, placed, c) >= 0 and failed < 0:
            failed = i
        _start(i, ships, alive, counters, c)
        if c.observes:
            _observe(i, obs, ships, alive, obstacles, c, near_gap, near)
    return failed


def _source_digest() -> str:
    """A digest of every source file of the package: the rules, the constants they read (`marine_zoo.spec`)
    and these loops (an edit anywhere recompiles, about 10 s, rather than risk a stale rule)."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _cached_entry_points(digest: str):
    """`step_worlds`, `reset_worlds` and `sample_world`, compiled once and kept in numba's disk cache. numba
    keys a cached function by its own file and bytecode, not by the rules and constants compiled into it from
    other modules; these close over ``digest`` (`_source_digest`), and numba's key holds a function's
    closure, so an edited rule compiles anew instead of running stale."""

    @numba.njit(cache=True, **OPTIONS)
    def step_worlds(waiting, cmd_v, cmd_w, ships, alive, obstacles, gains, counters, c, states, obs, events,
                    hits, gaps, remain, dev):  # fmt: skip
        digest  # noqa: B018  (in the cache key: see above)
        return _step_worlds(waiting, cmd_v, cmd_w, ships, alive, obstacles, gains, counters, c, states, obs,
                            events, hits, gaps, remain, dev)  # fmt: skip

    @numba.njit(cache=True, **OPTIONS)
    def reset_worlds(idx, sample, ships, alive, obstacles, counters, c, states, obs):
        digest  # noqa: B018
        return _reset_worlds(idx, sample, ships, alive, obstacles, counters, c, states, obs)

    @numba.njit(cache=True, **OPTIONS)
    def sample_world(states, ships, obstacles, placed, starts):
        """`_sample` of world 0, the single env's random start: ``ships`` a (len(SHIP_FIELDS), 1, ships)
        array, ``obstacles`` (3, 1, obstacles), ``placed`` (3, objects + 1) and ``starts`` the plain tuple of
        a `Starts`. numba types whole arrays and plain tuples at a call in a third of the time it takes for
        tuples of arrays and named tuples, a tenth of a reset's sampling."""
        digest  # noqa: B018
        s, o, p = ships, obstacles, placed
        ships = (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10])
        return _sample(0, states, ships, (o[0], o[1], o[2]), (p[0], p[1], p[2]), Starts(*starts))

    return step_worlds, reset_worlds, sample_world


step_worlds, reset_worlds, sample_world = _cached_entry_points(_source_digest())


def compiled(rule):
    """``rule`` compiled as the loops here compile it (for tests that hold it to the Python bits)."""
    return numba.njit(**OPTIONS)(rule)


# ----------------------------------------------------------------------------- rules over arrays
#: `marine_zoo.rules.swept_gap` as a numpy ufunc (the planner tests many motions at once)
swept_gaps = numba.vectorize(swept_gap)


@numba.vectorize
def shaped_rewards(remaining, deviation, w_g, w_dev, k_g, b_g, k_dev, b_dev):
    """`EnhancedReward`'s interim reward (without its COLREG term) as a numpy ufunc."""
    g, d = shaped_terms(remaining, deviation, w_g, w_dev, k_g, b_g, k_dev, b_dev)
    return g + d


#: `marine_zoo.rules.inside` as a numpy ufunc (the planner predicts many ships at once)
insides = numba.vectorize(inside)
#: `marine_zoo.rules.edge_distance` as a numpy ufunc (the planner's way left at its horizon)
edge_distances = numba.vectorize(rules.edge_distance)


@numba.vectorize
def step_events(gap, x, y, axis, sign, width, height, goal_fraction):
    """The event code (`marine_zoo.rules.event_code`) a ship's step ends in, judged as `_step_worlds` judges
    it, as a numpy ufunc: ``gap`` its closest approach during the step, (x, y) where it ended, (axis, sign)
    its goal edge (`marine_zoo.rules.goal_axis`), ``goal_fraction`` its goal band's depth over the area's
    size along that axis."""
    remain = rules.edge_remaining(x, y, axis, sign, width, height)
    return event_code(gap, remain, goal_fraction, out_of_bounds(x, y, width, height))
