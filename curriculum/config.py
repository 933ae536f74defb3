"""The curriculum run's configuration: one typed object, read from TOML and validated.

A config file holds top-level keys of :class:`CurriculumConfig`, a ``[dqn]`` table of overrides of the
preset (any :class:`agents.DQNConfig` field), and optional ``[[policy]]`` rows replacing the manager's
similarity-band policy. Unknown keys and bad values raise ValueError naming them. The default config is
``curriculum/configs/default.toml``.

``targets = { D = "self" }`` makes a stage's target ships learning agents (docs/multi-agent.md): ``"self"``,
driven by the student itself (parameter-shared self-play through the ParallelEnv), or ``"expert:C"``,
driven by the frozen final policy of the earlier stage C; ``"scripted"`` (the default) keeps the task's
scripted traffic.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import marine_zoo
from agents import DQNConfig
from agents.schedule import BETA0, T_TRANS_FRACTION
from agents.transfer import PLANNER
from curriculum.manager import DEFAULT_POLICY, ORDERS, CurriculumManager, Plan, PolicyRow, check_policy
from curriculum.metric import PAPER_WEIGHTS, check_weights
from curriculum.run_spec import env_kwargs
from marine_zoo.spec import POLICY_TASKS, get_task
from marine_zoo.validation import (
    check_bool,
    check_choice,
    check_finite,
    check_keys,
    check_non_negative_int,
    check_positive_int,
    is_number,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

DEFAULT_CONFIG = Path(__file__).parent / "configs" / "default.toml"
#: what drives a stage's target ships (``targets``): the task's scripted traffic, the student, or an expert
SCRIPTED, SELF, EXPERT_PREFIX = "scripted", "self", "expert:"
TARGET_MODES = (SCRIPTED, SELF, f"{EXPERT_PREFIX}<task>")
#: the tasks a stage can learn or rehearse: those a policy trains on by name (`marine_zoo.spec.POLICY_TASKS`),
#: in the batched env or, for ``Coast`` (polygons), as single envs in a mix (`marine_zoo.vector_singles`)
STAGE_TASKS = REHEARSABLE = POLICY_TASKS
#: the config's per-stage tables, keyed by tasks of ``tasks``
STAGE_TABLES = ("stage_steps", "experts", "targets", "stage_rehearsal", "stage_dqn")
#: the learner settings a stage may change (``stage_dqn``): how it optimises and explores, not the network,
#: the algorithm or the worlds, which its expert's copied network and the rehearsal split depend on
STAGE_DQN_KEYS = (
    "learning_rate", "lr_final_fraction", "max_grad_norm", "exploration_steps", "eps_start", "eps_end",
    "gamma", "q_lambda", "num_minibatches", "update_epochs", "batch_size", "train_freq",
    "target_update_interval",
)  # fmt: skip


@dataclass(frozen=True)
class CurriculumConfig:
    """Everything a curriculum run depends on; its resolved form is saved as ``config.json``."""

    tasks: tuple[str, ...] = ("A", "B", "C", "D")
    obs_type: str = "kinematics"
    obs_options: dict = field(default_factory=dict)
    reward: str = "typical"
    reward_options: dict = field(default_factory=dict)
    preset: str = "cpu"
    #: overrides of the preset's DQNConfig fields
    dqn: dict = field(default_factory=dict)
    #: training steps per stage (the budget); ``stage_steps`` overrides it per task
    steps: int = 60_000
    stage_steps: dict = field(default_factory=dict)
    #: evaluation episodes per stage, on seeds eval_seed .. eval_seed + eval_episodes - 1
    eval_episodes: int = 200
    eval_seed: int = 0
    #: a stage is mastered when its evaluation success rate reaches this
    threshold: float = 0.9
    seed: int = 0
    weights: tuple[float, float, float] = PAPER_WEIGHTS
    policy: tuple[PolicyRow, ...] = DEFAULT_POLICY
    #: the stages' order: "complexity" (the metric's, the paper's) or "given" (``tasks`` as written); each
    #: stage's expert is the most similar earlier stage either way
    order: str = "complexity"
    #: end a stage early once a greedy probe (probe_episodes on seeds 10000.., apart from the evaluation
    #: seeds) every probe_every steps reaches this success rate; 0 trains every stage to its full budget
    stop_at: float = 0.98
    probe_every: int = 50_000
    probe_episodes: int = 500
    #: per-task expert overrides: ``{"D": "planner"}`` makes the privileged planner that stage's
    #: consult-only expert (L-Path3 with ``planner_beta0`` over ``planner_t_trans_fraction`` of its budget);
    #: ``{"Coast": "DLarge"}`` makes an earlier stage its expert (copied and consulted by the policy row of
    #: their similarity) in place of the most similar one, when that stage is mastered
    experts: dict = field(default_factory=dict)
    planner_beta0: float = BETA0
    planner_t_trans_fraction: float = T_TRANS_FRACTION
    #: per-task target ships: ``{"D": "self"}``: every target ship of D learns, driven by the student (self-
    #: play); ``{"D": "expert:C"}``: driven by stage C's frozen final policy; "scripted" (default): the task's
    #: traffic. Mastery is judged as for every stage, the own ship among the task's scripted traffic; the
    #: stage's multi-ship evaluation is reported beside it
    targets: dict = field(default_factory=dict)
    #: also train each transfer stage from scratch on the same budget and seed, to measure the transfer
    scratch_baseline: bool = False
    #: after each stage, evaluate its final policy again on every earlier stage's task (the evaluation
    #: protocol, scripted traffic), to measure what the curriculum forgets; false skips those evaluations
    retention: bool = True
    #: in every stage after the first, this fraction of the batched env's worlds (rounded) run the earlier
    #: stages' tasks, split evenly among them, so that the network keeps training on them; 0: off
    #: (``stage_rehearsal`` sets it per stage). Needs a learner of a batched env (pqn, or dqn with batched)
    rehearsal: float = 0.0
    #: tasks outside the plan rehearsed with the earlier stages' tasks, in the same worlds (e.g.
    #: ``["Empty"]``, so that a policy keeps sailing on when the sea is clear); each one the batched env runs
    rehearsal_tasks: tuple[str, ...] = ()
    #: a rehearsed task's weight in the split of the rehearsal worlds (default 1 each): ``{DLarge = 7}``
    #: gives DLarge seven times another task's share, wherever it is rehearsed
    rehearsal_weights: dict = field(default_factory=dict)
    #: per-stage rehearsal fractions in place of ``rehearsal``: ``{Coast = 0.75}`` gives Coast's stage 3/4 of
    #: the worlds for the earlier tasks (the last stage has the most to keep); 0 turns a stage's off
    stage_rehearsal: dict = field(default_factory=dict)
    #: per-stage learner settings over ``[dqn]`` (`STAGE_DQN_KEYS`): ``{Coast = {learning_rate = 2.5e-4}}``
    #: lets the last stage learn at a lower rate than the rest
    stage_dqn: dict = field(default_factory=dict)
    checkpoint_every: int = 5_000

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise list inputs to tuples once, here
        # A string is the command line's comma-separated form ("A,B"), never a run of letters: "ALarge"
        # is one task.
        tasks = self.tasks.split(",") if isinstance(self.tasks, str) else self.tasks
        set_(self, "tasks", tuple(t.strip() if isinstance(t, str) else t for t in tasks))
        extra = self.rehearsal_tasks
        extra = extra.split(",") if isinstance(extra, str) else extra
        set_(self, "rehearsal_tasks", tuple(t.strip() if isinstance(t, str) else t for t in extra))
        if not self.tasks:
            raise ValueError("tasks must name at least one task")
        for t in self.tasks:
            check_choice("task", t, STAGE_TASKS)
        set_(self, "weights", check_weights(self.weights))
        set_(self, "policy", check_policy(self.policy))
        check_choice("config order", self.order, ORDERS)
        for name in ("obs_options", "reward_options", "dqn", "rehearsal_weights", *STAGE_TABLES):
            value = getattr(self, name)
            if not isinstance(value, dict):
                raise ValueError(f"config {name} must be a table (key = value pairs), got {value!r}")
        for name in ("steps", "eval_episodes", "checkpoint_every", "probe_every", "probe_episodes"):
            check_positive_int(f"config {name}", getattr(self, name))
        check_non_negative_int("config eval_seed", self.eval_seed)
        check_non_negative_int("config seed", self.seed)
        if self.seed > 2**64 - 1:  # torch.manual_seed's range
            raise ValueError(f"config seed must be an int in [0, 2**64 - 1], got {self.seed!r}")
        for name in STAGE_TABLES:
            for task in getattr(self, name):
                if task not in self.tasks:
                    raise ValueError(f"{name} names task {task!r}, which is not in tasks {list(self.tasks)}")
        for task, n in self.stage_steps.items():
            check_positive_int(f"config stage_steps.{task}", n)
        check_finite("config threshold", self.threshold, 0.0, 1.0, lo_open=True)
        check_finite("config stop_at", self.stop_at, 0.0, 1.0)
        for task, expert in self.experts.items():
            if expert != PLANNER:
                self._check_stage_expert(task, expert)
        for task, mode in self.targets.items():
            self._check_targets(task, mode)
        for name in ("planner_beta0", "planner_t_trans_fraction"):
            check_finite(f"config {name}", getattr(self, name), 0.0, 1.0, lo_open=True)
        check_bool("config scratch_baseline", self.scratch_baseline)
        check_bool("config retention", self.retention)
        self.dqn_config()  # unknown preset or DQN key -> ValueError naming it
        for task, changes in self.stage_dqn.items():
            if not isinstance(changes, dict):
                raise ValueError(f"config stage_dqn.{task} must be a table of DQN settings, got {changes!r}")
            check_keys(f"config stage_dqn.{task}", changes, STAGE_DQN_KEYS)
            try:
                self.dqn_config(task)
            except ValueError as e:  # DQNConfig names the field; say where it was set
                raise ValueError(f"config stage_dqn.{task}: {e}") from None
        self._check_rehearsal()
        self._check_env_options()

    def _check_stage_expert(self, task: str, expert) -> None:
        """``experts.{task}`` naming a stage: one that comes before ``task`` in the plan."""
        order = self.plan().tasks
        earlier = order[: order.index(task)]
        if expert not in earlier:
            raise ValueError(
                f"unknown experts.{task} {expert!r}; allowed: {PLANNER!r} or a stage before {task!r} in the "
                f"plan {order} ({', '.join(map(repr, earlier)) or 'none'})"
            )

    def _check_targets(self, task: str, mode) -> None:
        where = f"targets.{task}"
        if not isinstance(mode, str) or not (mode in (SCRIPTED, SELF) or mode.startswith(EXPERT_PREFIX)):
            raise ValueError(f"unknown {where} {mode!r}; allowed: {', '.join(map(repr, TARGET_MODES))}")
        if mode == SCRIPTED:
            return
        if get_task(task).n_targets == 0:
            raise ValueError(
                f"{where} = {mode!r} but task {task!r} has no target ships; allowed: {SCRIPTED!r}"
            )
        if self.experts.get(task) == PLANNER:
            raise ValueError(
                f"{where} = {mode!r} and experts.{task} = {PLANNER!r} do not combine: the planner plays the "
                "own ship among scripted traffic"
            )
        if mode.startswith(EXPERT_PREFIX):
            driver = mode[len(EXPERT_PREFIX) :]
            if driver not in self.tasks or driver == task:
                others = [f"{EXPERT_PREFIX}{t}" for t in self.tasks if t != task]
                raise ValueError(
                    f"unknown {where} {mode!r}; allowed: {', '.join(map(repr, (SCRIPTED, SELF, *others)))}"
                )

    def _check_rehearsal(self) -> None:
        """``rehearsal`` and ``stage_rehearsal`` in [0, 1), and when on: a learner of a batched env, and in
        every stage that rehearses, each earlier task at least one world and the stage's own task one."""
        check_finite("config rehearsal", self.rehearsal, 0.0, 1.0, hi_open=True)
        for task in self.rehearsal_tasks:
            allowed = tuple(t for t in REHEARSABLE if t not in self.tasks)
            check_choice("config rehearsal_tasks task", task, allowed)
        if len(set(self.rehearsal_tasks)) != len(self.rehearsal_tasks):
            raise ValueError(f"config rehearsal_tasks {list(self.rehearsal_tasks)} names a task twice")
        rehearsed = (*self.tasks, *self.rehearsal_tasks)
        for task, weight in self.rehearsal_weights.items():
            if task not in rehearsed:
                raise ValueError(
                    f"config rehearsal_weights names task {task!r}, which is neither in tasks nor in "
                    f"rehearsal_tasks; allowed: {', '.join(map(repr, rehearsed))}"
                )
            check_finite(f"config rehearsal_weights.{task}", weight, 0.0, lo_open=True)
        for task, fraction in self.stage_rehearsal.items():
            check_finite(f"config stage_rehearsal.{task}", fraction, 0.0, 1.0, hi_open=True)
        if not self.rehearses:
            if self.rehearsal_weights:
                raise ValueError(
                    f"config rehearsal_weights {self.rehearsal_weights} split the rehearsal worlds, but "
                    "rehearsal = 0 gives none: set rehearsal > 0"
                )
            if self.rehearsal_tasks:
                raise ValueError(
                    f"config rehearsal_tasks {list(self.rehearsal_tasks)} are rehearsed in the rehearsal "
                    "worlds, but rehearsal = 0 gives none: set rehearsal > 0"
                )
            return
        dqn = self.dqn_config()
        if not dqn.learns_batched:
            stages = f" (stage_rehearsal {self.stage_rehearsal})" if self.stage_rehearsal else ""
            raise ValueError(
                f"config rehearsal = {self.rehearsal:g}{stages} runs earlier tasks in some of a batched "
                f"env's worlds, but preset {self.preset!r} (algo {dqn.algo!r}, batched "
                f"{str(dqn.batched).lower()}) learns on a single env: use preset 'pqn' or [dqn] batched = "
                "true, or rehearsal = 0"
            )
        order = self.plan().tasks
        for n, task in enumerate(order[1:], start=1):  # each stage against its own count of earlier tasks
            fraction = self.rehearsal_of(task)
            worlds, earlier = self._rehearsal_total(fraction), n + len(self.rehearsal_tasks)
            if fraction and (worlds >= dqn.num_envs or worlds < earlier):
                name = "rehearsal" if task not in self.stage_rehearsal else f"stage_rehearsal.{task}"
                raise ValueError(
                    f"config {name} = {fraction:g} of {dqn.num_envs} worlds is {worlds}: it must leave the "
                    f"stage's own task at least one world and give each of the {earlier} tasks that stage "
                    f"{task!r} rehearses (earlier ones and rehearsal_tasks) at least one (between {earlier} "
                    f"and {dqn.num_envs - 1} worlds)"
                )

    @property
    def rehearses(self) -> bool:
        """Whether any stage rehearses (``rehearsal`` or a ``stage_rehearsal`` above 0)."""
        return bool(self.rehearsal) or any(self.stage_rehearsal.values())

    def _rehearsal_total(self, fraction: float) -> int:
        return round(fraction * self.dqn_config().num_envs)

    def rehearsal_of(self, task: str) -> float:
        """The share of ``task``'s worlds that rehearse: its ``stage_rehearsal``, else ``rehearsal``."""
        return float(self.stage_rehearsal.get(task, self.rehearsal))

    def rehearsal_worlds(self, earlier, fraction: float | None = None) -> dict[str, int]:
        """How many of a stage's batched worlds run each of the ``earlier`` tasks (the stages before it, in
        the plan's order) and each of ``rehearsal_tasks`` after them: ``fraction`` of the batch (default
        ``rehearsal``), rounded, split in proportion to ``rehearsal_weights`` (evenly without them), each
        task at least one world; what rounding leaves goes to the largest remainders, the first tasks among
        equal ones. {} with rehearsal off or no earlier task (the first stage rehearses nothing)."""
        fraction = self.rehearsal if fraction is None else fraction
        if not fraction or not earlier:
            return {}
        earlier = (*earlier, *self.rehearsal_tasks)
        total = self._rehearsal_total(fraction)
        weights = [float(self.rehearsal_weights.get(task, 1.0)) for task in earlier]
        quota = [total * w / sum(weights) for w in weights]
        worlds = [max(1, int(q)) for q in quota]
        while sum(worlds) < total:  # the largest remainder first; max() keeps the first of equal ones
            worlds[max(range(len(worlds)), key=lambda k: quota[k] - worlds[k])] += 1
        while sum(worlds) > total:  # the floor of one world overshot: take from the most over its quota
            above = [k for k in range(len(worlds)) if worlds[k] > 1]
            worlds[max(above, key=lambda k: worlds[k] - quota[k])] -= 1
        return dict(zip(earlier, worlds))

    def target_mode(self, task: str) -> str:
        """What drives ``task``'s target ships: ``"scripted"``, ``"self"`` or ``"expert:<task>"``."""
        return self.targets.get(task, SCRIPTED)

    def _check_env_options(self) -> None:
        """Build the env once, so that a bad observation or reward fails here, before a run directory
        is written, and not after a stage has trained on it."""
        for name in ("obs_options", "reward_options"):
            for key, value in getattr(self, name).items():
                # NaN and the infinities pass the env's own range checks unnoticed
                if is_number(value) or name == "reward_options":
                    check_finite(f"config {name}.{key}", value)
        try:
            marine_zoo.parallel_env(task=self.tasks[0], **self.env_kwargs()).close()
        except TypeError as e:  # an option of the wrong type, caught deep inside the env
            raise ValueError(f"config obs_options or reward_options: {e}") from None

    def on_tasks(self, tasks) -> CurriculumConfig:
        """This config on ``tasks`` instead of its own: its per-task settings (`STAGE_TABLES`,
        ``rehearsal_weights``) for those of them it names."""
        tasks = tuple(tasks)

        def kept(table: dict, also=()) -> dict:
            return {task: value for task, value in table.items() if task in tasks or task in also}

        tables = {name: kept(getattr(self, name)) for name in STAGE_TABLES}
        tables["experts"] = {t: e for t, e in tables["experts"].items() if e == PLANNER or e in tasks}
        weights = kept(self.rehearsal_weights, self.rehearsal_tasks)
        return replace(self, tasks=tasks, rehearsal_weights=weights, **tables)

    def plan(self) -> Plan:
        """The manager's plan of these tasks, with this config's weights, policy and order."""
        return CurriculumManager(list(self.tasks), self.weights, self.policy, self.order).plan()

    def dqn_config(self, task: str | None = None) -> DQNConfig:
        """The preset with ``[dqn]`` over it, and ``task``'s ``stage_dqn`` over that."""
        return DQNConfig.preset(self.preset).replace(**{**self.dqn, **self.stage_dqn.get(task, {})})

    def budget(self, task: str) -> int:
        return int(self.stage_steps.get(task, self.steps))

    def env_kwargs(self) -> dict:
        return env_kwargs(self)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tasks"], d["weights"] = list(self.tasks), list(self.weights)
        d["policy"] = [asdict(r) for r in self.policy]
        # These keys are left out at their defaults: a saved config without them reads as the same config
        # (the done stages of such a run have no retention record; the later ones measure it).
        if not d["targets"]:
            del d["targets"]
        if d["order"] == "complexity":
            del d["order"]
        if d["retention"]:
            del d["retention"]
        if not d["rehearsal"]:
            del d["rehearsal"]
        d["rehearsal_tasks"] = list(self.rehearsal_tasks)
        if not d["rehearsal_tasks"]:
            del d["rehearsal_tasks"]
        for key in ("rehearsal_weights", "stage_rehearsal", "stage_dqn"):
            if not d[key]:
                del d[key]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> CurriculumConfig:
        check_keys("config", data, [f.name for f in fields(cls)])
        return cls(**data)

    @classmethod
    def load(cls, path: str | Path | None = None, **overrides) -> CurriculumConfig:
        """Read a TOML file (default: the packaged default config) and apply keyword overrides."""
        path = Path(path) if path is not None else DEFAULT_CONFIG
        if not path.is_file():
            raise FileNotFoundError(f"no config file at {str(path)!r}")
        with path.open("rb") as f:
            try:
                data = tomllib.load(f)
            except tomllib.TOMLDecodeError as e:
                raise ValueError(f"{path}: not valid TOML: {e}") from None
        return cls.from_dict({**data, **overrides})
