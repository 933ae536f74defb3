"""What a curriculum config runs: the plan its tasks, weights and policy make, and each stage as the runner
trains it (the config's expert overrides, the stage's budget, T_trans in steps, its rehearsal worlds).

``marine-zoo curriculum plan [CONFIG]`` prints `plan_table`, and so does the runner before it trains. The
stages shown are those of a run in which every stage is mastered; when one is not, the runner re-picks the
experts of the later stages (`pick_expert`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from agents.transfer import PLANNER
from curriculum.config import CurriculumConfig
from curriculum.manager import STAGE_HEADER, Plan, Stage, markdown_table, stage_cells
from curriculum.run_spec import RunSpec, transfer_config
from curriculum.rundir import stage_dict


def make_plan(config: CurriculumConfig) -> Plan:
    """The manager's plan of the config's tasks, with its weights, policy and order."""
    return config.plan()


def pick_expert(config: CurriculumConfig, plan: Plan, planned: Stage, mastered: list[str]) -> Stage:
    """The config's override if it names one (``experts = {D = "planner"}``; or ``{Coast = "DLarge"}``: that
    earlier stage, if it is among the ``mastered``, with the policy row of its similarity), else the plan's
    choice among the ``mastered`` tasks."""
    override = config.experts.get(planned.task)
    if override in mastered:  # an earlier stage (the config checked that it comes before)
        return plan.expert_for(planned.task, [override])
    if override == PLANNER:
        return replace(
            planned, expert=PLANNER, similarity=None, path=3,
            beta0=config.planner_beta0, t_trans_fraction=config.planner_t_trans_fraction,
        )  # fmt: skip
    return plan.expert_for(planned.task, mastered)


def stage_spec(config: CurriculumConfig, stage: Stage, expert_dir: Path | str | None = None) -> RunSpec:
    """The run a stage trains: the config's env and learner (its ``stage_dqn`` over ``[dqn]``) on the stage's
    task and budget; T_trans is the
    policy's fraction of the stage's budget; with ``rehearsal``, some of its worlds run the earlier
    stages' tasks (`rehearsal_worlds`)."""
    dqn, budget = config.dqn_config(stage.task), config.budget(stage.task)
    transfer = transfer_config(
        stage.path, expert_dir, dqn, budget,
        beta0=stage.beta0, t_trans_fraction=stage.t_trans_fraction, t_trans_base="budget",
    )  # fmt: skip
    return RunSpec(
        stage.task, budget, config.seed, config.obs_type, config.obs_options, config.reward,
        config.reward_options, dqn, transfer, rehearsal_worlds(config, stage.task),
    )  # fmt: skip


def rehearsal_worlds(config: CurriculumConfig, task: str) -> dict[str, int]:
    """The worlds of ``task``'s stage that run each earlier stage's task (`CurriculumConfig.rehearsal_worlds`
    over the tasks before it in the plan: every earlier stage, mastered or not, as retention measures), in
    the stage's share of the worlds (`CurriculumConfig.rehearsal_of`)."""
    tasks = make_plan(config).tasks
    return config.rehearsal_worlds(tasks[: tasks.index(task)], config.rehearsal_of(task))


def planned_stages(config: CurriculumConfig, plan: Plan) -> list[Stage]:
    """Each stage as the runner starts it when every stage before it was mastered."""
    return [pick_expert(config, plan, planned, plan.tasks[:n]) for n, planned in enumerate(plan.stages)]


def _t_trans(config: CurriculumConfig, stage: Stage) -> int:
    """The stage's consult-expert period in steps (0 where it consults none). The expert's name stands in
    for its directory: the period does not depend on it."""
    transfer = stage_spec(config, stage, stage.expert).transfer
    return 0 if transfer is None else transfer.t_trans


def plan_dict(config: CurriculumConfig, plan: Plan) -> dict:
    """The plan (as plan.json holds it) and the stages as run: each with its ``budget``, ``t_trans`` (steps)
    and ``targets``."""
    stages = [
        {**stage_dict(s), "budget": config.budget(s.task), "t_trans": _t_trans(config, s),
         "targets": config.target_mode(s.task),
         **({"rehearsal": rehearsal_worlds(config, s.task)} if config.rehearses else {})}
        for s in planned_stages(config, plan)
    ]  # fmt: skip
    return {"plan": plan.to_dict(), "stages": stages}


def plan_table(config: CurriculumConfig, plan: Plan) -> str:
    """The stages as run, as a Markdown table: the plan's columns with T_trans in steps, each stage's budget,
    and what drives its target ships where the config says."""
    header = [*STAGE_HEADER, "T_trans", "budget", *(["targets"] if config.targets else []),
              *(["rehearsal (worlds)"] if config.rehearses else [])]  # fmt: skip
    rows = []
    for n, s in enumerate(planned_stages(config, plan), start=1):
        t_trans = f"{_t_trans(config, s):,} ({s.t_trans_fraction:.0%} of budget)" if s.path == 3 else "-"
        targets = [config.target_mode(s.task)] if config.targets else []
        worlds = rehearsal_worlds(config, s.task)
        rehearsal = [", ".join(f"{t} {k}" for t, k in worlds.items()) or "-"] if config.rehearses else []
        rows.append([*stage_cells(n, s), t_trans, f"{config.budget(s.task):,}", *targets, *rehearsal])
    return markdown_table(header, rows)
