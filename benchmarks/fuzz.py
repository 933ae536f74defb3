"""Property-based fuzzing of what users give the environments (hypothesis): scenarios, actions, keywords.

    .venv/bin/python benchmarks/fuzz.py --cases 100000          # the long profile: prints the counts
    .venv/bin/python benchmarks/fuzz.py --cases 2000 --seed 3    # a shorter one, another stream

tests/test_fuzz.py runs the same cases, a few hundred, in the default suite (the fast profile), and fails
on the first case that breaks a property; this script runs many and counts every outcome instead.

A case is one env (the PettingZoo ParallelEnv, its AEC form, the own-ship env of ``gymnasium.make``, or the
batched env of `marine_zoo.vector_env` / ``gymnasium.make_vec``), one start and up to a dozen steps:

- **Scenarios** are either a valid one (a task's random start saved with `to_scenario`, an Imazu encounter,
  the harbour) changed field by field (a value set to one of many kinds: numbers at and past the ends of the
  ranges, NaN, the infinities, bools, strings, None, lists, dicts, numpy scalars; a field deleted or added;
  an object repeated, dropped or replaced), or a whole one drawn from the allowed ranges
  (`marine_zoo.spec.MAX_SHIP_SPEED`, `MAX_RADIUS`, the area), numbers of every type.
- **Actions** of every type: valid ints, numpy ints and 0-d arrays, integral floats, ints out of range,
  other floats, None, bools, lists, strings, dicts, continuous (v, omega) in and out of the box, and for the
  batched env arrays of every dtype and shape.
- **Keywords**: one of the env's keywords set to such a value, or an unknown one, now and then.

Properties (each a violation when broken):

- every refusal is a ValueError or TypeError (a wrong type, a non-number where a number belongs, must be a
  TypeError) whose message names the bad field (``targets[1].speed``, ``own_ship``, the agent, the keyword);
- nothing valid is refused (an in-range whole scenario only for overlap or the env's capacity; a valid
  action never) and nothing out of range is taken (a number past its range, an action outside the space);
- what runs keeps every observation inside ``observation_space`` and finite, every reward finite, and
  every reset and step under `STEP_LIMIT_S` (100 ms); no case runs past `CASE_LIMIT_S` (a hang);
- the batched env started from a whole scenario plays it as the single env does, to the bit, until the
  episode's end (tests/test_vector.py holds the same for random starts).
"""

from __future__ import annotations

import argparse
import faulthandler
import functools
import gc
import math
import signal
import sys
import time
import warnings
from collections import Counter
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import marine_zoo
from marine_zoo.placements import sample_placement, to_scenario
from marine_zoo.scenarios import harbour, imazu
from marine_zoo.spec import MAX_RADIUS, MAX_SHIP_SPEED, TASKS

#: a reset or step slower than this is a violation (the batched env: this per `WORLDS_PER_LIMIT` worlds)
STEP_LIMIT_S = 0.1
WORLDS_PER_LIMIT = 1024
#: a case running longer than this (every reset and step of it) is a hang
CASE_LIMIT_S = 5.0
#: past this the process is stopped with every thread's traceback (a hang signals cannot interrupt)
HARD_LIMIT_S = 60.0
WIDTH = HEIGHT = 400.0
KINDS = ("parallel", "aec", "own", "vector")
#: numeric scenario fields, and the interval each allows: (lo, hi, lo open)
RANGES = {
    "speed": (0.0, MAX_SHIP_SPEED, False),
    "radius": (0.0, MAX_RADIUS, True),
    "heading": (-math.inf, math.inf, False),
}
STEPS = 10  # action draws a case makes at most

warnings.filterwarnings("ignore")  # PettingZoo's and Gymnasium's advice on names, infos and spaces


class Hang(BaseException):
    """A case that ran past `CASE_LIMIT_S` (a BaseException: no ``except Exception`` swallows it)."""


# ---------------------------------------------------------------------------------------------- values
def _cast(t, x):
    try:
        with np.errstate(all="ignore"):
            return t(x)
    except (OverflowError, ValueError):
        return np.float64(x)


EDGE_NUMBERS = [0, 0.0, -0.0, 1, -1, 5e-324, 1e-300, 10, 20, 99.999999, 100, 100.0, 100.00000001, 101,
                399.9999, 400, 400.0, 400.0000001, 401, 1e9, 1e300, -1e300, 2**63, -(2**63), 10**30,
                math.pi, 2 * math.pi, math.nan, math.inf, -math.inf]  # fmt: skip

numbers = st.one_of(
    st.sampled_from(EDGE_NUMBERS),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-500, 500),
)
#: any value a user might put in a field: numbers of every type, and every other kind of thing
nasty = st.one_of(
    numbers,
    st.tuples(st.sampled_from([np.float64, np.float32, np.int64, np.int32]), numbers).map(
        lambda tx: _cast(*tx)
    ),
    st.none(),
    st.booleans(),
    st.sampled_from([np.bool_(True), np.array(3.0), np.array([200.0, 30.0]), np.zeros((2, 2))]),
    st.text(max_size=4),
    st.sampled_from(["200", "small", "large", "constant", "reflect", "leave", "top", "circle", "polygon"]),
    st.lists(numbers, max_size=3),
    st.lists(st.lists(numbers, min_size=2, max_size=2), max_size=4),
    st.dictionaries(st.text(max_size=3), numbers, max_size=2),
    st.tuples(numbers, numbers),
)


def is_real(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def in_range(name: str, v) -> bool:
    lo, hi, lo_open = RANGES[name]
    x = float(v)
    return math.isfinite(x) and (lo < x if lo_open else lo <= x) and x <= hi


# ------------------------------------------------------------------------------------------- scenarios
def _bases() -> dict:
    """Valid scenarios by (task, learning targets): random starts of the task, saved; for D also Imazu
    encounters and the harbour (polygons, segments, a target that leaves at the edge)."""
    out = {}
    for name in ("A", "B", "C", "D", "DLarge"):
        task = TASKS[name]
        for lt in range(task.n_targets + 1):
            rng = np.random.default_rng(lt)
            out[(name, lt)] = [to_scenario(sample_placement(task, lt, rng)) for _ in range(12)]
    out[("D", 0)] += [imazu(k) for k in (1, 5, 12, 22)] + [harbour()]
    out[("D", 1)] += [harbour()]
    return out


BASES = _bases()


@dataclass
class Expect:
    """What a case's start may do: ``names``, one of which a refusal's message must hold; ``type_error``,
    whether it must be a TypeError (a non-number set where a number belongs); ``must_run`` (an in-range
    whole scenario), then refused only for one of ``only``; ``must_refuse`` (a number set past its range)."""

    names: tuple = ()
    type_error: bool = False
    must_run: bool = False
    must_refuse: bool = False
    only: tuple = ("overlap", "holds", "learning_targets")


def _paths(tree, prefix=()):
    """Every path (a tuple of keys and indices) into a scenario's dicts and lists."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _copy(tree):
    if isinstance(tree, dict):
        return {k: _copy(v) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_copy(v) for v in tree]
    return tree


def _where(path) -> tuple[str, str | None]:
    """The object a path lies in as a scenario error names it (``targets[1]``, ``own_ship``) and its field."""
    if not path:
        return "scenario", None
    if path[0] == "own_ship":
        return "own_ship", (path[1] if len(path) > 1 else None)
    if len(path) == 1:
        return str(path[0]), None
    return f"{path[0]}[{path[1]}]", (path[2] if len(path) > 2 else None)


@functools.cache
def _below(n: int):
    """Indices 0..n-1 (one strategy per n: hypothesis validates every new strategy, which costs)."""
    return st.integers(0, n - 1)


def pick(draw, seq):
    """One item of ``seq`` (a list built at draw time: no new strategy for it)."""
    return seq[draw(_below(len(seq)))]


OPS = ("set", "set", "set", "set", "delete", "add", "repeat", "drop", "whole")


@functools.cache
def mutated(base_key):
    """Valid scenarios of ``BASES[base_key]`` changed in one to three places, and what a refusal must say."""
    return _mutated(base_key)


@st.composite
def _mutated(draw, base_key):
    base_list = _base_list(base_key)
    scenario = _copy(pick(draw, base_list))
    names, type_error, must_refuse = set(), False, False
    n = draw(_below(3)) + 1
    for _ in range(n):
        paths = list(_paths(scenario))
        op = pick(draw, OPS)
        if op == "whole":
            value = draw(nasty)
            if draw(st.booleans()):
                key = pick(draw, ("own_ship", "targets", "obstacles"))
                scenario[key] = value
                names.add(key)
            else:
                scenario = value
                names.add("scenario")
            if not isinstance(scenario, dict):
                break
            continue
        if op in ("repeat", "drop"):
            groups = [
                g for g in ("targets", "obstacles") if isinstance(scenario.get(g), list) and scenario[g]
            ]
            if not groups:
                continue
            g = pick(draw, groups)
            k = draw(_below(len(scenario[g])))
            if op == "repeat":
                scenario[g].append(_copy(scenario[g][k]))
                names.update({"overlap", "holds", f"{g}[{len(scenario[g]) - 1}]", "has"})
            else:
                scenario[g].pop(k)
                names.update({"learning_targets", "has", "needs", f"{g}["})  # later ones moved down one
            continue
        if not paths:
            continue
        path = pick(draw, paths)
        parent = scenario
        for key in path[:-1]:
            parent = parent[key]
        obj, fld = _where(path)
        names.add(obj)
        if op == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif op == "add" and isinstance(parent, dict):
            parent[pick(draw, ("colour", "mass", "Speed", "x"))] = draw(nasty)
        else:
            value = draw(nasty)
            parent[path[-1]] = value
            if n == 1:
                type_error, must_refuse = _judge(path, fld, value, parent)
    return scenario, Expect(names=tuple(sorted(names)), type_error=type_error, must_refuse=must_refuse)


def _judge(path, fld, value, parent) -> tuple[bool, bool]:
    """For one value set at ``path`` (in the object's field ``fld``; ``parent`` holds it now): whether the
    refusal must be a TypeError (a non-number where a number belongs, a non-list where a point does), and
    whether a refusal must come at all (a number past its range)."""
    depth = len(path) - (2 if path[0] == "own_ship" else 3)  # 0: the field itself, 1: an item of it, ...
    if fld in RANGES and depth == 0:
        if not is_real(value):
            return True, False
        lo, hi, lo_open = RANGES[fld]
        if fld == "radius" and parent.get("shape") == "segment":
            lo_open = False  # a segment's half-width may be 0
        x = float(value)
        return False, not (math.isfinite(x) and (lo < x if lo_open else lo <= x) and x <= hi)
    point_depth = {"position": 0, "a": 0, "b": 0, "vertices": 1}.get(fld)
    if point_depth is None:
        return False, False
    if depth == point_depth:  # a point: a list or tuple of two numbers
        return not isinstance(value, (list, tuple, np.ndarray)), False
    if depth == point_depth + 1:  # a coordinate
        if not is_real(value):
            return True, False
        size = WIDTH if path[-1] == 0 else HEIGHT
        return False, not (0.0 <= float(value) <= size)
    return False, False


coordinate_x = st.one_of(st.floats(0, WIDTH), st.integers(0, 400), st.sampled_from([0.0, WIDTH, 5e-324]))
coordinate_y = st.one_of(st.floats(0, HEIGHT), st.integers(0, 400), st.sampled_from([0.0, HEIGHT]))
speeds = st.one_of(st.floats(0, MAX_SHIP_SPEED), st.sampled_from([0, 0.0, MAX_SHIP_SPEED, 100, 5e-324, 20]))
radii = st.one_of(  # mostly ship-sized, so that most whole scenarios fit without overlap
    st.floats(1, 15),
    st.floats(1, 15),
    st.floats(1, 15),
    st.floats(1, 15),
    st.floats(0, MAX_RADIUS, exclude_min=True),
    st.sampled_from([MAX_RADIUS, 5e-324, 1e-9]),
)
headings = st.one_of(
    st.floats(-10, 10), st.floats(-1e300, 1e300), st.sampled_from([0.0, math.pi, -math.pi, 2 * math.pi])
)


def typed(strategy, positive: bool = False):
    """Numbers of ``strategy`` as Python or numpy numbers (float64, float32); ``positive``: none that float32
    rounds to 0."""
    float32 = strategy.map(np.float32).filter(lambda v: np.isfinite(v) and (v > 0 or not positive))
    return st.one_of(strategy, strategy.map(np.float64), float32)  # float32 overflows, underflows: not those


X, Y, HEADING = typed(coordinate_x), typed(coordinate_y), typed(headings)
SPEED, RADIUS = typed(speeds), typed(radii, positive=True)
POSITION = st.tuples(X, Y).map(list)
CIRCLE = st.fixed_dictionaries({"position": POSITION, "radius": RADIUS})
TARGET = st.fixed_dictionaries({"position": POSITION, "heading": HEADING, "speed": SPEED, "radius": RADIUS})
OWN = st.fixed_dictionaries(
    {"position": POSITION, "heading": HEADING},
    optional={"radius": RADIUS, "speed": SPEED, "dynamics": st.sampled_from(["small", "large"])},
)
BEHAVIOR = st.sampled_from([None, None, None, None, "constant", "random_walk", "colreg"])
BOUNDARY = st.sampled_from([None, None, None, None, "reflect", "leave"])


@functools.cache
def _lists(strategy, low: int, high: int):
    return st.lists(strategy, min_size=low, max_size=high)


@functools.cache
def whole(max_targets=5, max_obstacles=3, batched=False, exact=False):
    """Scenarios drawn whole from the allowed ranges (the batched env: small own ships, constant traffic;
    ``exact``: exactly ``max_targets`` targets and ``max_obstacles`` obstacles)."""
    return _whole(max_targets, max_obstacles, batched, exact)


@st.composite
def _whole(draw, max_targets, max_obstacles, batched, exact):
    own = draw(OWN)
    if batched:
        own.pop("dynamics", None)
    low_t, low_o = (max_targets, max_obstacles) if exact else (0, 0)
    scenario = {"own_ship": own, "targets": draw(_lists(TARGET, low_t, max_targets))}
    obstacles = draw(_lists(CIRCLE, low_o, max_obstacles))
    if obstacles or draw(st.booleans()):
        scenario["obstacles"] = obstacles
    if not batched:
        for t in scenario["targets"]:
            behavior, boundary = draw(BEHAVIOR), draw(BOUNDARY)
            if behavior is not None:
                t["behavior"] = behavior
            if boundary is not None:
                t["boundary"] = boundary
    return scenario, Expect(must_run=True)


# --------------------------------------------------------------------------------------------- actions
valid_ints = st.integers(0, 6)
_valid_discrete = st.one_of(
    valid_ints,
    valid_ints.map(np.int64),
    valid_ints.map(np.uint8),
    valid_ints.map(np.array),
    valid_ints.map(float),
)
_invalid_discrete = st.one_of(
    st.integers(-(2**70), 2**70),
    st.sampled_from([7, -1, 3.5, True, False, np.bool_(True), "3", [3], (3,), np.array([3]), {"a": 3}]),
    nasty,
)


def weighted(*choices):
    """``(weight, strategy)`` pairs as one strategy that draws each in proportion to its weight
    (``st.one_of`` flattens nested choices into one list, each branch as likely as any other)."""
    table = tuple(strategy for weight, strategy in choices for _ in range(weight))
    return st.composite(lambda draw: draw(pick(draw, table)))()


#: three in four valid (Python and numpy ints, 0-d arrays, integral floats), so that episodes go on
discrete_actions = weighted((2, valid_ints), (1, _valid_discrete), (1, _invalid_discrete))
box = st.tuples(st.floats(0, 10), st.floats(-0.35, 0.35))
_valid_continuous = st.one_of(
    box.map(list), box.map(np.array), box.map(lambda a: np.array(a, np.float32)), st.sampled_from([(5, 0.35)])
)
_invalid_continuous = st.one_of(
    st.tuples(st.floats(-20, 20), st.floats(-1, 1)).map(list),
    st.sampled_from([[10, 0.35000001], [math.nan, 0], [["1"], 2], ["10", "0"], [True, 0], [1, 2, 3], 1e300]),
    nasty,
)
continuous_actions = weighted((3, _valid_continuous), (1, _invalid_continuous))


def valid_discrete(a) -> bool:
    if isinstance(a, np.ndarray) and a.shape == () and a.dtype.kind in "iuf":
        a = a[()]
    if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, float, np.integer, np.floating)):
        return False
    return 0 <= a < 7 and a == int(a)


#: the continuous action space (`marine_zoo.actions.ContinuousActions`): (v, omega) as float32
BOX = gym.spaces.Box(np.array([0.0, -0.35], np.float32), np.array([10.0, 0.35], np.float32))


def valid_continuous(a) -> bool:
    """Two real numbers (not bools, not strings) whose float32 values lie in `BOX`."""
    try:
        x = np.asarray(a)
    except (TypeError, ValueError):
        return False
    if x.dtype.kind not in "iuf" or x.shape != (2,):
        return False
    with np.errstate(all="ignore"):
        return bool(np.isfinite(x.astype(np.float64)).all() and BOX.contains(x.astype(np.float32)))


DTYPES = (np.int8, np.uint8, np.int32, np.float64, np.float32, bool, object, str)
FILLS = (0, 3, 6, 7, -1, 2.5)


@functools.cache
def batch_actions(n: int, discrete: bool):
    """One batched step's actions: mostly a valid array, else one of every kind of wrong."""
    return _batch_actions(n, discrete)


@st.composite
def _batch_actions(draw, n: int, discrete: bool):
    kind = draw(_below(10))
    if kind <= 5:
        if discrete:
            return np.array(draw(_lists(valid_ints, n, n)), dtype=np.int64)
        return np.array(draw(_lists(box, n, n)), dtype=np.float64)
    if kind == 6:
        dtype = pick(draw, DTYPES)
        shape = pick(draw, ((n,), (n, 2), (n + 1,), (), (n, 1)))
        with np.errstate(all="ignore"):
            return np.full(shape, pick(draw, FILLS), dtype=np.float64).astype(dtype)
    if kind == 7:
        return draw(_lists(discrete_actions if discrete else continuous_actions, n, n))
    return draw(nasty)


def valid_batch(a, n: int, discrete: bool) -> bool:
    x = np.asarray(a) if not isinstance(a, list) or _rectangular(a) else None
    if x is None:
        return False
    if discrete:
        return x.dtype.kind in "iu" and x.shape == (n,) and bool(((x >= 0) & (x < 7)).all())
    return (
        x.dtype.kind in "iuf"
        and x.shape == (n, 2)
        and bool(np.isfinite(x).all())
        and all(valid_continuous(row) for row in x)
    )


def _rectangular(a) -> bool:
    try:
        np.asarray(a)
        return True
    except (TypeError, ValueError):
        return False


# ----------------------------------------------------------------------------------------------- cases
@dataclass
class Case:
    kind: str
    kwargs: dict
    scenarios: list  # one per world (the batched env), one otherwise
    expect: Expect
    actions: list
    seed: int
    op: str = "run"  # or "close" (close, then step), "fresh" (step before any reset), "keyword"
    keyword: tuple | None = None  # (name, value) set for the "keyword" op


TASK_NAMES = ("A", "B", "C", "D", "DLarge")


CASE_KINDS = ("parallel", "parallel", "parallel", "aec", "own", "own", "vector", "vector")
ACTION_TYPES = ("discrete", "discrete", "discrete", "continuous")
OBS_TYPES = ("kinematics",) * 6 + ("lidar",) * 2 + ("pixels",)
SEEDS = st.integers(0, 2**32 - 1)


@functools.cache
def _keyword_values(name: str):
    return st.one_of(nasty, st.sampled_from(_good_values(name)), _options_values())


@functools.cache
def _base_list(key) -> list:
    """The valid scenarios a case starts from: ``(task, learning targets)`` for the single envs, ``(task,
    "batched")`` for the batched env (those it can start from)."""
    task, lt = key
    if lt == "batched":
        return [b for b in BASES[(task, 0)] if _batchable(b, task)]
    return BASES[(task, lt)]


@st.composite
def cases(draw):
    kind = pick(draw, CASE_KINDS)
    task = pick(draw, TASK_NAMES)
    action_type = pick(draw, ACTION_TYPES)
    kwargs = {"task": task, "action_type": action_type}
    n_targets = TASKS[task].n_targets
    lt = draw(_below(n_targets + 1)) if kind in ("parallel", "aec") else 0
    if lt:
        kwargs["learning_targets"] = lt
    if kind != "vector":
        kwargs["obs_type"] = pick(draw, OBS_TYPES)
        if draw(_below(4)) == 0:
            kwargs["reward"] = "enhanced"
    else:
        kwargs["num_envs"] = draw(_below(3)) + 1
        kwargs["autoreset_mode"] = pick(draw, ("next_step", "same_step"))
        kwargs["via"] = pick(draw, ("vector_env", "make_vec"))
    n = kwargs.get("num_envs", 1)
    mode = draw(_below(10))
    op, keyword = "run", None
    if mode <= 4:  # a valid scenario changed field by field
        key = (task, "batched" if kind == "vector" else lt)
        first, expect = draw(mutated(key))
        scenarios = [first] + [_copy(pick(draw, _base_list(key))) for _ in range(n - 1)]
    elif mode <= 7:  # a whole scenario from the allowed ranges
        if kind == "vector":  # the batched env of a task of the scenario's counts (`Case.kwargs["task"]`)
            first, expect = draw(whole(max_targets=4, max_obstacles=2, batched=True))
            scenarios = [first] + [_with_counts(draw, first) for _ in range(n - 1)]
            kwargs["task"] = _counts_task(first)
        else:
            first, expect = draw(whole())
            scenarios = [first]
            kwargs["task"] = "D"
            kwargs.pop("learning_targets", None)
            lt = draw(_below(min(2, len(first["targets"])) + 1)) if kind in ("parallel", "aec") else 0
            if lt:
                kwargs["learning_targets"] = lt
    elif mode == 8:  # random starts (no scenario), or a step before any reset, or after close
        scenarios, expect = [None] * n, Expect()
        op = pick(draw, ("run", "run", "close", "fresh"))
    else:  # one keyword set to any value, or an unknown one
        scenarios, expect = [None] * n, Expect()
        op = "keyword"
        names = ["max_cycles", "obs_options", "reward", "action_type", "obs_type", "colour"]
        names += (
            ["num_envs", "autoreset_mode"] if kind == "vector" else ["learning_targets", "end_on_own_done"]
        )
        name = pick(draw, names)
        keyword = (name, draw(_keyword_values(name)))
    if kind == "vector":
        acts = [draw(batch_actions(n, action_type == "discrete")) for _ in range(draw(_below(STEPS)) + 1)]
    else:
        pool = discrete_actions if action_type == "discrete" else continuous_actions
        acts = draw(_lists(pool, 1, STEPS))
    return Case(kind, kwargs, scenarios, expect, acts, draw(SEEDS), op, keyword)


def _good_values(name):
    return {
        "max_cycles": [1, 2, 500],
        "reward": ["typical", "enhanced"],
        "action_type": ["discrete", "continuous"],
        "obs_type": ["kinematics", "lidar"],
        "num_envs": [1, 2],
        "autoreset_mode": ["next_step", "same_step"],
        "learning_targets": [0, 1],
        "end_on_own_done": [True, False],
    }.get(name, [1])


@functools.cache
def _options_values():
    """obs_options dicts: a known option at the ends of its range or past them, or an unknown one."""
    key = st.sampled_from(["k_nearest", "velocity_scale", "radius_scale", "tcpa_scale", "dcpa_scale", "rays"])
    value = st.one_of(
        st.sampled_from([1, 2, 256, 257, 1e-300, 5e-324, 1e300, 0, -1, math.nan, True, "4"]),
        st.floats(0.01, 1e6),
    )
    return st.dictionaries(key, value, min_size=1, max_size=2)


def _batchable(scenario, task) -> bool:
    """Whether the batched env of ``task`` can start from this valid scenario (its counts, circles only,
    constant reflecting traffic)."""
    t = TASKS[task]
    obstacles = scenario.get("obstacles", [])
    return (
        len(scenario.get("targets", [])) == t.n_targets
        and len(obstacles) == t.n_obstacles
        and all("shape" not in o for o in obstacles)
        and all(x.get("behavior", "constant") == "constant" and x.get("boundary", "reflect") == "reflect"
                for x in scenario.get("targets", []))
    )  # fmt: skip


def _counts_task(scenario):
    """A batched-env task whose counts are the scenario's (Task D's rules otherwise)."""
    k, m = len(scenario["targets"]), len(scenario.get("obstacles", []))
    own = scenario["own_ship"]
    return TASKS["D"].replace(
        name=f"Fuzz{k}x{m}", n_targets=k, n_obstacles=m, own_radius=float(own.get("radius", 10.0))
    )


def _with_counts(draw, first):
    """Another world's scenario for the batch: the first's counts, its own draws."""
    k, m = len(first["targets"]), len(first.get("obstacles", []))
    other, _ = draw(whole(max_targets=k, max_obstacles=m, batched=True, exact=True))
    return other


# -------------------------------------------------------------------------------------------- running
@dataclass
class Tally:
    """Every outcome of a run of cases."""

    cases: int = 0
    ran: int = 0  # cases whose start was taken (and stepped)
    refused_value: int = 0  # refusals, ValueError (not TypeError)
    refused_type: int = 0  # refusals, TypeError
    actions_refused: int = 0
    steps: int = 0
    compared: int = 0  # cases whose batched run was held to the single env's
    slowest_step: float = 0.0
    slowest_where: str = ""
    slowest_reset: float = 0.0
    slowest_wall: float = 0.0  # wall time, any reset or step
    violations: Counter = field(default_factory=Counter)
    examples: dict = field(default_factory=dict)

    log: object = None  # a file each violation is written to as it happens (``--log``)

    def violate(self, what: str, case: Case, detail: str) -> None:
        self.violations[what] += 1
        text = f"{detail}\n    case: {_short(case)}"
        if len(self.examples.setdefault(what, [])) < 20:
            self.examples[what].append(text)
        if self.log is not None:
            print(f"[{self.cases}] {what}: {text}", file=self.log, flush=True)

    def refused(self, e: BaseException) -> None:
        if isinstance(e, TypeError):
            self.refused_type += 1
        else:
            self.refused_value += 1


#: where the project's own refusals are raised: a ValueError or TypeError from anywhere else (numpy, pymunk,
#: Python's unpacking) is an error that escaped its checks
OUR_RAISERS = tuple(
    f"marine_zoo/{m}.py" for m in ("validation", "placements", "spec", "env", "actions", "vector", "own_ship")
) + ("marine_zoo/observations/base.py", "marine_zoo/observations/kinematics.py",
     "marine_zoo/observations/lidar.py", "marine_zoo/observations/pixels.py", "marine_zoo/rewards.py",
     "marine_zoo/behaviors.py")  # fmt: skip


def _files(e: BaseException) -> list[str]:
    """The file the exception was raised in (Gymnasium's ``make`` raises a copy of its env's error, from it:
    the original's)."""
    while e.__cause__ is not None and type(e.__cause__) is type(e):
        e = e.__cause__
    tb, files = e.__traceback__, []
    while tb is not None:
        files.append(tb.tb_frame.f_code.co_filename)
        tb = tb.tb_next
    return files[-1:]


def _where_raised(e: BaseException) -> str:
    import traceback

    return "".join(traceback.format_exception(e)[-4:])


def _scale(case: Case) -> float:
    """How many times `STEP_LIMIT_S` and `CASE_LIMIT_S` a case's resets and steps may take: 1, or for a
    batch of more than `WORLDS_PER_LIMIT` worlds (a keyword case sets num_envs up to the batched env's
    bound) its size over that: a batch costs what its worlds do."""
    n = case.kwargs.get("num_envs", 1)
    if case.keyword is not None and case.keyword[0] == "num_envs" and type(case.keyword[1]) is int:
        n = case.keyword[1]
    return max(1.0, min(n, 2**16) / WORLDS_PER_LIMIT)


def _short(case: Case) -> str:
    text = repr(case)
    return text if len(text) < 1500 else text[:1500] + "..."


class Runner:
    """Runs cases against envs it keeps between cases (as a user resets one env many times), recording
    each outcome in ``tally``. ``strict``: raise AssertionError at the first violation (the test)."""

    def __init__(self, strict: bool = False) -> None:
        self.tally = Tally()
        self.strict = strict
        self._envs: dict = {}
        self._kwargs: dict = {}  # the keywords of the case's env (`_run`)
        self._scale = 1.0  # the case's time limits, in `STEP_LIMIT_S` and `CASE_LIMIT_S` (`_scale`)
        signal.signal(signal.SIGALRM, self._alarm)

    @staticmethod
    def _alarm(signum, frame):
        raise Hang(f"case ran past {CASE_LIMIT_S} s")

    def _violate(self, what: str, case: Case, detail: str) -> None:
        self.tally.violate(what, case, detail)
        if self.strict:
            raise AssertionError(f"{what}: {detail}\ncase: {case!r}")

    # ---------------------------------------------------------------- envs
    def _make(self, kind: str, kwargs: dict, fresh: bool = False):
        key = (kind, repr(sorted(kwargs.items())))
        if not fresh and key in self._envs:
            return self._envs[key]
        kw = dict(kwargs)
        if kind == "parallel":
            env = marine_zoo.parallel_env(**kw)
        elif kind == "aec":
            env = marine_zoo.env(**kw)
        elif kind == "own":
            task = kw.pop("task")
            env = gym.make(f"marine_zoo/Task{task}-v0", **kw)
        else:
            via = kw.pop("via")
            n = kw.pop("num_envs")
            if via == "make_vec" and isinstance(kw["task"], str):
                task = kw.pop("task")
                env = gym.make_vec(f"marine_zoo/Task{task}-v0", num_envs=n, **kw)
            else:
                env = marine_zoo.vector_env(num_envs=n, **kw)
        if not fresh:
            if len(self._envs) > 200:
                self._envs.clear()
            self._envs[key] = env
        return env

    # ---------------------------------------------------------------- one case
    def run(self, case: Case) -> None:
        t = self.tally
        t.cases += 1
        self._scale = _scale(case)
        faulthandler.dump_traceback_later(HARD_LIMIT_S * self._scale, exit=True)
        signal.setitimer(signal.ITIMER_REAL, CASE_LIMIT_S * self._scale)
        # No garbage collection inside a case: a full collection walks every object of this process, and
        # hypothesis keeps every case it drew, so late in a long run one takes a second and more, which
        # would be timed as the reset or step it fell in. The collector runs between cases instead.
        gc.disable()
        try:
            self._run(case)
        except Hang as e:
            signal.setitimer(signal.ITIMER_REAL, 0)
            self._violate("hang", case, str(e))
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            faulthandler.cancel_dump_traceback_later()
            gc.enable()

    def _refusal(self, case: Case, e: BaseException, names, what: str, type_error: bool = False) -> None:
        """Judge a refusal: a ValueError or TypeError naming one of ``names``."""
        msg = str(e)
        if not isinstance(e, (ValueError, TypeError)):
            self._violate("other exception", case, f"{what}: {type(e).__name__}: {msg}\n{_where_raised(e)}")
            return
        if not any(f.endswith(OUR_RAISERS) for f in _files(e)):
            self._violate("other exception", case, f"{what}: {type(e).__name__}: {msg}\n{_where_raised(e)}")
            return
        if names and not any(str(n) in msg for n in names):
            self._violate(
                "message names no bad field",
                case,
                f"{what}: {type(e).__name__}: {msg}; wanted one of {names}",
            )
        if type_error and not isinstance(e, TypeError):
            self._violate("wrong type refused without TypeError", case, f"{what}: {type(e).__name__}: {msg}")

    def _timed(self, case: Case, what: str, f):
        """``f()``, its CPU time held to `STEP_LIMIT_S` (CPU time: on a shared machine a step's wall time is
        also other processes' turns; both are reported)."""
        t0, c0 = time.perf_counter(), time.process_time()
        out = f()
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        t = self.tally
        t.slowest_wall = max(t.slowest_wall, wall)
        if what == "reset":
            t.slowest_reset = max(t.slowest_reset, cpu)
        elif cpu > t.slowest_step:
            t.slowest_step, t.slowest_where = cpu, f"{case.kind} {case.kwargs}"
        if cpu > STEP_LIMIT_S * self._scale:
            limit = f"{STEP_LIMIT_S * 1000:.0f} ms" + (" per 1024 worlds" if self._scale > 1 else "")
            self._violate(f"{what} slower than {limit}", case, f"{cpu * 1000:.1f} ms CPU")
        return out

    def _run(self, case: Case) -> None:
        t = self.tally
        kwargs = self._kwargs = dict(case.kwargs)  # the env's keywords (a "keyword" case changes one)
        if case.op == "keyword":
            name, value = case.keyword
            if name in ("num_envs",) and case.kind != "vector":
                return
            kwargs[name] = value
            try:
                env = self._make(case.kind, kwargs, fresh=True)
            except Exception as e:  # noqa: BLE001 - every exception is judged
                t.refused(e)
                keys = tuple(value) + tuple(map(repr, value)) if isinstance(value, dict) else ()
                self._refusal(case, e, (name, *keys), f"keyword {name}={value!r}")
                return
        else:
            env = self._make(case.kind, kwargs, fresh=case.op == "fresh")
        if case.op == "fresh":
            return self._fresh(case, env)
        options = None
        if case.scenarios[0] is not None:
            options = (
                {"scenarios": case.scenarios} if case.kind == "vector" else {"scenario": case.scenarios[0]}
            )
        try:
            start = self._timed(case, "reset", lambda: env.reset(seed=case.seed, options=options))
        except Exception as e:  # noqa: BLE001
            t.refused(e)
            ex = case.expect
            if ex.must_run:
                if not isinstance(e, (ValueError, TypeError)) or not any(s in str(e) for s in ex.only):
                    self._violate("valid scenario refused", case, f"{type(e).__name__}: {e}")
                return
            names = ex.names or ()
            self._refusal(case, e, names, "reset", ex.type_error)
            return
        if case.expect.must_refuse:
            self._violate("out-of-range value taken", case, f"names {case.expect.names}")
        t.ran += 1
        if case.op == "close":
            env.close()
            try:
                self._step(case, env, case.actions[0], closing=True)
            except Exception as e:  # noqa: BLE001
                self._refusal(case, e, ("close", "reset"), "step after close")
                if not isinstance(e, ValueError):
                    self._violate("step after close: not a ValueError", case, f"{type(e).__name__}: {e}")
            else:
                self._violate("step after close ran", case, "")
            self._envs = {k: v for k, v in self._envs.items() if v is not env}
            return
        self._check_start(case, env, start)
        twin = self._twin(case)
        for action in case.actions:
            if not self._alive(case, env):
                break
            if self._step(case, env, action, twin=twin) == "end":
                twin = None  # world 0's episode is over: each env starts the next its own way

    def _fresh(self, case: Case, env) -> None:
        if case.kind == "own":  # Gymnasium's OrderEnforcing answers first: its ResetNeeded is the refusal
            return
        try:
            self._step(case, env, case.actions[0], closing=True)
        except Exception as e:  # noqa: BLE001
            if not isinstance(e, ValueError) or "reset" not in str(e):
                self._violate("step before reset: unclear", case, f"{type(e).__name__}: {e}")
        else:
            self._violate("step before reset ran", case, "")

    def _alive(self, case: Case, env) -> bool:
        if case.kind == "parallel":
            return bool(env.agents)
        if case.kind == "aec":
            return bool(env.agents)
        return not getattr(self, "_own_done", False) if case.kind == "own" else True

    # ---------------------------------------------------------------- observations
    def _check_obs(self, case: Case, space, obs, where: str) -> None:
        if not space.contains(obs):
            arr = np.asarray(obs)
            lo = getattr(space, "low", None)
            detail = f"{where}: shape {arr.shape} dtype {arr.dtype}"
            if lo is not None and arr.shape == space.shape:
                bad = np.flatnonzero((arr < space.low) | (arr > space.high))
                detail += f" entries {bad[:8].tolist()} = {arr.reshape(-1)[bad[:8]].tolist()}"
            self._violate("observation outside the space", case, detail)
        elif np.asarray(obs).dtype.kind == "f" and not np.isfinite(obs).all():
            self._violate("observation not finite", case, where)

    def _check_start(self, case: Case, env, start) -> None:
        self._own_done = False
        obs, _ = start if case.kind != "aec" else (None, None)
        if case.kind == "parallel":
            for a, o in obs.items():
                self._check_obs(case, env.observation_space(a), o, f"reset {a}")
            if not env.state_space.contains(env.state()):
                self._violate("state outside state_space", case, "reset")
        elif case.kind == "aec":
            for a in env.agents:
                self._check_obs(case, env.observation_space(a), env.observe(a), f"reset {a}")
        else:
            self._check_obs(case, env.observation_space, obs, "reset")

    # ---------------------------------------------------------------- steps
    def _step(self, case: Case, env, action, closing: bool = False, twin=None):
        """One step with ``action`` (given to every live agent of a parallel env, or as the batch); a
        refused action is judged and the env stays as it was."""
        t = self.tally
        discrete = self._kwargs.get("action_type", "discrete") == "discrete"
        if case.kind == "parallel":
            agents = list(env.agents) or ["own_ship"]
            acts = {a: action for a in agents}
            call = lambda: env.step(acts)  # noqa: E731
            valid = valid_discrete(action) if discrete else valid_continuous(action)
            names = (repr(agents[0]),)
        elif case.kind == "aec":
            agent = env.agent_selection if getattr(env, "_has_reset", False) and env.agents else "own_ship"
            done = env._has_reset and env.agents and (env.terminations[agent] or env.truncations[agent])
            act = None if done else action
            call = lambda: env.step(act)  # noqa: E731
            valid = done or (valid_discrete(action) if discrete else valid_continuous(action))
            names = (repr(agent),)
        elif case.kind == "own":
            call = lambda: env.step(action)  # noqa: E731
            valid = valid_discrete(action) if discrete else valid_continuous(action)
            names = ("'own_ship'",)
        else:
            n = self._kwargs["num_envs"]
            call = lambda: env.step(action)  # noqa: E731
            valid = valid_batch(action, n, discrete)
            names = ("actions must be",)
        if closing:
            return call()
        try:
            out = self._timed(case, "step", call)
        except Exception as e:  # noqa: BLE001
            t.actions_refused += 1
            self._refusal(case, e, names, f"step with {action!r}")
            if valid:
                self._violate("valid action refused", case, f"{action!r}: {type(e).__name__}: {e}")
            return "refused"
        if not valid:
            self._violate("invalid action taken", case, repr(action))
        t.steps += 1
        return self._check_step(case, env, action, out, twin)

    def _check_step(self, case: Case, env, action, out, twin):
        """Check a step's observations and rewards; "end" when the twin (if any) is done with."""
        end = False
        if case.kind == "parallel":
            obs, rewards, terms, truncs, _ = out
            for a, o in obs.items():
                self._check_obs(case, env.observation_space(a), o, f"step {a}")
            if not all(math.isfinite(r) for r in rewards.values()):
                self._violate("reward not finite", case, repr(rewards))
            if env.agents and not env.state_space.contains(env.state()):
                self._violate("state outside state_space", case, "step")
        elif case.kind == "aec":
            for a in env.agents:
                self._check_obs(case, env.observation_space(a), env.observe(a), f"step {a}")
            if not all(math.isfinite(r) for r in env.rewards.values()):
                self._violate("reward not finite", case, repr(env.rewards))
        elif case.kind == "own":
            obs, reward, term, trunc, _ = out
            self._check_obs(case, env.observation_space, obs, "step")
            if not math.isfinite(reward):
                self._violate("reward not finite", case, repr(reward))
            self._own_done = term or trunc
        else:
            obs, rewards, terms, truncs, infos = out
            self._check_obs(case, env.observation_space, obs, "step")
            if "final_obs" in infos:
                self._check_obs(case, env.observation_space, infos["final_obs"], "final_obs")
            if not np.isfinite(rewards).all():
                self._violate("reward not finite", case, repr(rewards))
            if twin is not None and self._compare(case, twin, action, out):
                end = True
        return "end" if end else "ok"

    # ---------------------------------------------------------------- the batched env held to the single
    def _twin(self, case: Case):
        """For a batched env started from whole in-range scenarios: the single env (its action type) started
        from world 0's scenario, to play beside world 0."""
        if case.kind != "vector" or not case.expect.must_run:
            return None
        kwargs = {"task": case.kwargs["task"], "action_type": case.kwargs.get("action_type", "discrete")}
        single = self._make("parallel", kwargs)
        try:
            single.reset(seed=case.seed, options={"scenario": case.scenarios[0]})
        except Exception as e:  # noqa: BLE001
            self._violate(
                "the single env refuses what the batched env took", case, f"{type(e).__name__}: {e}"
            )
            return None
        self.tally.compared += 1
        return single

    def _compare(self, case: Case, single, action, out) -> bool:
        """World 0's step held to the single env's, to the bit; True once world 0's episode is over."""
        obs, rewards, terms, truncs, infos = out
        a = np.asarray(action)[0]
        s_obs, s_rew, s_term, s_trunc, _ = single.step({"own_ship": int(a) if a.ndim == 0 else a})
        ended = bool(terms[0] or truncs[0])
        mine = infos["final_obs"][0] if ended and "final_obs" in infos else obs[0]
        same = (
            np.array_equal(mine, s_obs["own_ship"])
            and rewards[0] == s_rew["own_ship"]
            and bool(terms[0]) == s_term["own_ship"]
            and bool(truncs[0]) == s_trunc["own_ship"]
        )
        if not same:
            diff = np.flatnonzero(mine != s_obs["own_ship"])
            self._violate(
                "batched env differs from the single env",
                case,
                f"entries {diff[:8].tolist()}: {mine[diff[:8]]} vs {s_obs['own_ship'][diff[:8]]}; rewards "
                f"{rewards[0]} vs {s_rew['own_ship']}, ends {terms[0]}/{truncs[0]} vs "
                f"{s_term['own_ship']}/{s_trunc['own_ship']}",
            )
            return True
        return ended


# ------------------------------------------------------------------------------------------------ main
def warm_up(runner: Runner) -> None:
    """Pay what the first case of each kind would: the compiled loops' specialisations (numba compiles one
    per layout of its arrays: one world or more, each action type) and the enhanced reward's ufunc, pixels'
    drawing, Gymnasium's make; a case's first step is then timed as what it costs a user from the second
    episode on (a first call in a process pays these once: up to about a second)."""
    for kind, kw in (
        ("parallel", {"task": "D", "obs_type": "pixels"}),
        ("parallel", {"task": "D", "obs_type": "lidar", "action_type": "continuous"}),
        ("own", {"task": "D", "obs_type": "pixels"}),
        ("aec", {"task": "D", "learning_targets": 1}),
    ):
        env = runner._make(kind, kw, fresh=True)
        env.reset(seed=0)
        for _ in range(3):
            if kind == "own":
                env.step(env.action_space.sample())
            elif kind == "aec":
                env.step(env.action_space(env.agent_selection).sample())
            else:
                env.step({a: env.action_space(a).sample() for a in env.agents})
    empty = {"own_ship": {"position": [200, 30]}, "targets": [], "obstacles": []}
    for n in (1, 2, 3):
        for action_type in ("discrete", "continuous"):
            for mode in ("next_step", "same_step"):
                for task in ("A", "D", _counts_task(empty)):
                    kw = {"task": task, "num_envs": n, "action_type": action_type, "autoreset_mode": mode}
                    env = runner._make("vector", {**kw, "via": "vector_env"}, fresh=True)
                    env.reset(seed=0)
                    if not isinstance(task, str):
                        env.reset(seed=0, options={"scenarios": [empty] * n})
                    for _ in range(3):
                        env.step(env.action_space.sample())
    # the enhanced reward's batched form, a numpy ufunc compiled at its first call (`kernels.shaped_rewards`)
    env = runner._make(
        "vector", {"task": "D", "num_envs": 2, "via": "make_vec", "reward": "enhanced"}, fresh=True
    )
    env.reset(seed=0)
    env.step(env.action_space.sample())


def fuzz(n_cases: int, seed: int | None, strict: bool = False, report_every: int = 0, log=None) -> Tally:
    """Run ``n_cases`` cases (hypothesis draws them: a fixed stream, or ``seed``'s) and return the tally;
    ``log``: a file to write each violation to as it is found."""
    import hypothesis

    runner = Runner(strict=strict)
    runner.tally.log = log
    warm_up(runner)
    start = time.perf_counter()

    def one(case):
        runner.run(case)
        if report_every and runner.tally.cases % report_every == 0:
            elapsed = time.perf_counter() - start
            print(
                f"  {runner.tally.cases} cases, {elapsed:.0f} s, {dict(runner.tally.violations)}", flush=True
            )

    test = given(cases())(one)
    if seed is not None:
        test = hypothesis.seed(seed)(test)
    settings(
        max_examples=n_cases,
        database=None,
        deadline=None,
        derandomize=seed is None,
        phases=[Phase.generate],  # no shrinking: every case is counted, none stops the run
        suppress_health_check=list(HealthCheck),
    )(test)()
    return runner.tally


def _cut(text: str, n: int = 160) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def report(t: Tally, wall: float, cpu: float | None = None) -> str:
    lines = [
        f"cases                         {t.cases}",
        f"  started and stepped         {t.ran}",
        f"  starts refused, ValueError  {t.refused_value}",
        f"  starts refused, TypeError   {t.refused_type}",
        f"steps taken                   {t.steps}",
        f"actions refused               {t.actions_refused}",
        f"batched runs held to single   {t.compared}",
        f"hangs                         {t.violations['hang']}",
        f"other exceptions              {t.violations['other exception']}",
        f"observations outside space    {t.violations['observation outside the space']}",
        f"slowest step (CPU time)       {t.slowest_step * 1000:.1f} ms ({_cut(t.slowest_where)})",
        f"slowest reset (CPU time)      {t.slowest_reset * 1000:.1f} ms",
        f"slowest reset or step (wall)  {t.slowest_wall * 1000:.1f} ms",
        f"all violations                {sum(t.violations.values())} {dict(t.violations)}",
        f"wall time                     {wall:.0f} s"
        + ("" if cpu is None else f" ({cpu:.0f} s of CPU time)"),
    ]
    for what, examples in t.examples.items():
        lines.append(f"\n{what} ({len(examples)}), first:\n  " + "\n  ".join(examples[:3]))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=None, help="hypothesis seed (default: derandomized)")
    parser.add_argument("--report-every", type=int, default=5000)
    parser.add_argument("--log", help="write each violation to this file as it is found")
    args = parser.parse_args(argv)
    t0, c0 = time.perf_counter(), time.process_time()
    log = open(args.log, "a") if args.log else None  # noqa: SIM115
    tally = fuzz(args.cases, args.seed, report_every=args.report_every, log=log)
    print(report(tally, time.perf_counter() - t0, time.process_time() - c0))
    return 1 if sum(tally.violations.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
