"""`marine-zoo train`: one learner on one task into a run directory; re-run the same command to resume.

::

    marine-zoo train --task A --obs kinematics --preset cpu --steps 100000 --seed 0 --out runs/a
    marine-zoo train --task B --expert runs/a --path 3 --beta0 0.9 --t-trans 21000 --out runs/b
    marine-zoo train --task D --preset pqn --expert zoo:C --out runs/d     # a shipped policy as the expert
    marine-zoo train --task D --learning-targets 2 --share all --steps 300000 --out runs/d-ships

The run directory holds config.json (what was asked), metrics.csv (one row per episode),
checkpoint.pt (the latest state, replay included, for resuming) and final.pt (the trained agent).
``--steps`` is the total to reach, so raising it on a re-run trains on from where the run stopped (lowering
it is refused: config.json would claim fewer steps than the run holds). A re-run must have config.json's
settings, whether or not a checkpoint exists yet; a finished run whose checkpoint.pt is gone is refused, not
trained again from scratch (docs/reliability.md).

With ``--learning-targets k`` the first k target ships learn beside the own ship through the ParallelEnv
(`agents.learn_parallel`, docs/multi-agent.md): ``--share`` says which ships share a network, each ship's
episodes go to ``<agent>/metrics.csv``, final.pt holds the own ship's network (and final_targets.pt the
targets' under ``own_vs_targets``), and ``--eval-episodes`` writes the multi-ship evaluation to
evaluation-multi.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from agents import (
    SHARE_MODES,
    DQNConfig,
    evaluate_multi_with_references,
    evaluate_with_references,
    format_multi_table,
    format_table,
)
from agents.checkpoint import RESUME_NAME
from agents.dqn import resolve_device
from agents.dqn_config import PRESETS
from agents.metrics_log import read_metrics
from agents.multi import multi_ship_env
from agents.schedule import BETA0, T_TRANS_FRACTION
from agents.transfer import EXPERT_OBS, PLANNER
from curriculum.commands import (
    add_device,
    add_obs,
    add_reward,
    add_task,
    add_threads,
    checkpoint_argument,
    learner_seed,
    non_negative_int,
    non_negative_number,
    positive_int,
    positive_number,
    probability,
    success_rate,
)
from curriculum.run_spec import RunSpec, transfer_config
from curriculum.rundir import check_learner_dir, claim
from curriculum.training import Probes, Ships, train, training_env
from marine_zoo.fileio import read_json, write_json
from marine_zoo.spec import get_task


def register(subparsers) -> None:
    p = subparsers.add_parser("train", help="train a DQN learner on one task (re-run to resume)")
    add_task(p, required=True, help="the task to learn")
    add_obs(p, default="kinematics", help="observation type (default: kinematics)")
    add_reward(p, default="typical", help="reward design (default: typical)")
    p.add_argument(
        "--preset",
        default="cpu",
        choices=PRESETS,
        help="DQNConfig preset (default: cpu; batched, pqn and pqn-pixels learn from the batched env)",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a DQNConfig field, JSON value (e.g. --set learning_rate=3e-4); repeatable",
    )
    p.add_argument(
        "--steps", type=positive_int, default=100_000, help="total environment steps (default: 100000)"
    )
    p.add_argument("--seed", type=learner_seed, default=0, help="the learner's seed (default: 0)")
    p.add_argument("--out", required=True, type=Path, help="run directory")
    p.add_argument(
        "--expert",
        help=f"the expert (L-Path2/3): a run directory, checkpoint file, zoo:NAME (shipped) or {PLANNER}",
    )
    p.add_argument(
        "--path",
        type=int,
        choices=(1, 2, 3),
        help="learning path: 1 scratch, 2 copy expert, 3 copy + consult (default: 3 with --expert)",
    )
    p.add_argument(
        "--copy-layers", type=positive_int, help="copy only the expert's first n layers (default: all)"
    )
    p.add_argument(
        "--beta0", type=probability, default=BETA0, help=f"initial transfer belief (default: {BETA0:g})"
    )
    p.add_argument(
        "--t-trans",
        type=non_negative_int,
        help=f"transfer period T_trans (default: {T_TRANS_FRACTION:g} * T_expl)",
    )
    p.add_argument("--t-expl", type=non_negative_int, help="exploration period T_expl (default: preset's)")
    p.add_argument(
        "--concavity", type=positive_number, default=2.0, help="epsilon curve exponent (default: 2)"
    )
    p.add_argument(
        "--expert-obs",
        choices=EXPERT_OBS,
        help="the expert reads this observation, not the student's (--path 3 on a batched env: a kinematics "
        "expert such as zoo:D consulted by a pixel student; nothing is copied)",
    )
    p.add_argument(
        "--distill",
        type=probability,
        default=0.0,
        help="PQN: the share of the update that regresses the student's Q-values onto the expert's, "
        "falling to 0 at T_trans (the rest: the TD loss; default 0: none)",
    )
    p.add_argument(
        "--distill-margin",
        type=non_negative_number,
        default=0.0,
        help="with --distill: the margin by which the expert's greedy action must lead the student's others, "
        "in Q units (DQfD's large-margin loss; default 0: none)",
    )
    p.add_argument("--checkpoint-every", type=positive_int, default=10_000, help="steps between checkpoints")
    p.add_argument(
        "--stop-at",
        type=success_rate,
        metavar="RATE",
        help="stop once 200 greedy probe episodes (seeds 10000..) succeed at RATE, checked every 10000 steps",
    )
    p.add_argument(
        "--learning-targets",
        type=non_negative_int,
        default=0,
        metavar="K",
        help="the first K target ships learn beside the own ship (default 0: scripted traffic only)",
    )
    p.add_argument(
        "--share",
        choices=SHARE_MODES,
        help="with --learning-targets: 'all' ships share one network (default), or 'own_vs_targets'",
    )
    p.add_argument(
        "--eval-episodes",
        type=non_negative_int,
        default=0,
        metavar="N",
        help="evaluate the final policy on seeds 0..N-1 beside the references (default 0: do not)",
    )
    add_device(p)
    add_threads(p, help="torch CPU threads (default: torch's choice)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--rerun",
        action="store_true",
        help="write recording.rrd in the run directory: curves, one episode in 100, an evaluation episode",
    )
    p.set_defaults(func=run)  # fmt: skip


def dqn_config(args: argparse.Namespace) -> DQNConfig:
    changes = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set takes KEY=VALUE, got {item!r}")
        try:
            changes[key] = json.loads(value)
        except json.JSONDecodeError:
            changes[key] = value  # a bare string such as two_networks
    return DQNConfig.preset(args.preset).replace(**changes)


def run_spec(args: argparse.Namespace) -> RunSpec:
    """The run the flags ask for (T_trans: ``--t-trans`` steps, else `T_TRANS_FRACTION` of the exploration
    period)."""
    dqn = dqn_config(args)
    path = args.path or (3 if args.expert else 1)
    if args.expert not in (None, PLANNER):  # refused now, not after the env and learner are built
        checkpoint_argument(args.expert, "--expert", others=(PLANNER,))
    # Eq. 11's periods and the copied layers would be dropped without a word where they do not apply, and
    # T_expl stretched over a T_trans longer than it: refuse them, so that config.json is what was asked
    for flag, given, needs in (("--t-trans", args.t_trans, 3), ("--t-expl", args.t_expl, 3),
                               ("--copy-layers", args.copy_layers, 2)):  # fmt: skip
        if given is not None and path < needs:
            raise ValueError(f"{flag} is used by --path {needs}{' or 3' if needs == 2 else ''} only "
                             f"(this run is --path {path})")  # fmt: skip
    if args.t_trans is not None and args.t_expl is not None and args.t_expl < args.t_trans:
        raise ValueError(f"--t-expl {args.t_expl} is shorter than --t-trans {args.t_trans}: the exploration "
                         "period must cover the transfer period (T_expl >= T_trans)")  # fmt: skip
    transfer = transfer_config(
        path, args.expert, dqn, args.steps,
        beta0=args.beta0, t_trans_fraction=T_TRANS_FRACTION, t_trans_base="exploration",
        t_trans=args.t_trans, t_expl=args.t_expl, copy_layers=args.copy_layers, concavity=args.concavity,
        expert_obs=args.expert_obs, distill=args.distill, distill_margin=args.distill_margin,
    )  # fmt: skip
    return RunSpec(args.task, args.steps, args.seed, obs_type=args.obs, reward=args.reward, dqn=dqn,
                   transfer=transfer)  # fmt: skip


def ships(args: argparse.Namespace) -> Ships | None:
    """The multi-ship settings the flags ask for (config.json records them): None for the own ship alone."""
    k, share, n = args.learning_targets, args.share, get_task(args.task).n_targets
    if k > n:
        raise ValueError(f"--learning-targets {k}: task {args.task!r} has {n} target ships; allowed: 0..{n}")
    if k == 0:
        if share is not None:
            raise ValueError(f"--share {share!r} needs --learning-targets >= 1: no other ship learns")
        return None
    refused = {"--rerun": args.rerun, f"--expert {PLANNER}": args.expert == PLANNER}
    for flag, given in refused.items():
        if given:  # each plays one ship among scripted traffic
            raise ValueError(f"{flag} is for a single-ship run; it does not combine with --learning-targets")
    return Ships(k, share or "all")


def run(args: argparse.Namespace) -> int:
    spec = run_spec(args)
    multi = ships(args)  # a bad --learning-targets or --share fails here, before --out is touched
    training_env(spec, multi).close()  # and so do a bad --obs or --reward
    resolve_device(args.device)  # and a --device this machine does not have
    with claim(args.out, "train") as out:
        if args.threads is not None:
            torch.set_num_threads(args.threads)
        check_same_run(out, spec, multi)
        if multi is not None:
            return _train_ships(args, out, spec, multi)
        return _train(args, out, spec)


def check_same_run(out: Path, spec: RunSpec, multi: Ships | None) -> None:
    """Refuse to train into ``out`` unless it is empty or holds this run: a run's settings are its
    config.json (written before training starts), compared whether or not a checkpoint exists yet, so a run
    killed before its first checkpoint is not replaced by another either. Its budget may be raised (it
    trains on), never lowered: config.json would claim fewer steps than the run holds. Its learner's files
    must resume as this run (`curriculum.rundir.check_learner_dir`)."""
    config = out / "config.json"
    if config.exists():  # claim() has refused a config.json of another kind of run
        previous = read_json(config, "train config")
        mine = {"learning_targets": multi.learning_targets, "share": multi.share} if multi else {}
        changed = spec.differences(previous) + [
            k for k in ("learning_targets", "share") if previous.get(k) != mine.get(k)
        ]
        if changed:
            raise ValueError(f"{out} holds a run with other settings ({', '.join(changed)}); "
                             "re-run with the same ones to resume, or choose a new --out")  # fmt: skip
        steps = previous.get("steps")
        if isinstance(steps, int) and spec.steps < steps:
            raise ValueError(f"--steps {spec.steps} is below the {steps} steps of the run in {out} (its "
                             f"config.json): a run's budget can be raised, not lowered; give --steps >= "
                             f"{steps} to resume, or choose a new --out")  # fmt: skip
    check_learner_dir(out)
    if not (out / RESUME_NAME).is_file() and (out / "metrics.csv").is_file():
        print(f"{out} has no {RESUME_NAME} yet (killed before its first): training from step 0", flush=True)


def _train(args: argparse.Namespace, out: Path, spec: RunSpec) -> int:
    hooks = None
    if args.rerun:
        from agents.training_recording import RunRecorder

        hooks = RunRecorder(out, spec.make_env())
    probes = Probes(args.stop_at) if args.stop_at is not None else None
    agent, _, probe = train(spec, out, probes=probes, hooks=hooks, config_json=spec.to_dict(),
                            progress=not args.no_progress, checkpoint_every=args.checkpoint_every,
                            device=args.device, verbose=True)  # fmt: skip
    if hooks is not None:
        hooks.record_evaluation(agent, spec.make_env(), seed=0, label=f"evaluation {args.task}")
        hooks.close()
    if probe is not None and probe.mastered_at is not None:
        print(f"mastered: probe success {probe.history[-1][1]:.0%} at step {probe.mastered_at:,}")
    rows = read_metrics(out / "metrics.csv")[-100:]
    success = sum(int(r["success"]) for r in rows) / max(len(rows), 1)
    print(f"{out}: {agent.step:,} steps, {agent.episode:,} episodes, success over the last {len(rows)} "
          f"episodes {success:.0%}, {agent.train_seconds:.0f} s; evaluate with: "
          f"marine-zoo evaluate {out}")  # fmt: skip
    if args.eval_episodes:
        results = evaluate_with_references(agent, spec.make_env(), args.eval_episodes, seed=0)
        print(format_table(results))
        write_json(out / "evaluation.json", {"task": spec.task, "obs": spec.obs_type,
                                             **{k: r.to_dict() for k, r in results.items()}})  # fmt: skip
    return 0


def _train_ships(args: argparse.Namespace, out: Path, spec: RunSpec, ships: Ships) -> int:
    """The own ship and ``ships.learning_targets`` targets learning together (`agents.ParallelLearner`)."""
    config = {**spec.to_dict(), "learning_targets": ships.learning_targets, "share": ships.share}
    probes = Probes(args.stop_at) if args.stop_at is not None else None
    own, _, _ = train(spec, out, ships=ships, probes=probes, config_json=config,
                      progress=not args.no_progress, checkpoint_every=args.checkpoint_every,
                      device=args.device, verbose=True)  # fmt: skip
    learner = own.learner
    rows = {a: {int(r["episode"]): int(r["success"]) for r in read_metrics(out / a / "metrics.csv")}
            for a in learner.agents}  # fmt: skip
    episodes = sorted(set.intersection(*(set(r) for r in rows.values())))[-100:]
    per_ship = ", ".join(
        f"{a} {sum(r[e] for e in episodes) / max(len(episodes), 1):.0%}" for a, r in rows.items()
    )
    every = sum(all(r[e] for r in rows.values()) for e in episodes) / max(len(episodes), 1)
    print(f"{out}: {learner.step:,} steps, {learner.episode:,} episodes; over the last {len(episodes)}: "
          f"every ship at its goal {every:.0%} ({per_ship}); {learner.train_seconds:.0f} s")  # fmt: skip
    if args.eval_episodes:
        env = multi_ship_env(spec.task, ships.learning_targets, **spec.env_kwargs())
        scripted = multi_ship_env(spec.task, 0, **spec.env_kwargs())
        results = evaluate_multi_with_references(learner, env, args.eval_episodes, seed=0,
                                                 scripted_env=scripted)  # fmt: skip
        print(format_multi_table(results))
        write_json(out / "evaluation-multi.json", {"task": spec.task, "obs": spec.obs_type,
                   "learning_targets": ships.learning_targets, "share": ships.share,
                   **{k: r.to_dict() for k, r in results.items()}})  # fmt: skip
    return 0
