"""Bad input raises ValueError naming the bad value and what is allowed."""

import gymnasium as gym
import pytest
from conftest import own, target

import marine_zoo
import marine_zoo.spec


def test_unknown_task():
    with pytest.raises(ValueError, match="unknown task 'E'.*'A'"):
        marine_zoo.parallel_env(task="E")
    env = marine_zoo.parallel_env(task="A")
    with pytest.raises(ValueError, match="unknown task 'Z'"):
        env.reset(options={"task": "Z"})


def test_unknown_keyword_and_options():
    with pytest.raises(ValueError, match=r"unknown keyword\(s\) \['speed'\].*allowed.*'task'"):
        marine_zoo.parallel_env(speed=3)
    with pytest.raises(ValueError, match=r"unknown keyword\(s\) \['colour'\]"):
        gym.make("marine_zoo/TaskA-v0", colour="red")
    with pytest.raises(ValueError, match="unknown obs_type 'radar'.*'kinematics'"):
        marine_zoo.parallel_env(obs_type="radar")
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['rays'\] for obs_type 'kinematics'"):
        marine_zoo.parallel_env(obs_options={"rays": 3})
    with pytest.raises(ValueError, match="unknown action_type 'joystick'"):
        marine_zoo.parallel_env(action_type="joystick")
    with pytest.raises(ValueError, match="learning_targets=1 but task 'A' has 0 target ships"):
        marine_zoo.parallel_env(task="A", learning_targets=1)
    with pytest.raises(ValueError, match="max_cycles must be an int >= 1, got 0"):
        marine_zoo.parallel_env(max_cycles=0)


@pytest.mark.parametrize("action", [7, -1, 2.5, "left", None])
def test_action_outside_the_space(action):
    env = marine_zoo.parallel_env(task="C")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action .* for 'own_ship' is outside Discrete\(7\): use 0..6"):
        env.step({"own_ship": action})


def test_continuous_action_outside_the_box():
    env = marine_zoo.parallel_env(task="C", action_type="continuous")
    env.reset(seed=0)
    env.step({"own_ship": [10.0, 0.0]})
    with pytest.raises(ValueError, match=r"outside the continuous space: v in \[0, 10\]"):
        env.step({"own_ship": [12.0, 0.0]})


def test_missing_or_extra_agent_actions():
    env = marine_zoo.parallel_env(task="C", learning_targets=1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \[.target_0.\]"):
        env.step({"own_ship": 3})
    with pytest.raises(ValueError, match=r"actions for agent\(s\) \['target_5'\] that are not live"):
        env.step({"own_ship": 3, "target_0": 3, "target_5": 3})


@pytest.mark.parametrize(
    ("scenario", "message"),
    [
        ({"obstacles": []}, r"scenario is missing field\(s\) \['own_ship'\]"),
        ({"own_ship": {"heading": 0}}, r"own_ship is missing field\(s\) \['position'\]"),
        (
            {"own_ship": own(), "obstacles": [{"position": [100, 100]}]},
            r"obstacles\[0\] is missing.*'radius'",
        ),
        (
            {"own_ship": own(), "obstacles": [{"position": [100, 100], "radius": -5}]},
            r"radius must be a finite number > 0",
        ),
        ({"own_ship": own(450, 30)}, r"own_ship.position \[450.0, 30.0\] is outside the area"),
        ({"own_ship": own(), "obstacles": [{"position": [205, 40], "radius": 20}]}, "overlap at the start"),
        (
            {"own_ship": own(), "targets": [target(50, 50, 0.0, behavior="zigzag")]},
            "unknown targets.0..behavior",
        ),
        ({"own_ship": own(), "targets": [target(50, 50, 0.0, colour=1)]}, r"unknown field\(s\) \['colour'\]"),
    ],
)
def test_malformed_scenario(scenario, message):
    env = marine_zoo.parallel_env(task="D")
    with pytest.raises(ValueError, match=message):
        env.reset(options={"scenario": scenario})


def test_task_spec_validation():
    with pytest.raises(ValueError, match="unknown dynamics 'huge'"):
        marine_zoo.TASKS["A"].replace(dynamics="huge")
    with pytest.raises(ValueError, match="TaskSpec.obstacle_radius must be a finite number >= 0"):
        marine_zoo.TASKS["A"].replace(obstacle_radius=-1.0)
    with pytest.raises(ValueError, match=r"unknown TaskSpec field\(s\) \['radius'\]"):
        marine_zoo.TASKS["A"].replace(radius=3)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("heading", float("nan"), r"own_ship.heading must be a finite number, got nan"),
        ("speed", float("inf"), r"own_ship.speed must be a finite number >= 0, got inf"),
        ("radius", float("nan"), r"own_ship.radius must be a finite number > 0, got nan"),
    ],
)
def test_a_scenario_refuses_non_finite_numbers(field, value, message):
    env = marine_zoo.parallel_env(task="A")
    with pytest.raises(ValueError, match=message):
        env.reset(options={"scenario": {"own_ship": {**own(), field: value}}})


def test_a_scenario_larger_than_the_state_layout_is_refused():
    # Task D's env has state() slots for 8 ships (marine_zoo.spec.STATE_SHIPS, more than the task's 3): a
    # ninth would be dropped from it silently (tests/test_scale.py: a task that holds more sizes it larger)
    assert marine_zoo.parallel_env(task="D").state_slots == (marine_zoo.spec.STATE_SHIPS, 8) == (8, 8)
    targets = [target(40 + 40 * k, 300, 0.0) for k in range(marine_zoo.spec.STATE_SHIPS)]
    env = marine_zoo.parallel_env(task="D")
    with pytest.raises(ValueError, match=r"holds 8 targets and 0 obstacles; at most 7 targets"):
        env.reset(options={"scenario": {"own_ship": own(), "targets": targets}})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (
            {"obs_options": {"velocity_scale": float("nan")}},
            r"velocity_scale must be a finite number > 0, got nan",
        ),
        (
            {"obs_type": "lidar", "obs_options": {"max_range": float("inf")}},
            r"max_range \(px\) must be a finite",
        ),
        ({"obs_options": {"k_nearest": True}}, r"k_nearest must be an int >= 1, got True"),
        (
            {"reward": "enhanced", "reward_options": {"w_dev": float("nan")}},
            r"reward option w_dev must be a finite",
        ),
        (
            {"reward_options": {"step_reward": "-1"}},
            r"reward option step_reward must be a finite number, got '-1'",
        ),
        ({"end_on_own_done": "false"}, r"end_on_own_done must be true or false, got 'false'"),
        ({"max_cycles": True}, r"max_cycles must be an int >= 1, got True"),
        ({"learning_targets": 1.5}, r"learning_targets must be an int >= 0, got 1.5"),
    ],
)
def test_env_options_refuse_values_that_would_be_read_wrongly(kwargs, message):
    with pytest.raises(ValueError, match=message):
        marine_zoo.parallel_env(task="D", **kwargs)


@pytest.mark.parametrize(
    ("frame_stack", "message"),
    [
        (2.7, r"frame_stack must be an int >= 1, got 2.7"),
        (10**6, r"frame_stack must be an int in 1..64, got 1000000"),
    ],
)
def test_frame_stack_must_be_a_small_int(frame_stack, message):
    with pytest.raises(ValueError, match=message):
        gym.make("marine_zoo/TaskA-v0", obs_type="pixels", frame_stack=frame_stack)


def test_a_task_spec_refuses_nan():
    with pytest.raises(ValueError, match=r"TaskSpec.target_speed must be a finite number >= 0, got nan"):
        marine_zoo.TASKS["D"].replace(target_speed=float("nan"))
