"""Learning benchmark: train from scratch over several seeds, probe along the way, evaluate at the end.

Each (task, seed) trains in its own process with one torch thread. Every ``--probe-every`` steps a greedy
probe runs on seeds 10000.. (apart from the evaluation seeds); stopping at mastery is off, so the final
policy is what the whole budget gives. At the end: the protocol's greedy evaluation on seeds
0..episodes-1, and a last probe of the final policy on the probe seeds: ``collapse`` is the best probe minus
that final probe (the no-collapse check: <= 0.03).

    .venv/bin/python benchmarks/learning.py --tasks D --seeds 0 1 2 --steps 300000 --out docs/results/learning
    .venv/bin/python benchmarks/learning.py --set n_step=1 --label no-nstep ...   # an ablation row
    .venv/bin/python benchmarks/learning.py --preset pqn --label pqn --tasks D --steps 1500000 \
        --probe-every 250000 --out docs/results/learning-pqn       # PQN on the batched env (agents.pqn)
    .venv/bin/python benchmarks/learning.py --batched --set num_envs=16 train_freq=16 --label dqn16-tf16 ...
                                                    # the replay DQN on 16 batched worlds, 1/8 of the updates
    .venv/bin/python benchmarks/learning.py --preset pqn --transfer path=3 expert="'planner'" ...
                                                    # consulting the planner (a TransferConfig, Eq. 11)

Writes ``OUT/LABEL-TASK-sSEED.json`` per run (probe curve, final evaluation) and prints a summary; runs
whose JSON exists are skipped, so an interrupted sweep resumes. ``--report DIR`` prints the Markdown table
of every label and task found in DIR: per-seed final success, the mean with its 95% t interval over
seeds, best probe and the largest collapse.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import parse_overrides  # noqa: E402  (after the path)


def train_one(job: dict) -> dict:
    import torch

    torch.set_num_threads(1)
    import gymnasium as gym

    import marine_zoo  # (registers the ids)
    from agents import DQNAgent, DQNConfig, TransferConfig, evaluate
    from agents.probes import StopWhenMastered

    env_id = f"marine_zoo/Task{job['task']}-v0"
    config = DQNConfig.preset(job["preset"]).replace(**job["overrides"])
    # the learner's reward; probes and the final evaluation score success and efficiency, which do not
    # depend on it
    reward = {"reward": job["reward"], "reward_options": job["reward_options"]}
    probe_env, eval_env = (gym.make(env_id, obs_type=job["obs"], **reward) for _ in range(2))
    if config.algo == "pqn" or job["batched"]:  # PQN learns from the batched env (agents.pqn), DQN may
        env = marine_zoo.vector_env(
            job["task"], config.num_envs, obs_type=job["obs"], autoreset_mode="same_step", **reward
        )
    else:
        env = gym.make(env_id, obs_type=job["obs"], **reward)
    transfer = TransferConfig(**job["transfer"]) if job["transfer"] else None
    agent = DQNAgent(
        probe_env.observation_space, probe_env.action_space, config, seed=job["seed"], device="cpu",
        transfer=transfer,
    )  # fmt: skip
    probe = StopWhenMastered(
        probe_env, threshold=None, every=job["probe_every"], episodes=job["probe_episodes"]
    )
    start = time.perf_counter()
    agent.learn(env, total_steps=job["steps"], callback=probe, progress=False)
    seconds = time.perf_counter() - start
    final = evaluate(agent, eval_env, episodes=job["episodes"], seed=0)
    final_probe = evaluate(
        agent, probe_env, episodes=job["probe_episodes"], seed=probe.seed
    ).success_rate.value
    name = f"{job['label']}-{job['task']}-s{job['seed']}"
    if job["save"]:
        Path(job["save"]).mkdir(parents=True, exist_ok=True)
        agent.save(Path(job["save"]) / f"{name}.pt", include_replay=False)
    rates = [r for _, r in probe.history]
    result = {
        **{
            k: job[k]
            for k in (
                "label",
                "task",
                "seed",
                "steps",
                "preset",
                "overrides",
                "obs",
                "batched",
                "reward",
                "reward_options",
                "transfer",
            )
        },
        "train_seconds": round(seconds, 1),
        "probes": probe.history,
        "best_probe": max(rates) if rates else None,
        "last_probe": rates[-1] if rates else None,
        "final_probe": final_probe,  # the end-of-budget policy on the probe seeds
        "collapse": round(max(rates) - final_probe, 3) if rates else None,
        "final": final.to_dict(),
    }
    path = Path(job["out"]) / f"{name}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, path)
    return result


def _per_seed(runs: list[dict], key: str, spec: str) -> str:
    """Each run's ``key``, "-" where a run has none (no probes; a wall time lost to an older checkpoint)."""
    return " / ".join("-" if r.get(key) is None else format(r[key], spec) for r in runs)


def report(folder: Path) -> str:
    from agents.stats import mean_interval
    from benchmarks.common import markdown_table

    groups: dict[tuple[str, str], list[dict]] = {}
    for f in sorted(folder.glob("*.json")):
        r = json.loads(f.read_text())
        groups.setdefault((r["label"], r["task"]), []).append(r)
    rows = []
    for (label, task), runs in groups.items():
        runs.sort(key=lambda r: r["seed"])
        finals = [r["final"]["success_rate"]["value"] for r in runs]
        efficiencies = [r["final"]["efficiency"]["value"] for r in runs]
        rows.append([
            label, task, f"{runs[0]['steps']:,}", " / ".join(f"{v:.3f}" for v in finals),
            _over_seeds(finals, mean_interval), " / ".join(f"{v:.3f}" for v in efficiencies),
            _over_seeds(efficiencies, mean_interval),
            _per_seed(runs, "best_probe", ".3f"), _per_seed(runs, "collapse", "+.3f"),
            " / ".join(f"{r['final']['goal_time']['value']:.1f}" for r in runs),
            _per_seed(runs, "train_seconds", ".0f"),
        ])  # fmt: skip
    header = ["label", "task", "steps", "success per seed (0..499)", "mean [95% over seeds]",
              "efficiency per seed", "mean [95% over seeds]", "best probe", "collapse", "goal time",
              "train s"]  # fmt: skip
    return markdown_table(header, rows)


def _over_seeds(values: list[float], mean_interval) -> str:
    """The mean over seeds with its 95% t interval (the mean alone for one seed)."""
    if len(values) < 2:
        return f"{values[0]:.3f}"
    mean, lo, hi = mean_interval(values, bounds=(0.0, 1.0))
    return f"{mean:.3f} [{lo:.3f}, {hi:.3f}]"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=["A", "B", "C", "D"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=300_000)
    p.add_argument("--preset", default="cpu")
    p.add_argument("--set", nargs="*", default=[], help="DQNConfig overrides, key=value (Python literals)")
    p.add_argument("--label", default="cpu")
    p.add_argument("--obs", default="kinematics")
    p.add_argument("--reward", default="typical", help="the learner's reward design (typical, enhanced)")
    p.add_argument("--reward-set", nargs="*", default=[], help="reward_options, key=value (Python literals)")
    p.add_argument(
        "--batched", action="store_true", help="DQN on the batched env too, with the config's num_envs worlds"
    )
    p.add_argument("--transfer", nargs="*", default=[], help="TransferConfig fields, key=value (literals)")
    p.add_argument("--probe-every", type=int, default=25_000)
    p.add_argument("--probe-episodes", type=int, default=200)
    p.add_argument("--episodes", type=int, default=500, help="final evaluation episodes (seeds 0..)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("docs/results/learning"))
    p.add_argument("--save", help="also save each final agent (no replay) into this directory (not docs/)")
    p.add_argument("--report", type=Path, help="print the table of the results in this folder and exit")
    args = p.parse_args()
    if args.report:
        print(report(args.report))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    overrides = parse_overrides(args.set)
    jobs = [
        {"label": args.label, "task": t, "seed": s, "steps": args.steps, "preset": args.preset,
         "overrides": overrides, "obs": args.obs, "probe_every": args.probe_every,
         "probe_episodes": args.probe_episodes, "episodes": args.episodes, "out": str(args.out),
         "save": args.save, "batched": args.batched, "reward": args.reward,
         "reward_options": parse_overrides(args.reward_set), "transfer": parse_overrides(args.transfer)}
        for t in args.tasks for s in args.seeds
        if not (args.out / f"{args.label}-{t}-s{s}.json").exists()
    ]  # fmt: skip
    with ProcessPoolExecutor(args.workers) as pool:
        for r in pool.map(train_one, jobs):
            f = r["final"]["success_rate"]
            print(
                f"{r['label']} {r['task']} seed {r['seed']}: final {f['value']:.3f} "
                f"best probe {r['best_probe']} final probe {r['final_probe']} ({r['train_seconds']} s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
