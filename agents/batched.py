"""What the learners of a batched env share (PQN, `agents.pqn`; DQN on a batched env, `agents.dqn_batched`):
checking the env, choosing every world's action by the belief schedule, and the worlds' episodes in progress
(their tallies, their metrics rows, their place in a checkpoint)."""

from __future__ import annotations

import numpy as np
import torch

from agents import checkpoint

TRANSFER, EXPLORE, EXPLOIT, DISAGREE = 0, 1, 2, 3  # as agents.dqn's COUNTERS


def check_batched_env(agent, envs, needs: str) -> None:
    """A batched env (`marine_zoo.vector_env`) in same-step autoreset whose worlds fit the agent."""
    single = getattr(envs, "single_observation_space", None)
    if single is None:
        raise ValueError(
            f"{needs} learns from a batched env: marine_zoo.vector_env(task, num_envs=N, "
            f"autoreset_mode='same_step'), got {type(envs).__name__}"
        )
    for what, mine, theirs in (
        ("observation space", agent.observation_space, single),
        ("action space", agent.action_space, envs.single_action_space),
    ):
        problem = checkpoint.space_mismatch(what, checkpoint.describe_space(mine), theirs)
        if problem:
            raise ValueError(f"this agent does not fit the env: {problem}")
    mode = envs.metadata.get("autoreset_mode")
    if getattr(mode, "value", mode) != "SameStep":
        raise ValueError(
            f"{needs} needs autoreset_mode='same_step' (every step a real transition), got {mode}"
        )
    if agent.expert is not None and getattr(agent.expert, "costly", False):
        raise ValueError("the planner expert plays one env at a time; consult it on the own-ship env")


def choose(agent, q: torch.Tensor, x: torch.Tensor, episodes: Episodes) -> np.ndarray:
    """Every world's action from one draw each (Eq. 11 at the global step): the expert's greedy action with
    probability p1, a random one with p2, else the greedy one of ``q``; tallied in ``episodes``."""
    n = len(q)
    p1, p2, _ = agent.schedule.probabilities(agent.step)
    u = agent.rng.random(n)
    random_actions = agent.rng.integers(agent.n_actions, size=n)
    source = np.where(u < p1, TRANSFER, np.where(u < p1 + p2, EXPLORE, EXPLOIT))
    greedy = q.argmax(dim=1).cpu().numpy()
    actions = np.where(source == EXPLORE, random_actions, greedy)
    episodes.counts[np.arange(n), source] += 1
    if agent.expert is not None:
        expert = agent.expert.greedy(x).cpu().numpy()
        actions = np.where(source == TRANSFER, expert, actions)
        episodes.counts[:, DISAGREE] += expert != greedy
    return actions


class Episodes:
    """The worlds' episodes in progress: return, length, per-source counts, and the losses of the updates
    made while each ran."""

    def __init__(self, n: int) -> None:
        self.ret = np.zeros(n)
        self.length = np.zeros(n, dtype=np.int64)
        self.counts = np.zeros((n, 4), dtype=np.int64)
        self.loss_sum = np.zeros(n)
        self.loss_n = np.zeros(n, dtype=np.int64)

    def step(self, rewards: np.ndarray) -> None:
        self.ret += rewards
        self.length += 1

    def add_loss(self, loss: float | None) -> None:
        if loss is not None:
            self.loss_sum += loss
            self.loss_n += 1

    def finish(self, agent, done: np.ndarray, info: dict, log, recent, callback) -> bool:
        """The metrics rows of worlds ``done`` (from the batched env's end infos); True if the callback
        asks to stop."""
        stop = False
        for i in done:
            event = info["event"][i]
            loss = self.loss_sum[i] / self.loss_n[i] if self.loss_n[i] else None
            row = agent.episode_row(
                ret=self.ret[i], length=int(self.length[i]), counts=self.counts[i].tolist(), event=event,
                efficiency=float(info["efficiency"][i]) if event == "goal" else 0.0, loss=loss,
            )  # fmt: skip
            agent.episode += 1
            recent.append(row["success"])
            if log is not None:
                log.write(row)
            stop = (callback is not None and callback(agent, row) is False) or stop
        for a in (self.ret, self.length, self.counts, self.loss_sum, self.loss_n):
            a[done] = 0
        return stop

    _FIELDS = ("ret", "length", "counts", "loss_sum", "loss_n")

    def state(self, envs, obs: np.ndarray, **extra) -> dict:
        """What a checkpoint keeps between two batched steps: the worlds (`MarineZooVectorEnv.get_state`),
        their observations, these tallies, and the learner's ``extra`` (tensors, numbers, lists of them)."""
        env_state = envs.get_state()
        return {
            "env": {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in env_state["arrays"].items()},
            "env_rng": env_state["rng"],
            "obs": torch.from_numpy(obs.copy()),
            **{k: torch.from_numpy(getattr(self, k).copy()) for k in self._FIELDS},
            **extra,
        }

    def restore(self, envs, saved: dict) -> np.ndarray:
        """Put the worlds and tallies back; returns their observations."""
        envs.set_state({"arrays": {k: v.numpy() for k, v in saved["env"].items()}, "rng": saved["env_rng"]})
        for k in self._FIELDS:
            getattr(self, k)[:] = saved[k].numpy()
        return saved["obs"].numpy().copy()
