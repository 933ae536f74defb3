"""One way to train a run spec: `train` is what ``marine-zoo train``, every curriculum stage (self-play and
expert-driven traffic included) and every sweep trial call.

::

    trained = train(spec, out)                               # a new run, or resumed from out/checkpoint.pt
    trained = train(spec, out, ships=Ships(2, "all"))       # 2 target ships learn beside the own ship
    trained = train(spec, out, probes=Probes(stop_at=0.95)) # greedy probes; stop once mastered
    trained.agent.predict(obs)                              # the own ship's policy, whatever learned it

The learner is the one the spec's `DQNConfig` names: a `DQNAgent` on the own-ship env, on the batched env
(``pqn`` and a ``batched`` DQN), among target ships driven by a frozen policy (``target_policy``), or an
`agents.ParallelLearner` when target ships learn too (``ships``). Whatever it is, a run directory holds
metrics.csv, checkpoint.pt (to resume) and final.pt (the own ship's network), and probes go to probes.csv.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from agents import DQNAgent, ParallelLearner
from agents.checkpoint import FINAL_NAME, RESUME_NAME
from agents.dqn import chain_callbacks
from agents.metrics_log import check_metrics
from agents.multi import OWN, multi_ship_env
from agents.probes import PROBES_NAME, StopWhenMastered
from curriculum import run_spec
from curriculum.run_spec import RunSpec
from marine_zoo.fileio import write_json
from marine_zoo.spec import get_task


@dataclass(frozen=True)
class Ships:
    """Target ships that learn beside the own ship: the first ``learning_targets`` of the task's, sharing
    networks as ``share`` says (`agents.SHARE_MODES`)."""

    learning_targets: int
    share: str = "all"


@dataclass(frozen=True)
class Probes:
    """Greedy probes of the own ship among the task's scripted traffic every ``every`` steps
    (`agents.probes.StopWhenMastered`); training stops at ``stop_at`` (None: probes are only recorded)."""

    stop_at: float | None = None
    every: int = 10_000
    episodes: int = 200


class Trained(NamedTuple):
    agent: DQNAgent | OwnShip  #: the own ship's policy (what probes and evaluations play)
    steps: int  #: the steps trained by this call (0 when the run had already reached its budget)
    probe: StopWhenMastered | None


class OwnShip:
    """The own ship's policy in an `agents.ParallelLearner`, read as a single agent: its ``predict`` and
    ``predict_batch``, and the run's env step (a probe's clock)."""

    def __init__(self, learner: ParallelLearner) -> None:
        self.learner = learner

    @property
    def step(self) -> int:
        return self.learner.step

    @property
    def train_seconds(self) -> float:
        return self.learner.train_seconds

    def predict(self, obs, deterministic: bool = True) -> int:
        return self.learner.learners[OWN].predict(obs, deterministic)

    def predict_batch(self, observations, envs=None) -> list[int]:  # batched probes and evaluations
        return self.learner.learners[OWN].predict_batch(observations, envs)


class NoHooks:
    """What training and the curriculum runner call around a run, doing nothing.
    `agents.training_recording.RunRecorder` (``--rerun``) has the same methods and records the curves, sampled
    episodes and stage events."""

    callback = None  # learn()'s per-episode callback

    def training_env(self, env, agent):
        return env

    def stage(self, text: str, step_offset: int | None = None) -> None:
        pass

    def event(self, kind: str, text: str) -> None:
        pass

    def record_evaluation(self, policy, env, seed: int = 0, label: str = "evaluation") -> str:
        return ""

    def close(self) -> None:
        pass


def training_env(spec: RunSpec, ships: Ships | None = None, target_policy=None):
    """The env ``spec``'s learner trains in: the own-ship env, the batched env (``dqn.learns_batched``),
    the own ship alone among target ships driven by ``target_policy``, or the multi-ship ParallelEnv
    (``ships``)."""
    if ships is not None and target_policy is not None:
        raise ValueError("learning target ships (ships) and driven ones (target_policy) exclude each other")
    if ships is None and target_policy is None:
        return spec.make_training_env()
    if spec.dqn.learns_batched:
        raise ValueError(f"target ships that learn or are driven by a policy need a DQN on one env (preset "
                         f"cpu or paper), not algo={spec.dqn.algo!r} batched={spec.dqn.batched}: the batched "
                         "env runs scripted traffic only")  # fmt: skip
    if ships is not None:
        return multi_ship_env(spec.task, ships.learning_targets, **spec.env_kwargs())
    n = get_task(spec.task).n_targets
    return run_spec.make_env(spec.task, **spec.env_kwargs(), learning_targets=n, target_policy=target_policy)


def train(
    spec: RunSpec,
    out: str | Path,
    *,
    ships: Ships | None = None,
    target_policy=None,
    probes: Probes | None = None,
    hooks=None,
    config_json: dict | None = None,
    progress: bool = False,
    checkpoint_every: int | None = None,
    device: str = "cpu",
    verbose: bool = False,
) -> Trained:
    """Train (or resume) ``spec`` into ``out`` up to ``spec.steps``; save final.pt and return the policy.

    A run resumes from out/checkpoint.pt when there is one; its metrics.csv must hold every episode the
    checkpoint counts (else a one-line error names it, before anything is written). ``config_json`` is
    written to out/config.json once those checks pass; ``verbose`` prints a line when a run resumes.
    ``hooks`` (`NoHooks`' methods) wrap the training env and get every episode's row; recording hooks
    serve single-learner runs only.
    """
    out = Path(out)
    hooks = hooks or NoHooks()
    env = training_env(spec, ships, target_policy)
    if ships is None:
        learner = spec.learner(out, env, device)
        check_metrics(out, learner.step, learner.episode)
        policy = learner
        env = hooks.training_env(env, learner)
    else:
        if hooks.callback is not None:
            raise ValueError("recording (--rerun) records one learner, not target ships learning beside it")
        if (out / RESUME_NAME).is_file():
            learner = ParallelLearner.load(out / RESUME_NAME, env, device)
        else:
            learner = ParallelLearner.create(env, ships.share, spec.dqn, spec.seed, device, spec.transfer)
        policy = OwnShip(learner)
    if config_json is not None:
        write_json(out / "config.json", config_json)
    start = learner.step
    if verbose and start:
        print(f"resuming {out} at step {start:,}", flush=True)
    probe = None
    if probes is not None:  # logged, so that a resumed run probes where an uninterrupted one does
        probe = StopWhenMastered(spec.make_env(), probes.stop_at, probes.every, probes.episodes,
                                 log=out / PROBES_NAME, start_step=start)  # fmt: skip
    if probe is None or probe.mastered_at is None:  # else a probe stopped the run just before a kill
        callback = chain_callbacks(hooks.callback, probe)
        if callback is not None and ships is not None:  # a ParallelLearner calls back with itself
            own_callback = callback
            callback = lambda _, row: own_callback(policy, row)  # noqa: E731
        learner.learn(env, spec.steps, run_dir=out, callback=callback, progress=progress,
                      checkpoint_every=checkpoint_every)  # fmt: skip
    if probe is not None:
        probe.final(policy)
    if ships is None:
        learner.save(out / FINAL_NAME, include_replay=False)
    else:
        learner.save_policies(out)  # final.pt: the own ship's network, which later stages may learn from
    env.close()
    return Trained(policy, learner.step - start, probe)
