"""The curriculum runner: executes a plan stage by stage into a run directory. Re-running resumes.

For each stage, in the plan's order: pick the expert among the tasks mastered so far (the plan's choice
when it was mastered, else the next best, else scratch), train the student for the stage's budget,
evaluate it beside the ``random``, ``straight`` and ``planner`` references on fixed seeds, and mark it
mastered at the success threshold. A stage that is not mastered is never used as an expert. A stage
killed midway continues from its last checkpoint; finished stages are skipped.

A stage's target ships (config ``targets``) are the task's scripted traffic, or learning agents: driven
by the student itself (``"self"``: every ship learns with one shared network, `agents.ParallelLearner`)
or by an earlier stage's frozen final policy (``"expert:<task>"``: the own ship learns alone among them).
Such a stage is still judged as every stage is (the own ship among the task's scripted traffic, so that
it can teach the later stages); its multi-ship evaluation (`agents.evaluate_multi_with_references`) goes
beside it into evaluation-multi.json, the stage's record and the summary.

Retention (config ``retention``, on by default): once a stage is judged, its final policy plays every
earlier stage's task again under the same protocol (`measure_retention`), and the stage is marked done with
that record in one write of state.json. A stage killed between its evaluation and that write resumes with
the retention alone: it is not trained or evaluated again. Rehearsal (config ``rehearsal``, off by default)
trains a later stage on a batch some of whose worlds run the earlier stages' tasks
(`curriculum.run_plan.rehearsal_worlds`); it is still probed, judged and measured on its own task.
"""

from __future__ import annotations

import time
from contextlib import closing
from pathlib import Path

from agents import (
    DQNAgent,
    evaluate,
    evaluate_multi_with_references,
    evaluate_with_references,
    format_multi_table,
    format_table,
)
from agents.checkpoint import FINAL_NAME
from agents.checkpoint import load as load_checkpoint
from agents.metrics_log import clock, read_metrics
from agents.multi import OWN, multi_ship_env
from agents.transfer import PLANNER
from agents.transfer_metrics import curve_from_metrics, transfer_report
from curriculum import run_spec, training
from curriculum.config import EXPERT_PREFIX, SCRIPTED, SELF, CurriculumConfig
from curriculum.manager import PATHS, Plan, Stage, markdown_table
from curriculum.run_plan import make_plan, pick_expert, plan_table, rehearsal_worlds, stage_spec
from curriculum.rundir import (
    RunDir,
    check_learner_dir,
    claim,
    forgotten,
    is_judged,
    retention_cell,
    retention_row,
    stage_dict,
)
from curriculum.training import NoHooks, OwnShip, Probes, Ships, Trained
from marine_zoo.spec import get_task


def stage_env(config: CurriculumConfig, task: str):
    """The own-ship env of ``task`` with the curriculum's settings."""
    return run_spec.make_env(task, **config.env_kwargs())


def target_driver(config: CurriculumConfig, task: str, stages: Path):
    """The frozen policy driving ``task``'s target ships under ``"expert:<task>"`` (from ``stages``, the
    run's stage directories), else None."""
    mode = config.target_mode(task)
    if not mode.startswith(EXPERT_PREFIX):
        return None
    source = stages / mode[len(EXPERT_PREFIX) :] / FINAL_NAME
    if not source.is_file():
        raise ValueError(f"targets.{task} = {mode!r}, but that stage has no final policy yet ({source})")
    return DQNAgent.load(source, device="cpu")


def train(config: CurriculumConfig, stage: Stage, out: Path, expert_dir: Path | None, progress: bool,
          hooks) -> Trained:  # fmt: skip
    """Train (or resume) a stage into ``out`` for its budget (`curriculum.training.train`). A self-play
    stage's ships all learn with one shared network; its probes, as every stage's, play the own ship among
    the task's scripted traffic."""
    ships, driver = stage_ships(config, stage.task, out.parent)
    return training.train(
        stage_spec(config, stage, expert_dir), out,
        ships=ships,
        target_policy=driver,
        probes=Probes(config.stop_at or None, config.probe_every, config.probe_episodes),
        hooks=hooks if ships is None else None,
        progress=progress,
        checkpoint_every=config.checkpoint_every,
    )  # fmt: skip


def stage_ships(config: CurriculumConfig, task: str, stages: Path | None):
    """(ships, target_policy) for `curriculum.training.train`: every ship learning (``"self"``), the target
    ships driven by an earlier stage's final policy in ``stages`` (``"expert:<task>"``; None: a stand-in
    that checks the env can be built), or neither (scripted traffic)."""
    mode = config.target_mode(task)
    if mode == SELF:
        return Ships(get_task(task).n_targets, "all"), None
    if mode == SCRIPTED:
        return None, None
    return None, (target_driver(config, task, stages) if stages is not None else lambda obs: 0)


def evaluate_ships(config: CurriculumConfig, task: str, agent, out: Path, rundir: RunDir) -> dict | None:
    """A stage with learning targets: every ship in the multi-ship evaluation, beside every ship sailing
    straight, on the config's seeds; writes evaluation-multi.json and returns it (None for scripted)."""
    mode = config.target_mode(task)
    if mode == SCRIPTED:
        return None
    par = multi_ship_env(task, get_task(task).n_targets, **config.env_kwargs())
    policy = agent.learner if isinstance(agent, OwnShip) else agent
    driver = target_driver(config, task, out.parent)
    if driver is not None:
        policy = {a: agent if a == OWN else driver for a in par.possible_agents}
    results = evaluate_multi_with_references(policy, par, config.eval_episodes, config.eval_seed)
    data = {"targets": mode, **{name: r.to_dict() for name, r in results.items()}}
    rundir.write_json(out / "evaluation-multi.json", data)
    print(format_multi_table(results), flush=True)
    return data


def evaluate_stage(config: CurriculumConfig, env, agent, out: Path, rundir: RunDir) -> dict:
    """Evaluate on the stage's ``env`` beside the references on the config's fixed seeds; write
    evaluation.json; return it."""
    results = evaluate_with_references(agent, env, config.eval_episodes, config.eval_seed)
    data = {name: r.to_dict() for name, r in results.items()}
    rundir.write_json(out / "evaluation.json", data)
    print(format_table(results), flush=True)
    return data


def measure_retention(config: CurriculumConfig, final: Path, earlier: dict[str, dict]) -> dict:
    """The policy in ``final`` (a stage's final.pt) on each task of ``earlier`` (task -> its stage's record,
    in the plan's order), with the evaluation protocol of every stage (greedy, `eval_episodes` from
    `eval_seed`, the own ship among the task's scripted traffic): ``{task: {"success": estimate, "drop":
    that task's own-stage success minus this one}}``, or ``{task: {"skipped": why}}`` for a task whose
    spaces the policy does not fit. The policy is read from final.pt, not taken from memory, so that a
    stage resumed only for its retention measures exactly what an uninterrupted one does. The drop is
    rounded to 9 decimals: float noise must not push an exact 0.05 over `RETENTION_DROP`."""
    policy = DQNAgent.load(final, device="cpu")
    retention = {}
    for task, record in earlier.items():
        with closing(stage_env(config, task)) as env:
            try:
                policy.check_env(env)
            except ValueError as e:
                retention[task] = {"skipped": str(e)}
                continue
            success = evaluate(policy, env, config.eval_episodes, config.eval_seed).to_dict()["success_rate"]
        own = record["evaluation"]["agent"]["success_rate"]["value"]
        retention[task] = {"success": success, "drop": round(own - success["value"], 9)}
    return retention


def _expert_source(rundir: RunDir, stage: Stage) -> Path | str | None:
    if stage.expert == PLANNER:
        return PLANNER
    return rundir.stage_dir(stage.expert) if stage.expert else None


def run(config: CurriculumConfig, out: str | Path, progress: bool = True, rerun: bool = False) -> dict:
    """Run (or resume) the curriculum into ``out``; returns the summary dict (also in summary.json).

    ``out`` is held for the run (`curriculum.rundir.claim`): a directory of another kind of run, or one
    another process is running in, is refused before anything is written. ``rerun`` records the run
    into ``out/recording.rrd`` (`agents.training_recording.RunRecorder`).
    """
    plan = make_plan(config)
    check_stages(config, plan)
    with claim(out, "curriculum"):
        return _run(config, plan, RunDir(out), progress, rerun)


def check_stages(config: CurriculumConfig, plan) -> None:
    """Build what every stage may train, once, before the run directory is touched: so that a value the
    config implies fails now, and not after the stages before it trained. Each stage's run spec with every
    expert the runner may pick for it (the plan's, any earlier task when stages go unmastered, none, the
    planner override), and each stage's training env (the batched env for pqn, the ships' env for
    learning targets)."""
    check_targets(config, plan)
    for n, planned in enumerate(plan.stages):
        earlier = [s.task for s in plan.stages[:n]]
        choices = [plan.expert_for(planned.task, []), *(plan.expert_for(planned.task, [t]) for t in earlier),
                   pick_expert(config, plan, planned, earlier)]  # fmt: skip
        for stage in choices:
            source = None if stage.expert is None else PLANNER if stage.expert == PLANNER else "expert"
            try:
                spec = stage_spec(config, stage, source)
            except (TypeError, ValueError) as e:
                raise ValueError(f"stage {stage.task} (expert {stage.expert or 'none'}): {e}") from None
        try:
            training.training_env(spec, *stage_ships(config, planned.task, None)).close()
        except (TypeError, ValueError) as e:
            raise ValueError(f"stage {planned.task}: {e}") from None


def check_targets(config: CurriculumConfig, plan) -> None:
    """An ``"expert:<task>"`` stage needs that task's stage trained before it, in the plan's order."""
    order = list(plan.tasks)
    for task, mode in config.targets.items():
        driver = mode[len(EXPERT_PREFIX) :] if mode.startswith(EXPERT_PREFIX) else None
        if driver is not None and order.index(driver) > order.index(task):
            before = [f"{EXPERT_PREFIX}{t}" for t in order[: order.index(task)]]
            raise ValueError(
                f"targets.{task} = {mode!r}, but the plan ({' -> '.join(order)}) trains {driver} after "
                f"{task}; allowed: {', '.join(map(repr, (SCRIPTED, SELF, *before)))}"
            )


def _run(config: CurriculumConfig, plan: Plan, rundir: RunDir, progress: bool, rerun: bool) -> dict:
    rundir.start(config, plan)
    state = rundir.state()
    _check_stage_dirs(config, rundir, state)  # before anything is written: the recording, a stage's files
    hooks = _hooks(config, rundir, rerun)
    print(f"Curriculum into {rundir.path}\n\n{plan_table(config, plan)}\n", flush=True)
    eta = _Eta(config, plan, state)
    try:
        for n, planned in enumerate(plan.stages, start=1):
            prefix, task = f"[{n}/{len(plan.stages)}] ", planned.task
            record = state.get(task, {})
            if record.get("done"):
                print(f"{prefix}{task}: done, skipped", flush=True)
                continue
            if is_judged(record):
                print(f"{prefix}{task}: trained and evaluated before, its retention is left", flush=True)
                trained = 0
            else:
                record, trained = _train_stage(config, plan, rundir, state, planned, n, progress, hooks)
            success = record["evaluation"]["agent"]["success_rate"]["value"]
            verdict = "mastered" if record["mastered"] else f"NOT mastered (threshold {config.threshold:g})"
            print(f"{prefix}{task}: success {success:.3f}, {verdict}", flush=True)
            _complete_stage(config, plan, rundir, state, task, prefix)
            print(f"{prefix}{task}: {eta.stage_done(config.budget(task), trained)}\n", flush=True)
    finally:
        hooks.close()
    return _summarize(config, plan, rundir, state)


def _train_stage(config: CurriculumConfig, plan: Plan, rundir: RunDir, state: dict, planned: Stage, n: int,
                 progress: bool, hooks) -> tuple[dict, int]:  # fmt: skip
    """Start (or resume) the ``n``-th stage, train and judge it, and write its record to state.json, not yet
    done: its retention is still to come. Returns the record and the steps trained here."""
    stage = _start_stage(config, plan, rundir, state, planned)
    how = f"{_describe_expert(stage)}{PATHS[stage.path]}"
    print(f"[{n}/{len(plan.stages)}] {stage.task}: {how}, {config.budget(stage.task):,} steps"
          f"{_describe_targets(config, stage.task)}{_describe_rehearsal(config, stage.task)}",
          flush=True)  # fmt: skip
    offset = sum(config.budget(t) for t in plan.tasks[: n - 1])  # stages share one global_step axis
    hooks.stage(f"stage {n}: {stage.task}, {how}", step_offset=offset)
    record, trained = _train_and_judge(config, stage, rundir, progress, hooks)
    state[stage.task] = record
    rundir.write_state(state)
    success = record["evaluation"]["agent"]["success_rate"]["value"]
    hooks.event("evaluation", f"{stage.task}: success {success:.3f} over {config.eval_episodes} episodes")
    if record["mastered"]:
        hooks.event("promotion", f"{stage.task} mastered: it may teach the later stages")
    return record, trained


def _complete_stage(config: CurriculumConfig, plan: Plan, rundir: RunDir, state: dict, task: str,
                    prefix: str) -> None:  # fmt: skip
    """Measure a judged stage's retention of the earlier stages' tasks (``config.retention``) and mark it
    done, both in one atomic write of state.json: a kill before it leaves the stage judged, and the re-run
    measures the retention again from its final.pt."""
    record = state[task]
    if config.retention:
        earlier = {t: state[t] for t in plan.tasks[: plan.tasks.index(task)]}
        record["retention"] = measure_retention(config, rundir.stage_dir(task) / FINAL_NAME, earlier)
        retention = record["retention"]
        if earlier:
            print(f"{prefix}{task}: retention {retention_cell(retention_row(retention))}", flush=True)
        for lost in forgotten(retention):
            drop = retention[lost]["drop"]
            print(f"{prefix}{task}: FORGOTTEN {lost}: {drop:.3f} below its own stage's success", flush=True)
    record["done"] = True
    rundir.write_state(state)


def _hooks(config: CurriculumConfig, rundir: RunDir, rerun: bool):
    """What records the run: `agents.training_recording.RunRecorder` with ``rerun``, else nothing."""
    if not rerun:
        return NoHooks()
    from agents.training_recording import RunRecorder  # rerun only when asked for

    return RunRecorder(rundir.path, stage_env(config, config.tasks[0]))  # its obs type picks the layout


def _start_stage(config: CurriculumConfig, plan: Plan, rundir: RunDir, state: dict, planned: Stage) -> Stage:
    """The stage as it trains, marked started in state.json. A stage picks its expert once, when it
    starts, among the tasks mastered so far; a resumed stage keeps that choice."""
    record = state.get(planned.task, {})
    mastered = [t for t, r in state.items() if r.get("done") and r["mastered"]]
    if "stage" in record:
        stage = Stage.from_dict(record["stage"])
    else:
        stage = pick_expert(config, plan, planned, mastered)
    state[stage.task] = {"stage": stage_dict(stage), "done": False}
    rundir.write_state(state)
    return stage


def _train_and_judge(config: CurriculumConfig, stage: Stage, rundir: RunDir, progress: bool,
                     hooks) -> tuple[dict, int]:  # fmt: skip
    """Train the stage, evaluate it (and its ships, and its scratch baseline where the config asks), and
    record an evaluation episode: its record for state.json (judged, not yet done), and the steps trained
    here."""
    stage_dir = rundir.stage_dir(stage.task)
    agent, trained, probe = train(config, stage, stage_dir, _expert_source(rundir, stage), progress, hooks)
    t_judge = time.monotonic()
    with closing(stage_env(config, stage.task)) as env:
        evaluation = evaluate_stage(config, env, agent, stage_dir, rundir)
        ships = evaluate_ships(config, stage.task, agent, stage_dir, rundir)
        hooks.record_evaluation(agent, env, seed=config.eval_seed, label=f"evaluation {stage.task}")
    record = {
        "stage": stage_dict(stage),
        "done": False,  # until its retention is measured (`_complete_stage`)
        "mastered": evaluation["agent"]["success_rate"]["value"] >= config.threshold,
        "steps": agent.step,
        # its learning over every resume (the checkpoints carry it), then this process's evaluations
        "wall_s": round(agent.train_seconds + time.monotonic() - t_judge, 1),
        "evaluation": evaluation,
        "probes": probe.history,
        "collapse": probe.collapse,
    }
    if ships is not None:
        record["multi_evaluation"] = ships
    if config.scratch_baseline and stage.expert:
        record["baseline"] = _baseline(config, stage, rundir, progress, hooks)
    return record, trained


class _Eta:
    """The run's elapsed time and ETA: the steps trained in this process give the rate, the budgets of the
    stages not yet done what is left."""

    def __init__(self, config: CurriculumConfig, plan: Plan, state: dict) -> None:
        self.started = time.monotonic()
        self.total = sum(config.budget(t) for t in plan.tasks)
        self.done = sum(config.budget(t) for t in plan.tasks if state.get(t, {}).get("done"))
        self.trained = 0

    def stage_done(self, budget: int, trained: int) -> str:
        """A stage of ``budget`` steps is done, ``trained`` of them here: the elapsed time and the ETA."""
        self.done += budget
        self.trained += trained
        elapsed = time.monotonic() - self.started
        eta = elapsed / max(self.trained, 1) * (self.total - self.done)
        return f"elapsed {clock(elapsed)}, ETA {clock(eta)}"


def _summarize(config: CurriculumConfig, plan: Plan, rundir: RunDir, state: dict) -> dict:
    """Write summary.json and summary.md (with the ships' table where targets learn), print it."""
    summary = rundir.write_summary(plan, state, config)
    text = rundir.summary_markdown(summary)
    if config.targets:
        text = _summary_with_ships(rundir, summary, state)
    print(text, flush=True)
    return summary


def _check_stage_dirs(config: CurriculumConfig, rundir: RunDir, state: dict) -> None:
    """Before a re-run writes anything: a stage that state.json marks done, or trained and evaluated (its
    retention still to measure), must still hold its final policy, readable (later stages learn from it, its
    retention is measured from it; a finished run must not report a stage it no longer has), and its
    metrics; its evaluation.json, a copy of its record in state.json, is written again from there when it
    is missing or damaged. Any other stage directory must resume as the same run
    (`curriculum.rundir.check_learner_dir`). A judged stage's checkpoint.pt is not read again."""
    for task in config.tasks:
        record = state.get(task, {})
        for baseline in (False, True):
            folder = rundir.stage_dir(task, baseline)
            judged = is_judged(record) and (not baseline or "baseline" in record)
            if not judged:
                if folder.is_dir():
                    check_learner_dir(folder)
                continue
            final = folder / FINAL_NAME
            if not final.is_file():
                marks = "done" if record["done"] else "trained and evaluated"
                state_json = str(rundir.path / "state.json")
                raise ValueError(f"{state_json!r} marks stage {folder.name} {marks}, but {str(final)!r} is "
                                 "missing: restore it, or use a new --out")  # fmt: skip
            finished = load_checkpoint(final).counters.episode  # a damaged file is named
            metrics = _metrics_dir(config, task, folder) / "metrics.csv"
            episodes = [r.get("episode") for r in read_metrics(metrics)]  # a missing or damaged file: named
            if config.target_mode(task) == SELF:  # one learner for every ship: it counts all their episodes
                finished = len(episodes)
            if episodes != [str(i) for i in range(finished)]:
                raise ValueError(f"{str(metrics)!r} is damaged: it does not hold the stage's {finished} "
                                 f"episodes ({FINAL_NAME}'s) in order; restore it")  # fmt: skip
            copies = {"evaluation.json": (record["baseline"] if baseline else record)["evaluation"]}
            if not baseline and "multi_evaluation" in record:
                copies["evaluation-multi.json"] = record["multi_evaluation"]
            for name, data in copies.items():
                try:
                    same = rundir.read_json(folder / name) == data
                except (OSError, ValueError):
                    same = False
                if not same:
                    rundir.write_json(folder / name, data)


def _summary_with_ships(rundir: RunDir, summary: dict, state: dict) -> str:
    """Add each stage's target mode and multi-ship figures to summary.json's rows and a table of them to
    summary.md; returns summary.md's text."""
    rows = []
    for row in summary["stages"]:
        ships = state[row["task"]].get("multi_evaluation")
        row["targets"] = ships["targets"] if ships else SCRIPTED
        if ships:
            agent, straight = ships["agent"], ships["straight"]
            row.update(
                per_ship_success=agent["per_ship_success"]["value"],
                all_ships_success=agent["all_ships_success"]["value"],
                ship_collision_rate=agent["ship_collision_rate"]["value"],
                straight_all_ships_success=straight["all_ships_success"]["value"],
            )
            rows.append([
                row["task"], row["targets"], _estimate(agent["per_ship_success"]),
                _estimate(agent["all_ships_success"]), f"{row['ship_collision_rate']:.3f}",
                f"{straight['per_ship_success']['value']:.3f}", f"{row['straight_all_ships_success']:.3f}",
            ])  # fmt: skip
    rundir.write_json(rundir.path / "summary.json", summary)
    text = rundir.summary_markdown(summary)
    if rows:
        header = ["task", "targets", "per-ship success", "all ships success", "ship-ship collision",
                  "straight per-ship", "straight all ships"]  # fmt: skip
        note = "Every ship of the task in the same evaluation episodes (95% intervals; docs/multi-agent.md)."
        text += f"\n## Stages with learning targets\n\n{markdown_table(header, rows)}\n\n{note}\n"
    rundir.write_text(rundir.path / "summary.md", text)
    return text


def _estimate(e: dict) -> str:
    return f"{e['value']:.3f} [{e['lo']:.3f}, {e['hi']:.3f}]"


def _baseline(config: CurriculumConfig, stage: Stage, rundir: RunDir, progress: bool, hooks) -> dict:
    """Train the stage's task from scratch on the same budget and seed; compare the learning curves."""
    scratch = Stage(stage.task, None, None, 1, 0.0, 0.0, stage.complexity, stage.features)
    out = rundir.stage_dir(stage.task, baseline=True)
    if not (out / "evaluation.json").is_file():
        agent, _, _ = train(config, scratch, out, None, progress, NoHooks())
        with closing(stage_env(config, stage.task)) as env:
            evaluate_stage(config, env, agent, out, rundir)
    evaluation = rundir.read_json(out / "evaluation.json")
    report = transfer_report(
        [curve_from_metrics(_metrics_dir(config, stage.task, rundir.stage_dir(stage.task)))],
        [curve_from_metrics(_metrics_dir(config, stage.task, out))],
        threshold=config.threshold,
    )
    return {"evaluation": evaluation, "transfer": report.to_dict()}


def _describe_targets(config: CurriculumConfig, task: str) -> str:
    mode = config.target_mode(task)
    if mode == SCRIPTED:
        return ""
    return ", target ships driven by the student" if mode == SELF else f", target ships driven by {mode}"


def _describe_rehearsal(config: CurriculumConfig, task: str) -> str:
    worlds = rehearsal_worlds(config, task)
    if not worlds:
        return ""
    return ", rehearsing " + ", ".join(f"{t} in {k} worlds" for t, k in worlds.items())


def _metrics_dir(config: CurriculumConfig, task: str, stage_dir: Path) -> Path:
    """Where a stage's own-ship metrics.csv is: a self-play stage writes one per ship, under <agent>/."""
    return stage_dir / OWN if config.target_mode(task) == SELF else stage_dir


def _describe_expert(stage: Stage) -> str:
    if stage.expert is None:
        return ""
    if stage.similarity is None:
        return f"expert {stage.expert} (consult only), "
    return f"expert {stage.expert} (similarity {stage.similarity:.3f}), "
