"""Adapters for outside multi-agent clients (docs/clients.md).

Ships of one episode may end at different steps, and some terminated while others are truncated; that is
PettingZoo's contract, but two popular clients assume otherwise:

- SuperSuit's ``pettingzoo_env_to_vec_env_v1`` keeps one slot per ship and refuses ships that leave before
  the others; its ``black_death_v3`` (3.11.0) ends the episode on ``terminations & truncations``, never
  true here. `BlackDeath` is that wrapper with the end fixed.
- RLlib's ``ParallelPettingZooEnv`` sets ``"__all__"`` from all(terminations) and, apart, all(truncations),
  so an episode whose ships end part terminated and part truncated never ends for it. `rllib_env` wraps a
  ParallelEnv so that it does (RLlib is the ``[ray]`` extra; it is imported only here).
"""

from __future__ import annotations

import functools

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper


class BlackDeath(BaseParallelWrapper):
    """A ship that finishes before the others stays in every dict with a zero observation, reward 0 and an
    empty info (its actions are dropped) until the last ship finishes; then every ship is done at once
    (terminated and truncated, as SuperSuit marks them)."""

    def reset(self, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        self.agents = list(self.env.agents)
        return obs, infos

    def step(self, actions):
        obs, rewards, _, _, infos = self.env.step({a: actions[a] for a in self.env.agents})  # live ships
        for agent in self.agents:
            if agent not in obs:  # finished at an earlier step
                obs[agent] = np.zeros_like(self.observation_space(agent).low)
                rewards[agent], infos[agent] = 0.0, {}
        over = not self.env.agents
        done = {agent: over for agent in self.agents}
        if over:
            self.agents = []
        return obs, rewards, done, dict(done), infos


def rllib_env(par_env):
    """``par_env`` as an RLlib ``MultiAgentEnv`` whose episode ends when no ship is left, however each
    one ended (``"__all__"`` terminated if any ship terminated, else truncated)."""
    return _rllib_class()(par_env)


@functools.cache
def _rllib_class():
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    class MarineZooRLlibEnv(ParallelPettingZooEnv):
        def step(self, action_dict):
            obs, rewards, terminations, truncations, infos = self.par_env.step(action_dict)
            over = not self.par_env.agents
            terminations["__all__"] = over and any(terminations.values())
            truncations["__all__"] = over and not terminations["__all__"]
            return obs, rewards, terminations, truncations, infos

    return MarineZooRLlibEnv
