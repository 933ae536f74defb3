"""Physics a user relies on: goals, collisions (even between steps), bounds, reflection, dynamics."""

import math

import numpy as np
import pytest
from conftest import NORTH, own, target

import marine_zoo

AHEAD = 3  # a4: (10 px/step, 0 rad/step)


def test_goal_is_detected_with_reward_and_efficiency(make_scenario_env):
    env, _ = make_scenario_env({"own_ship": own(200, 30)})
    steps = 0
    while env.agents:
        _, rew, term, trunc, info = env.step({"own_ship": AHEAD})
        steps += 1
    assert steps == 35  # 350 px to the goal band at 10 px/step
    assert info["own_ship"]["event"] == "goal"
    assert rew["own_ship"] == 200.0
    assert info["own_ship"]["efficiency"] == 1.0  # the straight line at top speed
    assert env.agents == []


def test_collision_with_obstacle(make_scenario_env):
    env, _ = make_scenario_env(
        {"own_ship": own(200, 30), "obstacles": [{"position": [200, 65], "radius": 20}]}
    )
    _, rew, term, _, info = env.step({"own_ship": AHEAD})
    assert term["own_ship"]
    assert info["own_ship"]["event"] == "collision"
    assert info["own_ship"]["hit"] == "obstacle_0"
    assert rew["own_ship"] == -200.0
    assert info["own_ship"]["efficiency"] == 0.0


def test_collision_with_ship(make_scenario_env):
    env, _ = make_scenario_env({"own_ship": own(200, 30), "targets": [target(200, 80, -NORTH)]})
    _, _, term, _, info = env.step({"own_ship": AHEAD})
    assert term["own_ship"] and info["own_ship"]["hit"] == "target_0"


def test_fast_small_ship_crossing_between_steps_collides(make_scenario_env):
    # Own ship (200,30)->(200,40); a 3 px target (170,35)->(230,35) at 60 px/step. Both ends are 30 px apart,
    # yet at mid-step both are at (200,35): a discrete overlap check would miss it.
    scenario = {"own_ship": own(200, 30), "targets": [target(170, 35, 0.0, speed=60, radius=3)]}
    env, _ = make_scenario_env(scenario)
    _, _, term, _, info = env.step({"own_ship": AHEAD})
    w = env.world
    assert math.dist((w.ships[0].x, w.ships[0].y), (w.ships[1].x, w.ships[1].y)) > 13  # apart at the end
    assert term["own_ship"] and info["own_ship"]["event"] == "collision"
    assert info["own_ship"]["hit"] == "target_0"
    assert info["own_ship"]["min_distance"] <= 0


def test_near_miss_is_not_a_collision(make_scenario_env):
    # Passing (200,30)->(200,40) beside an obstacle at (225,35): closest at mid-step, 25 - 10 - 10 = 5 px.
    env, _ = make_scenario_env(
        {"own_ship": own(200, 30), "obstacles": [{"position": [225, 35], "radius": 10}]}
    )
    _, _, term, _, info = env.step({"own_ship": AHEAD})
    assert not term["own_ship"]
    assert info["own_ship"]["min_distance"] == pytest.approx(5.0)


@pytest.mark.parametrize(("x", "y", "heading"), [(5, 200, math.pi), (395, 200, 0.0), (200, 5, -NORTH)])
def test_leaving_the_area_is_a_failure(make_scenario_env, x, y, heading):
    env, _ = make_scenario_env({"own_ship": own(x, y, heading)})
    _, rew, term, _, info = env.step({"own_ship": AHEAD})
    assert term["own_ship"] and info["own_ship"]["event"] == "out_of_bounds"
    assert rew["own_ship"] == -200.0


def test_scripted_ship_reflects_off_the_boundary(make_scenario_env):
    env, _ = make_scenario_env({"own_ship": own(), "targets": [target(380, 200, 0.0)]})
    env.step({"own_ship": AHEAD})
    t = env.world.ships[1]
    assert t.x == pytest.approx(380.0)  # 380 + 20 = 400 crosses 390, mirrored back to 380
    assert math.cos(t.heading) == pytest.approx(-1.0)
    for _ in range(30):
        env.step({"own_ship": 0 if env.world.ships[0].x > 200 else 6} if env.agents else {})
        if not env.agents:
            break
        assert t.radius <= t.x <= 400 - t.radius and t.radius <= t.y <= 400 - t.radius


def test_truncation_at_max_cycles_has_no_terminal_reward(make_scenario_env):
    env, _ = make_scenario_env({"own_ship": own(200, 200)}, max_cycles=3)
    for _ in range(3):
        _, rew, term, trunc, info = env.step({"own_ship": 0})  # circle left
    assert trunc["own_ship"] and not term["own_ship"]
    assert info["own_ship"]["event"] == "truncated"
    assert rew["own_ship"] == -1.0


def headings(dynamics, actions):
    env = marine_zoo.parallel_env(task="A")
    env.reset(seed=0, options={"scenario": {"own_ship": own(200, 200, dynamics=dynamics)}})
    out = []
    for a in actions:
        env.step({"own_ship": a})
        out.append(env.world.ships[0].heading)
    return np.unwrap(np.array(out)) - NORTH


def test_large_ship_turns_more_slowly_than_small():
    actions = [0] * 5  # a1: hard to port, 0.35 rad/step
    small, large = headings("small", actions), headings("large", actions)
    np.testing.assert_allclose(small, 0.35 * np.arange(1, 6))
    assert np.all(large < small - 0.1)
    assert large[-1] > 0  # it does turn, just later


def test_large_task_twin_uses_large_dynamics():
    env = marine_zoo.parallel_env(task="ALarge")
    env.reset(seed=0)
    env.step({"own_ship": AHEAD})
    assert env.world.ships[0].speed < 5.0  # a small ship would be at 10 px/step already
    assert marine_zoo.TASKS["ALarge"].features == (1, 1, 2)


def test_learning_target_leaves_agents_when_done_and_others_sail_on(make_scenario_env):
    scenario = {
        "own_ship": own(200, 30),
        "targets": [target(200, 395, NORTH, speed=0), target(50, 200, 0.0, speed=0)],
    }
    env, _ = make_scenario_env(scenario, learning_targets=2)
    # target_0 starts nearest the top edge, so its goal is the bottom; target_1's is the right edge.
    assert env.world.ships[1].goal == "bottom" and env.world.ships[2].goal == "right"
    _, _, term, _, info = env.step({"own_ship": AHEAD, "target_0": AHEAD, "target_1": AHEAD})
    assert term["target_0"] and info["target_0"]["event"] == "out_of_bounds"  # it sailed north, off the top
    assert env.agents == ["own_ship", "target_1"]
    assert not env.world.ships[1].alive


def test_own_ship_done_ends_the_episode_for_all_by_default(make_scenario_env):
    scenario = {"own_ship": own(200, 375), "targets": [target(50, 200, 0.0, speed=0)]}
    env, _ = make_scenario_env(scenario, learning_targets=1)
    _, _, term, trunc, info = env.step({"own_ship": AHEAD, "target_0": AHEAD})
    assert term["own_ship"] and trunc["target_0"] and info["target_0"]["event"] == "truncated"
    assert env.agents == []
    env, _ = make_scenario_env(scenario, learning_targets=1, end_on_own_done=False)
    env.step({"own_ship": AHEAD, "target_0": AHEAD})
    assert env.agents == ["target_0"]


def test_random_placements_respect_the_task():
    env = marine_zoo.parallel_env(task="B")
    for seed in range(50):
        env.reset(seed=seed)
        a, b = env.world.obstacles
        assert math.dist((a.x, a.y), (b.x, b.y)) > a.radius + b.radius
        for o in (a, b):
            assert 80 <= o.x <= 320 and 100 <= o.y <= 320
    env = marine_zoo.parallel_env(task="D")
    for seed in range(50):
        env.reset(seed=seed)
        for t in env.world.ships[1:]:
            assert math.dist((t.x, t.y), (200, 30)) >= 80 and t.speed == 20
