"""The replay DQN on a batched env: ``DQNAgent.learn(envs)`` with ``envs`` a `marine_zoo.vector_env` in
``autoreset_mode="same_step"``.

Each step chooses every world's action from one forward pass (`agents.batched.choose`: Eq. 11's belief
schedule at the global step), steps all worlds, and counts N transitions: one call of the agent's
`_learn_step` each, so the replay ratio is DQN's own, one update per ``train_freq`` transitions (raise
``train_freq`` to trade sample efficiency for wall time). A world's transitions reach the shared replay when
its episode ends, all at once and in order, so n-step returns stay exact per world (the replay reads them
forward); until then they wait in the world's own list. A checkpoint (between two batched steps, the first
past each ``checkpoint_every``) holds the replay, the worlds, those waiting lists and the episodes in
progress, so a resumed run is the same run.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path

import numpy as np
import torch

from agents import checkpoint
from agents.batched import Episodes, check_batched_env, choose
from agents.metrics_log import MetricsLog, Progress

_COLUMNS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated")


def learn_dqn_batched(
    agent, envs, total_steps: int, run_dir=None, callback=None, progress=True, checkpoint_every=10_000
):
    """`DQNAgent.learn` on a batched env, until the global step (transitions of all worlds) reaches
    ``total_steps``. Returns the agent."""
    check_batched_env(agent, envs, "algo='dqn' on a batched env")
    cfg, n = agent.config, envs.num_envs
    agent._symmetry = getattr(envs, "symmetry", None) if cfg.mirror_augment else None
    if agent.replay is None:
        agent.replay = agent._make_replay()
    episodes = Episodes(n)
    waiting: list[list[tuple]] = [[] for _ in range(n)]  # each world's transitions of its episode so far
    if agent.rollout is not None:
        obs = episodes.restore(envs, agent.rollout)
        waiting = [_unpack(w) for w in agent.rollout["waiting"]]
    else:
        obs = envs.reset(seed=agent.seed)[0]
    run_dir = Path(run_dir) if run_dir is not None else None
    log = MetricsLog(run_dir, agent.step) if run_dir is not None else None
    bar = Progress(agent.step, total_steps, progress)
    recent, stop = deque(maxlen=100), False
    next_checkpoint = (agent.step // checkpoint_every + 1) * checkpoint_every
    try:
        while agent.step < total_steps and not stop:
            x = torch.from_numpy(obs).to(agent.device)
            with torch.inference_mode():
                q = agent.q_net(x)
                if agent.two_networks:
                    q = q + agent.target_net(x)
            actions = choose(agent, q, x, episodes)
            next_obs, rewards, terminated, truncated, infos = envs.step(actions)
            ended = terminated | truncated
            arrived = np.where(ended[:, None], infos["final_obs"], next_obs) if ended.any() else next_obs
            scaled = rewards * cfg.reward_scale
            for i in range(n):
                waiting[i].append((obs[i], int(actions[i]), float(scaled[i]), arrived[i], bool(terminated[i]),
                                   bool(truncated[i])))  # fmt: skip
            episodes.step(rewards)
            done = np.flatnonzero(ended)
            for i in done:
                for transition in waiting[i]:
                    agent.replay.add(*transition)
                waiting[i] = []
            losses = [loss for loss in (agent._learn_step(total_steps) for _ in range(n)) if loss is not None]
            if losses:
                episodes.add_loss(float(torch.stack(losses).mean()))
            if done.size:
                stop = episodes.finish(agent, done, infos["final_info"], log, recent, callback)
            obs = next_obs
            if run_dir is not None and agent.step >= next_checkpoint:
                agent.rollout = episodes.state(envs, obs, waiting=[_pack(w) for w in waiting])
                agent.save(run_dir / checkpoint.RESUME_NAME)
                next_checkpoint = (agent.step // checkpoint_every + 1) * checkpoint_every
            bar.update(agent.step, agent.episode, recent)
    finally:
        agent.rollout = episodes.state(envs, obs, waiting=[_pack(w) for w in waiting])
        bar.update(agent.step, agent.episode, recent, force=True)
        bar.close()
        if log is not None:
            log.close()
    if run_dir is not None:
        agent.save(run_dir / checkpoint.RESUME_NAME)
    return agent


def _pack(transitions: list[tuple]) -> dict:
    """A world's waiting transitions as tensors (what a checkpoint can hold)."""
    if not transitions:
        return {}
    columns = list(zip(*transitions, strict=True))
    return {name: torch.from_numpy(np.array(column)) for name, column in zip(_COLUMNS, columns, strict=True)}


def _unpack(packed: dict) -> list[tuple]:
    if not packed:
        return []
    columns = [packed[name].numpy() for name in _COLUMNS]
    return [
        (o, int(a), float(r), no, bool(te), bool(tr)) for o, a, r, no, te, tr in zip(*columns, strict=True)
    ]
