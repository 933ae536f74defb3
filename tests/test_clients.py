"""Outside clients (issue 14, item 4): the ParallelEnv driven by RLlib and by SuperSuit + Stable-Baselines3.

Each training test trains one shared policy (parameter sharing: the own ship and both learning targets act
through the same network, each on its own observation) with PPO on Task D with two learning targets and
kinematics observations, and checks that the reward moves up from where the untrained policy starts.
Precisely: the mean per-ship return of the episodes that end in the last three training iterations
(RLlib) or rollouts (SB3) is at least ``RISE`` above the untrained level. Both libraries start PPO from a
near-uniform policy (final layer initialised near zero), so the untrained level is the uniform random
policy's mean per-ship return over 500 seeded episodes (about -156; its first-iteration estimate, some 15
RLlib or 40 SB3 episodes, is too noisy: -139 to -179 measured for RLlib). A pipeline that learns nothing
stays at that level give or take about 10 (the noise of the last three iterations' 40-50 episodes) and
fails. Measured, last three iterations: RLlib -98 to -119 over 20 runs (not repeatable from one process to
the next: its sampling depends on PYTHONHASHSEED), SB3 -88.6 (repeatable with its seed).

Both clients need a small adapter, in marine_zoo.wrappers:

- RLlib's ``ParallelPettingZooEnv`` sets ``"__all__"`` to all(terminations) and, apart, all(truncations):
  an episode whose ships end part terminated and part truncated (the own ship reaches its goal and the
  targets still sailing are truncated) never ends for RLlib, which then steps an env with no agents.
- SuperSuit's ``pettingzoo_env_to_vec_env_v1`` has one slot per ship and refuses ships that leave before
  the others; its ``black_death_v3`` (3.11.0) tests ``terminations & truncations`` for the episode's end,
  never true here, so the episode never ends for it either. ``BlackDeath`` is that wrapper with the
  episode's end fixed.

The clients are the ``[ray]`` and ``[sb3]`` extras, which ``make install`` installs: these tests import
them and fail, rather than skip, when they are missing.
"""

import functools

import numpy as np
import pytest

import marine_zoo
from marine_zoo.wrappers import BlackDeath, rllib_env

RISE = 20.0  # per ship, in reward units (the typical reward: +200 goal, -200 collision, -1 a step)
ENV_KWARGS = {"task": "D", "learning_targets": 2, "obs_type": "kinematics"}
STRAIGHT = 3  # a4: ahead at full speed


@functools.cache
def untrained_level(episodes: int = 500) -> float:
    """Mean per-ship return of the uniform random policy, one episode per seed 0..episodes-1."""
    rng = np.random.default_rng(0)
    env = marine_zoo.parallel_env(**ENV_KWARGS)
    total, ships = 0.0, 0
    for seed in range(episodes):
        env.reset(seed=seed)
        ships += len(env.agents)
        while env.agents:
            _, rewards, _, _, _ = env.step({a: int(rng.integers(7)) for a in env.agents})
            total += sum(rewards.values())
    return total / ships


def assert_reward_moves(client: str, returns_by_iteration: list[list[float]]) -> None:
    first = returns_by_iteration[0]
    last = [r for it in returns_by_iteration[-3:] for r in it]
    assert len(first) >= 10 and len(last) >= 30, "too few episodes ended to judge the reward"
    level = untrained_level()
    report = (
        f"{client}: mean return per ship: untrained (random policy) {level:.1f}, first iteration "
        f"{np.mean(first):.1f}, last three {np.mean(last):.1f}"
    )
    print(report)
    assert np.mean(last) >= level + RISE, report


# ---------------------------------------------------------------------------------------------- RLlib
def mixed_end_episode():
    """A seed whose last step, sailing straight, ends the own ship terminated and a target truncated."""
    for seed in range(50):
        env = marine_zoo.parallel_env(**ENV_KWARGS)
        env.reset(seed=seed)
        while True:
            live = list(env.agents)
            _, _, terminations, truncations, _ = env.step({a: STRAIGHT for a in live})
            if not env.agents:
                break
        if terminations.get("own_ship") and any(truncations.values()):
            return seed
    raise AssertionError("no mixed terminated/truncated end in 50 straight episodes")


def test_rllib_adapter_ends_an_episode_whose_ships_end_differently():
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    seed = mixed_end_episode()
    for wrap, ends in ((ParallelPettingZooEnv, False), (rllib_env, True)):
        env = wrap(marine_zoo.parallel_env(**ENV_KWARGS))
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminations, truncations, _ = env.step({a: STRAIGHT for a in obs})
            if not env.par_env.agents:
                break
        assert (terminations["__all__"] or truncations["__all__"]) is ends, wrap.__name__


def test_rllib_ppo_shared_policy_reward_moves(tmp_path, monkeypatch):
    import ray
    import ray.tune.trainable.trainable as trainable
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    monkeypatch.setattr(trainable, "DEFAULT_STORAGE_PATH", str(tmp_path), raising=False)  # not ~/ray_results
    register_env("marine_zoo_D2", lambda cfg: rllib_env(marine_zoo.parallel_env(**ENV_KWARGS)))
    iteration = [0]
    returns = [[] for _ in range(10)]

    def on_episode_end(episode, **kwargs):  # runs in this process: num_env_runners=0
        returns[iteration[0]].append(episode.get_return() / len(episode.agent_ids))  # per ship

    config = (
        PPOConfig()
        .environment("marine_zoo_D2")
        .env_runners(num_env_runners=0, num_envs_per_env_runner=4)
        .learners(num_learners=0)
        .multi_agent(policies={"shared"}, policy_mapping_fn=lambda agent_id, episode, **kw: "shared")
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(
                rl_module_specs={"shared": RLModuleSpec(model_config={"fcnet_hiddens": [64, 64]})}
            )
        )
        .training(train_batch_size_per_learner=1000, minibatch_size=250, num_epochs=4, lr=1e-3)
        .callbacks(on_episode_end=on_episode_end)
        .debugging(seed=0)
    )
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        algo = config.build_algo()
        for i in range(len(returns)):
            iteration[0] = i
            result = algo.train()
        assert set(algo.config.policies) == {"shared"}  # one network for all three ships
        assert result["env_runners"]["num_agent_steps_sampled_lifetime"].keys() >= {
            "own_ship", "target_0", "target_1"
        }  # fmt: skip
        algo.stop()
    finally:
        ray.shutdown()
    assert_reward_moves("RLlib PPO", returns)


# ---------------------------------------------------------------------------- SuperSuit + Stable-Baselines3
def first_early_finish():
    """(seed, step) of the first straight episode in which a target finishes before the own ship."""
    for seed in range(50):
        env = marine_zoo.parallel_env(**ENV_KWARGS)
        env.reset(seed=seed)
        while env.agents:
            before = set(env.agents)
            env.step({a: STRAIGHT for a in env.agents})
            if env.agents and set(env.agents) != before:
                return seed, env.steps
    raise AssertionError("no target finished early in 50 straight episodes")


def test_supersuit_needs_black_death_and_ours_keeps_every_slot_to_the_end():
    import supersuit as ss

    seed, step = first_early_finish()
    plain = ss.pettingzoo_env_to_vec_env_v1(marine_zoo.parallel_env(**ENV_KWARGS))
    plain.reset(seed=seed)
    with pytest.raises(AssertionError, match="varying numbers of active agents"):
        for _ in range(step):
            plain.step(np.full(3, STRAIGHT))

    raw = marine_zoo.parallel_env(**ENV_KWARGS)
    raw.reset(seed=seed)
    vec = ss.pettingzoo_env_to_vec_env_v1(BlackDeath(marine_zoo.parallel_env(**ENV_KWARGS)))
    vec.reset(seed=seed)
    slots = {a: i for i, a in enumerate(raw.possible_agents)}
    gone = set()
    while raw.agents:
        live = list(raw.agents)
        _, raw_rewards, _, _, _ = raw.step({a: STRAIGHT for a in live})
        obs, rewards, terminations, truncations, _ = vec.step(np.full(3, STRAIGHT))
        over = not raw.agents
        assert terminations.tolist() == [over] * 3 and truncations.tolist() == [over] * 3
        for agent, i in slots.items():
            if agent in gone:
                assert rewards[i] == 0.0 and (over or not obs[i].any())  # a black-dead slot
            else:
                assert rewards[i] == raw_rewards[agent]
        gone |= set(live) - set(raw.agents)
    assert gone == set(raw.possible_agents)


# SB3's VecEnv asks SuperSuit's wrapper for render_mode through get_attr, which it does not forward.
@pytest.mark.filterwarnings("ignore:The `render_mode` attribute is not defined:UserWarning")
def test_supersuit_sb3_ppo_shared_policy_reward_moves():
    import supersuit as ss
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    n_steps, rollouts = 256, 20

    class EpisodeReturns(BaseCallback):
        def __init__(self):
            super().__init__()
            self.by_rollout = [[]]

        def _on_rollout_end(self):
            self.by_rollout.append([])

        def _on_step(self):
            self.by_rollout[-1] += [i["episode"]["r"] for i in self.locals["infos"] if "episode" in i]
            return True

    vec = ss.pettingzoo_env_to_vec_env_v1(BlackDeath(marine_zoo.parallel_env(**ENV_KWARGS)))  # 3 slots
    vec = ss.concat_vec_envs_v1(vec, 4, num_cpus=0, base_class="stable_baselines3")  # 12 slots, one policy
    vec.venv.reset(seed=0)  # copy k gets seed k; SuperSuit's SB3 wrapper cannot take a seed itself
    vec = VecNormalize(VecMonitor(vec), norm_obs=False, norm_reward=True)  # VecMonitor sees the raw reward
    set_random_seed(0)  # not PPO(seed=...): that calls vec.seed(), which SuperSuit's wrapper lacks
    model = PPO(
        "MlpPolicy", vec, n_steps=n_steps, batch_size=256, n_epochs=4, learning_rate=1e-3,
        policy_kwargs={"net_arch": [64, 64]}, device="cpu",
    )  # fmt: skip
    log = EpisodeReturns()
    model.learn(total_timesteps=n_steps * vec.num_envs * rollouts, callback=log)
    by_rollout = log.by_rollout[:rollouts]
    assert len(by_rollout) == rollouts
    assert_reward_moves("SB3 PPO", by_rollout)
