"""The pixel replay's memory: bytes per transition and the process's resident set after 50,000 transitions.

    .venv/bin/python benchmarks/pixel_replay_memory.py [--transitions 50000] [--batched 16]

Fills the paper preset's replay (`agents.replay.FrameReplay`, capacity 50,000) with real 4 x 84 x 84 stacks of
Task D under random actions, from the own-ship env or, with ``--batched N``, from N batched pixel worlds whose
episodes arrive whole (as `agents.dqn_batched` stores them), and prints the frames stored per transition, the
buffer's bytes per transition and the process's peak RSS before and after (Linux ``ru_maxrss``).
"""

from __future__ import annotations

import argparse
import resource

import gymnasium as gym
import numpy as np

import marine_zoo
from agents import DQNConfig
from agents.replay import make_replay


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--transitions", type=int, default=50_000)
    p.add_argument("--batched", type=int, default=0, help="N batched worlds (0: the own-ship env)")
    args = p.parse_args()
    config = DQNConfig.paper()
    rng = np.random.default_rng(0)
    env = gym.make("marine_zoo/TaskD-v0", obs_type="pixels")
    replay = make_replay(env.observation_space, config.buffer_size, config.batch_size)
    before = rss_mb()
    if args.batched:
        envs = marine_zoo.vector_env("D", args.batched, obs_type="pixels", autoreset_mode="same_step")
        obs, _ = envs.reset(seed=0)
        waiting = [[] for _ in range(args.batched)]
        while replay.head < args.transitions:
            actions = rng.integers(7, size=args.batched)
            nxt, rewards, term, trunc, infos = envs.step(actions)
            ended = term | trunc
            arrived = nxt.copy()
            arrived[ended] = infos["final_obs"][ended] if ended.any() else arrived[ended]
            for i in range(args.batched):
                waiting[i].append((obs[i].copy(), int(actions[i]), float(rewards[i]), arrived[i].copy(),
                                   bool(term[i]), bool(trunc[i])))  # fmt: skip
            for i in np.flatnonzero(ended):
                for t in waiting[i]:
                    replay.add(*t)
                waiting[i] = []
            obs = nxt
    else:
        obs, _ = env.reset(seed=0)
        while replay.head < args.transitions:
            nxt, reward, term, trunc, _ = env.step(int(rng.integers(7)))
            replay.add(obs, 0, reward, nxt, term, trunc)
            obs = env.reset()[0] if term or trunc else nxt
    n = min(replay.head, replay.capacity)
    buffer = replay.frames.nbytes + replay.obs_ids.nbytes + replay.next_ids.nbytes
    source = f"batched {args.batched}" if args.batched else "own-ship env"
    print(f"{source}: {replay.head:,} transitions, "
          f"{replay.n_frames / replay.head:.2f} frames stored per transition; buffer {buffer / 1e6:.0f} MB "
          f"({buffer / replay.capacity:,.0f} bytes per transition at capacity {replay.capacity:,}); "
          f"peak RSS {before:.0f} MB before, {rss_mb():.0f} MB after ({n:,} held)")  # fmt: skip


if __name__ == "__main__":
    main()
