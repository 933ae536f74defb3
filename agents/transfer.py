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
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from gymnasium import spaces

from agents import checkpoint
from agents.dqn_config import DQNConfig
from agents.networks import QNetwork, acting_q, build_q_network, copy_layers
from agents.schedule import BETA0, T_TRANS_FRACTION, BeliefSchedule
from marine_zoo.validation import check_positive_int

PATHS = (1, 2, 3)
#: the expert name of the privileged planner (consult only)
PLANNER = "planner"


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
    """A trained agent's Q-network(s), frozen. ``greedy(x)`` is its greedy action for an input batch."""

    costly = False  # cheap: asked every step, so disagreement covers every step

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
            net = build_q_network(
                obs_space,
                action_space["n"],
                config.hidden_sizes,
                config.layer_norm,
                config.network,
                config.pixel_input,
            ).to(device)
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
    def greedy(self, x: torch.Tensor) -> torch.Tensor:
        return acting_q(self.nets, x).argmax(dim=1)

    def check_student(
        self, observation_space: spaces.Space, action_space: spaces.Space, config: DQNConfig
    ) -> None:
        """Refuse a student whose env spaces or network shape differ from the expert's."""
        for what, stored, actual in (
            ("observation space", self.observation_space, observation_space),
            ("action space", self.action_space, action_space),
        ):
            problem = checkpoint.space_mismatch(what, stored, actual)
            if problem:
                raise ValueError(f"expert {self.source!r} does not fit the student's env: {problem}")
        image = len(observation_space.shape) == 3  # a CNN: its layers and input; else an MLP: its sizes
        for field in ("network", "pixel_input") if image else ("hidden_sizes",):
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


def load_expert(source: str, device: str | torch.device = "cpu") -> Expert | PlannerExpert:
    """The expert named by a TransferConfig: ``"planner"``, else a checkpoint file or run directory."""
    return PlannerExpert() if source == PLANNER else Expert.load(source, device)


def expert_from_state_dict(state: dict, device: str | torch.device = "cpu") -> Expert | PlannerExpert:
    return PlannerExpert() if state["source"] == PLANNER else Expert.from_state_dict(state, device)
