"""Belief-based transfer: the frozen expert, copy expert, and the three learning paths.

- L-Path1: learn from scratch (no expert; linear epsilon-greedy).
- L-Path2: copy expert (all layers, or the first n with the rest at the student's own init), then
  learn by self with the scratch schedule.
- L-Path3: copy expert, consult expert (Eq. 11: the expert's greedy action with probability p1), learn
  by self once p1 has reached 0 at T_trans.

The student is an ordinary `DQNAgent` built with a `TransferConfig`; the expert comes from a checkpoint,
is frozen (eval mode, no gradients, never handed to an optimiser) and travels inside the student's
checkpoints, so a student resumes without the expert's file.

``expert="planner"`` consults the privileged `agents.PlannerPolicy` instead (L-Path3 only: there is no
network to copy). The learner binds it to the env it trains on; as it costs milliseconds a decision, it
is asked only on transfer steps, so its disagreement count covers those steps.

Experts across observations: ``expert_obs="kinematics"`` consults a network expert that reads the
kinematics rows (``zoo:D``, say) while the student reads pixels (L-Path3 on a batched env made with
``kinematics_view``: the expert reads each world's rows, the student its frames; nothing is copied, as a
kinematics MLP has no layer a CNN could take). ``distill`` in (0, 1] (PQN) makes every update's loss
``(1 - w) TD + w D``, ``w = distill (1 - t / T_trans)`` at the round's global step t, where D regresses all
the student's Q-values onto the expert's on the rollout's states (with ``distill_margin`` m, plus DQfD's
large-margin term max_a [Q(s, a) + m (a != a_E)] - Q(s, a_E), a_E the expert's greedy action, since
an expert's near-equal Q-values lose their order in a regression): the belief hands the update over from the
expert's values to the student's own returns, as it hands the actions over. So the expert's function is
copied where its weights cannot be: policy distillation (Rusu et al. 2016) on the student's own states, as
DAgger gathers them (Ross et al. 2011).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

from agents import checkpoint
from agents.batched_run import check_kinematics_view
from agents.dqn_config import DQNConfig
from agents.networks import QNetwork, acting_q, copy_layers, q_network_for
from agents.schedule import BETA0, T_TRANS_FRACTION, BeliefSchedule
from marine_zoo.validation import check_choice, check_finite, check_positive_int

PATHS = (1, 2, 3)
#: the expert name of the privileged planner (consult only)
PLANNER = "planner"
#: what an expert may read when it is not the student's observation (`TransferConfig.expert_obs`)
EXPERT_OBS = ("kinematics",)


@dataclass(frozen=True)
class TransferConfig:
    """Which learning path a learner takes, and the consult-expert schedule of L-Path3.

    ``expert`` is a checkpoint file or a run directory; ``copy_layers`` None copies every layer.
    ``beta0``, ``t_trans``, ``t_expl`` and ``concavity`` are Eq. 11's and are used by path 3 only.
    """

    path: int = 1
    expert: str | None = None
    copy_layers: int | None = None
    beta0: float = BETA0
    t_trans: int = round(T_TRANS_FRACTION * DQNConfig.exploration_steps)
    t_expl: int = DQNConfig.exploration_steps  # the paper's exploration period (Table 3)
    concavity: float = 2.0
    #: None: the expert reads the student's observation; "kinematics": it reads the kinematics rows of the
    #: worlds the student sees as pixels (path 3, nothing copied)
    expert_obs: str | None = None
    #: the share of the update given to regressing the student's Q-values onto the expert's at step 0,
    #: falling to 0 at T_trans (PQN; 0: none, 1: the expert's values alone at first)
    distill: float = 0.0
    #: with ``distill``, the margin by which the expert's greedy action must lead the student's others
    #: (DQfD's large-margin loss, Hester et al. 2018), in Q units; 0: the regression alone
    distill_margin: float = 0.0

    def __post_init__(self) -> None:
        if self.path not in PATHS:
            raise ValueError(f"TransferConfig.path must be one of {PATHS}, got {self.path!r}")
        if self.path == 1 and self.expert is not None:
            raise ValueError(
                "L-Path1 learns from scratch and takes no expert; use path 2 or 3 with an expert"
            )
        if self.path > 1 and self.expert is None:
            raise ValueError(f"L-Path{self.path} copies an expert: give TransferConfig.expert a checkpoint")
        if self.path == 2 and self.expert == PLANNER:
            raise ValueError(
                "the planner has no network to copy: L-Path2 needs a checkpoint; consult it with path 3"
            )
        if self.copy_layers is not None:  # None: every layer
            check_positive_int("TransferConfig.copy_layers", self.copy_layers)
        if self.beta0 > 1:
            raise ValueError(f"TransferConfig.beta0 is a probability, must be in [0, 1], got {self.beta0!r}")
        BeliefSchedule(self.beta0, self.t_trans, self.t_expl, concavity=self.concavity)  # validates the rest
        if self.expert_obs is not None:
            check_choice("TransferConfig.expert_obs", self.expert_obs, EXPERT_OBS)
            if self.path != 3 or self.expert == PLANNER:
                raise ValueError(
                    f"expert_obs={self.expert_obs!r} consults a network that reads another observation: it "
                    f"takes path 3 and a checkpoint (nothing can be copied), got path {self.path} and expert "
                    f"{self.expert!r}"
                )
        check_finite("TransferConfig.distill", self.distill, 0.0, 1.0)
        check_finite("TransferConfig.distill_margin", self.distill_margin, 0.0)
        if self.distill_margin and not self.distill:
            raise ValueError(
                f"TransferConfig.distill_margin {self.distill_margin!r} is part of the distillation: give "
                "distill > 0 too"
            )
        if self.distill and (self.path != 3 or self.expert == PLANNER or self.t_trans == 0):
            raise ValueError(
                f"TransferConfig.distill {self.distill!r} regresses onto a network expert's Q-values during "
                f"T_trans: it takes path 3, a checkpoint and t_trans > 0, got path {self.path}, expert "
                f"{self.expert!r}, t_trans {self.t_trans}"
            )

    def distill_weight(self, step: int) -> float:
        """The distillation's share of the loss at global step ``step``: ``distill``, falling to 0 at
        T_trans."""
        return self.distill * max(0.0, 1.0 - step / self.t_trans) if self.distill else 0.0

    def schedule(self, config: DQNConfig) -> BeliefSchedule:
        """Eq. 11 for path 3; the config's linear epsilon (no transfer actions) for paths 1 and 2."""
        if self.path == 3:
            return BeliefSchedule(
                self.beta0, self.t_trans, self.t_expl, config.eps_start, config.eps_end, self.concavity
            )
        return BeliefSchedule.scratch(config.exploration_steps, config.eps_start, config.eps_end)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> TransferConfig:
        return cls(**data)


class Expert:
    """A trained agent's Q-network(s), frozen. ``greedy(x)`` is its greedy action for an input batch,
    ``q(x)`` its Q-values; ``view(x)`` is its input for the student's input ``x`` (``x`` itself, or for an
    expert ``across`` observations the bound batch's kinematics rows of the same worlds)."""

    costly = False  # cheap: asked every step, so disagreement covers every step
    across = False  # reads the student's observation (True: the kinematics rows, `bind`)
    _rows = None

    def __init__(
        self,
        nets: list[QNetwork],
        observation_space: dict,
        action_space: dict,
        config: DQNConfig,
        source: str,
    ):
        for net in nets:
            net.eval()
            net.requires_grad_(False)
        self.nets = nets
        self.observation_space = observation_space
        self.action_space = action_space
        self.config = config
        self.source = source

    @classmethod
    def load(cls, path: str | Path, device: str | torch.device = "cpu") -> Expert:
        """The expert of a checkpoint file or run directory (its final.pt, else checkpoint.pt)."""
        file = checkpoint.resolve(path)
        saved = checkpoint.load(file)
        nets = [saved.q_net] + ([saved.target_net] if saved.config["double"] == "two_networks" else [])
        return cls._build(nets, saved.observation_space, saved.action_space, saved.config, str(file), device)

    @classmethod
    def _build(cls, state_dicts, observation_space, action_space, config, source, device) -> Expert:
        config = DQNConfig.from_dict(config)
        obs_space = checkpoint.space_from_description(observation_space)
        nets = []
        for sd in state_dicts:
            net = q_network_for(config, obs_space, action_space["n"]).to(device)
            net.load_state_dict(sd)
            nets.append(net)
        return cls(nets, observation_space, action_space, config, source)

    def state_dict(self) -> dict:
        return {
            "nets": [net.state_dict() for net in self.nets],
            "observation_space": self.observation_space,
            "action_space": self.action_space,
            "config": self.config.to_dict(),
            "source": self.source,
        }

    @classmethod
    def from_state_dict(cls, state: dict, device: str | torch.device = "cpu") -> Expert:
        return cls._build(
            state["nets"],
            state["observation_space"],
            state["action_space"],
            state["config"],
            state["source"],
            device,
        )

    @torch.inference_mode()
    def q(self, x: torch.Tensor) -> torch.Tensor:
        return acting_q(self.nets, x)

    def greedy(self, x: torch.Tensor) -> torch.Tensor:
        return self.q(x).argmax(dim=1)

    def bind(self, envs) -> None:
        """An expert ``across`` observations reads ``envs``' kinematics rows (`MarineZooVectorEnv
        .kinematics_rows`), which must be the observation it was trained on; any other needs nothing."""
        if not self.across:
            return
        check_kinematics_view(envs, self.observation_space, f"expert {self.source!r}")
        self._rows = envs.kinematics_rows

    def view(self, x: torch.Tensor) -> torch.Tensor:
        if not self.across:
            return x
        if self._rows is None:
            raise RuntimeError(
                "an expert across observations is bound to its env by learn(); bind(envs) first"
            )
        return torch.from_numpy(self._rows()).to(x.device)

    def check_student(
        self, observation_space: spaces.Space, action_space: spaces.Space, config: DQNConfig
    ) -> None:
        """Refuse a student whose env spaces or network shape differ from the expert's (across
        observations: its action space; `bind` checks what the expert reads)."""
        for what, stored, actual in (
            *([] if self.across else [("observation space", self.observation_space, observation_space)]),
            ("action space", self.action_space, action_space),
        ):
            problem = checkpoint.space_mismatch(what, stored, actual)
            if problem:
                raise ValueError(f"expert {self.source!r} does not fit the student's env: {problem}")
        if self.across:
            return
        image = len(observation_space.shape) == 3  # a CNN: its layers and input; else an MLP: its sizes
        for field in ("network", "pixel_input", "cnn_head_sizes") if image else ("hidden_sizes",):
            mine, theirs = getattr(config, field), getattr(self.config, field)
            if mine != theirs:
                raise ValueError(f"expert {self.source!r} has {field} {theirs!r}, the student {mine!r}: copy "
                                 "expert needs the same network")  # fmt: skip

    def copy_into(self, q_net: QNetwork, twin: QNetwork | None, n_layers: int | None) -> None:
        """Copy expert: the first ``n_layers`` (all when None) into the student's net (and its twin)."""
        copy_layers(self.nets[0], q_net, n_layers)
        if twin is not None:
            copy_layers(self.nets[-1], twin, n_layers)


class PlannerExpert:
    """The privileged planner as a consult-only expert; ``bind(env)`` (one env or a batched env) before
    asking it: `greedy` for one env, `act_worlds` for worlds of a batched env."""

    source = PLANNER
    costly = True  # asked on transfer steps only

    def __init__(self) -> None:
        self.policy = None

    def bind(self, env) -> None:
        from agents.planner import PlannerPolicy

        self.policy = PlannerPolicy(env)

    def _bound(self):
        if self.policy is None:
            raise RuntimeError("the planner expert is bound to its env by learn(); call bind(env) first")
        return self.policy

    def greedy(self, x: torch.Tensor) -> torch.Tensor:
        return torch.tensor([self._bound().predict(None)])

    def act_worlds(self, idx: np.ndarray) -> np.ndarray:
        """The planner's action in each of worlds ``idx`` of the bound batched env."""
        return self._bound().predict_worlds(idx)

    def state_dict(self) -> dict:
        return {"source": PLANNER}


def load_expert(transfer: TransferConfig, device: str | torch.device = "cpu") -> Expert | PlannerExpert:
    """The expert a TransferConfig names: ``"planner"``, else a checkpoint file or run directory."""
    if transfer.expert == PLANNER:
        return PlannerExpert()
    return _across(Expert.load(transfer.expert, device), transfer)


def expert_from_state_dict(
    state: dict, transfer: TransferConfig, device: str | torch.device = "cpu"
) -> Expert | PlannerExpert:
    if state["source"] == PLANNER:
        return PlannerExpert()
    return _across(Expert.from_state_dict(state, device), transfer)


def _across(expert: Expert, transfer: TransferConfig) -> Expert:
    expert.across = transfer.expert_obs is not None
    return expert
