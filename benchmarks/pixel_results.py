"""Export `marine-zoo train` runs learned from pixels into docs/results/pixels/: one JSON per run in the
shape of docs/results/learning-pqn/ (``benchmarks/learning.py --report`` reads both), the reference
policies on the same evaluation seeds (OUT/references/TASK.json), and the training curves as a PNG.
A `marine-zoo curriculum run` directory exports one JSON per finished stage (``LABEL-TASK-sSEED.json``,
with the stage's expert, path and mastery beside it), evaluated the same way.

    .venv/bin/python benchmarks/pixel_results.py runs/pixels/A-s0 runs/pixels/A-s1 runs/pixels/A-s2 \\
        --label pqn-pixels --preset pqn-pixels --out docs/results/pixels
    .venv/bin/python benchmarks/pixel_results.py runs/pixcur-s0 runs/pixcur-s1 --label curriculum \\
        --preset pqn-pixels --out docs/results/pixels
    .venv/bin/python benchmarks/pixel_results.py runs/pixg97-s2 --tasks D --label curriculum-g97 \\
        --preset pqn-pixels --out docs/results/pixels

Each run is evaluated greedily (its final.pt) on seeds 0..episodes-1; ``train_seconds`` is the wall time the
run's log printed (``--log`` files in the same order), else null. A run's curve is its training success over a
moving window of 200 episodes, read from its metrics.csv; the PNG shows every run of the label in OUT, those
exported earlier included, so seeds can be exported as they finish.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

WINDOW = 200


def curve(run: Path) -> tuple[list[int], list[float]]:
    from agents.metrics_log import read_metrics

    rows = read_metrics(run / "metrics.csv")
    steps, rates, window = [], [], []
    for row in rows:
        window.append(int(row["success"]))
        if len(window) > WINDOW:
            window.pop(0)
        if len(window) == WINDOW:
            steps.append(int(row["step"]))
            rates.append(sum(window) / WINDOW)
    return steps, rates


def export(run: Path, label: str, preset: str, episodes: int, log: Path | None, tasks=None) -> list[dict]:
    """The run's results: one for a train run, one per finished stage of a curriculum run (of ``tasks`` only,
    when given: a run whose earlier stages were copied from another exports its own)."""
    from marine_zoo.fileio import read_json

    config = read_json(run / "config.json", "run config")
    if "tasks" not in config:  # a `marine-zoo train` run: its wall time is the one its log printed
        seconds = None
        if log is not None and log.is_file():
            found = re.findall(r"episodes [^;]*?, (\d+) s; evaluate with", log.read_text())
            seconds = float(found[-1]) if found else None
        return [result(run, config, config["task"], config["steps"], config["dqn"], seconds, label, preset,
                       episodes)]  # fmt: skip
    from curriculum.config import CurriculumConfig

    curriculum = CurriculumConfig.from_dict(config)
    stages = read_json(run / "state.json", "curriculum state")["stages"]
    out = []
    for task, stage in stages.items():
        if not stage.get("done") or (tasks is not None and task not in tasks):
            continue
        dqn = curriculum.dqn_config(task).to_dict()  # the stage's own learner settings (stage_dqn)
        r = result(run / "stages" / task, config, task, stage["steps"], dqn, stage["wall_s"], label, preset,
                   episodes)  # fmt: skip
        plan = stage["stage"]
        r["stage"] = {"expert": plan["expert"], "path": plan["path"], "beta0": plan.get("beta0"),
                      "mastered": stage["mastered"], "run": run.name}  # fmt: skip
        out.append(r)
    return out


def result(run: Path, config: dict, task: str, steps: int, dqn: dict, seconds, label: str, preset: str,
           episodes: int) -> dict:  # fmt: skip
    """One trained policy (``run``/final.pt) on ``task`` evaluated greedily on seeds 0..episodes-1."""
    import torch

    from agents import DQNAgent, evaluate
    from curriculum.run_spec import make_env

    torch.set_num_threads(1)
    env_kwargs = {"obs_type": config["obs_type"], "reward": config["reward"]}
    agent = DQNAgent.load(run / "final.pt", device="cpu")
    final = evaluate(agent, make_env(task, **env_kwargs), episodes=episodes, seed=0)
    steps_seen, rates = curve(run)
    every = max(len(steps_seen) // 200, 1)  # about 200 points a curve
    return {
        "label": label, "task": task, "seed": config["seed"], "steps": steps,
        "preset": preset, "overrides": {}, "obs": config["obs_type"],
        "batched": bool(dqn.get("batched")) or dqn["algo"] == "pqn",
        "dqn": dqn, "train_seconds": seconds, "probes": [], "best_probe": None, "last_probe": None,
        "final_probe": None, "collapse": None, "final": final.to_dict(),
        "curve_window": WINDOW, "curve": [steps_seen[::every], rates[::every]],
        # DESIGN.md's keys of a committed learning result, beside learning.py's
        "obs_type": config["obs_type"], "wall_s": seconds, "success_rate": final.success_rate.value,
        "efficiency": final.efficiency.value,
    }  # fmt: skip


def references(task: str, episodes: int) -> dict:
    from agents import evaluate
    from agents.policies import reference_policies
    from curriculum.run_spec import make_env

    env = make_env(task, obs_type="pixels")
    return {name: evaluate(p, env, episodes, seed=0).to_dict() for name, p in reference_policies(env).items()}


def figure(results: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for r in results:
        ax.plot(*r["curve"], label=f"{r['label']} {r['task']} seed {r['seed']}")
    ax.axhline(0.95, color="grey", lw=0.8, ls="--")
    ax.set(xlabel="env steps", ylabel=f"training success (moving {WINDOW} episodes)", ylim=(0, 1),
           title=title)  # fmt: skip
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--label", required=True)
    p.add_argument("--preset", required=True, help="the DQNConfig preset the runs were trained with")
    p.add_argument("--log", nargs="*", type=Path, default=[], help="each run's printed log, in order")
    p.add_argument("--episodes", type=int, default=500)
    p.add_argument("--out", type=Path, default=Path("docs/results/pixels"))
    p.add_argument("--tasks", type=lambda s: s.split(","), default=None,
                   help="curriculum runs: export only these stages (comma-separated), e.g. D")  # fmt: skip
    args = p.parse_args()
    from marine_zoo.fileio import read_json, write_json

    args.out.mkdir(parents=True, exist_ok=True)
    logs = args.log + [None] * (len(args.runs) - len(args.log))
    results = []
    for run, log in zip(args.runs, logs, strict=True):
        for r in export(run, args.label, args.preset, args.episodes, log, args.tasks):
            write_json(args.out / f"{args.label}-{r['task']}-s{r['seed']}.json", r)
            results.append(r)
            print(f"{run} {r['task']}: success {r['final']['success_rate']['value']:.3f}, efficiency "
                  f"{r['final']['efficiency']['value']:.3f}", flush=True)  # fmt: skip
    for task in sorted({r["task"] for r in results}):
        write_json(args.out / "references" / f"{task}.json", references(task, args.episodes))
    # every run of the label, those exported before included, so a later seed adds its curve to the others'
    shown = [read_json(f, "pixel result") for f in sorted(args.out.glob(f"{args.label}-*-s*.json"))]
    algo = "PQN" if results[0]["dqn"]["algo"] == "pqn" else "the replay DQN"
    title = f"Learning from pixels (84 x 84 x 4, Mnih 2013 CNN, {algo})"
    figure(shown, args.out / f"{args.label}-curves.png", title)


if __name__ == "__main__":
    main()
