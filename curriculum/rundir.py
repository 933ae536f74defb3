"""A curriculum run directory: what is in it, and writing it so that no file is ever half-written.

::

    DIR/config.json                 the resolved config (a re-run must match it)
    DIR/plan.json                   the plan, as made before training
    DIR/state.json                  per-stage progress and results, rewritten atomically after each change
    DIR/stages/<task>/              the stage's learner: checkpoint.pt, final.pt, metrics.csv, evaluation.json
    DIR/stages/<task>-scratch/      the scratch baseline of a transfer stage (``scratch_baseline = true``)
    DIR/summary.json, summary.md    one row per stage
    DIR/recording.rrd               the rerun recording (``--rerun``)
    DIR/.lock                       held by the process running in DIR (see :func:`claim`)

The functions below serve every kind of run directory: :func:`claim` one for a run, :func:`run_kind` to
tell the kinds apart, :func:`trained_on` to read what a ``marine-zoo train`` run was trained on.
"""

from __future__ import annotations

import errno
import fcntl  # the lock; marine-zoo runs on Linux and macOS
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path

from agents.checkpoint import FINAL_NAME, RESUME_NAME
from curriculum.config import CurriculumConfig
from curriculum.manager import PATHS, Plan, Stage, markdown_table
from marine_zoo.fileio import atomic_write, read_json, stale_temp_files, write_json
from marine_zoo.spec import TASKS
from marine_zoo.validation import check_choice, is_number

LOCK_NAME = ".lock"
#: what each kind of run directory holds, for messages
KINDS = {
    "curriculum": "a curriculum run (marine-zoo curriculum run)",
    "train": "a single-task run (marine-zoo train)",
    "learner": "a learner's files without a config.json (a curriculum stage, or learn(run_dir=...))",
    "sweep": "a sweep (marine-zoo sweep)",
}
#: the keys of a stage's record in state.json: always, and once the stage is trained and evaluated
_STAGE_KEYS = ("stage", "done")
_JUDGED_KEYS = ("mastered", "steps", "wall_s", "evaluation")
#: an earlier task whose success a later stage's policy lowers by more than this is flagged as forgotten
RETENTION_DROP = 0.05


def run_kind(path: Path) -> str | None:
    """The kind of run ``path`` holds (a key of :data:`KINDS`), or None: no such directory, an empty
    one, or one without a run's files."""
    if (path / "sweep.json").is_file():
        return "sweep"
    config = path / "config.json"
    if config.is_file():
        data = read_json(config, "run config")
        if "tasks" in data:
            return "curriculum"
        if "task" in data:
            return "train"
        raise ValueError(f"{str(config)!r} is not a marine-zoo run config (it has neither tasks nor task)")
    if (path / "plan.json").is_file() or (path / "state.json").is_file():
        return "curriculum"
    if any((path / name).is_file() for name in (RESUME_NAME, FINAL_NAME, "metrics.csv")):
        return "learner"
    return None


#: the run directories this process holds (`claim`): a POSIX lock does not refuse its own process
_HELD: set[Path] = set()


@contextmanager
def claim(path: str | Path, kind: str, flag: str = "--out") -> Iterator[Path]:
    """Hold ``path`` as the run directory of a ``kind`` run for the block, creating it if needed.

    Refuses, with a ValueError naming ``flag`` and the path, a file, a directory that cannot be written,
    one holding another kind of run (its config.json would be overwritten, and it could never resume),
    and one that another process (or this one) holds: two runs in one directory corrupt each other's files.
    The hold is an exclusive POSIX record lock (``lockf``) on ``DIR/.lock``: the system drops it when the
    process ends, killed or not, and a forked child (a sweep's pool worker) does not inherit it, so a lock
    is never held by a process that is no longer the run. Once held, the temp files that writers killed
    mid-write left in the run (`marine_zoo.fileio.stale_temp_files`) are removed.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {str(path)!r} is a file; the run needs a directory there")
    found = run_kind(path)
    if found not in (None, kind):
        raise ValueError(
            f"{flag} {str(path)!r} holds {KINDS[found]}; {KINDS[kind]} must not write into it: "
            f"choose another {flag}"
        )
    in_use = ValueError(
        f"{flag} {str(path)!r} is in use by another run (it holds {LOCK_NAME}); wait for that one to "
        f"end, or choose another {flag}"
    )
    key = path.resolve()
    if key in _HELD:  # checked before opening: closing a second descriptor would drop this process's lock
        raise in_use
    try:
        path.mkdir(parents=True, exist_ok=True)
        lock = open(path / LOCK_NAME, "a")  # noqa: SIM115 - held open for the whole block
    except OSError as e:
        where = f" ({e.filename!r})" if e.filename and e.filename != str(path) else ""
        raise ValueError(f"{flag} {str(path)!r} cannot be written: {e.strerror or e}{where}") from None
    try:
        try:
            fcntl.lockf(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:  # EAGAIN or EACCES: another process holds it
            if e.errno not in (errno.EAGAIN, errno.EACCES):
                raise ValueError(f"{flag} {str(path)!r} cannot be locked: {e.strerror or e}") from None
            raise in_use from None
        _HELD.add(key)
        try:
            if found == kind:  # a run of ours: what a killed writer left is no one's now
                for stale in stale_temp_files(path):
                    stale.unlink(missing_ok=True)
            yield path
        finally:
            _HELD.discard(key)
    finally:
        lock.close()  # drops the lock


def check_learner_dir(path: Path) -> None:
    """Refuse, naming the file, a learner's directory that cannot be resumed as the same run: a checkpoint
    or metrics file that is not a regular file, a checkpoint without its metrics, or a finished learner
    (final.pt or an evaluation) whose checkpoint.pt is gone, which would otherwise be trained again from
    scratch beside its old results. A directory with metrics but no checkpoint (killed before its first
    one) is fine: it starts again from step 0, and its metrics are cut to that step."""
    for name in (RESUME_NAME, "metrics.csv"):
        f = path / name
        if (f.exists() or f.is_symlink()) and not f.is_file():
            raise ValueError(f"{str(f)!r} is not a regular file; the run cannot resume from {str(path)!r}")
    if (path / RESUME_NAME).is_file():
        if not ((path / "metrics.csv").is_file() or any(path.glob("*/metrics.csv"))):  # one per ship
            raise ValueError(
                f"{str(path / 'metrics.csv')!r} is missing beside {str(path / RESUME_NAME)!r}: the run's "
                "episodes so far are lost; restore it, or choose another directory"
            )
        return
    for name in (FINAL_NAME, "final_targets.pt", "evaluation.json", "evaluation-multi.json"):
        if (path / name).exists():
            raise ValueError(
                f"{str(path / RESUME_NAME)!r} is missing, but {str(path / name)!r} says this run finished: "
                "without its checkpoint it cannot train on, and would be trained again from scratch; "
                "restore it, or choose another directory"
            )


def trained_on(path: str | Path) -> dict:
    """``task``, ``obs`` and ``reward`` of a ``marine-zoo train`` run directory, as far as its config.json
    gives them; {} for a checkpoint file or a directory without one. A curriculum run directory is
    refused: it holds one learner per stage, and those are what can be evaluated or recorded."""
    path = Path(path)
    kind = run_kind(path) if path.is_dir() else None
    if kind == "curriculum":
        raise ValueError(
            f"{str(path)!r} is a curriculum run directory, with one learner per stage: name a stage and its "
            f"task, e.g. {str(path / 'stages' / 'A')!r} --task A (and the curriculum's observation type)"
        )
    if kind != "train":
        return {}
    config = path / "config.json"
    data = read_json(config, "run config")
    if "obs_type" in data:  # RunSpec's key; a config.json without it names the observation "obs"
        data["obs"] = data["obs_type"]
    for key in ("task", "obs", "reward"):
        if key in data and not isinstance(data[key], str):
            raise ValueError(f"{str(config)!r}: {key} must be a name, got {data[key]!r}")
    try:
        check_choice("task", data["task"], tuple(TASKS))
    except ValueError as e:
        raise ValueError(f"{str(config)!r}: {e}") from None
    return {key: data[key] for key in ("task", "obs", "reward") if key in data}


def stage_dict(stage: Stage) -> dict:
    return {**asdict(stage), "features": list(stage.features)}


class RunDir:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    def stage_dir(self, task: str, baseline: bool = False) -> Path:
        return self.path / "stages" / (f"{task}-scratch" if baseline else task)

    # ------------------------------------------------------------------ JSON, atomically
    def write_json(self, path: Path, data) -> None:
        write_json(path, data)

    @staticmethod
    def read_json(path: Path) -> dict:
        return read_json(path)

    def start(self, config: CurriculumConfig, plan: Plan) -> None:
        """Write config.json, then plan.json; or check that the run already here has the same config and
        a readable plan (a missing plan is made again: it follows from the config). A run without its
        config.json (plan.json or state.json there) is refused: its settings are unknown."""
        resolved = config.to_dict()
        previous, saved = self.path / "config.json", self.path / "plan.json"
        if previous.exists() or previous.is_symlink():
            old = read_json(previous, "curriculum config")  # a damaged one (or a directory) is named
            changed = sorted(k for k in set(old) | set(resolved) if old.get(k) != resolved.get(k))
            if changed:
                raise ValueError(
                    f"{self.path} holds a run with another config (differs in {changed}); "
                    "re-run with the same config to resume, or choose a new --out"
                )
            if saved.exists():  # a damaged one is named, not left as it is
                try:
                    Plan.from_dict(read_json(saved, "curriculum plan"))
                except (TypeError, ValueError) as e:
                    reason = str(e) if str(saved) in str(e) else f"{str(saved)!r} is damaged: {e}"
                    raise ValueError(f"{reason}; delete it to have it made again from config.json") from None
                return
        else:
            found = [n for n in ("plan.json", "state.json") if (self.path / n).exists()]
            if found:
                raise ValueError(
                    f"{str(previous)!r} is missing, but {self.path} holds a curriculum run "
                    f"({', '.join(found)}): its settings are unknown; restore the file, or choose a new --out"
                )
            self.write_json(previous, resolved)  # first: a run killed after it has its settings
        self.write_json(saved, plan.to_dict())

    def state(self) -> dict:
        """Per-stage progress from state.json ({} before the first stage); a damaged file is refused."""
        p = self.path / "state.json"
        if not (p.exists() or p.is_symlink()):  # a directory there is named by read_json
            return {}
        stages = read_json(p, "curriculum state").get("stages")
        if not isinstance(stages, dict):
            raise ValueError(f"{str(p)!r} is not a curriculum state: it needs a 'stages' object")
        for task, record in stages.items():
            _check_record(p, task, record)
        return stages

    def write_state(self, stages: dict) -> None:
        self.write_json(self.path / "state.json", {"stages": stages})

    # ------------------------------------------------------------------ summary
    def write_summary(self, plan: Plan, state: dict, config: CurriculumConfig) -> dict:
        rows = [_summary_row(state[t], config) for t in plan.tasks if state.get(t, {}).get("done")]
        summary = {"threshold": config.threshold, "eval_episodes": config.eval_episodes, "stages": rows}
        if config.retention:
            summary["retention_drop"] = RETENTION_DROP
            summary["forgetting"] = forgetting(rows)
        if config.rehearses:
            summary["rehearsal"] = config.rehearsal
            if config.stage_rehearsal:
                summary["stage_rehearsal"] = config.stage_rehearsal
        self.write_json(self.path / "summary.json", summary)
        text = self.summary_markdown(summary)
        self.write_text(self.path / "summary.md", text)
        return summary

    def write_text(self, path: Path, text: str) -> None:
        atomic_write(path, lambda f: f.write(text.encode()))

    @staticmethod
    def summary_markdown(summary: dict) -> str:
        header = [
            "task", "expert", "similarity", "path", "steps", "success", "goal time", "efficiency",
            "straight", "random", "planner", "scratch", "mastered",
        ]  # fmt: skip
        retention = any("retention" in r for r in summary["stages"])
        if retention:
            header.append("retention")
        rows = []
        for r in summary["stages"]:
            rows.append(
                [
                    r["task"],
                    r["expert"] or "-",
                    "-" if r["similarity"] is None else f"{r['similarity']:.3f}",
                    PATHS[r["path"]],
                    f"{r['steps']:,}",
                    f"{r['success_rate']:.3f} [{r['success_lo']:.3f}, {r['success_hi']:.3f}]",
                    "-" if r["goal_time"] is None else f"{r['goal_time']:.1f}",
                    f"{r['efficiency']:.3f}",
                    f"{r['straight_success']:.3f}",
                    f"{r['random_success']:.3f}",
                    f"{r['planner_success']:.3f}",
                    "-" if r.get("scratch_success") is None else f"{r['scratch_success']:.3f}",
                    "yes" if r["mastered"] else "no",
                    *([retention_cell(r.get("retention"))] if retention else []),
                ]
            )
        note = (
            f"\nSuccess rates over {summary['eval_episodes']} evaluation episodes (95% Wilson interval), "
            f"beside the straight, random and planner references on the same seeds; mastered at >= "
            f"{summary['threshold']:g}."
        )
        if retention:
            note += "\n\n" + retention_note(summary)
        if "rehearsal" in summary:
            stages = summary.get("stage_rehearsal", {})
            others = " but " + ", ".join(f"{t} ({f:g})" for t, f in stages.items()) if stages else ""
            note += (f"\n\nRehearsal: {summary['rehearsal']:g} of the worlds of every stage after the first"
                     f"{others} trained on the earlier stages' tasks.")  # fmt: skip
        return "# Curriculum summary\n\n" + markdown_table(header, rows) + "\n" + note + "\n"


def retention_row(retention: dict) -> dict:
    """A stage's retention record (state.json) as its summary row gives it: per earlier task the success
    now with its interval and the drop from that task's own stage, or why it was skipped."""
    row = {}
    for task, r in retention.items():
        if "skipped" in r:
            row[task] = {"skipped": r["skipped"]}
        else:
            s = r["success"]
            row[task] = {"success": s["value"], "success_lo": s["lo"], "success_hi": s["hi"],
                         "drop": r["drop"]}  # fmt: skip
    return row


def forgotten(retention: dict) -> list[str]:
    """The earlier tasks of a stage's retention (record or row) that lost more than `RETENTION_DROP`."""
    return [task for task, r in retention.items() if "drop" in r and r["drop"] > RETENTION_DROP]


def forgetting(rows: list[dict]) -> list[dict]:
    """Every (stage, earlier task) pair of the summary's ``rows`` flagged by `forgotten`, with its drop."""
    return [
        {"stage": row["task"], "task": task, "drop": row["retention"][task]["drop"]}
        for row in rows
        for task in forgotten(row.get("retention", {}))
    ]


def retention_cell(retention: dict | None) -> str:
    """``A 0.990 (-0.010), B 0.970 (-0.020)``: each earlier task's success now and its change, ``!`` after
    a forgotten one; ``-`` for the first stage or one without a record (finished before retention)."""
    if not retention:
        return "-"
    flagged = forgotten(retention)
    cells = []
    for task, r in retention.items():
        if "skipped" in r:
            cells.append(f"{task} skipped")
        else:  # + 0.0: no change prints as +0.000, not -0.000
            mark = "!" if task in flagged else ""
            cells.append(f"{task} {r['success']:.3f} ({-r['drop'] + 0.0:+.3f}){mark}")
    return ", ".join(cells)


def retention_note(summary: dict) -> str:
    """What the retention column means, and the (stage, task) pairs it flags."""
    drop = summary["retention_drop"]
    text = ("Retention: each earlier stage's task evaluated again with this stage's final policy (same "
            "protocol), its success and the change from its own stage's; ! marks a loss of more than "
            f"{drop:g}.")  # fmt: skip
    pairs = summary["forgetting"]
    if pairs:
        listed = ", ".join(f"({p['stage']}, {p['task']}) -{p['drop']:.3f}" for p in pairs)
        return f"{text}\n\n**Forgotten** (stage, earlier task): {listed}."
    return f"{text} No stage lost more than {drop:g} on an earlier task."


def _check_record(path: Path, task: str, record) -> None:
    """A stage's record in state.json has what the runner reads from it."""
    if not isinstance(record, dict):
        raise ValueError(f"{str(path)!r}: stage {task!r} is not an object: {record!r}")
    if not isinstance(record.get("done", False), bool):  # "yes", 1: not the runner's; refuse, not guess
        raise ValueError(
            f"{str(path)!r}: stage {task!r} has done = {record['done']!r}; it must be true or false"
        )
    judged = is_judged(record)
    needed = _STAGE_KEYS + (_JUDGED_KEYS if judged else ())
    missing = [key for key in needed if key not in record]
    if missing:
        raise ValueError(f"{str(path)!r}: stage {task!r} is missing {missing}")
    if judged and not isinstance(record["mastered"], bool):
        raise ValueError(
            f"{str(path)!r}: stage {task!r} has mastered = {record['mastered']!r}; it must be true or false"
        )
    try:
        Stage.from_dict(record["stage"])
    except (TypeError, ValueError) as e:
        raise ValueError(f"{str(path)!r}: stage {task!r} has a damaged stage: {e}") from None
    if judged:
        evaluation = record["evaluation"]
        policies = ("agent", "straight", "random", "planner")
        if not (isinstance(evaluation, dict) and all(isinstance(evaluation.get(k), dict) for k in policies)):
            raise ValueError(f"{str(path)!r}: stage {task!r} needs an evaluation of each of {list(policies)}")
    if "retention" in record:
        _check_retention(path, task, record["retention"])


def is_judged(record: dict) -> bool:
    """A stage trained and evaluated: done, or killed before its retention was measured (it has its
    evaluation but not yet ``done``)."""
    return bool(record.get("done")) or "evaluation" in record


def _check_retention(path: Path, task: str, retention) -> None:
    """Each entry of a retention record is a success estimate with its drop, or the reason it was skipped."""
    if not isinstance(retention, dict):
        raise ValueError(f"{str(path)!r}: stage {task!r} has retention = {retention!r}; it must be an object")
    for earlier, r in retention.items():
        entry = r if isinstance(r, dict) else {}
        success = entry.get("success") if isinstance(entry.get("success"), dict) else {}
        estimate = all(is_number(success.get(k)) for k in ("value", "lo", "hi"))
        measured = estimate and is_number(entry.get("drop"))
        if not (measured or isinstance(entry.get("skipped"), str)):
            raise ValueError(
                f"{str(path)!r}: stage {task!r} has a damaged retention record ({earlier}: {r!r}); it needs "
                "per earlier task a success estimate and its drop, or why it was skipped"
            )


def _summary_row(record: dict, config: CurriculumConfig) -> dict:
    stage, ev = record["stage"], record["evaluation"]
    agent = ev["agent"]
    row = {
        "task": stage["task"],
        "expert": stage["expert"],
        "similarity": stage["similarity"],
        "path": stage["path"],
        "beta0": stage["beta0"],
        "t_trans": round(stage["t_trans_fraction"] * config.budget(stage["task"])),
        "steps": record["steps"],
        "wall_s": record["wall_s"],
        "success_rate": agent["success_rate"]["value"],
        "success_lo": agent["success_rate"]["lo"],
        "success_hi": agent["success_rate"]["hi"],
        "goal_time": agent["goal_time"]["value"],  # None when no episode succeeded
        "efficiency": agent["efficiency"]["value"],
        "collision_rate": agent["collision_rate"]["value"],
        "straight_success": ev["straight"]["success_rate"]["value"],
        "random_success": ev["random"]["success_rate"]["value"],
        "planner_success": ev["planner"]["success_rate"]["value"],
        "mastered": record["mastered"],
        "best_probe": max((r for _, r in record.get("probes", [])), default=None),
        "collapse": record.get("collapse"),
    }
    if "retention" in record:
        row["retention"] = retention_row(record["retention"])
    if "baseline" in record:
        row["scratch_success"] = record["baseline"]["evaluation"]["agent"]["success_rate"]["value"]
        row["transfer"] = record["baseline"]["transfer"]
    return row
