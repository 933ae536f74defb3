"""`DQNConfig`: every hyperparameter of the learner in one typed, validated object.

``DQNConfig.paper()`` is the paper's Table 3; where the paper is silent (learning starts, target
update period, network sizes, gradient clipping) the value is ours and says so. ``DQNConfig.cpu()`` is
tuned so the kinematics tasks learn on a 2-core CPU (see docs/agents.md for how it was measured).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

from marine_zoo.observations.kinematics import ROW_FRAMES
from marine_zoo.validation import (
    check_bool,
    check_choice,
    check_finite,
    check_keys,
    check_non_negative_int,
    check_positive_int,
)

DOUBLE_MODES = ("target", "two_networks")
#: "dqn": the replay learner on one env; "pqn": Gallici et al. 2024 on a batched env (`agents.pqn`)
ALGOS = ("dqn", "pqn")
#: the names `DQNConfig.preset` takes
PRESETS = ("cpu", "paper", "batched", "pqn", "pqn-pixels")
NETWORKS = ("mnih2013", "nature")
#: how a CNN reads uint8 pixels (`agents.networks.PIXEL_INPUTS`)
PIXEL_INPUTS = ("ink", "raw")
#: what a config dict without one of these fields means by its absence (the Nature CNN; pixels read as
#: brightness)
LEGACY_DEFAULTS = {"network": "nature", "pixel_input": "raw"}


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of the double + dueling DQN. The defaults are the paper's (``paper()``)."""

    buffer_size: int = 50_000  # Table 3: replay memory N
    batch_size: int = 32  # Table 3
    gamma: float = 0.99  # Table 3
    learning_rate: float = 1e-4  # Table 3 (Adam)
    #: steps of acting before the first update (ours: the paper does not say)
    learning_starts: int = 10_000
    #: environment steps per gradient update (Table 3: one update per step)
    train_freq: int = 1
    #: steps between updates of the target net (ours: Nature DQN's 10,000)
    target_update_interval: int = 10_000
    #: each target update moves the target net this fraction towards the online net (1: a hard copy;
    #: 0 would never move it, so it is refused)
    tau: float = 1.0
    eps_start: float = 1.0  # Table 3
    eps_end: float = 0.01  # Table 3
    #: steps over which epsilon falls linearly from eps_start to eps_end (Table 3: 1 M frames)
    exploration_steps: int = 1_000_000
    #: hidden layer sizes of the MLP used for vector observations
    hidden_sizes: tuple[int, ...] = (256, 256)
    #: the CNN for pixel observations (`agents.networks.CNNS`): the paper's "same network as the original
    #: DQN paper", Mnih et al. 2013 ("mnih2013"), or the Nature DQN's ("nature", Mnih et al. 2015)
    network: str = "mnih2013"
    #: hidden layer sizes of an MLP between the CNN's fully connected layer and the dueling head (ours;
    #: empty, the default, is the paper's network, whose head is linear on the CNN's features). With
    #: ``aux_kinematics`` the auxiliary head reads the CNN's features, and this MLP turns the
    #: ship positions and motions they encode into action values, as an MLP does from kinematics rows
    cnn_head_sizes: tuple[int, ...] = ()
    #: how the CNN reads a pixel (ours; the paper does not say): "ink", (255 - p) / 255, so open water is
    #: 0 and only ships, obstacles and the goal band excite the first layer; "raw", p / 255. The two are one
    #: affine map apart, but with the white water at 1 every filter's response is dominated by the
    #: background: fitting Monte-Carlo returns of Task A from pixels, the same CNN reached R^2 0.94 (ink)
    #: against 0.52 (raw) in 600 updates (docs/agents.md, "Learning from pixels")
    pixel_input: str = "ink"
    #: "target": double DQN with a lagged target net (van Hasselt 2015); "two_networks": the paper's
    #: wording, each sampled experience updates one of two networks at random, valued by the other
    double: str = "target"
    #: gradient-norm clip of each update; 0 turns clipping off (ours)
    max_grad_norm: float = 10.0
    #: rewards are multiplied by this before they are stored (the paper: 1, raw rewards). The env's
    #: +-200 terminal rewards put Q in the hundreds, where the Huber loss is in its linear part.
    reward_scale: float = 1.0
    #: steps each return spans before it bootstraps (1: the paper's one-step target); exact at episode ends
    n_step: int = 1
    #: train each sampled transition as itself or, with probability 1/2, as its mirror image, where the
    #: env declares a mirror symmetry (``env.unwrapped.symmetry``; ignored where it has none)
    mirror_augment: bool = False
    #: the learning rate falls linearly over each `learn` budget to this fraction of learning_rate
    #: (1: constant); annealing to 0 lets the policy settle instead of drifting between probes
    lr_final_fraction: float = 1.0
    #: the learner: "dqn" (replay, target net; the fields above) or "pqn" (no replay, no target net:
    #: Q(lambda) returns over rollouts of a batched env; the fields below). Both act by the same schedule.
    algo: str = "dqn"
    #: dqn: learn from ``num_envs`` batched worlds (`marine_zoo.vector_env`: one forward pass for all, one
    #: shared replay, `agents.dqn_batched`) instead of one own-ship env; pqn always learns from them
    batched: bool = False
    #: pqn, and dqn with ``batched``: worlds stepped together (`marine_zoo.vector_env(..., num_envs=...)`)
    num_envs: int = 32
    #: pqn: steps of each world per rollout; an update round follows every rollout
    rollout_steps: int = 32
    #: pqn: lambda of the Q(lambda) returns (0: one-step targets, 1: Monte Carlo)
    q_lambda: float = 0.65
    #: pqn: minibatches per epoch over a rollout's num_envs * rollout_steps transitions, and epochs per round
    num_minibatches: int = 4
    update_epochs: int = 2
    #: a LayerNorm after each hidden layer of the MLP (pqn's default; dqn's is off)
    layer_norm: bool = False
    #: pqn from pixels: weight c of an auxiliary loss, c * 0.5 * mean (k - k_true)^2, where a linear head
    #: on the CNN's last hidden layer estimates each state's kinematics rows k_true (the batched env's
    #: ``kinematics_view``: the 44 numbers `marine_zoo.observations.kinematics` would give). Training only:
    #: acting reads the frames alone. 0 (the default) has no such head (ours; docs/agents.md, "Learning
    #: from pixels", says why)
    aux_kinematics: float = 0.0
    #: the frame of the auxiliary head's offsets and relative velocities (`marine_zoo.observations.kinematics
    #: .turn_rows`): "ship", the rows as the kinematics observation gives them (forward, left), or "goal",
    #: the own ship's goal frame, the axes of the north-up frames the CNN reads, where they are linear in
    #: what the frames show (ours)
    aux_frame: str = "ship"

    def __post_init__(self) -> None:
        for name in ("hidden_sizes", "cnn_head_sizes"):
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        positive = ("buffer_size", "batch_size", "train_freq", "target_update_interval", "n_step")
        for name in (*positive, "num_envs", "rollout_steps", "num_minibatches", "update_epochs"):
            check_positive_int(f"DQNConfig.{name}", getattr(self, name))
        for name in ("learning_starts", "exploration_steps"):
            check_non_negative_int(f"DQNConfig.{name}", getattr(self, name))
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"DQNConfig.batch_size ({self.batch_size}) must not exceed buffer_size ({self.buffer_size})"
            )
        check_finite("DQNConfig.gamma", self.gamma, 0.0, 1.0)
        check_finite("DQNConfig.tau", self.tau, 0.0, 1.0, lo_open=True)
        check_finite("DQNConfig.eps_start", self.eps_start, 0.0, 1.0)
        check_finite("DQNConfig.eps_end", self.eps_end, 0.0, self.eps_start)
        check_finite("DQNConfig.max_grad_norm", self.max_grad_norm, 0.0)
        check_finite("DQNConfig.lr_final_fraction", self.lr_final_fraction, 0.0, 1.0)
        check_bool("DQNConfig.mirror_augment", self.mirror_augment)
        check_finite("DQNConfig.reward_scale", self.reward_scale, 0.0, lo_open=True)
        check_finite("DQNConfig.learning_rate", self.learning_rate, 0.0, lo_open=True)
        if not (isinstance(self.hidden_sizes, tuple) and self.hidden_sizes):
            raise ValueError(
                f"DQNConfig.hidden_sizes must be a non-empty tuple of ints >= 1, got {self.hidden_sizes!r}"
            )
        for i, size in enumerate(self.hidden_sizes):
            check_positive_int(f"DQNConfig.hidden_sizes[{i}]", size)
        if not isinstance(self.cnn_head_sizes, tuple):
            raise ValueError(
                "DQNConfig.cnn_head_sizes must be a tuple of ints >= 1 (empty: none), "
                f"got {self.cnn_head_sizes!r}"
            )
        for i, size in enumerate(self.cnn_head_sizes):
            check_positive_int(f"DQNConfig.cnn_head_sizes[{i}]", size)
        check_choice("DQNConfig.double", self.double, DOUBLE_MODES)
        check_choice("DQNConfig.network", self.network, NETWORKS)
        check_choice("DQNConfig.pixel_input", self.pixel_input, PIXEL_INPUTS)
        check_choice("DQNConfig.algo", self.algo, ALGOS)
        check_finite("DQNConfig.q_lambda", self.q_lambda, 0.0, 1.0)
        check_bool("DQNConfig.layer_norm", self.layer_norm)
        check_bool("DQNConfig.batched", self.batched)
        check_finite("DQNConfig.aux_kinematics", self.aux_kinematics, 0.0)
        check_choice("DQNConfig.aux_frame", self.aux_frame, ROW_FRAMES)
        if self.aux_frame != "ship" and not self.aux_kinematics:
            raise ValueError(
                f"DQNConfig.aux_frame {self.aux_frame!r} is the frame of the auxiliary head's targets: "
                "set aux_kinematics > 0, or leave aux_frame 'ship'"
            )
        if self.aux_kinematics and self.algo != "pqn":
            raise ValueError(
                f"DQNConfig.aux_kinematics {self.aux_kinematics!r} is a term of PQN's update: algo='pqn', "
                f"got {self.algo!r}"
            )
        if self.algo == "pqn":
            if self.double != "target":
                raise ValueError("DQNConfig.double='two_networks' is a dqn mode; pqn has one network")
            if self.num_envs * self.rollout_steps < self.num_minibatches:
                raise ValueError(
                    f"DQNConfig.num_minibatches ({self.num_minibatches}) exceeds a rollout's "
                    f"num_envs * rollout_steps = {self.num_envs * self.rollout_steps} transitions"
                )

    @classmethod
    def paper(cls) -> DQNConfig:
        """Table 3 of the paper (pixels, 1 M exploration frames)."""
        return cls()

    @classmethod
    def cpu(cls) -> DQNConfig:
        """Tuned for kinematics observations on a 2-core CPU (docs/agents.md has the ablation): from
        scratch, Task D past 0.90 greedy success within 300,000 steps."""
        return cls(
            buffer_size=100_000,
            batch_size=128,
            gamma=0.99,
            learning_rate=5e-4,
            learning_starts=1_000,
            train_freq=2,
            target_update_interval=1_000,
            exploration_steps=50_000,
            eps_end=0.02,
            hidden_sizes=(128, 128),
            max_grad_norm=1.0,
            reward_scale=0.01,
            n_step=3,
            mirror_augment=True,
            lr_final_fraction=0.0,
        )

    @classmethod
    def pqn(cls) -> DQNConfig:
        """PQN on the batched env for kinematics observations (docs/agents.md, "PQN"): 32 worlds,
        rollouts of 32 steps, 4 minibatches x 2 epochs a round, Q(0.65) returns, LayerNorm."""
        return cls(
            algo="pqn",
            num_envs=32,
            rollout_steps=32,
            q_lambda=0.65,
            num_minibatches=4,
            update_epochs=2,
            layer_norm=True,
            gamma=0.99,
            learning_rate=5e-4,
            lr_final_fraction=0.0,
            exploration_steps=200_000,
            eps_end=0.02,
            hidden_sizes=(128, 128),
            max_grad_norm=10.0,
            reward_scale=0.01,
        )

    @classmethod
    def pqn_pixels(cls) -> DQNConfig:
        """PQN from pixels (docs/agents.md, "Learning from pixels"): the paper's CNN reading ink, at half the
        kinematics learning rate and with 16 minibatches of 64 a round, so a CNN from scratch gets four times
        the updates per transition; epsilon reaches its floor at 150,000 steps."""
        return replace(cls.pqn(), learning_rate=2.5e-4, num_minibatches=16, exploration_steps=150_000)

    @classmethod
    def batched_cpu(cls) -> DQNConfig:
        """The replay DQN (``cpu``) on 16 batched worlds with one update per 16 transitions
        (docs/results/replay-ratio: Task D 0.937 in 70-116 s, against 0.942 on one env in 678-749 s)."""
        return replace(cls.cpu(), batched=True, num_envs=16, train_freq=16)

    @property
    def learns_batched(self) -> bool:
        """Whether the learner trains on a batched env (pqn, or dqn with ``batched``)."""
        return self.algo == "pqn" or self.batched

    @classmethod
    def preset(cls, name: str) -> DQNConfig:
        """``"paper"``, ``"cpu"``, ``"batched"`` (cpu on 16 batched worlds), ``"pqn"`` or ``"pqn-pixels"``."""
        presets = {"cpu": cls.cpu, "paper": cls.paper, "batched": cls.batched_cpu, "pqn": cls.pqn,
                   "pqn-pixels": cls.pqn_pixels}  # fmt: skip
        check_choice("preset", name, tuple(presets))
        return presets[name]()

    def to_dict(self) -> dict:
        d = asdict(self)
        for name in ("hidden_sizes", "cnn_head_sizes"):  # JSON has lists, so a written dict reads back equal
            d[name] = list(getattr(self, name))
        return d

    @classmethod
    def from_dict(cls, data: dict) -> DQNConfig:
        """Build from a dict (e.g. JSON); an unknown key raises ValueError naming it. A dict without a
        field gets what its absence means (`LEGACY_DEFAULTS`), else the field's default."""
        check_keys("DQNConfig", data, _FIELDS)
        return cls(**complete(data))

    def replace(self, **changes) -> DQNConfig:
        """A copy with some fields changed (unknown fields raise ValueError, values are validated)."""
        check_keys("DQNConfig", changes, _FIELDS)
        return replace(self, **changes)


_FIELDS = sorted(f.name for f in fields(DQNConfig))


def complete(data: dict) -> dict:
    """A config dict with every field: those it lacks as their absence means (`LEGACY_DEFAULTS`), else
    the field's default."""
    return {**DQNConfig().to_dict(), **LEGACY_DEFAULTS, **data}
