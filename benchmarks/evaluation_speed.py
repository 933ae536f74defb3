"""Evaluation speed: 500 episodes of tasks A-D, each agent beside the random, straight and planner references.

What is timed is `agents.evaluate_with_references` (what ``marine-zoo evaluate`` and every curriculum stage
run) on each task, three ways:

- ``one at a time``: ``batch_size=1``, one env and one episode after another, one policy call a step (the
  evaluation loop before batching), the tasks one after another in this process;
- ``batched``: ``batch_size=64`` (the default): 64 episodes in flight, one policy call a step for all of
  them (one forward pass for the agent, one vectorised plan search for the planner), in this process;
- ``batched, 2 workers``: the same, the four tasks shared by a pool of 2 worker processes forked from this
  one (largest first), its start and the agents' loading included.

Each mode's results must be the others', to the last field (``same_results``). Each mode's wall time and
the CPU time of the processes that did its work (per task, and of the busiest process: what the mode takes
on free cores); the batched modes' fastest of ``--repeats``. Each process runs torch on one thread. Writes
docs/results/evaluation-speed.json:

    .venv/bin/python benchmarks/evaluation_speed.py --run runs/demo-free --repeats 3

``--run``: a curriculum run directory (``marine-zoo curriculum run --out DIR``); each task's agent is its
``stages/<task>`` checkpoint. Without it, an untrained agent (seed 0) stands in, whose episodes are not a
trained agent's.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script: find common.py beside it
from common import markdown_table, single_threaded  # noqa: E402

#: the tasks' order in the pool: the slowest (the planner's longest searches) first
POOL_ORDER = ("D", "B", "C", "A")


def make(task: str, run: str | None):
    """Task ``task``'s env (the run's settings: kinematics, typical reward) and its agent."""
    from agents import DQNAgent, DQNConfig
    from curriculum.run_spec import make_env

    env = make_env(task)
    if run is None:
        return env, DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu(), seed=0, device="cpu")
    return env, DQNAgent.load(Path(run) / "stages" / task, env=env, device="cpu")


def evaluate_task(task: str, run: str | None, episodes: int, seed: int, batch_size: int, env_agent=None):
    """One `evaluate_with_references` call on ``task``, timed alone: (task, wall s, CPU s of this process,
    this process's id, {policy: result dict})."""
    single_threaded()
    from agents import evaluate_with_references

    env, agent = env_agent or make(task, run)
    start, cpu = time.perf_counter(), time.process_time()
    results = evaluate_with_references(agent, env, episodes, seed, batch_size=batch_size)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return task, wall, cpu, os.getpid(), {name: r.to_dict() for name, r in results.items()}


def in_process(tasks, run, episodes, seed, batch_size) -> tuple[float, list]:
    """The tasks one after another here: (wall s, [evaluate_task's tuples]); the agents load untimed."""
    loaded = {task: make(task, run) for task in tasks}
    start = time.perf_counter()
    done = [evaluate_task(t, run, episodes, seed, batch_size, loaded[t]) for t in tasks]
    return time.perf_counter() - start, done


def in_pool(tasks, run, episodes, seed, batch_size, workers) -> tuple[float, list]:
    """The tasks shared by ``workers`` processes forked for it, their start included."""
    order = sorted(tasks, key=lambda t: POOL_ORDER.index(t) if t in POOL_ORDER else -1)
    start = time.perf_counter()
    context = multiprocessing.get_context("fork")  # the imports are done: start in milliseconds
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(evaluate_task, t, run, episodes, seed, batch_size) for t in order]
        done = [f.result() for f in futures]
    return time.perf_counter() - start, done


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", help="a curriculum run directory with stages/<task> (default: untrained)")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", default="A,B,C,D")
    parser.add_argument("--batch-size", type=int, default=64)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument(
        "--repeats", type=int, default=1, help="time each batched mode this many times, keep the fastest"
    )
    parser.add_argument("--modes", default="one,batched,pool", help="of one, batched, pool")
    parser.add_argument("--out", type=Path, default=Path("docs/results/evaluation-speed.json"))
    args = parser.parse_args()
    single_threaded()
    tasks = args.tasks.split(",")
    modes = {
        "one": ("one at a time", lambda: in_process(tasks, args.run, args.episodes, args.seed, 1)),
        "batched": (
            f"batched {args.batch_size}",
            lambda: in_process(tasks, args.run, args.episodes, args.seed, args.batch_size),
        ),
        "pool": (
            f"batched {args.batch_size}, {args.workers} workers",
            lambda: in_pool(tasks, args.run, args.episodes, args.seed, args.batch_size, args.workers),
        ),
    }
    timings, results = {}, {}
    load_before = os.getloadavg()[0]
    for key in args.modes.split(","):
        label, run_mode = modes[key]
        best = None
        for _ in range(1 if key == "one" else args.repeats):  # one at a time: minutes, once
            wall, done = run_mode()
            if best is None or wall < best[0]:
                best = (wall, done)
        wall, done = best
        results[label] = {t: r for t, *_, r in done}
        per_process: dict[int, float] = {}
        for _, _, cpu, pid, _ in done:
            per_process[pid] = per_process.get(pid, 0.0) + cpu
        timings[label] = {
            "wall_s": wall,
            "cpu_s": sum(per_process.values()),
            "busiest_process_cpu_s": max(per_process.values()),
            "processes": len(per_process),
            "tasks_wall_s": {t: w for t, w, *_ in done},
            "tasks_cpu_s": {t: c for t, _, c, *_ in done},
        }
        print(f"{label}: {wall:.1f} s wall, {timings[label]['cpu_s']:.1f} s CPU", flush=True)
    first = next(iter(results.values()))
    same = all(r == first for r in results.values())
    base = next(iter(timings.values()))
    rows = []
    for label, t in timings.items():
        busiest = t["busiest_process_cpu_s"]
        speed_up = base["busiest_process_cpu_s"] / busiest
        per_task = [f"{t['tasks_cpu_s'][k]:.1f}" for k in tasks]
        wall_up = base["wall_s"] / t["wall_s"]
        rows.append([label, f"{t['wall_s']:.1f}", f"{wall_up:.1f}x", f"{t['cpu_s']:.1f}", f"{busiest:.1f}",
                     f"{speed_up:.1f}x", *per_task])  # fmt: skip
    headers = ["mode", "wall s", "wall speed-up", "CPU s", "busiest process CPU s", "CPU speed-up"]
    print(markdown_table(headers + [f"{t} CPU s" for t in tasks], rows))
    print(f"same results in every mode: {same}")
    success = {t: {name: r["success_rate"]["value"] for name, r in first[t].items()} for t in tasks}
    data = {
        "command": "python benchmarks/evaluation_speed.py " + " ".join(sys.argv[1:]),
        "machine": f"{platform.machine()}, {multiprocessing.cpu_count()} cores",
        "load_average": {"before": load_before, "after": os.getloadavg()[0]},  # 1-minute, other jobs included
        "run": args.run,
        "episodes": args.episodes,
        "seed": args.seed,
        "repeats": args.repeats,
        "tasks": tasks,
        "policies": list(next(iter(first.values()))),
        "modes": {label: _rounded(t) for label, t in timings.items()},
        "same_results": same,
        "success_rate": success,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {args.out}")


def _rounded(v):
    if isinstance(v, dict):
        return {k: _rounded(x) for k, x in v.items()}
    return round(v, 2) if isinstance(v, float) else v


if __name__ == "__main__":
    main()
