"""`RunSpec`: one training run, the single description that `marine-zoo train` and every curriculum stage
build their env, learner and transfer from, and that a train run directory's ``config.json`` records.

=================  ==========================================================================
field              meaning
=================  ==========================================================================
``task``           the task learned (``marine_zoo.TASKS``)
``steps``          the budget: global steps to reach (raising it on a re-run trains on)
``seed``           the learner's seed (episode seeds derive from it)
``obs_type``, ...  ``obs_options``, ``reward``, ``reward_options``: the env's settings
``dqn``            the learner's `agents.DQNConfig`
``transfer``       the learning path (`agents.TransferConfig`), None for scratch
``rehearsal``      worlds of the batched env that run other tasks: ``{task: worlds}`` ({}: none)
=================  ==========================================================================

T_trans, the consult-expert period of Eq. 11, is given in both places as a fraction of a named base
(`transfer_config`): ``"exploration"`` (the paper's: 700 K of its 1 M exploration frames, `marine-zoo
train`'s default 0.7) or ``"budget"`` (the run's step budget: the curriculum's ``t_trans_fraction``, whose
stages are shorter than the paper's exploration period). The base is written beside the fraction, so a 0.7
never means two things.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from agents import DQNAgent, DQNConfig, TransferConfig
from agents.checkpoint import RESUME_NAME
from agents.dqn_config import complete
from agents.schedule import BETA0, T_TRANS_FRACTION
from marine_zoo.validation import check_choice, check_finite

#: what a T_trans fraction is a fraction of
T_TRANS_BASES = ("exploration", "budget")

_ENV_FIELDS = ("obs_type", "obs_options", "reward", "reward_options")


def transfer_config(
    path: int,
    expert: str | Path | None,
    dqn: DQNConfig,
    budget: int,
    *,
    beta0: float = BETA0,
    t_trans_fraction: float = T_TRANS_FRACTION,
    t_trans_base: str = "exploration",
    t_trans: int | None = None,
    t_expl: int | None = None,
    copy_layers: int | None = None,
    concavity: float = 2.0,
    expert_obs: str | None = None,
    distill: float = 0.0,
    distill_margin: float = 0.0,
) -> TransferConfig | None:
    """The learner's path: None for scratch (path 1); else its `TransferConfig`, with T_trans as
    ``t_trans_fraction`` of the base (or ``t_trans`` steps when given) and T_expl the learner's exploration
    period (or ``t_expl``), stretched to cover T_trans."""
    if path == 1 and expert is None:
        return None
    check_choice("T_trans base", t_trans_base, T_TRANS_BASES)
    check_finite("t_trans_fraction", t_trans_fraction, 0.0)
    t_expl = dqn.exploration_steps if t_expl is None else t_expl
    if path != 3:
        t_trans = 0
    elif t_trans is None:
        t_trans = round(t_trans_fraction * (t_expl if t_trans_base == "exploration" else budget))
    return TransferConfig(
        path=path,
        expert=None if expert is None else str(expert),
        copy_layers=copy_layers,
        beta0=beta0 if path == 3 else 0.0,
        t_trans=t_trans,
        t_expl=max(t_expl, t_trans),
        concavity=concavity,
        expert_obs=expert_obs,
        distill=distill,
        distill_margin=distill_margin,
    )


def env_kwargs(settings) -> dict:
    """The env keywords of anything holding the four env fields (a `RunSpec`, a curriculum config)."""
    return {
        "obs_type": settings.obs_type,
        "obs_options": dict(settings.obs_options) or None,
        "reward": settings.reward,
        "reward_options": dict(settings.reward_options) or None,
    }


def make_env(task: str, **env_kwargs):
    """``gymnasium.make("marine_zoo/Task<task>-v0", **env_kwargs)``: the own-ship env every run trains in."""
    import gymnasium as gym

    import marine_zoo  # noqa: F401  (registers the ids)

    return gym.make(f"marine_zoo/Task{task}-v0", **env_kwargs)


def make_vector_env(task: str, num_envs: int, rehearsal: Mapping | None = None, **env_kwargs):
    """`marine_zoo.vector_env` of ``num_envs`` worlds in same-step autoreset: the env a PQN run (or a DQN
    run with ``batched``) trains in. With ``rehearsal`` (``{other task: worlds}``), that many of the worlds
    run each other task, the rest ``task`` (`marine_zoo.mixed_vector_env`). A task the batched env refuses
    (Coast) is a mix too: its worlds are single envs (`marine_zoo.vector_singles`)."""
    import marine_zoo

    rehearsal = dict(rehearsal or {})
    if not rehearsal and marine_zoo.get_task(task).batch_refusal() is None:
        return marine_zoo.vector_env(task, num_envs, autoreset_mode="same_step", **env_kwargs)
    own = num_envs - sum(rehearsal.values())
    if task in rehearsal or own < 1:
        raise ValueError(
            f"rehearsal {rehearsal} must name other tasks than {task!r} and leave it some of the "
            f"{num_envs} worlds"
        )
    return marine_zoo.mixed_vector_env({task: own, **rehearsal}, autoreset_mode="same_step", **env_kwargs)


@dataclass(frozen=True)
class RunSpec:
    """One training run (table above)."""

    task: str
    steps: int
    seed: int = 0
    obs_type: str = "kinematics"
    obs_options: Mapping = field(default_factory=dict)
    reward: str = "typical"
    reward_options: Mapping = field(default_factory=dict)
    dqn: DQNConfig = field(default_factory=DQNConfig.cpu)
    transfer: TransferConfig | None = None
    rehearsal: Mapping = field(default_factory=dict)

    def env_kwargs(self) -> dict:
        return env_kwargs(self)

    def make_env(self, task: str | None = None):
        """The own-ship Gymnasium env of this run (or of another ``task`` with the same settings)."""
        return make_env(task or self.task, **self.env_kwargs())

    def make_training_env(self):
        """The env the learner trains in: the own-ship env, or for ``algo="pqn"`` and a ``batched`` DQN the
        batched env of ``dqn.num_envs`` worlds, ``rehearsal``'s of them running other tasks (probes and
        evaluations use `make_env` for both: the run's own task)."""
        if self.dqn.learns_batched:
            kwargs = self.env_kwargs()
            if self.transfer is not None and self.transfer.expert_obs is not None:
                if self.obs_type != "pixels":
                    raise ValueError(
                        f"expert_obs={self.transfer.expert_obs!r} is for a pixel student; this run reads "
                        f"{self.obs_type!r}: leave expert_obs out, an expert reading it fits as it is"
                    )
                kwargs["kinematics_view"] = {}  # what the expert reads: the default kinematics rows
            if self.dqn.aux_kinematics:
                if self.obs_type != "pixels":
                    raise ValueError(
                        f"DQNConfig.aux_kinematics {self.dqn.aux_kinematics!r} estimates the kinematics rows "
                        f"from pixels; this run reads {self.obs_type!r}"
                    )
                kwargs["kinematics_view"] = {}  # the auxiliary head's targets
            return make_vector_env(self.task, self.dqn.num_envs, self.rehearsal, **kwargs)
        if self.rehearsal:
            raise ValueError(
                f"rehearsal {dict(self.rehearsal)} runs other tasks in a batched env's worlds; algo="
                f"{self.dqn.algo!r} batched={self.dqn.batched} learns on a single env"
            )
        return self.make_env()

    def to_dict(self) -> dict:
        """What config.json holds (JSON types only)."""
        return {
            "task": self.task,
            "steps": self.steps,
            "seed": self.seed,
            **{k: getattr(self, k) if isinstance(getattr(self, k), str) else dict(getattr(self, k))
               for k in _ENV_FIELDS},
            "dqn": self.dqn.to_dict(),
            "transfer": None if self.transfer is None else self.transfer.to_dict(),
            # left out when empty: a config.json from before rehearsal reads as the same run
            **({"rehearsal": dict(self.rehearsal)} if self.rehearsal else {}),
        }  # fmt: skip

    def learner(self, out: Path, env, device: str = "cpu") -> DQNAgent:
        """The run's learner: resumed from ``out``'s checkpoint when there is one, else a new one."""
        if (Path(out) / RESUME_NAME).is_file():
            return DQNAgent.load(Path(out) / RESUME_NAME, env=env, device=device)
        spaces = (getattr(env, "single_observation_space", env.observation_space),
                  getattr(env, "single_action_space", env.action_space))  # fmt: skip
        return DQNAgent(*spaces, self.dqn, self.seed, device, self.transfer)

    def differences(self, previous: Mapping) -> list[str]:
        """The settings in which a run directory's config.json (``previous``) differs from this spec; the
        budget may differ (a re-run with more steps trains on). A file that names the observation ``obs``,
        lacks the env options or a learner field (read as its absence means, `agents.dqn_config.complete`), or
        holds a path-1 transfer dict, reads as the same."""
        previous = {"obs_options": {}, "reward_options": {}, **previous}
        if isinstance(previous.get("dqn"), Mapping):
            previous["dqn"] = complete(dict(previous["dqn"]))
        if "obs" in previous:
            previous.setdefault("obs_type", previous["obs"])
        if (previous.get("transfer") or {}).get("path") == 1:  # older files wrote scratch's unused schedule
            previous["transfer"] = None
        mine = self.to_dict()
        return sorted(k for k in mine if k != "steps" and previous.get(k) != mine[k])
