"""PettingZoo's own checkers on every task, the AEC form and the max_cycles contract."""

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test

import marine_zoo


@pytest.mark.parametrize("task", list(marine_zoo.TASKS))
def test_parallel_api_every_task(task):
    parallel_api_test(marine_zoo.parallel_env(task=task), num_cycles=300)


@pytest.mark.parametrize("task", ["C", "D"])
def test_parallel_api_with_learning_target(task):
    parallel_api_test(marine_zoo.parallel_env(task=task, learning_targets=1), num_cycles=300)


def test_aec_api():
    api_test(marine_zoo.env(task="D", learning_targets=1), num_cycles=300)


def test_max_cycles():
    max_cycles_test(marine_zoo)


def test_possible_agents_and_cached_spaces():
    env = marine_zoo.parallel_env(task="D", learning_targets=2)
    assert env.possible_agents == ["own_ship", "target_0", "target_1"]
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
    assert env.action_space("own_ship").n == 7
    assert env.metadata["name"] == "marine_zoo_v0"


def test_every_task_shares_one_observation_space():
    # The curriculum copies networks between tasks: their input shapes must match.
    spaces = [marine_zoo.parallel_env(task=t).observation_space("own_ship") for t in marine_zoo.TASKS]
    assert all(s == spaces[0] for s in spaces)


def test_reset_task_option_switches_task():
    env = marine_zoo.parallel_env(task="A")
    env.reset(seed=0, options={"task": "D"})
    assert env.task.name == "D"
    assert len(env.world.ships) == 3 and not env.world.obstacles
    env.reset(seed=1)  # the switch persists
    assert env.task.name == "D"


def test_state_is_in_its_space():
    env = marine_zoo.parallel_env(task="B")
    env.reset(seed=0)
    state = env.state()
    assert env.state_space.contains(state)
    assert state[0] == 1.0 and np.isclose(state[1], 0.5)  # own ship present, x = 200 / 400
