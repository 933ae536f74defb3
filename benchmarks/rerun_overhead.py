"""Rerun overhead: training with the ``--rerun`` recording against the same training without it.

    .venv/bin/python benchmarks/rerun_overhead.py       # the table in docs/benchmarks.md ("Rerun overhead")

Training: ``DQNAgent.learn`` on Task A, kinematics, ``DQNConfig.cpu()``, seed 0, for ``--steps`` steps,
once bare and once through :class:`agents.recording.RunRecorder` (curves of every episode, sent in
batches, plus every ``--every``-th training episode recorded in full). The learner is deterministic, so
both runs take the same actions and the same updates: the difference is the recording. The two are timed
in pairs (``--repeats`` of them, which one runs first alternating, to spread the shared machine's noise
over both), in wall time and in CPU time of all the process's threads (rerun writes from its own; CPU time
is the steadier measure on a loaded machine). Each pair's overhead is ``recorded / bare - 1``; the budget
is 5% (the median pair).

Per step: the cost of recording one env step (scene, observation, action and reward) for each observation
type, against the bare env step, on Task D with a straight-ahead policy.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script: find common.py beside it
from common import markdown_table, single_threaded  # noqa: E402

from agents import DQNAgent, DQNConfig, StraightPolicy  # noqa: E402
from agents.recording import RunRecorder  # noqa: E402
from marine_zoo import OwnShipEnv  # noqa: E402
from marine_zoo.recording import RecordEpisodes, Recording  # noqa: E402

BUDGET = 0.05


def train(steps: int, every: int | None) -> tuple[float, float, int, int]:
    """Wall and CPU seconds (all threads: rerun writes from its own) of one training run, recorded every
    ``every`` episodes or bare, its episodes, and the scene rows it recorded."""
    env = OwnShipEnv(task="A")
    agent = DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu(), seed=0, device="cpu")
    with tempfile.TemporaryDirectory() as run_dir:
        start, cpu = time.perf_counter(), time.process_time()
        scene_rows = 0
        if every is None:
            agent.learn(env, total_steps=steps, progress=False)
        else:
            with RunRecorder(run_dir, env, episode_every=every) as recorder:
                agent.learn(
                    recorder.training_env(env, agent), steps, callback=recorder.callback, progress=False
                )
            scene_rows = recorder.recording.step
        return time.perf_counter() - start, time.process_time() - cpu, agent.episode, scene_rows


def rollout(env, episodes: int) -> int:
    """Sail straight ahead through Task D episodes 0..episodes-1; returns the steps taken."""
    policy, steps = StraightPolicy(), 0
    for seed in range(episodes):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(policy.predict(None))
            done, steps = terminated or truncated, steps + 1
    return steps


def step_cost(obs_type: str, episodes: int, record: bool) -> float:
    """Microseconds per env step, recorded or not."""
    env = OwnShipEnv(task="D", obs_type=obs_type)
    with tempfile.TemporaryDirectory() as tmp, Recording(Path(tmp) / "x.rrd") as recording:
        start = time.perf_counter()
        steps = rollout(RecordEpisodes(env, recording) if record else env, episodes)
        return (time.perf_counter() - start) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20_000, help="training steps per run (default 20,000)")
    parser.add_argument("--repeats", type=int, default=4, help="bare/recorded pairs (default 4)")
    parser.add_argument("--every", type=int, default=100, help="record every n-th training episode")
    parser.add_argument("--episodes", type=int, default=20, help="Task D episodes per step-cost row")
    args = parser.parse_args()
    single_threaded()

    cost_rows, cost = [], {}
    for obs_type in ("kinematics", "lidar", "pixels"):
        bare = step_cost(obs_type, args.episodes, record=False)
        recorded = step_cost(obs_type, args.episodes, record=True)
        cost[obs_type] = recorded - bare
        cost_rows.append([obs_type, f"{bare:.0f}", f"{recorded:.0f}", f"{recorded - bare:.0f}"])
    print(f"Per env step, Task D, straight ahead, {args.episodes} episodes:\n")
    print(markdown_table(["obs_type", "bare us/step", "recorded us/step", "recording us/step"], cost_rows))

    train(1_000, args.every)  # warm-up: imports, allocations, rerun's first stream
    rows, wall, cpu = [], [], []
    for pair in range(args.repeats):
        # Alternate which runs first, so a drift in the machine's load favours neither.
        order = (None, args.every) if pair % 2 == 0 else (args.every, None)
        runs = {every: train(args.steps, every) for every in order}
        bare_wall, bare_cpu, n_episodes, _ = runs[None]
        rec_wall, rec_cpu, _, scene_rows = runs[args.every]
        wall.append(rec_wall / bare_wall - 1)
        cpu.append(rec_cpu / bare_cpu - 1)
        rows.append([pair, "bare" if order[0] is None else "recorded", n_episodes, scene_rows,
                     f"{bare_wall:.2f}", f"{rec_wall:.2f}", f"{wall[-1]:+.1%}",
                     f"{bare_cpu:.2f}", f"{rec_cpu:.2f}", f"{cpu[-1]:+.1%}"])  # fmt: skip
    print(f"\nTraining, Task A kinematics, cpu preset, {args.steps:,} steps, a recorded episode every "
          f"{args.every}:\n")  # fmt: skip
    headers = ["pair", "first", "episodes", "scene rows", "bare wall s", "recorded wall s", "wall overhead",
               "bare CPU s", "recorded CPU s", "CPU overhead"]  # fmt: skip
    print(markdown_table(headers, rows))
    for name, overheads in (("wall", wall), ("CPU", cpu)):
        median = statistics.median(overheads)
        verdict = "ok" if median <= BUDGET else "OVER"
        print(f"\nmedian {name} overhead {median:+.1%} (budget {BUDGET:.0%}): {verdict}")
    # The pairs' spread on a shared machine is wider than the recording's cost; its expected share is
    # the recorded scene rows at the measured per-step cost.
    expected = scene_rows * cost["kinematics"] * 1e-6 / bare_wall
    per_row = cost["kinematics"]
    print(f"expected from the per-step cost: {scene_rows} rows x {per_row:.0f} us = {expected:+.1%}")


if __name__ == "__main__":
    main()
