"""What the learners of a batched env share (PQN, `agents.pqn`; DQN on a batched env, `agents.dqn_batched`):
checking the env, choosing every world's action by the belief schedule, the worlds' episodes in progress
(their tallies and metrics rows), and a run's bookkeeping (`BatchedRun`: log, progress line, checkpoints)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from agents import checkpoint
from agents.metrics_log import MetricsLog
from agents.run_shell import RunShell
from agents.schedule import DISAGREE, EXPLORE, TRANSFER, action_source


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


def check_kinematics_view(envs, expected: dict, who: str) -> None:
    """Refuse ``envs`` unless it writes kinematics rows in the ``expected`` space (a
    `checkpoint.describe_space` dict): what an expert across observations and PQN's auxiliary head read."""
    space = getattr(envs, "kinematics_space", None)
    if space is None:
        raise ValueError(
            f"{who} reads kinematics rows: train on a batched pixel env made with kinematics_view={{}} "
            f"(the env given has none: {type(envs).__name__})"
        )
    problem = checkpoint.space_mismatch("observation space", expected, space)
    if problem:
        raise ValueError(f"{who} does not read the env's kinematics_view: {problem}")


def choose(
    agent, q: torch.Tensor, x: torch.Tensor, episodes: Episodes, expert_q: torch.Tensor | None = None
) -> np.ndarray:
    """Every world's action from one draw each (Eq. 11 at the global step): the expert's greedy action with
    probability p1, a random one with p2, else the greedy one of ``q``; tallied in ``episodes``. A network
    expert is asked for every world (disagreement counts every step); a costly one, the planner, only for
    the worlds it steers (disagreement counts those), as on one env. ``expert_q``: a network expert's
    Q-values of ``x`` where the learner has them already (PQN while it distils), so it is not asked twice."""
    n = len(q)
    p1, p2, _ = agent.schedule.probabilities(agent.step)
    u = agent.rng.random(n)
    random_actions = agent.rng.integers(agent.n_actions, size=n)
    source = action_source(u, p1 if agent.expert is not None else 0.0, p2)
    greedy = q.argmax(dim=1).cpu().numpy()
    actions = np.where(source == EXPLORE, random_actions, greedy)
    episodes.counts[np.arange(n), source] += 1
    if agent.expert is not None and agent.expert.costly:
        asked = np.flatnonzero(source == TRANSFER)
        if asked.size:
            expert = agent.expert.act_worlds(asked)
            actions[asked] = expert
            episodes.counts[asked, DISAGREE] += expert != greedy[asked]
    elif agent.expert is not None:
        if expert_q is None:
            expert_q = agent.expert.q(agent.expert.view(x))
        expert = expert_q.argmax(dim=1).cpu().numpy()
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

    def finish(self, agent, done: np.ndarray, info: dict, log, ended) -> None:
        """The metrics rows of worlds ``done`` (from the batched env's end infos), each written to ``log`` and
        given to ``ended`` (`agents.run_shell.RunShell.ended`)."""
        for i in done:
            event = info["event"][i]
            loss = self.loss_sum[i] / self.loss_n[i] if self.loss_n[i] else None
            row = agent.episode_row(
                ret=self.ret[i], length=int(self.length[i]), counts=self.counts[i].tolist(), event=event,
                efficiency=float(info["efficiency"][i]) if event == "goal" else 0.0, loss=loss,
            )  # fmt: skip
            agent.episode += 1
            if log is not None:
                log.write(row)
            ended(row)
        for a in (self.ret, self.length, self.counts, self.loss_sum, self.loss_n):
            a[done] = 0

    _FIELDS = ("ret", "length", "counts", "loss_sum", "loss_n")

    def state(self, envs, obs: np.ndarray, **extra) -> dict:
        """What a checkpoint keeps between two batched steps: the worlds (`MarineZooVectorEnv.get_state`),
        their observations, these tallies, and the learner's ``extra`` (tensors, numbers, lists of them)."""
        env_state = envs.get_state()
        return {
            "env": {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in env_state["arrays"].items()},
            "env_rng": torch.from_numpy(env_state["rng"]),
            "obs": torch.from_numpy(obs.copy()),
            **{k: torch.from_numpy(getattr(self, k).copy()) for k in self._FIELDS},
            **extra,
        }

    def restore(self, envs, saved: dict) -> np.ndarray:
        """Put the worlds and tallies back; returns their observations."""
        rng = saved["env_rng"]  # the worlds' generator rows; a dict in checkpoints of one batch generator
        rng = rng.numpy() if isinstance(rng, torch.Tensor) else rng
        envs.set_state({"arrays": {k: v.numpy() for k, v in saved["env"].items()}, "rng": rng})
        for k in self._FIELDS:
            getattr(self, k)[:] = saved[k].numpy()
        return saved["obs"].numpy().copy()


class BatchedRun(RunShell):
    """One `learn` on a batched env: the `RunShell` around its steps, and the worlds::

        with BatchedRun(agent, envs, total_steps, run_dir, callback, progress, checkpoint_every) as run:
            while run.going():
                ...                  # choose with run.episodes, step, keep run.obs up to date
                run.report(ended, infos)
                run.checkpoint()     # at the learner's boundary between steps

    It binds a planner expert (or one across observations) to the worlds, starts them (from the agent's
    checkpointed ``rollout``, else ``envs.reset(seed=agent.seed)``), writes a metrics row per finished
    episode, and saves a resumable checkpoint at the first boundary past each ``checkpoint_every`` steps and
    at a clean end, the worlds and their episodes in progress included.
    ``extra()`` gives the learner's own part of a checkpoint (tensors, numbers, lists and dicts of them)."""

    def __init__(self, agent, envs, total_steps, run_dir, callback, progress, checkpoint_every, extra=dict):
        self.envs, self.extra = envs, extra
        if agent.expert is not None:  # the planner reads the worlds' states (`MarineZooVectorEnv.snapshot`),
            agent.expert.bind(envs)  # an expert across observations their kinematics rows
        self.episodes = Episodes(envs.num_envs)
        restored = agent.rollout is not None
        self.obs = self.episodes.restore(envs, agent.rollout) if restored else envs.reset(seed=agent.seed)[0]
        self.log = MetricsLog(Path(run_dir), agent.step) if run_dir is not None else None
        super().__init__(agent, total_steps, run_dir, callback, progress, [self.log] if self.log else [])
        self.every = checkpoint_every
        self.next_checkpoint = (agent.step // checkpoint_every + 1) * checkpoint_every

    def report(self, ended: np.ndarray, infos: dict) -> None:
        """The rows of the episodes that ended this step (and the callback's word), then the progress line."""
        if ended.any():
            done = np.flatnonzero(ended)
            self.episodes.finish(self.learner, done, infos["final_info"], self.log, self.ended)
        self.tick()

    def checkpoint(self) -> None:
        if self.run_dir is not None and self.learner.step >= self.next_checkpoint:
            self.save()
            self.next_checkpoint = (self.learner.step // self.every + 1) * self.every

    def save(self) -> None:
        self.learner.rollout = self.episodes.state(self.envs, self.obs, **self.extra())
        super().save()

    def __exit__(self, error, *rest) -> None:
        # the worlds stay with the agent, saved or not: a later learn() on them goes on from here
        self.learner.rollout = self.episodes.state(self.envs, self.obs, **self.extra())
        super().__exit__(error, *rest)
