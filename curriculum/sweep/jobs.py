"""What a sweep runs: the plan of its expert and trial jobs, one job (train or resume, evaluate, keep the
curves), the reference policies, and `run`, which executes them and writes the results."""

from __future__ import annotations

import json
import time
from collections.abc import Iterable
from pathlib import Path

from curriculum.run_spec import RunSpec
from curriculum.sweep.backends import BACKENDS, execute, import_ray, ray_session
from curriculum.sweep.curves import learning_curves
from curriculum.sweep.files import check_files, read_references, read_trial
from curriculum.sweep.grid import TRIAL_DEFAULTS, SweepConfig, trial_spec
from curriculum.sweep.reporting import write_results
from curriculum.sweep.results import collect
from marine_zoo.fileio import read_json, write_json
from marine_zoo.validation import check_choice, check_positive_int


def run_job(job: dict) -> dict:
    """Train (or resume) one trial or expert, evaluate it, write evaluation.json with its learning curves
    (`curriculum.sweep.curves`); return it. Runs in a worker process (a pool's or a Ray task's) with one
    torch thread. A trial with ``probe_every`` probes the student greedily as it learns (probes.csv, kept
    across a resume by `StopWhenMastered`)."""
    import torch

    from agents import evaluate
    from curriculum.training import Probes, train

    torch.set_num_threads(1)
    out = Path(job["dir"])
    done = out / "evaluation.json"
    if not done.is_file():
        started = time.monotonic()
        spec: RunSpec = job["spec"]
        probes = None
        if job.get("probe_every"):  # an expert's job has none
            probes = Probes(None, job["probe_every"], job["probe_episodes"])
        agent, _, probe = train(spec, out, probes=probes, checkpoint_every=job["checkpoint_every"])
        result = evaluate(agent, spec.make_env(), episodes=job["eval_episodes"], seed=0)
        curves = learning_curves(out, spec.steps, probe.history if probe is not None else None)
        write_json(done, {"evaluation": result.to_dict(), "steps": agent.step,
                          "wall_s": round(time.monotonic() - started, 1), **curves})  # fmt: skip
    return read_json(done, "trial evaluation")


def references_job(job: dict) -> dict:
    """The reference policies on one task's evaluation seeds (the same for every trial of that task)."""
    from agents.evaluation import evaluate
    from agents.policies import reference_policies

    env = job["spec"].make_env()
    return {name: evaluate(p, env, job["eval_episodes"], seed=0).to_dict()
            for name, p in reference_policies(env, seed=0).items()}  # fmt: skip


def run(config: SweepConfig, out: str | Path, backend: str = "local", workers: int = 2,
        address: str | None = None) -> list[dict]:  # fmt: skip
    """Run (or resume) the sweep into ``out``; return the result rows (also in results.csv/json)."""
    from curriculum.rundir import claim

    check_choice("backend", backend, BACKENDS)
    check_positive_int("--workers", workers)
    if backend == "ray":
        import_ray()  # say how to get it before anything is written
    with claim(out, "sweep") as out:
        saved = out / "sweep.json"
        if saved.is_file():
            check_same_sweep(read_json(saved, "sweep config"), config.raw, out)
        write_json(saved, config.raw)
        experts, trials = plan(config, out)
        check_files(out, experts, trials)  # a damaged file is named now, not after hours of training
        trials_todo = [j for j in trials if not (Path(j["dir"]) / "evaluation.json").is_file()]
        # an expert is (re)trained only for a trial still to run: a sweep restored from its committed small
        # files (trials' trial.json and evaluation.json, no checkpoints) retrains just what it needs
        needed = {j["expert_dir"] for j in trials_todo}
        todo = [
            [j for j in experts if j["dir"] in needed and not (Path(j["dir"]) / "evaluation.json").is_file()],
            trials_todo,
        ]
        done_experts = sum(j["dir"] in needed for j in experts) - len(todo[0])
        progress = JobProgress(sum(map(len, todo)), done_before=len(trials) - len(trials_todo) + done_experts)
        with ray_session(backend, workers, address):
            for jobs in todo:  # the experts first: the trials copy or consult them
                execute(jobs, run_job, backend, workers, address, progress.done)
        references = out / "references.json"
        if not references.is_file():
            tasks = {}
            for job in _reference_jobs(config, trials):
                tasks[job["task"]] = references_job(job)
            write_json(references, tasks)
        rows = collect(config, out)
        write_results(out, rows, read_references(references))
        return rows


def check_same_sweep(saved: dict, raw: dict, out: Path) -> None:
    """Refuse to run ``raw`` into a directory holding another sweep. The one change allowed is more seeds:
    a config equal to the saved one but for ``seeds``, which keep every saved seed, extends the sweep (a
    study run on 5 seeds grows to 10 with its trials kept; each trial's seed is in its directory name)."""
    if saved == raw:
        return
    same_but_seeds = {k: v for k, v in saved.items() if k != "seeds"} == {
        k: v for k, v in raw.items() if k != "seeds"
    }
    old, new = saved.get("seeds", []), raw.get("seeds", [])
    if same_but_seeds and set(old) <= set(new):
        return
    changed = sorted(k for k in saved.keys() | raw.keys() if saved.get(k) != raw.get(k))
    hint = f" (seeds may only grow: {old} -> {new} drops some)" if changed == ["seeds"] else ""
    raise ValueError(
        f"{str(out)!r} holds a sweep with another config (differs in {changed}){hint}; choose another --out"
    )


def plan(config: SweepConfig, out: Path) -> tuple[list[dict], list[dict]]:
    """The expert jobs and the trial jobs (each trial's settings written to its trial.json)."""
    experts, trials = {}, []
    for index, setting in enumerate(config.settings):
        for seed in config.seeds:
            v = setting.values
            expert_dir = None
            if v["expert"] not in (None, "planner"):
                expert_dir = out / "experts" / f"{v['expert']}-s{seed}"
                key = (str(expert_dir), json.dumps(_expert_values(v), sort_keys=True))
                experts.setdefault(key, {
                    "dir": str(expert_dir), "spec": trial_spec(_expert_values(v), seed, None),
                    "checkpoint_every": v["checkpoint_every"], "eval_episodes": config.eval_episodes,
                })  # fmt: skip
            trial_dir = out / "trials" / f"{index:03d}-s{seed}"
            trial_dir.mkdir(parents=True, exist_ok=True)
            info = {"label": setting.label, "changes": setting.changes, "settings": v, "seed": seed}
            if (trial_dir / "trial.json").exists():  # this sweep's trial? (sweep.json lost, another config)
                _check_trial(trial_dir / "trial.json", info)
            else:
                write_json(trial_dir / "trial.json", info)
            trials.append({"dir": str(trial_dir), "spec": trial_spec(v, seed, expert_dir),
                           "expert_dir": None if expert_dir is None else str(expert_dir),
                           "eval_episodes": config.eval_episodes,
                           **{k: v[k] for k in ("checkpoint_every", "probe_every", "probe_episodes")},
                           })  # fmt: skip
    dirs = [e["dir"] for e in experts.values()]
    if len(set(dirs)) != len(dirs):
        raise ValueError(
            "two settings train different experts on the same task; give them one expert setting"
        )
    return list(experts.values()), trials


def _check_trial(path: Path, info: dict) -> None:
    """A trial.json already there must be of the trial ``info`` describes: its settings may lack keys that
    came later (their defaults), never hold other values."""
    old, new = read_trial(path), json.loads(json.dumps(info))
    differs = sorted(
        k for k, v in new["settings"].items() if k in old["settings"] and old["settings"][k] != v
    )
    differs += ["seed"] if old["seed"] != new["seed"] else []
    if differs:
        raise ValueError(f"{str(path)!r} is a trial with other settings (differs in {differs}): the "
                         "directory holds another sweep; choose another --out")  # fmt: skip


def _expert_values(v: dict) -> dict:
    """The settings of a trial's expert: the trial's own, trained from scratch on the expert's task. A grid
    over how the expert is used (path, beta0, T_trans) shares one expert per seed; the expert is not
    probed (no report draws it)."""
    unused = {k: TRIAL_DEFAULTS[k] for k in ("path", "beta0", "t_trans_fraction", "probe_every")}
    return {**v, **unused, "task": v["expert"], "steps": v["expert_steps"], "expert": None}


def _reference_jobs(config: SweepConfig, trials: list[dict]) -> Iterable[dict]:
    seen = set()
    for job in trials:
        spec = job["spec"]
        if spec.task not in seen:
            seen.add(spec.task)
            yield {"task": spec.task, "spec": spec, "eval_episodes": config.eval_episodes}


class JobProgress:
    """One line per finished job: how many are done, and the time left at the rate so far."""

    def __init__(self, total: int, done_before: int = 0) -> None:
        self.total, self.count, self.started = total, 0, time.monotonic()
        if done_before:
            print(f"{done_before} jobs already done (skipped); {total} to run", flush=True)

    def done(self, job: dict, result: dict) -> None:
        self.count += 1
        elapsed = time.monotonic() - self.started
        eta = elapsed / self.count * (self.total - self.count)
        success = result["evaluation"]["success_rate"]["value"]
        print(f"[{self.count}/{self.total}] {job['dir']}: success {success:.3f}; elapsed {elapsed:.0f} s, "
              f"ETA {eta:.0f} s", flush=True)  # fmt: skip
