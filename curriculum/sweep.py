"""Sweeps: one base training run over a grid of settings and seeds, each trial its own run directory, on a
process pool or a Ray cluster; resumable; results as CSV/JSON and figures like the paper's Figures 8-13.

A sweep config (TOML)::

    name = "reward"                         # the study, as figures title it
    seeds = [0, 1, 2, 3, 4]
    eval_episodes = 500                     # greedy evaluation on seeds 0.. after each trial
    [base]                                  # one trial's settings: the keys of TRIAL_DEFAULTS
    task = "B"
    steps = 60000
    reward = "enhanced"
    [grid]                                  # axes: a dotted key into base, and the values it takes
    "reward_options.w_dev" = [0.0, 0.5, 1.0, 1.5, 2.0]
    [baseline]                              # optional: one more setting, base with these changes
    reward = "typical"

Trials are every grid point (and the baseline) times every seed. ``expert = "A"`` in a setting trains, per
seed, an expert on task A first (``expert_steps``, the setting's env and learner, from scratch) and
transfers from it by ``path``; ``expert = "planner"`` consults the planner. The run directory::

    DIR/sweep.json                  the config (a re-run must match it)
    DIR/experts/<task>-s<seed>/     the experts the trials learn from
    DIR/trials/<id>/                a trial: trial.json (its settings), metrics.csv, checkpoint.pt,
                                    final.pt, evaluation.json (written last: a trial with it is done)
    DIR/references.json             random / straight / planner on each task's evaluation seeds
    DIR/results.csv, results.json   one row per trial; results.json also holds each trial's learning curve
    DIR/curves.png, bars.png        mean learning curves with 95% bands, and final success and goal time

A killed sweep re-run with the same command skips finished trials and resumes the others from their
checkpoints. ``marine-zoo sweep report DIR`` redraws the tables and figures from results.json alone.
"""

from __future__ import annotations

import copy
import csv
import ctypes
import glob
import io
import itertools
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.checkpoint import FINAL_NAME, TEMP_NAME, atomic_write, read_json, write_json
from curriculum.config import tomllib
from curriculum.run_spec import RunSpec, transfer_config
from marine_zoo.spec import TASKS
from marine_zoo.validation import check_choice, check_keys, check_non_negative_int, check_positive_int

#: a trial's settings and their defaults; a grid axis names one of these (dotted into the dict-valued ones)
TRIAL_DEFAULTS = {
    "task": "A",
    "steps": 50_000,
    "obs_type": "kinematics",
    "obs_options": {},
    "reward": "typical",
    "reward_options": {},
    "preset": "cpu",
    "dqn": {},  # DQNConfig overrides of the preset
    "expert": None,  # None, "planner", or a task the sweep trains an expert on
    "expert_steps": 50_000,
    "path": 1,  # 1 scratch, 2 copy, 3 copy + consult (consult only with the planner)
    "beta0": 0.9,
    "t_trans_fraction": 0.7,  # of the exploration period, as the paper's Figs 11-12 give it
    "checkpoint_every": 10_000,
}
SWEEP_KEYS = ("name", "seeds", "eval_episodes", "base", "grid", "baseline")
BACKENDS = ("local", "ray")
CURVE_POINTS = 50
#: the evaluation's measures in a result row, each with its interval
METRICS = ("success_rate", "goal_time", "efficiency", "collision_rate")


@dataclass(frozen=True)
class Setting:
    label: str  # "w_dev=0.5", or "baseline"
    values: dict  # the full trial settings
    changes: dict = field(default_factory=dict)  # what the grid (or the baseline) changed, by dotted key


@dataclass(frozen=True)
class SweepConfig:
    name: str
    seeds: tuple[int, ...]
    eval_episodes: int
    settings: tuple[Setting, ...]
    raw: dict  # the config as read (what sweep.json holds)

    @classmethod
    def from_dict(cls, data: dict) -> SweepConfig:
        """Validate a sweep config: unknown keys, empty or non-list axes and bad values are refused with the
        key named; every setting is built into its run spec once, so a value of the wrong type fails here,
        before anything is trained."""
        check_keys("sweep", data, SWEEP_KEYS)
        seeds = data.get("seeds", [0, 1, 2])
        if not isinstance(seeds, list) or not seeds:
            raise ValueError(f"sweep seeds must be a non-empty list of ints, got {seeds!r}")
        for s in seeds:
            check_non_negative_int("sweep seed", s)
        episodes = check_positive_int("eval_episodes", data.get("eval_episodes", 500))
        base = {**copy.deepcopy(TRIAL_DEFAULTS), **_table(data, "base")}
        check_keys("sweep base", base, TRIAL_DEFAULTS)
        grid = _table(data, "grid")
        for key in grid:
            _dotted_check(key)
        settings = list(_grid_settings(base, grid, ""))
        if "baseline" in data:  # its list values are axes of its own (one scratch baseline per task, say)
            baseline = _table(data, "baseline")
            for key in baseline:
                _dotted_check(key)
            fixed = {k: v for k, v in baseline.items() if not isinstance(v, list)}
            axes = {k: v for k, v in baseline.items() if isinstance(v, list)}
            settings += _grid_settings(_apply(base, fixed), axes, "baseline", fixed)
        for s in settings:
            try:
                trial_spec(s.values, seeds[0], expert_dir=Path("expert"))
            except (TypeError, ValueError) as e:
                raise ValueError(f"sweep setting {s.label!r}: {e}") from None
        return cls(str(data.get("name", "sweep")), tuple(seeds), episodes, tuple(settings), data)

    @classmethod
    def load(cls, path: str | Path) -> SweepConfig:
        try:
            data = tomllib.loads(Path(path).read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"sweep config {str(path)!r} does not exist") from None
        except tomllib.TOMLDecodeError as e:
            raise ValueError(f"sweep config {str(path)!r} is not valid TOML: {e}") from None
        return cls.from_dict(data)


def _grid_settings(base: dict, axes: dict, name: str, fixed: dict | None = None):
    """One setting per point of the axes' product, labelled by its coordinates (after ``name``)."""
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"sweep grid axis {key!r} must be a non-empty list, got {values!r}")
    for combo in itertools.product(*axes.values()):
        changes = dict(zip(axes, combo))
        coords = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in changes.items())
        label = ", ".join(p for p in (name, coords) if p) or "base"
        yield Setting(label, _apply(base, changes), {**(fixed or {}), **changes})


def _table(data: dict, key: str) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ValueError(f"sweep {key} must be a table, got {value!r}")
    return value


def _dotted_check(key: str) -> None:
    head, _, tail = key.partition(".")
    check_choice("sweep key", head, tuple(TRIAL_DEFAULTS))
    if tail and not isinstance(TRIAL_DEFAULTS[head], dict):
        raise ValueError(f"sweep key {key!r}: {head!r} is not a table; allowed dotted keys go into "
                         f"{[k for k, v in TRIAL_DEFAULTS.items() if isinstance(v, dict)]}")  # fmt: skip


def _apply(base: dict, changes: dict) -> dict:
    out = copy.deepcopy(base)
    for key, value in changes.items():
        head, _, tail = key.partition(".")
        if tail:
            out[head] = {**out[head], tail: value}
        else:
            out[head] = value
    return out


def trial_spec(values: dict, seed: int, expert_dir: Path | str | None) -> RunSpec:
    """The run of one trial (or, with ``expert_dir`` None and ``path`` 1, of an expert)."""
    from agents import DQNConfig

    check_choice("task", values["task"], tuple(TASKS))
    dqn = DQNConfig.preset(values["preset"]).replace(**values["dqn"])
    expert, path = values["expert"], values["path"]
    check_choice("path", path, (1, 2, 3))
    if expert not in (None, "planner"):
        check_choice("expert task", expert, tuple(TASKS))
    # path 1 is scratch whatever the expert (a grid over path keeps one expert for its other values)
    source = None if expert is None or path == 1 else "planner" if expert == "planner" else expert_dir
    transfer = transfer_config(
        path if source is not None else 1, source, dqn, values["steps"],
        beta0=values["beta0"], t_trans_fraction=values["t_trans_fraction"], t_trans_base="exploration",
    )  # fmt: skip
    steps = check_positive_int("steps", values["steps"])
    spec = RunSpec(values["task"], steps, seed, values["obs_type"], values["obs_options"], values["reward"],
                   values["reward_options"], dqn, transfer)  # fmt: skip
    spec.make_env().close()  # a bad observation or reward option fails now
    return spec


# --------------------------------------------------------------------------------------------- jobs
def run_job(job: dict) -> dict:
    """Train (or resume) one trial or expert, evaluate it, write evaluation.json; return its row. Runs in
    a worker process (a pool's or a Ray task's) with one torch thread."""
    import torch

    from agents import evaluate
    from agents.metrics_log import read_csv_rows
    from agents.transfer_metrics import curve_from_metrics

    torch.set_num_threads(1)
    out = Path(job["dir"])
    done = out / "evaluation.json"
    if not done.is_file():
        started = time.monotonic()
        spec: RunSpec = job["spec"]
        env = spec.make_training_env()  # the batched env for pqn and a batched dqn
        agent = spec.learner(out, env)
        agent.learn(env, spec.steps, run_dir=out, progress=False, checkpoint_every=job["checkpoint_every"])
        agent.save(out / FINAL_NAME, include_replay=False)
        result = evaluate(agent, spec.make_env(), episodes=job["eval_episodes"], seed=0)
        episodes = len(read_csv_rows(out / "metrics.csv"))  # a short trial averages what it has
        curve = curve_from_metrics(out, window=min(100, episodes))
        grid = np.linspace(curve.steps[0], spec.steps, CURVE_POINTS)
        values = np.interp(grid, curve.steps, curve.values)
        write_json(done, {"evaluation": result.to_dict(), "steps": agent.step,
                          "wall_s": round(time.monotonic() - started, 1),
                          "curve": [grid.round(1).tolist(), values.round(4).tolist()]})  # fmt: skip
    return read_json(done, "trial evaluation")


def references_job(job: dict) -> dict:
    """The reference policies on one task's evaluation seeds (the same for every trial of that task)."""
    from agents.evaluation import evaluate
    from agents.policies import reference_policies

    env = job["spec"].make_env()
    return {name: evaluate(p, env, job["eval_episodes"], seed=0).to_dict()
            for name, p in reference_policies(env, seed=0).items()}  # fmt: skip


def execute(jobs: list[dict], fn: Callable, backend: str, workers: int, address: str | None,
            done: Callable[[dict, dict], None]) -> None:  # fmt: skip
    """Run ``fn`` on every job on the backend, calling ``done(job, result)`` as each one finishes. A job that
    raises stops the run: the jobs not started are cancelled, those under way finish (and are kept)."""
    if not jobs:
        return
    if backend == "ray":
        ray = _import_ray()
        task = ray.remote(num_cpus=1)(fn)
        pending = {task.remote(job): job for job in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            done(pending.pop(ready[0]), ray.get(ready[0]))
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=workers, initializer=die_with, initargs=(os.getpid(),))
    try:
        futures = {pool.submit(fn, job): job for job in jobs}
        for future in as_completed(futures):
            done(futures[future], future.result())
    finally:  # a failed trial is reported now, not after every other trial has trained
        pool.shutdown(wait=True, cancel_futures=True)


#: prctl(2)'s option that signals a process when its parent dies (linux/prctl.h)
PR_SET_PDEATHSIG = 1


def die_with(parent: int) -> None:
    """A pool worker's initializer: end the worker when the sweep process ``parent`` dies, by SIGKILL or
    SIGTERM as well as by an exception, so that no trial trains on unseen after it (writing into a run that
    a re-run then resumes beside it). On Linux the kernel kills the worker with its parent
    (``PR_SET_PDEATHSIG``); everywhere a watchdog thread ends it within a second of the parent's end."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no libc symbol: the watchdog alone
            pass
    direct = os.getppid() == parent  # fork: the sweep is the parent (else a fork server is)
    if not direct and not _alive(parent):  # it died before the prctl took hold
        os._exit(1)
    threading.Thread(target=_watch, args=(parent, direct), name="watch-parent", daemon=True).start()


def _watch(parent: int, direct: bool) -> None:
    while (os.getppid() == parent) if direct else _alive(parent):
        time.sleep(0.5)
    os._exit(1)  # the sweep is gone: its lock and its bookkeeping with it


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, dead but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rpartition(")")[2].split()[0] != "Z"
    except (OSError, IndexError):
        return True  # no /proc (macOS): kill(0) is all there is


@contextmanager
def _ray_session(backend: str, workers: int, address: str | None):
    """With ``ray``: connect to the cluster at ``address``, or start a local one of ``workers`` CPUs, for
    the block, and disconnect (stopping a local one) after it."""
    if backend != "ray":
        yield
        return
    ray = _import_ray()
    ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
             log_to_driver=False)  # fmt: skip
    try:
        yield
    finally:
        ray.shutdown()


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError(
            "--backend ray needs Ray, which is an optional extra: pip install -e '.[ray]'"
        ) from None
    return ray


# --------------------------------------------------------------------------------------------- sweep
def run(config: SweepConfig, out: str | Path, backend: str = "local", workers: int = 2,
        address: str | None = None) -> list[dict]:  # fmt: skip
    """Run (or resume) the sweep into ``out``; return the result rows (also in results.csv/json)."""
    from curriculum.rundir import claim

    check_choice("backend", backend, BACKENDS)
    check_positive_int("--workers", workers)
    if backend == "ray":
        _import_ray()  # say how to get it before anything is written
    with claim(out, "sweep") as out:
        saved = out / "sweep.json"
        if saved.is_file() and read_json(saved, "sweep config") != config.raw:
            raise ValueError(f"{str(out)!r} holds a sweep with another config; choose another --out")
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
        progress = Progress(sum(map(len, todo)), done_before=len(trials) - len(trials_todo) + done_experts)
        with _ray_session(backend, workers, address):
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
                           "checkpoint_every": v["checkpoint_every"],
                           "eval_episodes": config.eval_episodes})  # fmt: skip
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
    over how the expert is used (path, beta0, T_trans) shares one expert per seed."""
    unused = {k: TRIAL_DEFAULTS[k] for k in ("path", "beta0", "t_trans_fraction")}
    return {**v, **unused, "task": v["expert"], "steps": v["expert_steps"], "expert": None}


def _reference_jobs(config: SweepConfig, trials: list[dict]) -> Iterable[dict]:
    seen = set()
    for job in trials:
        spec = job["spec"]
        if spec.task not in seen:
            seen.add(spec.task)
            yield {"task": spec.task, "spec": spec, "eval_episodes": config.eval_episodes}


class Progress:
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


def collect(config: SweepConfig, out: Path) -> list[dict]:
    rows = []
    for trial_dir in sorted(d for d in (out / "trials").iterdir() if d.is_dir()):
        info = read_trial(trial_dir / "trial.json")
        ev = read_evaluation(trial_dir / "evaluation.json")
        e = ev["evaluation"]
        rows.append({
            "trial": trial_dir.name, "label": info["label"], **info["changes"], "seed": info["seed"],
            "task": info["settings"]["task"], "steps": ev["steps"],
            **{f"{m}{suffix}": e[m][key] for m in METRICS
               for suffix, key in (("", "value"), ("_lo", "lo"), ("_hi", "hi"))},
            "auc": round(float(np.mean(ev["curve"][1])), 4), "wall_s": ev["wall_s"], "curve": ev["curve"],
        })  # fmt: skip
    return rows


# ------------------------------------------------------------------------------ reading the files back
def _damaged(path: Path, what: str, needs: str, again: str = "") -> ValueError:
    return ValueError(f"{str(path)!r} is not {what}: it needs {needs}{again}")


def read_trial(path: Path) -> dict:
    """A trial's trial.json, checked for what `collect` reads of it."""
    info = read_json(path, "trial's settings")
    settings = info.get("settings")
    if not (isinstance(info.get("label"), str) and isinstance(info.get("changes"), dict)
            and isinstance(settings, dict) and isinstance(settings.get("task"), str)
            and isinstance(info.get("seed"), int)):  # fmt: skip
        raise _damaged(path, "a trial's settings", "label, changes, settings (with task) and seed",
                       "; delete it to have the sweep write it again")  # fmt: skip
    return info


def read_evaluation(path: Path) -> dict:
    """A trial's or expert's evaluation.json, checked for what `collect` and the progress lines read."""
    ev = read_json(path, "trial evaluation")
    e, curve = ev.get("evaluation"), ev.get("curve")
    ok = (
        isinstance(e, dict)
        and all(isinstance(e.get(m), dict) and {"value", "lo", "hi"} <= set(e[m]) for m in METRICS)
        and isinstance(ev.get("steps"), int)
        and _is_number(ev.get("wall_s"))
        and isinstance(curve, list)
        and len(curve) == 2
        and all(isinstance(c, list) and c and all(map(_is_number, c)) for c in curve)
        and len(curve[0]) == len(curve[1])
    )
    if not ok:
        raise _damaged(path, "a trial's evaluation", f"evaluation (with {', '.join(METRICS)}), steps, wall_s "
                       "and curve", "; delete it to have the trial evaluated again")  # fmt: skip
    return ev


def read_references(path: Path) -> dict:
    """references.json: per task, per reference policy, its evaluation."""
    data = read_json(path, "sweep's references")
    for refs in data.values():
        policies = refs.values() if isinstance(refs, dict) else [None]
        if not all(isinstance(r, dict) and "value" in _mapping(r.get("success_rate")) for r in policies):
            raise _damaged(path, "a sweep's references", "per task, each reference policy's evaluation",
                           "; delete it to have the sweep evaluate them again")  # fmt: skip
    return data


#: what a row of results.json holds that the report reads
ROW_KEYS = ("label", "task", "seed", "success_rate", "goal_time", "auc", "curve")


def read_results(out: Path) -> dict:
    """results.json of the sweep in ``out``, checked for what `report` reads."""
    path = Path(out) / "results.json"
    if not path.is_file():
        what = "a sweep that has not finished" if (Path(out) / "sweep.json").is_file() else "no sweep"
        raise ValueError(f"{str(out)!r} holds {what}: there is no {str(path)!r} to report from")
    data = read_json(path, "sweep's results")
    rows = data.get("rows")
    ok_rows = isinstance(rows, list) and all(isinstance(r, dict) and set(ROW_KEYS) <= set(r) for r in rows)
    if not (ok_rows and isinstance(data.get("references"), dict)):
        raise _damaged(path, "a sweep's results", f"rows (each with {', '.join(ROW_KEYS)}) and references",
                       "; run the sweep again to write it")  # fmt: skip
    return data


def _mapping(v) -> dict:
    return v if isinstance(v, dict) else {}


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def check_files(out: Path, experts: list[dict], trials: list[dict]) -> None:
    """Read back what a re-run relies on before it trains: every trial's trial.json, every finished job's
    evaluation.json and the references; a job still to run must resume as the same run
    (`curriculum.rundir.check_learner_dir`). A damaged file raises a ValueError naming it."""
    from curriculum.rundir import check_learner_dir

    for job in [*experts, *trials]:
        folder = Path(job["dir"])
        if job in trials:
            read_trial(folder / "trial.json")
        if (folder / "evaluation.json").exists():
            read_evaluation(folder / "evaluation.json")
        else:
            check_learner_dir(folder)
    if (out / "references.json").exists():
        read_references(out / "references.json")


def write_results(out: Path, rows: list[dict], references: dict) -> None:
    """results.csv (no curves), results.json (with them and the references), the figures."""
    write_json(out / "results.json", {"rows": rows, "references": references})
    columns = list(dict.fromkeys(k for r in rows for k in r if k != "curve"))
    text = io.StringIO()
    w = csv.DictWriter(text, columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    atomic_write(out / "results.csv", lambda f: f.write(text.getvalue().encode()))
    figures(out, rows, references)


#: the range each quantity of a row can take: its intervals stay inside
BOUNDS = {"success_rate": (0.0, 1.0), "goal_time": (0.0, math.inf), "auc": (0.0, 1.0)}
#: and the range of a paired difference (success, AUC) and a ratio (goal time)
PAIRED_BOUNDS = {"success_rate": (-1.0, 1.0), "auc": (-1.0, 1.0), "goal_time_ratio": (0.0, math.inf)}


def over_seeds(values: list[float], bounds: tuple[float, float]) -> tuple[float, float, float]:
    """(mean, lo, hi) of per-seed ``values``: the 95% t interval, inside ``bounds``. One value has no
    spread to estimate a width from, so its interval is all of ``bounds`` (one seed cannot tell a result
    from luck); none gives nans."""
    from agents.stats import mean_interval

    if not values:
        return (math.nan,) * 3
    if len(values) == 1:
        return (float(values[0]), *bounds)
    return mean_interval(values, bounds=bounds)


def _has(value) -> bool:
    """A measured value: not None (JSON's nan, as a goal time without a successful episode) nor nan."""
    return value is not None and value == value


def summary(rows: list[dict]) -> list[dict]:
    """Per setting: the mean over seeds of success, goal time and AUC, with 95% intervals. A mean is over
    the seeds that measured it (a seed without a successful episode has no goal time): ``n`` says how many
    per quantity, ``seeds`` how many trials the setting has."""
    out = []
    for label in dict.fromkeys(r["label"] for r in rows):
        mine = [r for r in rows if r["label"] == label]
        entry = {"label": label, "seeds": len(mine), "n": {}}
        for metric, bounds in BOUNDS.items():
            values = [r[metric] for r in mine if _has(r[metric])]
            entry[metric] = over_seeds(values, bounds)
            entry["n"][metric] = len(values)
        out.append(entry)
    return out


def _cell(t, n: int, of: int, fmt: str = "{:.3f}") -> str:
    """``mean [lo, hi]``, with ``(n=k)`` when fewer than all ``of`` seeds (or pairs) measured it."""
    if t[0] != t[0]:
        return "-"
    text = f"{fmt.format(t[0])} [{fmt.format(t[1])}, {fmt.format(t[2])}]"
    return text if n == of else f"{text} (n={n})"


def markdown(rows: list[dict], references: dict) -> str:
    """The per-setting table (means over seeds with 95% intervals) beside the references."""
    from curriculum.manager import markdown_table

    table = [[e["label"], str(e["seeds"]), _cell(e["success_rate"], e["n"]["success_rate"], e["seeds"]),
              _cell(e["goal_time"], e["n"]["goal_time"], e["seeds"], "{:.1f}"),
              _cell(e["auc"], e["n"]["auc"], e["seeds"])] for e in summary(rows)]  # fmt: skip
    for task, refs in references.items():
        table += [[f"{name} (Task {task})", "-", f"{r['success_rate']['value']:.3f}", "-", "-"]
                  for name, r in refs.items()]  # fmt: skip
    note = ("Means over seeds with 95% t intervals, inside each quantity's range (one seed: the whole range);"
            " (n=k): only k seeds measured it (goal time: those with a successful episode).")  # fmt: skip
    header = ["setting", "seeds", "success", "goal time", "AUC (mean success in training)"]
    return f"{markdown_table(header, table)}\n\n{note}"


def _is_reference(row: dict, against: str) -> bool:
    """``against`` names the reference rows: a label ("baseline" also matches "baseline, task=B") or a
    grid coordinate "key=value" ("path=1")."""
    if row["label"] == against or row["label"].startswith(against + ", "):
        return True
    key, sep, value = against.partition("=")
    return bool(sep) and key in row and str(row[key]) == value


def paired(rows: list[dict], against: str) -> list[dict]:
    """Per setting, its difference from the reference rows ``against`` of the same task and seed: success
    and AUC as differences (in [-1, 1]), goal time as a ratio (>= 0, over the pairs where both found the
    goal), each a mean over the pairs with a 95% t interval inside that range; ``n``: the pairs of each."""
    refs = {(r["task"], r["seed"]): r for r in rows if _is_reference(r, against)}
    if not refs:
        labels = sorted(dict.fromkeys(r["label"] for r in rows))
        raise ValueError(
            f"--against {against!r} matches no trial; labels: {labels}, or a key=value of the grid"
        )
    out = []
    for label in dict.fromkeys(r["label"] for r in rows if not _is_reference(r, against)):
        pairs = [
            (r, refs[r["task"], r["seed"]])
            for r in rows
            if r["label"] == label and (r["task"], r["seed"]) in refs
        ]
        if not pairs:
            continue
        entry = {"label": label, "pairs": len(pairs), "n": {}}
        for metric in ("success_rate", "auc"):
            values = [a[metric] - b[metric] for a, b in pairs if _has(a[metric]) and _has(b[metric])]
            entry[metric] = over_seeds(values, PAIRED_BOUNDS[metric])
            entry["n"][metric] = len(values)
        ratios = [a["goal_time"] / b["goal_time"] for a, b in pairs if _has(a["goal_time"]) and
                  _has(b["goal_time"]) and b["goal_time"] > 0]  # fmt: skip
        entry["goal_time_ratio"] = over_seeds(ratios, PAIRED_BOUNDS["goal_time_ratio"])
        entry["n"]["goal_time_ratio"] = len(ratios)
        out.append(entry)
    return out


def paired_markdown(rows: list[dict], against: str) -> str:
    from curriculum.manager import markdown_table

    def cells(e: dict) -> list[str]:
        columns = (("success_rate", "{:+.3f}"), ("goal_time_ratio", "{:.3f}"), ("auc", "{:+.3f}"))
        return [_cell(e[m], e["n"][m], e["pairs"], fmt) for m, fmt in columns]

    table = [[e["label"], str(e["pairs"]), *cells(e)] for e in paired(rows, against)]
    return markdown_table(
        ["setting", "pairs", f"success - {against}", f"goal time / {against}", f"AUC - {against}"], table
    )


def figures(out: Path, rows: list[dict], references: dict) -> None:
    """curves.png: each setting's mean learning curve with its 95% band over seeds; bars.png: final success
    and goal time per setting with 95% intervals, the references as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.stats import t_ppf

    if not rows:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    for label in dict.fromkeys(r["label"] for r in rows):
        curves = [r["curve"] for r in rows if r["label"] == label]
        grid = np.asarray(curves[0][0])
        values = np.array([np.interp(grid, c[0], c[1]) for c in curves])
        mean = values.mean(axis=0)
        ax.plot(grid, mean, label=label)
        if len(values) > 1:
            half = t_ppf(0.975, len(values) - 1) * values.std(axis=0, ddof=1) / math.sqrt(len(values))
            ax.fill_between(grid, np.clip(mean - half, 0, 1), np.clip(mean + half, 0, 1), alpha=0.2)
    ax.set(xlabel="training step", ylabel="success (last 100 episodes)", ylim=(0, 1.02))
    ax.legend(fontsize=8)
    _save(fig, out / "curves.png")

    entries = summary(rows)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    x = np.arange(len(entries))
    panels = ((axes[0], "success_rate", "success"), (axes[1], "goal_time", "goal time (steps)"))
    for ax, metric, name in panels:
        mean = np.array([e[metric][0] for e in entries])
        err = np.array([[e[metric][0] - e[metric][1], e[metric][2] - e[metric][0]] for e in entries]).T
        # an unbounded side (goal time over one seed) is drawn up to the tallest bar's finite reach
        top = np.nanmax(np.where(np.isfinite(err[1]), mean + err[1], mean), initial=0.0)
        err = np.where(np.isinf(err), np.clip(top - mean, 0, None), np.nan_to_num(err))
        ax.bar(x, np.nan_to_num(mean), yerr=err, capsize=4, color="tab:blue", alpha=0.8)
        labels = [e["label"] if e["n"][metric] == e["seeds"] else f"{e['label']} (n={e['n'][metric]})"
                  for e in entries]  # fmt: skip
        ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(name)
    for task, refs in references.items():
        for (name, r), style in zip(refs.items(), (":", "--", "-.")):
            rate = r["success_rate"]["value"]
            axes[0].axhline(rate, ls=style, color="gray", lw=1, label=f"{name} ({task})")
    axes[0].set_ylim(0, 1.02)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out / "bars.png")


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    atomic_write(path, lambda f: fig.savefig(f, dpi=110, format="png"))
    plt.close(fig)


#: what a study keeps when it is committed or moved: enough to redraw it and to resume it elsewhere
SMALL_FILES = ("sweep.json", "references.json", "results.csv", "results.json", "curves.png", "bars.png")
TRIAL_FILES = ("trial.json", "evaluation.json")


#: the checks of the files `export` copies (results.json's takes the sweep's directory)
READERS = {"trial.json": read_trial, "evaluation.json": read_evaluation, "references.json": read_references,
           "results.json": read_results}  # fmt: skip


def export(out: str | Path, dest: str | Path) -> list[Path]:
    """Copy a sweep's small files (no checkpoints, no metrics, no experts) from ``out`` to ``dest``; a sweep
    run with ``--out`` a copy of ``dest`` resumes from them, retraining only what its missing trials need."""
    out, dest = Path(out), Path(dest)
    if not (out / "sweep.json").is_file():
        raise ValueError(f"{str(out)!r} holds no sweep (no sweep.json)")
    files = [out / n for n in SMALL_FILES if (out / n).is_file()]
    files += [f for n in TRIAL_FILES for f in sorted(out.glob(f"trials/*/{n}"))]
    # what is copied is what a restored sweep resumes from: a damaged file is named, and nothing copied
    read_json(out / "sweep.json", "sweep config")
    for f in files:
        if f.name in READERS:
            READERS[f.name](out if f.name == "results.json" else f)
    copied = []
    for f in files:
        target = dest / f.relative_to(out)
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(target, lambda fh, f=f: fh.write(f.read_bytes()))
        # an export killed while writing this file left its temp file: the file is whole now
        for stale in target.parent.glob(f".{glob.escape(target.name)}.*.tmp"):
            if TEMP_NAME.match(stale.name):
                stale.unlink(missing_ok=True)
        copied.append(target)
    return copied


def report(out: str | Path, against: str | None = None) -> str:
    """Redraw the figures from ``out/results.json`` alone and return the table, and with ``against`` the
    paired differences from those reference trials (same task and seed)."""
    data = read_results(Path(out))
    figures(Path(out), data["rows"], data["references"])
    text = markdown(data["rows"], data["references"])
    if against is not None:
        text += "\n\nPaired by task and seed:\n\n" + paired_markdown(data["rows"], against)
    return text
