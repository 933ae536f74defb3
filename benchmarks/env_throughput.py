"""Env throughput: steps/s per task and observation type, next to floors measured in the same run.

    .venv/bin/python benchmarks/env_throughput.py                 # the table in docs/benchmarks.md
    .venv/bin/python benchmarks/env_throughput.py --agreement     # fast-vs-paper pixel agreement
    .venv/bin/python benchmarks/env_throughput.py --targets 1,2,4,8,16,32,64   # Scale: cost per target
    .venv/bin/python benchmarks/env_throughput.py --batched 1,8,64,256 --obs pixels  # the batched pixel env
    .venv/bin/python benchmarks/env_throughput.py --traffic constant,random_walk,colreg  # scripted traffic

Columns: ``parallel`` is the PettingZoo ParallelEnv stepping the own ship alone; ``gym`` is
``gymnasium.make("marine_zoo/Task?-v0")`` (the wrapper learners use; pixels stacked 4 deep); ``sync N`` is a
``gymnasium.vector.SyncVectorEnv`` of N copies in this process, ``async N`` an ``AsyncVectorEnv`` of N
copies in N worker processes, both counted in env steps (N per vector step). Actions are random (seeded);
episodes reset as they end. Each figure is the best of 3 timing windows, timed in this process's CPU time
(so other users of a shared machine do not slow it), except ``async N``, timed in wall time.

Floors: ``pymunk`` is a bare pymunk space holding the same bodies, each step setting every ship's velocity,
stepping the space and reading every position back; ``draw`` is one 84 x 84 grayscale draw of the same
scene (``Painter`` straight at 84 px: copy the background, draw every ship). Vector observations are held
to the pymunk floor, pixels to pymunk + draw; ``x floor`` is the env's cost per step in floors.

``--targets``: the own-ship env (``gym``) on Task D with n target ships instead of 2 (its rules otherwise:
20 px/step, random headings, >= 80 px from the own ship's start), per observation type, beside the pymunk
floor of the same bodies. Episodes reset as they end, as above, and in dense traffic random actions end them
within a few steps: each step and each reset (sampling the placement, building the pymunk space) is clocked on
its own. ``steps/s`` counts both, ``step us`` is a step alone, ``floor us`` a floor step, ``x floor`` their
ratio. ``us/target``: the growth of ``step us`` from the first row, per added target (``floor us/target``:
the same for the floor). ``batched 1024``: `marine_zoo.vector_env` of the same task with 1024 worlds
(kinematics only), in env steps/s.

``--batched 1,8,64,256,1024``: `marine_zoo.vector_env` of Task D (or ``--tasks``) at each N, in env steps per
second of CPU time (N per batched step, random actions, autoreset), beside the single own-ship env (``gym``)
and the pymunk floor measured in the same run: ``x gym`` is the batch's rate over the single env's, and the
checks are >= 1,000,000 steps/s at N = 1024 and >= 10 x the single env at N = 64; with ``--obs pixels``
the same for the pixel envs (the single one stacked 4 deep as learners use it), the second check only.

``--traffic constant,random_walk,colreg``: the ParallelEnv (kinematics) on Task D with ``--targets``
(default 5) target ships of each behaviour, its circle world stepped compiled
(`marine_zoo.world.command_source`) and the same world forced through pymunk, beside the pymunk floor of the
same bodies: ``x pymunk path`` is the compiled rate over the forced one.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import pymunk

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script: find common.py beside it
from common import markdown_table, per_second, single_threaded  # noqa: E402

import marine_zoo  # noqa: E402
from marine_zoo.observations import make_observation  # noqa: E402
from marine_zoo.rendering import GRAY_PALETTE, Painter  # noqa: E402

OBS = {
    "kinematics": {"obs_type": "kinematics"},
    "lidar": {"obs_type": "lidar"},
    "pixels/fast": {"obs_type": "pixels"},
    "pixels/paper": {"obs_type": "pixels", "obs_options": {"pipeline": "paper"}},
}
#: the numbers we hold ourselves to (DESIGN): one process, Task D
GOALS = {"kinematics": 20_000, "pixels/fast": 8_000}
MAX_FLOORS = 3.0


def _actions(seed: int = 0, shape=()):
    rng = np.random.default_rng(seed)
    return itertools.cycle(list(rng.integers(0, 7, size=(4096, *shape))))


def parallel_rate(task: str, obs: str, seconds: float) -> float:
    env = marine_zoo.parallel_env(task=task, **OBS[obs])
    env.reset(seed=0)
    actions = _actions()

    def step():
        env.step({"own_ship": next(actions)})
        if not env.agents:
            env.reset()

    return per_second(step, seconds)


def gym_rate(task: str, obs: str, seconds: float) -> float:
    env = gym.make(f"marine_zoo/Task{task}-v0", **OBS[obs])
    env.reset(seed=0)
    actions = _actions()

    def step():
        _, _, terminated, truncated, _ = env.step(next(actions))
        if terminated or truncated:
            env.reset()

    return per_second(step, seconds)


VECTOR = {"sync": gym.vector.SyncVectorEnv, "async": gym.vector.AsyncVectorEnv}


def vector_rate(task: str, obs: str, kind: str, copies: int, seconds: float) -> float:
    make = partial(gym.make, f"marine_zoo/Task{task}-v0", **OBS[obs])
    envs = VECTOR[kind]([make] * copies)  # autoreset: episodes restart on their own
    try:
        envs.reset(seed=0)
        actions = _actions(shape=(copies,))
        # Wall time: an AsyncVectorEnv's work runs in its worker processes.
        clock = time.perf_counter if kind == "async" else time.process_time
        return copies * per_second(lambda: envs.step(next(actions)), seconds, warmup=5, clock=clock)
    finally:
        envs.close()


class PymunkFloor:
    """The task's bodies in a bare pymunk space, driven the way the env drives them."""

    def __init__(self, world) -> None:
        self.space = pymunk.Space()
        self.bodies = []
        for s in world.ships:
            body = pymunk.Body(1.0, float("inf"))
            body.position = (s.x, s.y)
            shape = pymunk.Circle(body, s.radius)
            shape.sensor = True
            self.space.add(body, shape)
            self.bodies.append((body, (s.vx, s.vy)))
        for o in world.obstacles:
            shape = pymunk.Circle(self.space.static_body, o.radius, offset=(o.x, o.y))
            shape.sensor = True
            self.space.add(shape)

    def step(self) -> list:
        for body, velocity in self.bodies:
            body.velocity = velocity
        self.space.step(1.0)
        return [body.position for body, _ in self.bodies]


def floor_rates(task: str, seconds: float) -> tuple[float, float]:
    """(pymunk steps/s, pymunk + one 84 x 84 draw steps/s) for a sampled scene of the task."""
    env = marine_zoo.parallel_env(task=task)
    env.reset(seed=0)
    world = env.world
    physics = PymunkFloor(world)
    painter = Painter(world.width, world.height, world.goal_band, 84, 84, GRAY_PALETTE)
    painter.set_static(world)
    own = world.ships[0]

    def both():
        physics.step()
        return painter.paint(world, own).copy()

    return per_second(physics.step, seconds), per_second(both, seconds)


def throughput(tasks, copies, seconds) -> None:
    rows, checks = [], []
    for task in tasks:
        for obs in OBS:
            # Floors are re-measured beside each figure: on a shared machine the load drifts.
            pymunk_floor, pixel_floor = floor_rates(task, seconds)
            floor = pixel_floor if obs.startswith("pixels") else pymunk_floor
            par, gym_ = parallel_rate(task, obs, seconds), gym_rate(task, obs, seconds)
            vec = [vector_rate(task, obs, kind, n, seconds) for kind in VECTOR for n in copies]
            rows.append(
                [task, obs, f"{par:,.0f}", f"{gym_:,.0f}", f"{floor:,.0f}", f"{floor / gym_:.1f}"]
                + [f"{v:,.0f}" for v in vec]
            )
            print(" | ".join(rows[-1]), file=sys.stderr, flush=True)  # progress
            if task == "D" and obs in GOALS:
                ok = gym_ >= GOALS[obs] and floor / gym_ <= MAX_FLOORS
                checks.append(
                    f"Task D {obs}: {gym_:,.0f} steps/s (goal >= {GOALS[obs]:,}), "
                    f"{floor / gym_:.1f} x floor (goal <= {MAX_FLOORS:g}): {'met' if ok else 'MISSED'}"
                )
    headers = ["task", "obs", "parallel", "gym", "floor", "x floor"]
    headers += [f"{kind} {n}" for kind in VECTOR for n in copies]
    print(markdown_table(headers, rows))
    print()
    print("\n".join(checks))


def traffic(behaviors: list[str], n_targets: int, seconds: float) -> None:
    """``--traffic``: see the module."""
    from marine_zoo import world

    rows = []
    for b in behaviors:
        task = marine_zoo.TASKS["D"].replace(name=f"D-{b}", target_behavior=b, n_targets=n_targets)
        floor = floor_rates(task, seconds)[0]
        compiled = parallel_rate(task, "kinematics", seconds)
        source, world.command_source = world.command_source, lambda behavior: None  # every world: pymunk
        try:
            forced = parallel_rate(task, "kinematics", seconds)
        finally:
            world.command_source = source
        rows.append([b, str(n_targets), f"{compiled:,.0f}", f"{forced:,.0f}", f"{floor:,.0f}",
                     f"{compiled / forced:.1f}", f"{floor / compiled:.1f}"])  # fmt: skip
        print(" | ".join(rows[-1]), file=sys.stderr, flush=True)
    headers = ["traffic", "targets", "compiled", "through pymunk", "floor", "x pymunk path", "x floor"]
    print(markdown_table(headers, rows))


def pymunk_rate(task, seconds: float) -> float:
    """Steps/s of the pymunk floor alone (`PymunkFloor`) for a sampled scene of the task."""
    env = marine_zoo.parallel_env(task=task)
    env.reset(seed=0)
    return per_second(PymunkFloor(env.world).step, seconds)


def targets_task(n: int):
    """Task D with ``n`` target ships."""
    return marine_zoo.TASKS["D"].replace(name=f"D{n}", n_targets=n)


def _timed_steps(env, seconds: float, repeats: int = 3, warmup: int = 20):
    """(steps/s with resets, us per step alone, us per reset, steps per episode) of random actions: the best
    of ``repeats`` windows of this process's CPU time, each step and reset clocked on its own."""
    clock, actions = time.process_time, _actions()
    env.reset(seed=0)
    best = None
    for window in range(repeats + 1):  # window 0 warms up
        steps = resets = 0
        stepping = resetting = 0.0
        start = clock()
        while steps < warmup if window == 0 else clock() - start < seconds / repeats:
            t0 = clock()
            _, _, terminated, truncated, _ = env.step(next(actions))
            t1 = clock()
            stepping += t1 - t0
            steps += 1
            if terminated or truncated:
                env.reset()
                resetting += clock() - t1
                resets += 1
        if window and (best is None or steps / (stepping + resetting) > best[0]):
            best = (steps / (stepping + resetting), 1e6 * stepping / steps, 1e6 * resetting / max(resets, 1),
                    steps / max(resets, 1))  # fmt: skip
    return best


def scale(targets, observations, seconds) -> None:
    """The own-ship env's cost per step against the number of target ships, next to the pymunk floor."""
    rows, base, fits = [], {}, []
    for obs in observations:
        measured = []  # (n, step us, floor us, reset us)
        for n in targets:
            task = targets_task(n)
            pymunk_floor = pymunk_rate(task, seconds)
            env = gym.make("marine_zoo/TaskD-v0", task=task, **OBS[obs])
            rate, step_us, reset_us, length = _timed_steps(env, seconds)
            env.close()
            floor_us = 1e6 / pymunk_floor
            n0, step0, floor0 = base.setdefault(obs, (n, step_us, floor_us))
            slopes = [
                f"{(v - v0) / (n - n0):.2f}" if n > n0 else "-"
                for v, v0 in ((step_us, step0), (floor_us, floor0))
            ]
            vector = f"{batched_rate(task, 1024, seconds):,.0f}" if obs == "kinematics" else "-"
            rows.append(
                [n, obs, f"{rate:,.0f}", f"{length:.0f}", f"{reset_us:,.0f}", f"{step_us:.1f}",
                 f"{floor_us:.1f}", f"{step_us / floor_us:.1f}", *slopes, vector]
            )  # fmt: skip
            print(" | ".join(map(str, rows[-1])), file=sys.stderr, flush=True)  # progress
            measured.append((n, step_us, floor_us, reset_us))
        if len(measured) > 1:  # a least-squares line through every row: steadier than any one row's slope
            n, *columns = np.array(measured).T
            lines = zip(("step", "floor", "reset"), (np.polyfit(n, column, 1) for column in columns))
            terms = [f"{name} {a:.1f} us + {b:.2f} us/target" for name, (b, a) in lines]
            fits.append(f"{obs}: " + "; ".join(terms))
    headers = ["targets", "obs", "steps/s", "episode steps", "reset us", "step us", "floor us", "x floor",
               "us/target", "floor us/target", "batched 1024"]  # fmt: skip
    print(markdown_table(headers, rows))
    print()
    print("\n".join(fits))


def _random_worlds(n_per_task: int):
    """Varied states of every task: seeded resets, then a random number of random actions."""
    rng = np.random.default_rng(0)
    for task in ["A", "B", "C", "D", "ALarge", "DLarge"]:
        env = marine_zoo.parallel_env(task=task)
        for seed in range(n_per_task):
            env.reset(seed=seed)
            for _ in range(rng.integers(0, 40)):
                env.step({"own_ship": int(rng.integers(7))})
                if not env.agents:
                    env.reset(seed=seed)
            yield env.world


def agreement(n_per_task: int) -> None:
    """How far ``fast`` frames are from ``paper`` frames, for each supersampling factor."""
    paper = make_observation("pixels", 400, 400, {"pipeline": "paper"})
    rows = []
    for factor in (1, 2, 4, 8):
        fast = make_observation("pixels", 400, 400, {"pipeline": "fast", "supersample": factor})
        frames = []
        for world in _random_worlds(n_per_task):
            for ship in world.live:
                frames.append(np.abs(fast.observe(world, ship).astype(np.int16) - paper.observe(world, ship)))
        d = np.stack(frames)
        per_frame = d.mean(axis=(1, 2))
        p99, p999 = np.percentile(d, [99, 99.9])
        means = f"{per_frame.mean():.3f}", f"{per_frame.max():.3f}"
        rows.append([factor, len(d), *means, f"{p99:.0f}", f"{p999:.0f}", int(d.max())])
    headers = ["supersample", "frames", "mean abs", "worst frame mean", "p99", "p99.9", "max"]
    print(markdown_table(headers, rows))


def batched_rate(task, n: int, seconds: float, obs_options=None, obs_type: str = "kinematics") -> float:
    """Env steps/s of `marine_zoo.vector_env` with ``n`` worlds (n per batched step)."""
    envs = marine_zoo.vector_env(task, n, obs_type=obs_type, obs_options=obs_options)
    envs.reset(seed=0)
    actions = _actions(shape=(n,))
    return n * per_second(lambda: envs.step(next(actions)), seconds, warmup=5)


def batched(tasks, sizes, seconds, obs_type: str = "kinematics") -> None:
    rows, checks = [], []
    for task in tasks:
        single_obs = "pixels/fast" if obs_type == "pixels" else obs_type
        floor, single = pymunk_rate(task, seconds), gym_rate(task, single_obs, seconds)
        rates = {n: batched_rate(task, n, seconds, obs_type=obs_type) for n in sizes}
        for n, rate in rates.items():
            rows.append([task, n, f"{rate:,.0f}", f"{1e6 * n / rate:,.1f}", f"{rate / single:.1f}",
                         f"{single:,.0f}", f"{floor:,.0f}"])  # fmt: skip
            print(" | ".join(map(str, rows[-1])), file=sys.stderr, flush=True)
        if task == "D":
            if 1024 in rates and obs_type == "kinematics":
                checks.append(f"N = 1024: {rates[1024]:,.0f} steps/s (goal >= 1,000,000): "
                              f"{'met' if rates[1024] >= 1e6 else 'MISSED'}")  # fmt: skip
            if 64 in rates:
                checks.append(f"N = 64: {rates[64] / single:.1f} x the single {obs_type} env (goal >= 10): "
                              f"{'met' if rates[64] >= 10 * single else 'MISSED'}")  # fmt: skip
    headers = ["task", "N", "batched steps/s", "us per batched step", "x gym", "gym steps/s", "pymunk floor"]
    print(f"obs_type {obs_type}")
    print(markdown_table(headers, rows))
    print()
    print("\n".join(checks))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", default="A,B,C,D", help="comma-separated task names")
    parser.add_argument("--copies", default="2,8", help="vector env sizes, comma-separated")
    parser.add_argument("--seconds", type=float, default=0.5, help="timing window per figure")
    parser.add_argument("--agreement", action="store_true", help="measure fast-vs-paper pixel agreement")
    parser.add_argument("--states", type=int, default=100, help="random states per task for --agreement")
    parser.add_argument(
        "--targets", help="Scale: comma-separated target counts on Task D (e.g. 1,2,4,8,16,32,64)"
    )
    parser.add_argument("--obs", default="kinematics,lidar", help="observation types for --targets")
    parser.add_argument(
        "--batched", help="the batched env at these N, comma-separated (e.g. 1,8,64,256,1024)"
    )
    parser.add_argument("--traffic", help="scripted behaviours on Task D, comma-separated (see the module)")
    args = parser.parse_args(argv)
    single_threaded()
    if args.traffic:
        traffic(args.traffic.split(","), int(args.targets or 5), args.seconds)
    elif args.batched:
        tasks = ["D"] if args.tasks == parser.get_default("tasks") else args.tasks.split(",")
        obs = "kinematics" if args.obs == parser.get_default("obs") else args.obs
        batched(tasks, [int(n) for n in args.batched.split(",")], args.seconds, obs)
    elif args.agreement:
        agreement(args.states)
    elif args.targets:
        scale([int(n) for n in args.targets.split(",")], args.obs.split(","), args.seconds)
    else:
        throughput(args.tasks.split(","), [int(n) for n in args.copies.split(",")], args.seconds)


if __name__ == "__main__":
    main()
