"""The compiled world procedures: each world's start, step and observation, for the batched env's N worlds
(`marine_zoo.vector`) and the single env's one circle world (`marine_zoo.world.World`).

The loops run over worlds and objects and call the rules marked `marine_zoo.rules.rule` (in
`marine_zoo.rules`, `marine_zoo.observations.base` and `marine_zoo.observations.kinematics`), which numba
compiles from the very source the Python code runs: one implementation of each rule. The procedures of one
world are written here once, over "world i, ship a", and both envs call them: the start (`_start_ships`),
one ship's dynamics (`_steer`) and its motion and boundary (`_advance`; both: `_move_ship`), a ``colreg``
target's command (`_colreg_turn`), an agent's closest approach and event (`_contact`,
`_outcome`) and its kinematics observation rows, the K nearest in order (`_observe`). The batch's loops
(`_step_worlds`, `_reset_worlds`) drive them for the own ship of every world, the single env's
(`_step_world`) for every agent of its world (the own ship and learning targets, each with its goal).

State is the envs' arrays, passed as they are: ``ships``, a tuple of (num_envs, ships) float arrays in
`SHIP_FIELDS` order (the own ship in column 0); ``alive`` beside it; ``obstacles``, a tuple of
(num_envs, obstacles) arrays x, y, radius; ``boundary``, each ship's (`AGENT`, `REFLECT`, `LEAVE`);
``counters``, (num_envs,) arrays steps, straight steps and least gap; the task's constants in `Constants`
(the single env's: `Frame`); ``states``, one `marine_zoo.pcg64` generator row per world (random starts
draw from world i's own stream, the numbers ``np.random.default_rng`` would draw).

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

from marine_zoo import behaviors, colreg, pcg64, rules
from marine_zoo.observations import base, kinematics
from marine_zoo.rules import (
    INF,
    LEARNING_EDGES,
    LEARNING_SPAWN_ALONG,
    NO_EVENT,
    TAU,
    closest_point_of_approach,
    deviation,
    edge_spawn,
    event_code,
    follow,
    inside,
    mirror_back,
    out_of_bounds,
    reflected_cpa,
    remaining,
    shaped_terms,
    straight_run,
    swept_gap,
)

#: numba's options for the loops and the rules: IEEE division (the rules' denominators are never 0, so this
#: only drops the zero check that Python semantics put on every division)
OPTIONS = {"error_model": "numpy"}
_jit = numba.njit(**OPTIONS)
#: the per-ship procedures the loops call for every ship, inlined into them by numba: left to LLVM, a call
#: passes the 11 ship arrays with their reference counts each time (the batch ran about 20% slower)
_inline = numba.njit(inline="always", **OPTIONS)
for _rule in rules.RULES:  # every module that marks rules is imported above
    register_jitable(**OPTIONS)(_rule)

SHIP_FIELDS = ("x", "y", "px", "py", "heading", "speed", "turn", "vx", "vy", "cruise", "radius")
OBSTACLE_FIELDS = ("ox", "oy", "orad")
COUNTER_FIELDS = ("steps", "straight_steps", "min_distance")
#: the length of a kinematics observation's row: presence, then `object_row`'s features
ROW = len(kinematics.OBJECT_FEATURES)
#: a ship's boundary: an agent's is none (leaving the area is its event), a scripted ship reflects off it
#: or leaves the water there
AGENT, REFLECT, LEAVE = range(3)
#: where a single env ship's command comes from (`_step_world`): its cruise (a constant target), the
#: ``commands`` given (an agent's, a random walker's drawn before the step), or the ``colreg`` traffic's
#: decision in the step (`_colreg_turn`)
CRUISE, GIVEN, COLREG = range(3)
#: `marine_zoo.colreg.THRESHOLDS`' risk gate, as `marine_zoo.colreg.classify` reads it (the ``colreg``
#: behaviour's, `marine_zoo.behaviors.Colreg`)
GATE = colreg.THRESHOLDS.gate
#: the goal edges by index (`World.load` writes a ship's index; the rules read one without a goal as bound
#: for the last, "left", as `marine_zoo.rules.goal_axis` does)
GOALS = ("top", "bottom", "right", "left")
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
    fixed: int  # the first obstacles, the task's fixed circles: given in the obstacle arrays, not drawn


#: A task's constants, as the loops read them (`MarineZooVectorEnv.constants` builds them; the targets'
#: boundary is each ship's ``boundary``): the world's, the kinematics observation's (``observes``: whether
#: the loops write it at all, which a pixel batch does not need; ``scales``: `KinematicsObservation.scales`),
#: then those of `Starts`, so that `_sample` reads either. One flat tuple: numba types a nested one at each
#: call, a cost on every step.
Constants = NamedTuple(
    "Constants",
    [("goal_fraction", float), ("max_speed", float), ("observes", bool), ("k_nearest", int),
     ("scales", tuple), *Starts.__annotations__.items()],
)  # fmt: skip


class Frame(NamedTuple):
    """The single env's constants, as `_step_world` reads them: the area, and the kinematics observation's
    K (0: no rows) and scales (`KinematicsObservation.scales`)."""

    width: float
    height: float
    k_nearest: int
    scales: tuple


def starts(task) -> Starts:
    """The random-start constants of a `TaskSpec` (floats, so that every task compiles to one type)."""
    t = task
    own = (*t.own_start, t.own_heading, t.own_speed, t.own_radius)
    return Starts(
        float(t.width), float(t.height), tuple(float(v) for v in own), float(t.target_radius),
        float(t.target_speed), float(t.target_min_start_distance), float(t.obstacle_radius),
        tuple(float(v) for v in t.obstacle_region), float(t.height - t.goal_band), float(t.spawn_clearance),
        MAX_TRIES, len(t.fixed_obstacles),
    )  # fmt: skip


# --------------------------------------------------------------------------------------- one world
@_jit
def _start_ships(i, ships, alive):
    """The rest of world i's ships' start from their positions, headings, speeds and radii: what both envs
    derive from a placement (the single env's `marine_zoo.world.World.load` too)."""
    x, y, px, py, heading, speed, turn, vx, vy, cruise, radius = ships
    for k in range(x.shape[1]):
        h = heading[i, k] % TAU
        heading[i, k] = h
        vx[i, k], vy[i, k] = speed[i, k] * math.cos(h), speed[i, k] * math.sin(h)
        px[i, k], py[i, k] = x[i, k], y[i, k]
        turn[i, k] = 0.0
        cruise[i, k] = speed[i, k]  # a constant target's command (`behaviors.Behavior.reset`)
        # a slot of radius 0 holds no ship: a start with fewer targets than the batch has slots (an
        # encounter task's 1 to n)
        alive[i, k] = radius[i, k] > 0.0


@_jit
def _start(i, ships, alive, counters, c):
    """World i's start from its positions, headings, speeds and radii, and its counters."""
    _start_ships(i, ships, alive)
    x, y = ships[0], ships[1]
    steps, straight_steps, min_distance = counters
    steps[i], min_distance[i] = 0, INF
    straight_steps[i] = straight_run(x[i, 0], y[i, 0], "top", c.goal_fraction, c.width, c.height, c.max_speed)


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
def _draw_on_edge(row, edge, r, placed, n, c):
    """A learning target's place on its start edge (`marine_zoo.rules.edge_spawn`) by rejection, drawn
    from ``row``: (found, x, y, heading), the fraction along the edge uniform in LEARNING_SPAWN_ALONG until
    it keeps clear of the n circles placed."""
    lo, hi = LEARNING_SPAWN_ALONG
    xs, ys, rs = placed
    for _ in range(c.max_tries):
        cx, cy, h = edge_spawn(edge, pcg64.uniform(row, lo, hi), c.width, c.height)
        if _free(cx, cy, r, 0.0, xs, ys, rs, n):
            return True, cx, cy, h
    return False, 0.0, 0.0, 0.0


@_jit
def _sample(i, states, ships, obstacles, placed, edges, c):
    """A random start for world i from its generator ``states[i]``, each object rejection-sampled:
    obstacles in their region, clear of the goal band (after the ``c.fixed`` given ones), then targets:
    the first ``len(edges)``, learning ones, on an edge drawn (its index into LEARNING_EDGES written to
    ``edges``) and heading into the area at rest, the rest anywhere, far enough from the own ship (x, y,
    then heading); nothing overlaps. The single env samples its circle worlds here too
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
    for k in range(c.fixed):
        xs[n], ys[n], rs[n] = ox[i, k], oy[i, k], orad[i, k]
        n += 1
    x0, x1, y0, y1 = c.obstacle_region
    ro, rt = c.obstacle_radius, c.target_radius
    for k in range(c.fixed, ox.shape[1]):  # obstacles in their region, clear of the goal band
        ok, cx, cy = _draw(row, x0, x1, y0, y1, ro, c.spawn_clearance, c.obstacle_top, 0.0, placed, n, c)
        if not ok:
            return n - 1
        ox[i, k], oy[i, k], orad[i, k] = cx, cy, ro
        xs[n], ys[n], rs[n] = cx, cy, ro
        n += 1
    for k in range(1, x.shape[1]):
        if k <= edges.shape[0]:  # a learning target: its edge, then its place on it
            edge = pcg64.integers(row, len(LEARNING_EDGES))
            ok, cx, cy, h = _draw_on_edge(row, edge, rt, placed, n, c)
            edges[k - 1], v = edge, 0.0
        else:  # a scripted one anywhere, far enough from the own ship
            ok, cx, cy = _draw(row, rt, c.width - rt, rt, c.height - rt, rt, 0.0, INF,
                               c.target_min_start_distance, placed, n, c)  # fmt: skip
            h, v = (pcg64.uniform(row, 0.0, TAU) if ok else 0.0), c.target_speed
        if not ok:
            return n - 1
        x[i, k], y[i, k], heading[i, k], speed[i, k], radius[i, k] = cx, cy, h, v, rt
        xs[n], ys[n], rs[n] = cx, cy, rt
        n += 1
    x[i, 0], y[i, 0], heading[i, 0], speed[i, 0], radius[i, 0] = sx, sy, sh, sv, sr
    return -1


@_inline
def _steer(i, k, v, w, ships, gains):
    """Ship k of world i's dynamics under the command (v, w): its speed, turn rate and heading."""
    heading, speed, turn = ships[4], ships[5], ships[6]
    speed[i, k], turn[i, k], heading[i, k] = follow(
        speed[i, k], turn[i, k], heading[i, k], v, w, gains[0][k], gains[1][k]
    )


@_inline
def _advance(i, k, ships, alive, boundary, c):
    """Ship k of world i's motion at its speed and heading, then its `boundary` (`AGENT`: none, the env
    judges its leaving; `REFLECT`; `LEAVE`: it leaves the water at the edge, as `World.remove`). Position
    plus velocity is pymunk's step (p + v dt, dt = 1, no forces), to the bit."""
    x, y, px, py, heading, speed, _, vx, vy, _, radius = ships
    s, h = speed[i, k], heading[i, k]
    svx, svy = s * math.cos(h), s * math.sin(h)
    px[i, k], py[i, k] = x[i, k], y[i, k]
    nx, ny = x[i, k] + svx, y[i, k] + svy
    if boundary == REFLECT and not inside(nx, ny, radius[i, k], c.width, c.height):
        nx, ny, h = mirror_back(nx, ny, h, radius[i, k], c.width, c.height)
        svx, svy = s * math.cos(h), s * math.sin(h)
    elif boundary == LEAVE and out_of_bounds(nx, ny, c.width, c.height):
        alive[i, k] = False
        s, svx, svy = 0.0, 0.0, 0.0
    x[i, k], y[i, k], heading[i, k], speed[i, k] = nx, ny, h, s
    vx[i, k], vy[i, k] = svx, svy


@_inline
def _move_ship(i, k, v, w, ships, alive, gains, boundary, c):
    """Ship k of world i through one step under the command (v, w): dynamics (`_steer`), then motion and
    boundary (`_advance`)."""
    _steer(i, k, v, w, ships, gains)
    _advance(i, k, ships, alive, boundary, c)


@_inline
def _colreg_turn(i, k, ships, alive, traffic, giving):
    """``colreg`` ship k of world i's turn rate this step (`marine_zoo.behaviors.Colreg.command`, by the
    same rules: `marine_zoo.colreg.classify`, `marine_zoo.behaviors.starboard_turn`): it gives way to each
    live ship at risk in a give-way situation, and to those it gave way to until they pass (``giving[k]``,
    by ship); ``traffic[:, k]``: the course change it has commanded so far (updated), its alteration (rad)
    and its largest turn rate."""
    x, y, _, _, heading, speed, _, _, _, _, radius = ships
    keep = False
    for j in range(x.shape[1]):
        if j != k and alive[i, j]:
            _, tcpa, _, code = colreg.classify(
                x[i, j] - x[i, k], y[i, j] - y[i, k], heading[i, k], speed[i, k], heading[i, j], speed[i, j],
                radius[i, k] + radius[i, j], GATE,
            )  # fmt: skip
            giving[k, j] = colreg.gives_way(code) or (giving[k, j] and tcpa > 0.0)
            keep = keep or giving[k, j]
        else:
            giving[k, j] = False
    omega = behaviors.starboard_turn(keep, traffic[0, k], traffic[1, k], traffic[2, k])
    traffic[0, k] += omega
    return omega


@_jit
def _move(i, cmd_v, cmd_w, ships, alive, gains, boundary, c):
    """Every live ship of batched world i through one step: the own ship under its command, the targets
    at their cruise (a ship that left stays still)."""
    cruise = ships[9]
    for k in range(cruise.shape[1]):
        if alive[i, k]:
            v, w = (cmd_v, cmd_w) if k == 0 else (cruise[i, k], 0.0)
            _move_ship(i, k, v, w, ships, alive, gains, boundary[k], c)


@_inline
def _contact(i, a, ships, alive, obstacles):
    """Ship a's least edge-to-edge gap during world i's step to any other live ship or obstacle, and what
    (ships by index, then obstacles from the number of ships; first of equals)."""
    x, y, px, py, _, _, _, _, _, _, radius = ships
    ox, oy, orad = obstacles
    x0, y0, px0, py0, r0 = x[i, a], y[i, a], px[i, a], py[i, a], radius[i, a]
    best, what = INF, -1
    for k in range(x.shape[1]):
        if k != a and alive[i, k]:
            gap = swept_gap(px0 - px[i, k], py0 - py[i, k], x0 - x[i, k], y0 - y[i, k], r0 + radius[i, k])
            if gap < best:
                best, what = gap, k
    for j in range(ox.shape[1]):
        gap = swept_gap(px0 - ox[i, j], py0 - oy[i, j], x0 - ox[i, j], y0 - oy[i, j], r0 + orad[i, j])
        if gap < best:
            best, what = gap, x.shape[1] + j
    return best, what


@_jit
def _outcome(i, a, goal, goal_fraction, ships, alive, obstacles, c):
    """How agent a's step in world i ended: (its least gap, what it came closest to (`_contact`), the
    remaining distance and deviation the reward reads, the event code), for its ``goal`` edge and goal band
    (``goal_fraction``)."""
    gap, hit = _contact(i, a, ships, alive, obstacles)
    x, y = ships[0][i, a], ships[1][i, a]
    rem = remaining(x, y, goal, c.width, c.height)
    event = event_code(gap, rem, goal_fraction, out_of_bounds(x, y, c.width, c.height))
    return gap, hit, rem, deviation(x, y, goal, c.width, c.height), event


@_jit
def _observe(i, a, goal, out, ships, alive, obstacles, boundary, c, near_gap, near):
    """Ship a's kinematics observation in world i into the row ``out`` (`KinematicsObservation`): its own
    state for its ``goal`` edge, then the K nearest other live ships and obstacles (among equal gaps in
    that order), each a row; a ship whose `boundary` is `REFLECT` is read on its folded path. ``near_gap`` /
    ``near`` are (K,) scratch."""
    x, y, _, _, heading, speed, turn, vx, vy, _, radius = ships
    ox, oy, orad = obstacles
    sx, sy, h = x[i, a], y[i, a], heading[i, a]
    cs, sn = math.cos(h), math.sin(h)
    own = base.own_features(sx, sy, cs, sn, speed[i, a], turn[i, a], goal, c.width, c.height)
    for f in range(len(own)):
        out[f] = own[f]
    ns, k, found = x.shape[1], c.k_nearest, 0
    for j in range(ns + ox.shape[1]):  # insertion into the nearest-first list: stable, O(n K)
        if j < ns:
            if j == a or not alive[i, j]:
                continue
            gap = kinematics.center_gap(x[i, j] - sx, y[i, j] - sy, radius[i, j])
        else:
            gap = kinematics.center_gap(ox[i, j - ns] - sx, oy[i, j - ns] - sy, orad[i, j - ns])
        if found == k and gap >= near_gap[k - 1]:
            continue
        p = min(found, k - 1)
        while p > 0 and near_gap[p - 1] > gap:
            near_gap[p], near[p] = near_gap[p - 1], near[p - 1]
            p -= 1
        near_gap[p], near[p] = gap, j
        found = min(found + 1, k)
    svx, svy, sr = vx[i, a], vy[i, a], radius[i, a]
    start = len(own)
    for row in range(k):
        at = start + row * ROW
        if row >= found:
            out[at : at + ROW] = 0.0
            continue
        j = near[row]
        if j < ns:
            bx, by, bvx, bvy, br, moving = x[i, j], y[i, j], vx[i, j], vy[i, j], radius[i, j], 1.0
        else:
            bx, by, bvx, bvy, br, moving = ox[i, j - ns], oy[i, j - ns], 0.0, 0.0, orad[i, j - ns], 0.0
        dx, dy, dvx, dvy = bx - sx, by - sy, bvx - svx, bvy - svy
        if j < ns and boundary[j] == REFLECT:
            tcpa, dcpa = reflected_cpa(
                sx, sy, svx, svy, sr, bx, by, bvx, bvy, br, c.width, c.height, c.scales[3]
            )
        else:
            tcpa, dcpa = closest_point_of_approach(dx, dy, dvx, dvy, br + sr)
        feats = kinematics.object_row(dx, dy, dvx, dvy, br, moving, tcpa, dcpa, cs, sn, *c.scales)
        out[at] = 1.0
        for f in range(len(feats)):
            out[at + 1 + f] = feats[f]


@_jit
def _step_world(moving, ships, alive, obstacles, gains, commands, kinds, fractions, traffic, giving, c, rows,
                outcomes, codes):  # fmt: skip
    """The single env's world (world 0 of one) through one step (``moving``), or observed where it stands:
    every live ship steers by its command (`kinds` row 2: its `CRUISE`, the ``commands`` (v, w) `GIVEN`, or
    the `COLREG` decision, `_colreg_turn`, on ``traffic`` and ``giving``), in ship order, and then moves
    (`kinds` row 0, its boundary: `AGENT` for an agent). A ``colreg`` ship so decides on every ship where it
    stood, those before it already steered, as the world stepped through pymunk does. Then each live
    agent's outcome (`_outcome` into ``outcomes``: gap, remaining, deviation; ``codes``: what it came
    closest to, event) and, where ``c.k_nearest`` > 0, each live ship's kinematics row (agents only once
    moved), for its goal (`kinds` row 1, an index into `GOALS`) and goal band (``fractions``)."""
    boundary, goals, sources = kinds[0], kinds[1], kinds[2]
    n = boundary.shape[0]
    if moving:
        cruise = ships[9]
        for k in range(n):
            if alive[0, k]:
                if sources[k] == GIVEN:
                    v, w = commands[0, k], commands[1, k]
                elif sources[k] == CRUISE:
                    v, w = cruise[0, k], 0.0
                else:
                    v, w = cruise[0, k], _colreg_turn(0, k, ships, alive, traffic, giving)
                _steer(0, k, v, w, ships, gains)
        for k in range(n):
            if alive[0, k]:
                _advance(0, k, ships, alive, boundary[k], c)
    near_gap, near = np.empty(max(c.k_nearest, 1)), np.empty(max(c.k_nearest, 1), np.int64)
    for a in range(n):
        if not alive[0, a] or (moving and boundary[a] != AGENT):
            continue
        goal = GOALS[goals[a]]
        if moving:
            gap, hit, rem, dev, event = _outcome(0, a, goal, fractions[a], ships, alive, obstacles, c)
            outcomes[0, a], outcomes[1, a], outcomes[2, a] = gap, rem, dev
            codes[0, a], codes[1, a] = hit, event
        if c.k_nearest:
            _observe(0, a, goal, rows[a], ships, alive, obstacles, boundary, c, near_gap, near)


# ------------------------------------------------------------------------------------------ batches
@_jit
def _step_worlds(waiting, sample, cmd_v, cmd_w, ships, alive, obstacles, gains, boundary, counters, c, states,
                 obs, events, hits, gaps, remain, dev):  # fmt: skip
    """One step of every world: those ``waiting`` (their episode ended at the last step) start anew
    instead (event NO_EVENT), from a random start (``sample``) or from what the caller placed in their
    arrays (an encounter task's starts, drawn in Python); every other moves, meets what it meets
    (``gaps``, ``hits``, ``events``, ``remain`` / ``dev`` for the reward) and counts the step. Then each
    is observed. Returns the first world whose new start found no place, or -1."""
    n, k = obs.shape[0], c.k_nearest
    near_gap, near = np.empty(k), np.empty(k, np.int64)
    m = alive.shape[1] + obstacles[0].shape[1]
    placed = (np.empty(m), np.empty(m), np.empty(m))
    no_learning = np.empty(0, np.int64)  # the batch's targets are all scripted
    steps, _, min_distance = counters
    failed = -1
    for i in range(n):
        if waiting[i]:
            if sample and _sample(i, states, ships, obstacles, placed, no_learning, c) >= 0 and failed < 0:
                failed = i
            _start(i, ships, alive, counters, c)
            events[i], hits[i], gaps[i] = NO_EVENT, -1, INF
        else:
            _move(i, cmd_v[i], cmd_w[i], ships, alive, gains, boundary, c)
            steps[i] += 1
            gap, hits[i], remain[i], dev[i], events[i] = _outcome(
                i, 0, "top", c.goal_fraction, ships, alive, obstacles, c
            )
            gaps[i], min_distance[i] = gap, min(min_distance[i], gap)
        if c.observes:
            _observe(i, 0, "top", obs[i], ships, alive, obstacles, boundary, c, near_gap, near)
    return failed


@_jit
def _reset_worlds(idx, sample, ships, alive, obstacles, boundary, counters, c, states, obs):
    """Start worlds ``idx`` anew, from a random start (``sample``) or from the positions, headings, speeds
    and radii already in ``ships`` / ``obstacles`` (a scenario), and observe them. Returns the first
    world whose random start found no place, or -1."""
    near_gap, near = np.empty(c.k_nearest), np.empty(c.k_nearest, np.int64)
    m = alive.shape[1] + obstacles[0].shape[1]
    placed = (np.empty(m), np.empty(m), np.empty(m))
    no_learning = np.empty(0, np.int64)  # the batch's targets are all scripted
    failed = -1
    for i in idx:
        if sample and _sample(i, states, ships, obstacles, placed, no_learning, c) >= 0 and failed < 0:
            failed = i
        _start(i, ships, alive, counters, c)
        if c.observes:
            _observe(i, 0, "top", obs[i], ships, alive, obstacles, boundary, c, near_gap, near)
    return failed


def _source_digest() -> str:
    """A digest of every source file of the package: the rules, the constants they read (`marine_zoo.spec`)
    and these loops (an edit anywhere recompiles, about 10 s, rather than risk a stale rule)."""
    digest = hashlib.sha256()
    for path in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _cached_entry_points(digest: str):
    """The entry points (the batch's `step_worlds`, `reset_worlds`; the single env's `sample_world`,
    `start_world`, `step_world`), compiled once and kept in numba's disk cache. numba
    keys a cached function by its own file and bytecode, not by the rules and constants compiled into it from
    other modules; these close over ``digest`` (`_source_digest`), and numba's key holds a function's
    closure, so an edited rule compiles anew instead of running stale."""

    @numba.njit(cache=True, **OPTIONS)
    def step_worlds(waiting, sample, cmd_v, cmd_w, ships, alive, obstacles, gains, boundary, counters, c,
                    states, obs, events, hits, gaps, remain, dev):  # fmt: skip
        digest  # noqa: B018  (in the cache key: see above)
        return _step_worlds(waiting, sample, cmd_v, cmd_w, ships, alive, obstacles, gains, boundary, counters,
                            c, states, obs, events, hits, gaps, remain, dev)  # fmt: skip

    @numba.njit(cache=True, **OPTIONS)
    def reset_worlds(idx, sample, ships, alive, obstacles, boundary, counters, c, states, obs):
        digest  # noqa: B018
        return _reset_worlds(idx, sample, ships, alive, obstacles, boundary, counters, c, states, obs)

    @numba.njit(cache=True, **OPTIONS)
    def sample_world(states, ships, obstacles, placed, edges, starts):
        """`_sample` of world 0, the single env's random start: ``ships`` a (len(SHIP_FIELDS), 1, ships)
        array, ``obstacles`` (3, 1, obstacles), ``placed`` (3, objects + 1), ``edges`` (learning targets,)
        int and ``starts`` the plain tuple of a `Starts`. numba types whole arrays and plain tuples at a call
        in a third of the time it takes for tuples of arrays and named tuples, a tenth of a reset's
        sampling."""
        digest  # noqa: B018
        s, o, p = ships, obstacles, placed
        ships = (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10])
        return _sample(0, states, ships, (o[0], o[1], o[2]), (p[0], p[1], p[2]), edges, Starts(*starts))

    @numba.njit(cache=True, **OPTIONS)
    def start_world(ships, alive):
        """`_start_ships` of the single env's world: ``ships`` as `sample_world`'s, ``alive`` (1, ships)."""
        digest  # noqa: B018
        s = ships
        _start_ships(0, (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10]), alive)

    @numba.njit(cache=True, **OPTIONS)
    def step_world(moving, ships, alive, obstacles, gains, commands, kinds, fractions, traffic, giving, frame,
                   rows, outcomes, codes):  # fmt: skip
        """`_step_world`, with whole arrays (``ships`` and ``obstacles`` as `sample_world`'s; ``gains``,
        ``commands`` (2, ships), ``traffic``, ``outcomes`` (3, ships) float, ``kinds`` (3, ships) and
        ``codes`` (2, ships) int, ``giving`` (ships, ships) bool, ``rows`` (ships, observation) float32) and
        ``frame`` the float array width, height, K, then the 5 scales."""
        digest  # noqa: B018
        s, o, f = ships, obstacles, frame
        ships = (s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10])
        c = Frame(f[0], f[1], int(f[2]), (f[3], f[4], f[5], f[6], f[7]))
        _step_world(moving, ships, alive, (o[0], o[1], o[2]), gains, commands, kinds, fractions, traffic,
                    giving, c, rows, outcomes, codes)  # fmt: skip

    return step_worlds, reset_worlds, sample_world, start_world, step_world


step_worlds, reset_worlds, sample_world, start_world, step_world = _cached_entry_points(_source_digest())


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
