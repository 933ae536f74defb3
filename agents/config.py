"""`DQNConfig`: every hyperparameter of the learner in one typed, validated object.

``DQNConfig.paper()`` is the paper's Table 3; where the paper is silent (learning starts, target
update period, network sizes, gradient clipping) the value is ours and says so. ``DQNConfig.cpu()`` is
tuned so the kinematics tasks learn on a 2-core CPU (see docs/agents.md for how it was measured).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

DOUBLE_MODES = ("target", "two_networks")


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
    #: each target update moves the target net this fraction towards the online net (1: a hard copy)
    tau: float = 1.0
    eps_start: float = 1.0  # Table 3
    eps_end: float = 0.01  # Table 3
    #: steps over which epsilon falls linearly from eps_start to eps_end (Table 3: 1 M frames)
    exploration_steps: int = 1_000_000
    #: hidden layer sizes of the MLP used for vector observations (pixels use the Nature CNN)
    hidden_sizes: tuple[int, ...] = (256, 256)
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

    def __post_init__(self) -> None:
        if isinstance(self.hidden_sizes, list):
            object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        for name in ("buffer_size", "batch_size", "train_freq", "target_update_interval", "n_step"):
            _check_int(name, getattr(self, name), minimum=1)
        for name in ("learning_starts", "exploration_steps"):
            _check_int(name, getattr(self, name), minimum=0)
        if self.batch_size > self.buffer_size:
            raise ValueError(
                f"DQNConfig.batch_size ({self.batch_size}) must not exceed buffer_size ({self.buffer_size})"
            )
        _check_float("gamma", self.gamma, 0.0, 1.0)
        _check_float("tau", self.tau, 0.0, 1.0)
        _check_float("eps_start", self.eps_start, 0.0, 1.0)
        _check_float("eps_end", self.eps_end, 0.0, self.eps_start)
        _check_float("max_grad_norm", self.max_grad_norm, 0.0, math.inf)
        if not isinstance(self.mirror_augment, bool):
            raise ValueError(f"DQNConfig.mirror_augment must be True or False, got {self.mirror_augment!r}")
        if not (isinstance(self.reward_scale, (int, float)) and 0.0 < self.reward_scale < math.inf):
            raise ValueError(f"DQNConfig.reward_scale must be a number > 0, got {self.reward_scale!r}")
        if not (isinstance(self.learning_rate, (int, float)) and 0.0 < self.learning_rate < math.inf):
            raise ValueError(f"DQNConfig.learning_rate must be a number > 0, got {self.learning_rate!r}")
        if not (
            isinstance(self.hidden_sizes, tuple)
            and self.hidden_sizes
            and all(isinstance(h, int) and not isinstance(h, bool) and h > 0 for h in self.hidden_sizes)
        ):
            raise ValueError(
                f"DQNConfig.hidden_sizes must be a non-empty tuple of ints > 0, got {self.hidden_sizes!r}"
            )
        if self.double not in DOUBLE_MODES:
            raise ValueError(f"DQNConfig.double must be one of {DOUBLE_MODES}, got {self.double!r}")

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
        )

    @classmethod
    def preset(cls, name: str) -> DQNConfig:
        """``"paper"`` or ``"cpu"``."""
        presets = {"paper": cls.paper, "cpu": cls.cpu}
        if name not in presets:
            raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(map(repr, presets))}")
        return presets[name]()

    def to_dict(self) -> dict:
        d = asdict(self)
        d["hidden_sizes"] = list(self.hidden_sizes)
        return d

    @classmethod
    def from_dict(cls, data: dict) -> DQNConfig:
        """Build from a dict (e.g. JSON); an unknown key raises ValueError naming it."""
        _check_keys(data)
        return cls(**data)

    def replace(self, **changes) -> DQNConfig:
        """A copy with some fields changed (unknown fields raise ValueError, values are validated)."""
        _check_keys(changes)
        return replace(self, **changes)


def _check_keys(data: dict) -> None:
    known = {f.name for f in fields(DQNConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown DQNConfig key(s) {unknown}; allowed: {sorted(known)}")


def _check_int(name: str, value, minimum: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise ValueError(f"DQNConfig.{name} must be an int >= {minimum}, got {value!r}")


def _check_float(name: str, value, lo: float, hi: float) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not lo <= value <= hi:
        raise ValueError(f"DQNConfig.{name} must be a number in [{lo}, {hi}], got {value!r}")
