"""Rerun overhead: training with the ``--rerun`` recording against the same training without it.

    .venv/bin/python benchmarks/rerun_overhead.py       # the table in docs/benchmarks.md ("Rerun overhead")

Training: ``DQNAgent.learn`` on Task A, kinematics, ``DQNConfig.cpu()``, seed 0, for ``--steps`` steps,
once bare and once through :class:`agents.training_recording.RunRecorder` (curves of every episode, sent in
batches, plus every ``--every``-th training episode recorded in full). The learner is deterministic, so
both runs take the same actions and the same updates: the difference is the recording. The two are timed
side by side in pairs (``--repeats`` of them, which one runs first alternating, to spread drifts in the
machine's load over both), in wall time and in CPU time of all the process's threads. Each pair's
overhead is ``recorded / bare - 1``; the budget is 5% (the median pair). Since other jobs only ever slow
a run down, the fastest run of each side is also compared (best of ``--repeats``).

On a machine shared with other jobs the pairs scatter by more than the recording costs, so the recorded
run also accounts for its recording directly: the wall time spent inside the recording code on the
learner's thread (recorder calls, the learn callback, opening and closing the file) plus the CPU time of
every other thread (rerun's writer). That sum over the bare run's wall time is the direct overhead (it
leaves out the wrapper passing unrecorded steps through: one Python call per step).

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
from agents.training_recording import RunRecorder, TrainingRecorder  # noqa: E402
from marine_zoo import OwnShipEnv  # noqa: E402
from marine_zoo.recording.env_wrappers import RecordEpisodes  # noqa: E402
from marine_zoo.recording.recorder import EpisodeRecorder  # noqa: E402
from marine_zoo.recording.writer import Recording  # noqa: E402

BUDGET = 0.05


class Stopwatch:
    """Wall time spent inside some methods, counting nested calls once (``step`` calls ``flush``)."""

    def __init__(self, methods: list[tuple[type, str]]) -> None:
        self.methods, self.seconds, self._depth = methods, 0.0, 0

    def __enter__(self) -> Stopwatch:
        self._saved = [(cls, name, getattr(cls, name)) for cls, name in self.methods]
        for cls, name, method in self._saved:
            setattr(cls, name, self._timed(method))
        return self

    def __exit__(self, *exc) -> None:
        for cls, name, method in self._saved:
            setattr(cls, name, method)

    def _timed(self, method):
        def timed(*args, **kwargs):
            self._depth += 1
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                self._depth -= 1
                if self._depth == 0:
                    self.seconds += time.perf_counter() - start

        return timed


#: every entry point of the recording code a training run goes through
RECORDING_CODE = [
    *((Recording, name) for name in ("__init__", "close")),
    *((EpisodeRecorder, name) for name in ("reset", "step", "flush")),
    *((TrainingRecorder, name) for name in ("__call__", "flush", "stage", "event")),
]


def train(steps: int, every: int | None) -> dict:
    """One training run, recorded every ``every`` episodes or bare: wall and CPU seconds (all threads),
    episodes, the scene rows recorded, and the recording's own cost (see the module's docstring)."""
    env = OwnShipEnv(task="A")
    agent = DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu(), seed=0, device="cpu")
    with tempfile.TemporaryDirectory() as run_dir, Stopwatch(RECORDING_CODE) as inside:
        start, cpu, own_cpu = time.perf_counter(), time.process_time(), time.thread_time()
        scene_rows = 0
        if every is None:
            agent.learn(env, total_steps=steps, progress=False)
        else:
            with RunRecorder(run_dir, env, episode_every=every) as recorder:
                agent.learn(
                    recorder.training_env(env, agent), steps, callback=recorder.callback, progress=False
                )
            scene_rows = recorder.recording.step
        cpu = time.process_time() - cpu
        other_threads = cpu - (time.thread_time() - own_cpu)
        return {"wall": time.perf_counter() - start, "cpu": cpu, "episodes": agent.episode,
                "scene_rows": scene_rows, "recording": inside.seconds + other_threads}  # fmt: skip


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

    cost_rows = []
    for obs_type in ("kinematics", "lidar", "pixels"):
        bare = step_cost(obs_type, args.episodes, record=False)
        recorded = step_cost(obs_type, args.episodes, record=True)
        cost_rows.append([obs_type, f"{bare:.0f}", f"{recorded:.0f}", f"{recorded - bare:.0f}"])
    print(f"Per env step, Task D, straight ahead, {args.episodes} episodes:\n")
    print(markdown_table(["obs_type", "bare us/step", "recorded us/step", "recording us/step"], cost_rows))

    train(1_000, args.every)  # warm-up: imports, allocations, rerun's first stream
    rows, wall, cpu, direct, bares, recorded = [], [], [], [], [], []
    for pair in range(args.repeats):
        # Alternate which runs first, so a drift in the machine's load favours neither.
        order = (None, args.every) if pair % 2 == 0 else (args.every, None)
        runs = {every: train(args.steps, every) for every in order}
        bare, rec = runs[None], runs[args.every]
        bares.append(bare)
        recorded.append(rec)
        wall.append(rec["wall"] / bare["wall"] - 1)
        cpu.append(rec["cpu"] / bare["cpu"] - 1)
        direct.append(rec["recording"] / bare["wall"])
        first = "bare" if order[0] is None else "recorded"
        rows.append([pair, first, bare["episodes"], rec["scene_rows"], f"{bare['wall']:.2f}",
                     f"{rec['wall']:.2f}", f"{wall[-1]:+.1%}", f"{bare['cpu']:.2f}", f"{rec['cpu']:.2f}",
                     f"{cpu[-1]:+.1%}", f"{rec['recording']:.3f}", f"{direct[-1]:+.2%}"])  # fmt: skip
    print(f"\nTraining, Task A kinematics, cpu preset, {args.steps:,} steps, a recorded episode every "
          f"{args.every}:\n")  # fmt: skip
    headers = ["pair", "first", "episodes", "scene rows", "bare wall s", "recorded wall s", "wall overhead",
               "bare CPU s", "recorded CPU s", "CPU overhead", "recording s", "direct overhead"]  # fmt: skip
    print(markdown_table(headers, rows))
    for name, overheads in (("wall", wall), ("CPU", cpu), ("direct", direct)):
        median = statistics.median(overheads)
        verdict = "ok" if median <= BUDGET else "OVER"
        print(f"median {name} overhead {median:+.2%} (budget {BUDGET:.0%}): {verdict}")
    # Other jobs only ever slow a run down, so each side's fastest run is its least disturbed one.
    best = min(r["wall"] for r in recorded) / min(r["wall"] for r in bares) - 1
    verdict = "ok" if best <= BUDGET else "OVER"
    print(f"best-of-{args.repeats} wall overhead {best:+.2%} (budget {BUDGET:.0%}): {verdict}")


if __name__ == "__main__":
    main()
