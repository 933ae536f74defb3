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
