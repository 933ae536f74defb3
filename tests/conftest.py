"""Shared test helpers."""

import math

import pytest
import torch

import marine_zoo

NORTH = math.pi / 2


def own(x=200.0, y=30.0, heading=NORTH, **kw):
    return {"position": [x, y], "heading": heading, **kw}


def target(x, y, heading, speed=20.0, radius=10.0, **kw):
    return {"position": [x, y], "heading": heading, "speed": speed, "radius": radius, **kw}


@pytest.fixture
def make_scenario_env():
    """An env reset to an explicit scenario: make(scenario, **env_kwargs) -> (env, observations)."""

    def make(scenario, seed=0, **kwargs):
        env = marine_zoo.parallel_env(**{"task": "D", **kwargs})
        observations, _ = env.reset(seed=seed, options={"scenario": scenario})
        return env, observations

    return make


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One torch thread per test: the suite shares 2 cores, and more threads only contend."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def assert_resumes_exactly(make_agent, make_envs, tmp_path, total: int, every: int):
    """``make_agent()`` on ``make_envs()``: ``total`` steps straight equal ``total // 2``, a save, a load and
    the rest, to the bit (weights, counters, metrics.csv); checkpoints every ``every`` steps. Returns the
    resumed agent."""
    from agents import DQNAgent

    straight = make_agent()
    straight.learn(make_envs(), total, tmp_path / "a", progress=False, checkpoint_every=every)
    make_agent().learn(make_envs(), total // 2, tmp_path / "b", progress=False, checkpoint_every=every)
    resumed = DQNAgent.load(tmp_path / "b" / "checkpoint.pt", device="cpu")
    resumed.learn(make_envs(), total, tmp_path / "b", progress=False, checkpoint_every=every)
    for a, b in zip(straight.q_net.state_dict().values(), resumed.q_net.state_dict().values(), strict=True):
        assert torch.equal(a, b)
    counters = ("step", "episode", "updates")
    assert [getattr(straight, c) for c in counters] == [getattr(resumed, c) for c in counters]
    assert straight.episode > 0 and straight.updates > 0
    assert (tmp_path / "a" / "metrics.csv").read_text() == (tmp_path / "b" / "metrics.csv").read_text()
    return resumed


def assert_pqn_resumes_exactly(make_envs, tmp_path, total: int, every: int, exploration_steps: int) -> None:
    """`assert_resumes_exactly` for a small PQN learner on ``make_envs()``."""
    from agents import DQNAgent, DQNConfig

    envs = make_envs()
    config = DQNConfig.pqn().replace(num_envs=envs.num_envs, rollout_steps=16, hidden_sizes=(32, 32),
                                     exploration_steps=exploration_steps, lr_final_fraction=1.0)  # fmt: skip

    def agent():
        return DQNAgent(envs.single_observation_space, envs.single_action_space, config, seed=0, device="cpu")

    assert_resumes_exactly(agent, make_envs, tmp_path, total, every)
