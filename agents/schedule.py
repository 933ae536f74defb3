"""`BeliefSchedule`: where each action comes from at step t (the paper's Eq. 11).

p1 = beta0 * (1 - t / T_trans) for t <= T_trans, else 0   (transfer: the expert's greedy action)
p2 = eps(t) * (1 - p1)                                     (explore: a uniformly random action)
p3 = (1 - eps(t)) * (1 - p1)                               (exploit: the student's greedy action)

eps(t) = eps_end + (eps_start - eps_end) * (1 - (t / T_expl) ** k), held at eps_end after T_expl.
k > 1 keeps eps high early (concave), which the paper needs to leave room for transfer actions;
k = 1 is ordinary linear epsilon-greedy. Learning from scratch is beta0 = 0 with k = 1, so every
learner selects actions through this one schedule.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from marine_zoo.validation import check_finite

#: the initial transfer belief beta0 by default: the paper's best for a similar task (Task B from Task A)
BETA0 = 0.9
#: T_trans as a fraction of T_expl by default: the paper's best transfer period, 700 K of its 1 M frames
T_TRANS_FRACTION = 0.7

TRANSFER, EXPLORE, EXPLOIT, DISAGREE = 0, 1, 2, 3  # indices into the per-episode counts
SOURCES = ("transfer", "explore", "exploit")  # action sources, by index
#: the per-episode counts, by index: one per action source, then the expert-student disagreements
COUNTERS = (*SOURCES, "disagree")


def action_source(u, p1: float, p2: float):
    """Where an action comes from, given u ~ U(0, 1) and Eq. 11's (p1, p2): the expert if u < p1, a random
    action if u < p1 + p2, else the student's greedy one. ``u`` a float (one action: an int is returned) or
    an array (one per world: an array of the same shape). Without an expert p1 is 0."""
    source = np.where(u < p1, TRANSFER, np.where(u < p1 + p2, EXPLORE, EXPLOIT))
    return int(source) if source.ndim == 0 else source


@dataclass(frozen=True)
class BeliefSchedule:
    beta0: float
    t_trans: int
    t_expl: int
    eps_start: float = 1.0
    eps_end: float = 0.01
    concavity: float = 2.0

    def __post_init__(self) -> None:
        for name in ("beta0", "t_trans", "t_expl", "eps_start", "eps_end", "concavity"):
            check_finite(f"BeliefSchedule.{name}", getattr(self, name), 0.0)
        if self.t_expl < self.t_trans:
            raise ValueError(
                "BeliefSchedule needs t_expl >= t_trans, "
                f"got t_expl={self.t_expl!r} and t_trans={self.t_trans!r}"
            )
        if self.eps_start > 1 or self.eps_end > self.eps_start:
            raise ValueError(
                "BeliefSchedule needs 0 <= eps_end <= eps_start <= 1, "
                f"got eps_start={self.eps_start!r}, eps_end={self.eps_end!r}"
            )
        if self.concavity == 0:
            raise ValueError(
                "BeliefSchedule.concavity must be > 0 (1 is linear, 2 the paper's concave curve)"
            )

    @classmethod
    def scratch(cls, exploration_steps: int, eps_start: float = 1.0, eps_end: float = 0.01) -> BeliefSchedule:
        """No expert: linear epsilon-greedy over ``exploration_steps``."""
        return cls(0.0, 0, exploration_steps, eps_start, eps_end, concavity=1.0)

    def transfer_probability(self, t: float) -> float:
        """p1(t): the chance of taking the expert's action, clipped to [0, 1]."""
        if t >= self.t_trans:  # also covers T_trans = 0, where Eq. 11a has no transfer period at all
            return 0.0
        return min(1.0, max(0.0, self.beta0 * (1.0 - t / self.t_trans)))

    def epsilon(self, t: float) -> float:
        if t >= self.t_expl:
            return self.eps_end
        return self.eps_end + (self.eps_start - self.eps_end) * (1.0 - (t / self.t_expl) ** self.concavity)

    def probabilities(self, t: float) -> tuple[float, float, float]:
        """(p1, p2, p3) at step t: transfer, explore, exploit. They sum to 1."""
        if t < 0:
            raise ValueError(f"step t must be >= 0, got {t!r}")
        p1 = self.transfer_probability(t)
        eps = self.epsilon(t)
        return p1, eps * (1.0 - p1), (1.0 - eps) * (1.0 - p1)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> BeliefSchedule:
        return cls(**data)
