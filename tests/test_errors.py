"""Bad input raises ValueError naming the bad value and what is allowed (a TypeError that is a ValueError
too for a value of the wrong type: `marine_zoo.validation.InputTypeError`)."""

import math
import re
import signal
import warnings
from contextlib import contextmanager

import gymnasium as gym
import numpy as np
import pytest
from conftest import NORTH, own, target

import marine_zoo
import marine_zoo.spec
from marine_zoo import kernels, rules
from marine_zoo.spec import MAX_RADIUS, MAX_SHIP_SPEED
from marine_zoo.validation import InputTypeError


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
            r"obstacles\[0\].radius must be a number in \(0, 100\] px, got -5",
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
        ("speed", float("inf"), r"own_ship.speed must be a number in \[0, 100\] px/step, got inf"),
        ("radius", float("nan"), r"own_ship.radius must be a number in \(0, 100\] px, got nan"),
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


# ------------------------------------------------------------------------------------------------------
# Issue 22, the env side: every physical input in a stated range, every refusal clear, on every API.


class _Hang(BaseException):
    pass


@contextmanager
def time_limit(seconds: float):
    """Fail a call that runs past ``seconds`` instead of hanging the suite (Python code only)."""

    def alarm(signum, frame):
        raise _Hang(f"ran past {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


FAST_TARGET = {"own_ship": {"position": [200, 30]},
               "targets": [{"position": [100, 200], "heading": 0.3, "speed": 1e9, "radius": 10}]}  # fmt: skip


@pytest.mark.parametrize("speed", [1e9, 1e5, 400, 100.5])
def test_a_target_faster_than_its_range_is_refused_at_once_not_a_hang(speed):
    # It used to be taken: at 1e9 px/step reset() never returned (the folded CPA walked one bounce at a
    # time), and from about 400 px/step the observation left its space.
    scenario = {**FAST_TARGET, "targets": [{**FAST_TARGET["targets"][0], "speed": speed}]}
    env = marine_zoo.parallel_env(task="D")
    with (
        time_limit(5.0),
        pytest.raises(ValueError, match=r"targets\[0\].speed must be a number in \[0, 100\] px/step"),
    ):
        env.reset(seed=0, options={"scenario": scenario})
    with time_limit(5.0), pytest.raises(ValueError, match=r"targets\[0\].speed"):
        marine_zoo.vector_env(task="C", num_envs=1).reset(
            options={"scenarios": [{**scenario, "targets": scenario["targets"][:1]}]}
        )


@pytest.mark.parametrize("compiled", [False, True])
def test_the_folded_cpa_is_bounded_whatever_the_speed_and_horizon(compiled):
    cpa = kernels.compiled(rules.reflected_cpa) if compiled else rules.reflected_cpa
    cpa(200.0, 30.0, 0.0, 10.0, 10.0, 100.0, 200.0, 20.0, 6.0, 10.0, 400.0, 400.0, 20.0)  # compiled here
    with time_limit(5.0):
        for v, horizon in ((1e9, 20.0), (1e300, 20.0), (20.0, 1e12), (5e-324, 1e300)):
            t, d = cpa(200.0, 30.0, 0.0, 10.0, 10.0, 100.0, 200.0, v, 0.3 * v, 10.0, 400.0, 400.0, horizon)
            assert math.isfinite(d) and not math.isnan(t)
        # a ship as wide as the area: every wall hit is at once, the bound ends it
        t, d = cpa(200.0, 30.0, 0.0, 10.0, 10.0, 200.0, 200.0, 5.0, 5.0, 200.0, 400.0, 400.0, 20.0)
        assert math.isfinite(d)


def test_the_folded_cpa_meets_far_fewer_walls_than_its_bound_at_the_allowed_extremes():
    """At the allowed extremes (speed 100 along an axis, radius 100) within the default 20-step horizon a
    path meets 10 walls: the bound (`rules.MAX_FOLDS`) never cuts an in-range observation short, so it is
    the same as with no bound."""
    span = 400.0 - 2 * MAX_RADIUS
    assert MAX_SHIP_SPEED * 20.0 / span + 2 <= 16 < rules.MAX_FOLDS


@pytest.mark.parametrize("compiled", [False, True])
def test_mirroring_back_folds_a_ship_that_crossed_more_than_the_area(compiled):
    mirror = kernels.compiled(rules.mirror_back) if compiled else rules.mirror_back
    # one mirroring, as always: the same numbers as before
    assert mirror(-5.0, 200.0, math.pi, 10.0, 400.0, 400.0)[:2] == (25.0, 200.0)
    # past one mirroring (a small area, a ship started on the wall): folded inside, as many times as it takes
    for x in (-1000.0, 1234.5, -1e9, 1e12):
        nx, ny, h = mirror(x, 50.0, 0.25, 10.0, 100.0, 100.0)
        assert 10.0 <= nx <= 90.0 and ny == 50.0 and 0.0 <= h < 2 * math.pi


def _extreme_scenarios():
    """Scenarios at the ends of the allowed ranges: the fastest ships, the largest, on walls and corners."""
    fast, big = MAX_SHIP_SPEED, MAX_RADIUS
    yield {
        "own_ship": {"position": [200, 200], "radius": 5e-324, "speed": fast},
        "targets": [
            {"position": [0, 0], "heading": 1.0, "speed": fast, "radius": big},
            {"position": [400, 400], "heading": 4.0, "speed": fast, "radius": 1e-9},
        ],
    }
    yield {
        "own_ship": {"position": [0, 200], "heading": math.pi, "speed": fast, "radius": 10},
        "targets": [
            {"position": [400, 0], "heading": 2.0, "speed": fast, "radius": big},
            {"position": [399, 399], "heading": 1e300, "speed": fast, "radius": 1},
        ],
    }
    yield {"own_ship": {"position": [200, 0], "heading": -math.pi / 2, "speed": 0, "radius": big},
           "targets": [{"position": [400, 200], "heading": 0.0, "speed": fast, "radius": 10},
                       {"position": [5e-324, 400], "heading": 0.7, "speed": fast, "radius": 20}],
           "obstacles": [{"position": [400, 400], "radius": 1}]}  # fmt: skip


@pytest.mark.parametrize("obs_type", ["kinematics", "lidar", "pixels"])
@pytest.mark.parametrize("action_type", ["discrete", "continuous"])
def test_observations_stay_in_their_space_at_the_extremes_of_the_ranges(obs_type, action_type):
    actions = [3, 0, 6] if action_type == "discrete" else [[10.0, 0.35], [0.0, -0.35], [5.0, 0.0]]
    for scenario in _extreme_scenarios():
        env = marine_zoo.parallel_env(
            task="D", obs_type=obs_type, action_type=action_type, learning_targets=1
        )
        obs, _ = env.reset(seed=0, options={"scenario": scenario})
        for step in range(40):
            for agent, o in obs.items():
                assert env.observation_space(agent).contains(o), (agent, step, o)
            assert env.state_space.contains(env.state())
            if not env.agents:
                break
            obs, *_ = env.step({a: actions[step % 3] for a in env.agents})


def test_the_batched_env_stays_in_its_space_at_the_extremes_of_the_ranges():
    scenarios = [{**s, "obstacles": []} for s in _extreme_scenarios()]
    for s in scenarios:
        s["own_ship"] = {**s["own_ship"], "radius": 10}
    envs = marine_zoo.vector_env(task="D", num_envs=len(scenarios))
    obs, _ = envs.reset(seed=0, options={"scenarios": scenarios})
    for step in range(60):
        assert envs.observation_space.contains(obs), step
        obs, rewards, *_ = envs.step(np.full(len(scenarios), step % 7))
        assert np.isfinite(rewards).all()


def test_numbers_of_every_real_type_are_taken_and_strings_and_bools_are_not():
    env = marine_zoo.parallel_env(task="C")
    taken = {"own_ship": {"position": np.array([200.0, 30.0]), "heading": np.float32(1.5)},
             "targets": [{"position": [np.int64(100), np.float32(300.5)], "heading": np.int32(0),
                          "speed": np.float32(20.0), "radius": np.uint8(10)}]}  # fmt: skip
    env.reset(seed=0, options={"scenario": taken})
    assert env.world.ships[1].speed == 20.0 and type(env.world.ships[1].x) is float
    for field, value in [("position", ["200", "30"]), ("position", [True, True]), ("position", [200, 30, 1]),
                         ("position", np.array(3.0)), ("position", None), ("speed", "20"),
                         ("radius", True), ("heading", None)]:  # fmt: skip
        target = {"position": [100, 300], "heading": 0.0, "speed": 20.0, "radius": 10.0, field: value}
        with pytest.raises(TypeError, match=rf"targets\[0\]\.{field} must be .*got {re.escape(repr(value))}"):
            env.reset(options={"scenario": {"own_ship": own(), "targets": [target]}})


def test_positions_of_the_wrong_type_are_refused_by_every_api():
    for bad in (["200", "30"], [True, True]):
        scenario = {"own_ship": {"position": bad}}
        for reset in (
            marine_zoo.parallel_env(task="A").reset,
            marine_zoo.env(task="A").reset,
            gym.make("marine_zoo/TaskA-v0").reset,
        ):
            with pytest.raises(TypeError, match=r"own_ship.position must be a point \[x, y\] of two numbers"):
                reset(options={"scenario": scenario})
        with pytest.raises(
            TypeError, match=r"options\['scenarios'\]\[0\]: own_ship.position must be a point"
        ):
            marine_zoo.vector_env(task="A", num_envs=1).reset(options={"scenarios": [scenario]})


def test_every_range_is_refused_by_name_in_a_task_spec_too():
    task = marine_zoo.TASKS["D"]
    for field, value, message in [
        ("target_speed", 1e9, r"TaskSpec.target_speed \(px/step\) must be a number in \[0, 100\]"),
        ("own_radius", 150.0, r"TaskSpec.own_radius \(px\) must be a number in \(0, 100\]"),
        ("width", 0.0, r"TaskSpec.width \(px\) must be a number in \[100, 2000\]"),
        ("own_start", (500.0, 30.0), r"TaskSpec.own_start \[500.0, 30.0\] is outside the area"),
        ("obstacle_region", (300.0, 100.0, 0.0, 10.0), r"obstacle_region .* is empty"),
    ]:
        with pytest.raises(ValueError, match=message):
            task.replace(**{field: value})


CIRCLE_OF_65 = [[200 + 50 * math.cos(k / 10), 250 + 50 * math.sin(k / 10)] for k in range(65)]


def test_obstacle_shapes_are_bounded_and_typed():
    env = marine_zoo.parallel_env(task="D")
    for obstacle, error, message in [
        ({"shape": "segment", "a": [10, 10], "b": [100, 10], "radius": 1e9}, ValueError,
         r"obstacles\[0\].radius must be a number in \[0, 100\] px"),
        ({"shape": "segment", "a": ["10", 10], "b": [100, 10]}, TypeError, r"obstacles\[0\].a must be a"),
        ({"shape": "polygon", "vertices": [[10, 10], [20, 10], [20, "x"]]}, TypeError,
         r"obstacles\[0\].vertices\[2\] must be a point"),
        ({"shape": "polygon", "vertices": CIRCLE_OF_65},
         ValueError, r"obstacles\[0\].vertices must be a list of 3 to 64 points"),
        ({"position": [200, 200], "radius": 101}, ValueError, r"obstacles\[0\].radius must be a number in"),
    ]:  # fmt: skip
        with pytest.raises(error, match=message):
            env.reset(options={"scenario": {"own_ship": own(), "obstacles": [obstacle]}})
    with pytest.raises(TypeError, match=r"scenario targets must be a list of dicts, got 5"):
        env.reset(options={"scenario": {"own_ship": own(), "targets": 5}})
    with pytest.raises(TypeError, match=r"unknown targets\[0\].dynamics \['small'\]"):
        env.reset(
            options={"scenario": {"own_ship": own(), "targets": [target(50, 300, 0.0, dynamics=["small"])]}}
        )


def _single_envs():
    """The three single-env APIs, each reset, with a step that gives ``action`` to the own ship."""
    par = marine_zoo.parallel_env(task="D")
    par.reset(seed=0)
    aec = marine_zoo.env(task="D")
    aec.reset(seed=0)
    own_env = gym.make("marine_zoo/TaskD-v0")
    own_env.reset(seed=0)
    return {
        "parallel": (par, lambda a: par.step({"own_ship": a})),
        "aec": (aec, aec.step),
        "own": (own_env, own_env.step),
    }


@pytest.mark.parametrize("api", ["parallel", "aec", "own"])
@pytest.mark.parametrize("action", [None, [3], "3", True, np.bool_(False), {"v": 3}, np.array([3])])
def test_an_action_of_the_wrong_type_is_a_type_error_naming_it_and_the_space(api, action):
    _, step = _single_envs()[api]
    with pytest.raises(
        TypeError, match=r"action .* for 'own_ship' is outside Discrete\(7\): use 0..6 \(an int\)"
    ):
        step(action)


@pytest.mark.parametrize("api", ["parallel", "aec", "own"])
def test_valid_actions_of_every_integer_type_are_taken(api):
    _, step = _single_envs()[api]
    for action in (3, np.int64(3), np.uint8(2), np.array(4), 5.0):
        step(action)


def test_the_parallel_env_refuses_actions_that_are_not_a_dict():
    env = marine_zoo.parallel_env(task="D")
    env.reset(seed=0)
    for actions in (None, [3], 3, "own_ship"):
        with pytest.raises(
            TypeError,
            match=r"step\(\) takes a dict of actions \{agent: action\} for the live agents \['own_ship'\]",
        ):
            env.step(actions)
    with pytest.raises(ValueError, match=r"actions for agent\(s\) \['x', 0\] that are not live"):
        env.step({"own_ship": 3, "x": 1, 0: 2})


@pytest.mark.parametrize("api", ["parallel", "aec", "own"])
def test_a_step_after_close_says_so(api):
    env, step = _single_envs()[api]
    env.close()
    with pytest.raises(ValueError, match=r"step\(\) called after close\(\)"):
        step(3)
    env.reset(seed=0)  # and a closed env starts again
    step(3)


def test_a_step_before_reset_says_so():
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\); call reset\(\) first"):
        marine_zoo.parallel_env(task="D").step({"own_ship": 3})
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        marine_zoo.env(task="D").step(3)
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\)"):
        marine_zoo.vector_env(task="D", num_envs=2).step(np.array([3, 3]))
    with pytest.raises(ValueError, match=r"state\(\) called before reset\(\)"):
        marine_zoo.parallel_env(task="D").state()


def test_the_batched_env_refuses_a_step_before_reset_and_after_close():
    # before the fix it stepped worlds of zeros and returned rewards
    envs = marine_zoo.vector_env(task="D", num_envs=2)
    with pytest.raises(ValueError, match=r"step\(\) called before reset\(\); call reset\(\) first"):
        envs.step(np.array([3, 3]))
    envs.reset(seed=0)
    envs.step(np.array([3, 3]))
    envs.close()
    with pytest.raises(ValueError, match=r"step\(\) called after close\(\)"):
        envs.step(np.array([3, 3]))


@pytest.mark.parametrize(
    "actions", [np.array(["3", "3"]), ["a", "b"], None, [None, None], np.array([True, False]), [[3], 3], "33"]
)
def test_the_batched_env_refuses_actions_of_the_wrong_type_by_name(actions):
    envs = marine_zoo.vector_env(task="D", num_envs=2)
    envs.reset(seed=0)
    with pytest.raises(TypeError, match=r"actions must be 2 ints in 0..6 \(shape \(2,\)\), got .*dtype"):
        envs.step(actions)
    continuous = marine_zoo.vector_env(task="D", num_envs=2, action_type="continuous")
    continuous.reset(seed=0)
    with pytest.raises(TypeError, match=r"actions must be shape \(2, 2\), v in \[0, 10\]"):
        continuous.step(np.array([["1", "0"], ["1", "0"]]) if actions is not None else None)


def test_an_unknown_keyword_to_the_batched_env_is_named():
    with pytest.raises(
        ValueError, match=r"unknown keyword\(s\) \['foo'\] for the batched env; allowed: \['num_envs', 'task'"
    ):
        gym.make_vec("marine_zoo/TaskD-v0", num_envs=2, foo=1)
    with pytest.raises(ValueError, match=r"unknown keyword\(s\) \['foo'\] for the batched env"):
        marine_zoo.vector_env(task="D", num_envs=2, foo=1)
    with pytest.raises(
        ValueError, match=r"\['render_mode'\] is a keyword of the single env: .*vectorization_mode='sync'"
    ):
        gym.make_vec("marine_zoo/TaskD-v0", num_envs=2, render_mode="rgb_array")


def test_the_aec_env_checks_each_action_when_it_is_given():
    # With a learning target the ParallelEnv steps only after the last agent acts: the own ship's bad
    # action is refused at once, naming it, not later in the target's name.
    env = marine_zoo.env(task="D", learning_targets=1)
    env.reset(seed=0)
    assert env.agent_selection == "own_ship"
    with pytest.raises(ValueError, match=r"action 9 for 'own_ship' is outside Discrete\(7\)"):
        env.step(9)
    env.step(3)
    env.step(3)  # target_0: the ParallelEnv steps


def test_reset_options_and_seeds_of_the_wrong_type_are_refused():
    env = marine_zoo.parallel_env(task="D")
    with pytest.raises(TypeError, match=r"reset options must be a dict"):
        env.reset(options="scenario")
    with pytest.raises(TypeError, match=r"seed must be an int >= 0, got '1'"):
        env.reset(seed="1")
    with pytest.raises(ValueError, match=r"seed must be an int >= 0, got -1"):
        env.reset(seed=-1)
    envs = marine_zoo.vector_env(task="D", num_envs=2)
    with pytest.raises(TypeError, match=r"options\['scenarios'\] must be a list of 2 scenarios"):
        envs.reset(options={"scenarios": 3})
    with pytest.raises(TypeError, match=r"seed must be an int >= 0, got 1.5"):
        envs.reset(seed=1.5)


def test_options_that_are_not_dicts_are_refused_by_name():
    with pytest.raises(TypeError, match=r"obs_options for obs_type 'kinematics' must be a dict"):
        marine_zoo.parallel_env(obs_options=3.5)
    with pytest.raises(TypeError, match=r"reward_options must be a dict"):
        marine_zoo.parallel_env(reward_options=["w_g"])
    with pytest.raises(TypeError, match=r"reward_options must be a dict"):
        marine_zoo.vector_env(num_envs=1, reward_options={1: 2})
    with pytest.raises(ValueError, match=r"k_nearest must be an int in 1..256, got 1000000000"):
        marine_zoo.parallel_env(obs_options={"k_nearest": 10**9})
    with pytest.raises(ValueError, match=r"n_rays must be an int in 1..4096"):
        marine_zoo.parallel_env(obs_type="lidar", obs_options={"n_rays": 10**9})


def test_a_refused_first_reset_leaves_the_gymnasium_env_usable():
    # Gymnasium 1.4's passive env checker, once its first reset has raised, fails the next step with
    # "TypeError: cannot unpack non-iterable NoneType object": the envs are registered without it.
    env = gym.make("marine_zoo/TaskD-v0")
    with pytest.raises(ValueError, match="outside the area"):
        env.reset(options={"scenario": {"own_ship": {"position": [999, 0]}}})
    env.reset(seed=0)
    env.step(3)
    env.step(3)


def test_supersuits_black_death_ends_in_an_error_that_names_the_cause_and_the_adapter():
    import supersuit as ss

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vec = ss.pettingzoo_env_to_vec_env_v1(
            ss.black_death_v3(marine_zoo.parallel_env(task="D", learning_targets=2))
        )
        vec.reset(seed=0)
        with pytest.raises(ValueError) as error:
            for _ in range(1000):
                vec.step(np.full(3, 3))
    message = str(error.value)
    assert "step() called with no live agents" in message
    assert "SuperSuit" in message and "black_death_v3" in message and "terminated *and* truncated" in message
    assert "marine_zoo.wrappers.BlackDeath" in message and "docs/clients.md" in message


def test_a_step_after_the_episode_ended_names_the_adapter_for_padding_wrappers():
    env = marine_zoo.parallel_env(task="A")
    env.reset(seed=0, options={"scenario": {"own_ship": own(200, 5, heading=-NORTH)}})
    while env.agents:
        env.step({"own_ship": 3})
    with pytest.raises(
        ValueError, match=r"the episode ended at the last step .*marine_zoo.wrappers.BlackDeath"
    ):
        env.step({"own_ship": 3})
    assert "SuperSuit" not in str(pytest.raises(ValueError, env.step, {"own_ship": 3}).value)


def test_a_choice_of_the_wrong_type_is_a_type_error_and_a_value_error():
    with pytest.raises(TypeError, match=r"unknown obs_type \['kinematics'\]"):
        marine_zoo.parallel_env(obs_type=["kinematics"])
    with pytest.raises(ValueError, match=r"unknown obs_type \['kinematics'\]"):  # the CLI catches ValueError
        marine_zoo.parallel_env(obs_type=["kinematics"])
    assert issubclass(InputTypeError, TypeError) and issubclass(InputTypeError, ValueError)


def test_a_goal_must_be_an_edge_even_none():
    # found by the fuzz harness: {"goal": None} on a learning target ended in a KeyError inside reset()
    env = marine_zoo.parallel_env(task="C", learning_targets=1)
    for goal, error in ((None, TypeError), ("up", ValueError), (3, TypeError)):
        t = target(15.0, 209.0, 0.0, speed=0.0, goal=goal)
        with pytest.raises(error, match=rf"unknown targets\[0\].goal {goal!r}; allowed: 'top', 'bottom'"):
            env.reset(options={"scenario": {"own_ship": own(), "targets": [t]}})


def test_the_batched_env_takes_the_continuous_actions_the_single_env_takes():
    # found by the fuzz harness: omega = 0.35 (float64) is above the float32 box's 0.34999999 and was refused
    envs = marine_zoo.vector_env(task="D", num_envs=2, action_type="continuous")
    envs.reset(seed=0)
    envs.step(np.array([[10.0, 0.35], [0.0, -0.35]]))
    with pytest.raises(ValueError, match=r"got v in \[0, 10\] and omega in \[-0.35, 0.36\]"):
        envs.step(np.array([[10.0, 0.36], [0.0, -0.35]]))


def test_a_batch_too_large_to_hold_is_refused_before_it_allocates():
    # found by the fuzz harness: num_envs=10**9 ended in numpy's MemoryError (164 GiB for the observations)
    with pytest.raises(ValueError, match=r"num_envs must be an int in 1..65536, got 1000000000"):
        marine_zoo.vector_env(task="D", num_envs=10**9)
