"""The replay DQN on a batched env: ``DQNAgent.learn(envs)`` with ``envs`` a `marine_zoo.vector_env` in
``autoreset_mode="same_step"``.

Each step chooses every world's action from one forward pass (`agents.batched_run.choose`: Eq. 11's belief
schedule at the global step), steps all worlds, and counts N transitions: one call of the agent's
`learn_step` each, so the replay ratio is DQN's own, one update per ``train_freq`` transitions (raise
``train_freq`` to trade sample efficiency for wall time). A world's transitions reach the shared replay when
its episode ends, all at once and in order, so n-step returns stay exact per world (the replay reads them
forward); until then they wait in the world's own list. A checkpoint (between two batched steps, the first
past each ``checkpoint_every``) holds the replay, the worlds, those waiting lists and the episodes in
progress, so a resumed run is the same run.
"""

from __future__ import annotations

import numpy as np
import torch

from agents.batched_run import BatchedRun, check_batched_env, choose

_COLUMNS = ("obs", "actions", "rewards", "next_obs", "terminated", "truncated")


def learn_dqn_batched(
    agent, envs, total_steps: int, run_dir=None, callback=None, progress=True, checkpoint_every=10_000
):
    """`DQNAgent.learn` on a batched env, until the global step (transitions of all worlds) reaches
    ``total_steps``. Returns the agent."""
    check_batched_env(agent, envs, "algo='dqn' on a batched env")
    cfg, n = agent.config, envs.num_envs
    agent.prepare_learning(getattr(envs, "symmetry", None))
    waiting: list[list[tuple]] = [[] for _ in range(n)]  # each world's transitions of its episode so far
    if agent.rollout is not None:
        waiting = [_unpack(w) for w in agent.rollout["waiting"]]
    extra = lambda: {"waiting": [_pack(w) for w in waiting]}  # noqa: E731
    with BatchedRun(agent, envs, total_steps, run_dir, callback, progress, checkpoint_every, extra) as run:
        while run.going():
            obs = run.obs
            x = torch.from_numpy(obs).to(agent.device)
            q = agent.q_values(x)
            actions = choose(agent, q, x, run.episodes)
            run.obs, rewards, terminated, truncated, infos = envs.step(actions)
            ended = terminated | truncated
            arrived = run.obs
            if ended.any():  # an ended world's transition arrives at its last observation
                arrived = run.obs.copy()
                arrived[ended] = infos["final_obs"][ended]
            scaled = rewards * cfg.reward_scale
            for i in range(n):  # copies: a view keeps the whole step's array alive until the episode ends
                waiting[i].append((obs[i].copy(), int(actions[i]), float(scaled[i]), arrived[i].copy(),
                                   bool(terminated[i]), bool(truncated[i])))  # fmt: skip
            run.episodes.step(rewards)
            for i in np.flatnonzero(ended):
                for transition in waiting[i]:
                    agent.replay.add(*transition)
                waiting[i] = []
            losses = [loss for loss in (agent.learn_step(total_steps) for _ in range(n)) if loss is not None]
            if losses:
                run.episodes.add_loss(float(torch.stack(losses).mean()))
            run.report(ended, infos)
            run.checkpoint()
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
