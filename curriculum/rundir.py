"""A curriculum run directory: what is in it, and writing it so that no file is ever half-written.

::

    DIR/config.json                 the resolved config (a re-run must match it)
    DIR/plan.json                   the plan, as made before training
    DIR/state.json                  per-stage progress and results, rewritten atomically after each change
    DIR/stages/<task>/              the stage's learner: checkpoint.pt, final.pt, metrics.csv, evaluation.json
    DIR/stages/<task>-scratch/      the scratch baseline of a transfer stage (``scratch_baseline = true``)
    DIR/summary.json, summary.md    one row per stage
    DIR/recording.rrd               the rerun recording (``--rerun``)
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from agents.checkpoint import atomic_write, write_json
from curriculum.config import CurriculumConfig
from curriculum.manager import PATHS, Plan, Stage, markdown_table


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
    def read_json(path: Path):
        with open(path) as f:
            return json.load(f)

    def start(self, config: CurriculumConfig, plan: Plan) -> None:
        """Write config.json and plan.json, or check that a run already here used the same config."""
        resolved = config.to_dict()
        previous = self.path / "config.json"
        if previous.is_file():
            old = self.read_json(previous)
            changed = sorted(k for k in set(old) | set(resolved) if old.get(k) != resolved.get(k))
            if changed:
                raise ValueError(
                    f"{self.path} holds a run with another config (differs in {changed}); "
                    "re-run with the same config to resume, or choose a new --out"
                )
            return
        self.write_json(self.path / "plan.json", plan.to_dict())
        self.write_json(previous, resolved)

    def state(self) -> dict:
        p = self.path / "state.json"
        return self.read_json(p)["stages"] if p.is_file() else {}

    def write_state(self, stages: dict) -> None:
        self.write_json(self.path / "state.json", {"stages": stages})

    # ------------------------------------------------------------------ summary
    def write_summary(self, plan: Plan, state: dict, config: CurriculumConfig) -> dict:
        rows = [_summary_row(state[t], config) for t in plan.tasks if state.get(t, {}).get("done")]
        summary = {"threshold": config.threshold, "eval_episodes": config.eval_episodes, "stages": rows}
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
                ]
            )
        note = (
            f"\nSuccess rates over {summary['eval_episodes']} evaluation episodes (95% Wilson interval), "
            f"beside the straight, random and planner references on the same seeds; mastered at >= "
            f"{summary['threshold']:g}."
        )
        return "# Curriculum summary\n\n" + markdown_table(header, rows) + "\n" + note + "\n"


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
    if "baseline" in record:
        row["scratch_success"] = record["baseline"]["evaluation"]["agent"]["success_rate"]["value"]
        row["transfer"] = record["baseline"]["transfer"]
    return row
