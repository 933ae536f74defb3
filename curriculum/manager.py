"""The curriculum manager: orders tasks by complexity and picks each task's expert and transfer settings.

The plan is made before training, on the assumption that every stage gets mastered. When a stage turns
out not mastered, the runner asks ``Plan.expert_for(task, mastered)`` for the next best expert.

The policy table maps the expert's similarity to a learning path and (beta0, T_trans). Its defaults
follow the paper's findings: for a similar task (Task B from Task A, 0.449) copy-and-consult with a high
belief beta0 = 0.9 and a long transfer period (700K of its ~1M-frame exploration period worked best);
for a dissimilar task (Task D from Task A, 0.320) a lower belief beta0 = 0.5 worked best, with the same
700K period. T_trans is a fraction of the stage's step budget, since our budgets are far smaller than
the paper's; the runner turns it into steps.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields

from agents.schedule import BETA0, T_TRANS_FRACTION
from marine_zoo.spec import TaskSpec, get_task
from marine_zoo.validation import check_choice, check_keys

from .metric import PAPER_WEIGHTS, Features, check_weights, complexity, features_of, similarity

PATHS = {1: "L-Path1", 2: "L-Path2", 3: "L-Path3"}  # scratch; copy expert; copy + consult expert
#: how a plan orders its stages: by the metric's complexity (the paper), or as the tasks are given
ORDERS = ("complexity", "given")


def _check_keys(what: str, data: Mapping, cls) -> None:
    check_keys(what, data, [f.name for f in fields(cls)])


@dataclass(frozen=True)
class PolicyRow:
    """Transfer settings for experts at least ``min_similarity`` similar to the student's task.

    ``path`` 1 learns from scratch (the expert is not used), 2 copies the expert, 3 copies and consults
    it with belief ``beta0`` for the first ``t_trans_fraction`` of the stage's step budget.
    """

    min_similarity: float
    path: int
    beta0: float = 0.0
    t_trans_fraction: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_similarity <= 1.0:
            raise ValueError(f"policy min_similarity must be in [0, 1], got {self.min_similarity!r}")
        if self.path not in PATHS:
            raise ValueError(f"policy path must be one of {sorted(PATHS)}, got {self.path!r}")
        if self.path == 3:
            if not (math.isfinite(self.beta0) and 0 < self.beta0 <= 1):  # a belief: a probability
                raise ValueError(f"policy beta0 must be a number in (0, 1] for path 3, got {self.beta0!r}")
            if not 0.0 < self.t_trans_fraction <= 1.0:
                raise ValueError(
                    f"policy t_trans_fraction must be in (0, 1] for path 3, got {self.t_trans_fraction!r}"
                )
        elif self.beta0 != 0 or self.t_trans_fraction != 0:
            raise ValueError(
                f"policy path {self.path} does not consult an expert, so beta0 and t_trans_fraction "
                f"must be 0; got beta0={self.beta0!r}, t_trans_fraction={self.t_trans_fraction!r}"
            )

    @classmethod
    def from_dict(cls, data: Mapping) -> PolicyRow:
        _check_keys("policy row", data, cls)
        return cls(**data)


#: The paper-derived default: at 0.4 it splits Table 4 into A-B, C-D (0.449) and the rest (<= 0.366).
DEFAULT_POLICY = (
    PolicyRow(min_similarity=0.4, path=3, beta0=BETA0, t_trans_fraction=T_TRANS_FRACTION),
    PolicyRow(min_similarity=0.0, path=3, beta0=0.5, t_trans_fraction=T_TRANS_FRACTION),
)


def check_policy(policy: Iterable[PolicyRow | Mapping]) -> tuple[PolicyRow, ...]:
    """Rows sorted by falling ``min_similarity``; every similarity in [0, 1] must find exactly one band."""
    rows = [r if isinstance(r, PolicyRow) else PolicyRow.from_dict(r) for r in policy]
    if not rows:
        raise ValueError("the policy table needs at least one row, got none")
    rows.sort(key=lambda r: r.min_similarity, reverse=True)
    bounds = [r.min_similarity for r in rows]
    if len(set(bounds)) != len(bounds):
        raise ValueError(f"policy rows need distinct min_similarity values, got {sorted(bounds)}")
    if bounds[-1] != 0.0:
        raise ValueError(
            f"the policy table must cover similarity 0; its lowest min_similarity is {bounds[-1]!r}"
        )
    return tuple(rows)


def policy_row(policy: Sequence[PolicyRow], sim: float) -> PolicyRow:
    """The band of a checked policy that ``sim`` falls in."""
    return next(r for r in policy if sim >= r.min_similarity)


@dataclass(frozen=True)
class Stage:
    """One step of a curriculum: learn ``task``, from ``expert`` (None: from scratch) by ``path``."""

    task: str
    expert: str | None
    similarity: float | None  # of the expert's task to this one; None without an expert
    path: int
    beta0: float
    t_trans_fraction: float
    complexity: float
    features: Features

    def __post_init__(self) -> None:
        if self.path not in PATHS:
            raise ValueError(f"stage path must be one of {sorted(PATHS)}, got {self.path!r}")
        if (self.expert is None) != (self.path == 1):
            raise ValueError(
                f"stage {self.task!r}: path 1 (scratch) and only it has no expert, got "
                f"path {self.path!r} with expert {self.expert!r}"
            )

    @classmethod
    def from_dict(cls, data: Mapping) -> Stage:
        _check_keys("stage", data, cls)
        missing = sorted({f.name for f in fields(cls)} - set(data))
        if missing:
            raise ValueError(f"stage is missing key(s) {missing}")
        return cls(**{**data, "features": tuple(float(v) for v in data["features"])})


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """An aligned Markdown table, readable as plain text in a terminal too."""
    widths = [max(len(r[c]) for r in [header, *rows]) for c in range(len(header))]

    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(cell.ljust(w) for cell, w in zip(cells, widths, strict=True)) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(header), rule, *map(line, rows)])


#: the columns of a plan's table that say what stage ``n`` learns from whom (`stage_cells`)
STAGE_HEADER = ("stage", "task", "features", "complexity", "expert", "similarity", "path", "beta0")


def stage_cells(n: int, s: Stage) -> list[str]:
    """Stage ``n``'s cells under `STAGE_HEADER`."""
    return [
        str(n),
        s.task,
        "(" + ", ".join(f"{v:g}" for v in s.features) + ")",
        f"{s.complexity:.3f}",
        s.expert or "-",
        "-" if s.similarity is None else f"{s.similarity:.3f}",
        PATHS[s.path],
        f"{s.beta0:g}" if s.path == 3 else "-",
    ]


def _similarity_key(sim: float) -> float:
    # Equal similarities must compare equal even when float rounding differs in the last bit.
    return round(sim, 12)


@dataclass(frozen=True)
class Plan:
    """An ordered list of stages, with the weights and policy that made it (to re-pick experts later)."""

    stages: tuple[Stage, ...]
    weights: Features
    policy: tuple[PolicyRow, ...]

    @property
    def tasks(self) -> list[str]:
        return [s.task for s in self.stages]

    def stage(self, task: str) -> Stage:
        for s in self.stages:
            if s.task == task:
                return s
        raise ValueError(f"task {task!r} is not in this plan; its tasks: {self.tasks}")

    def expert_for(self, task: str, mastered: Iterable[str]) -> Stage:
        """The stage for ``task`` with its expert re-picked among the ``mastered`` tasks before it.

        The expert is the most similar mastered earlier task (ties: the more complex, then the later in
        the plan), with the policy row for that similarity; with none mastered, the task learns from scratch.
        """
        if isinstance(mastered, str):
            raise ValueError(f"mastered must be a collection of task names, got the string {mastered!r}")
        mastered = set(mastered)
        unknown = sorted(mastered - set(self.tasks))
        if unknown:
            raise ValueError(f"mastered task(s) {unknown} are not in this plan; its tasks: {self.tasks}")
        target = self.stage(task)
        position = self.tasks.index(task)
        candidates = [
            (_similarity_key(similarity(s.features, target.features, self.weights)), s.complexity, i, s)
            for i, s in enumerate(self.stages[:position])
            if s.task in mastered
        ]
        if not candidates:
            return _stage(target.task, target.features, target.complexity, None, None, None)
        sim, _, _, expert = max(candidates, key=lambda c: c[:3])
        row = policy_row(self.policy, sim)
        return _stage(target.task, target.features, target.complexity, expert.task, sim, row)

    def table(self) -> str:
        """The plan as a Markdown table, one row per stage."""
        rows = [
            [*stage_cells(i, s), f"{s.t_trans_fraction:.0%} of budget" if s.path == 3 else "-"]
            for i, s in enumerate(self.stages, start=1)
        ]
        return markdown_table([*STAGE_HEADER, "T_trans"], rows)

    def __str__(self) -> str:
        return self.table()

    def to_dict(self) -> dict:
        return {
            "weights": list(self.weights),
            "policy": [asdict(r) for r in self.policy],
            "stages": [{**asdict(s), "features": list(s.features)} for s in self.stages],
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> Plan:
        _check_keys("plan", data, cls)
        missing = sorted({"stages", "weights", "policy"} - set(data))
        if missing:
            raise ValueError(f"plan is missing key(s) {missing}")
        return cls(
            stages=tuple(Stage.from_dict(s) for s in data["stages"]),
            weights=check_weights(data["weights"]),
            policy=check_policy(data["policy"]),
        )


def _stage(
    task: str, features: Features, cx: float, expert: str | None, sim: float | None, row: PolicyRow | None
) -> Stage:
    """A stage; without an expert, or where the policy says path 1, it learns from scratch."""
    if row is None or row.path == 1:
        return Stage(task, None, None, 1, 0.0, 0.0, cx, features)
    return Stage(task, expert, sim, row.path, row.beta0, row.t_trans_fraction, cx, features)


class CurriculumManager:
    """Plans a curriculum over ``tasks`` (names in ``marine_zoo.TASKS`` or ``TaskSpec`` objects).

    >>> print(CurriculumManager(["A", "B", "C", "D"]).plan())  # doctest: +SKIP
    """

    def __init__(
        self,
        tasks: Sequence[str | TaskSpec],
        weights: Sequence[float] = PAPER_WEIGHTS,
        policy: Iterable[PolicyRow | Mapping] = DEFAULT_POLICY,
        order: str = "complexity",
    ) -> None:
        if isinstance(tasks, str) or len(tasks) == 0:
            raise ValueError(f"tasks must be a non-empty list of task names or TaskSpecs, got {tasks!r}")
        bad = [t for t in tasks if not isinstance(t, (str, TaskSpec))]
        if bad:
            raise ValueError(f"a task must be a task name or a TaskSpec, got {bad[0]!r}")
        specs = [get_task(t) if isinstance(t, str) else t for t in tasks]
        names = [s.name for s in specs]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"duplicate task(s) {duplicates} in {names}; each task may appear once")
        self.weights = check_weights(weights)
        self.policy = check_policy(policy)
        check_choice("order", order, ORDERS)
        self.order = order
        self.specs = specs

    def plan(self) -> Plan:
        """Order by complexity (ties keep the given order; with ``order="given"`` the tasks' own order),
        then give each task its best earlier expert."""
        features = {s.name: features_of(s) for s in self.specs}
        cx = {name: complexity(f, self.weights) for name, f in features.items()}
        order = list(features)
        if self.order == "complexity":
            order.sort(key=lambda name: cx[name])  # a stable sort: ties keep the input order
        # Plan as if every stage were mastered; expert_for then picks from all earlier stages.
        draft = Plan(
            tuple(_stage(n, features[n], cx[n], None, None, None) for n in order), self.weights, self.policy
        )
        stages = tuple(draft.expert_for(n, mastered=order[:i]) for i, n in enumerate(order))
        return Plan(stages, self.weights, self.policy)
