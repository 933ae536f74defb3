"""Exact rewards of Eq. 8 and Eqs. 9-10, through the env and the functions, with Eq. 10's clipping."""

import pytest
from conftest import own

from marine_zoo.rewards import EnhancedReward, TypicalReward, make_reward

AHEAD = 3


def test_typical_reward_per_step_and_terminal():
    r = TypicalReward()
    assert r(None, 0.5, 0.1) == (-1.0, {"step": -1.0})
    assert r("goal", 0.0, 0.0)[0] == 200.0
    assert r("collision", 0.5, 0.0)[0] == -200.0
    assert r("out_of_bounds", 0.5, 0.0)[0] == -200.0


def test_enhanced_reward_at_a_given_position(make_scenario_env):
    # One step north from (300, 100): y = 110, remaining = 290/400 = 0.725, x_dev = |300/400 - 1/2| = 0.25
    env, _ = make_scenario_env({"own_ship": own(300, 100)}, reward="enhanced")
    _, rew, _, _, info = env.step({"own_ship": AHEAD})
    r_g, r_dev = 2 * 0.725 - 1, 0.25
    assert rew["own_ship"] == pytest.approx(-(r_g + r_dev))
    assert info["own_ship"]["reward_components"] == pytest.approx({"goal": -r_g, "deviation": -r_dev})


def test_enhanced_reward_weights_are_parameters(make_scenario_env):
    env, _ = make_scenario_env(
        {"own_ship": own(300, 100)}, reward="enhanced", reward_options={"w_g": 0.5, "w_dev": 2.0}
    )
    _, rew, _, _, _ = env.step({"own_ship": AHEAD})
    assert rew["own_ship"] == pytest.approx(-(0.5 * 0.45 + 2.0 * 0.25))


def test_enhanced_reward_clips_eq_10():
    r = EnhancedReward(k_g=4.0, k_dev=2.0)
    # r_g = 4 * 0.9 - 1 = 2.6 -> 1; r_dev = 2 * 0.4 = 0.8 -> 0.5
    assert r(None, 0.9, 0.4)[0] == pytest.approx(-(1.0 + 0.5))
    # r_g = 4 * 0.0 - 1 = -1 (the lower clip); r_dev = 2 * 0 + 0 = 0
    assert r(None, 0.0, 0.0)[0] == pytest.approx(1.0)
    r = EnhancedReward(b_dev=-0.2)
    assert r(None, 0.5, 0.1)[1]["deviation"] == 0.0  # 0.1 - 0.2 < 0 clipped to 0
    assert r("goal", 0.0, 0.0)[0] == 200.0  # terminal rewards unchanged


def test_shaping_penalty_shrinks_towards_the_goal():
    r = EnhancedReward()
    assert r(None, 0.9, 0.0)[0] < r(None, 0.5, 0.0)[0] < r(None, 0.1, 0.0)[0]


def test_unknown_reward_and_parameter_raise():
    with pytest.raises(ValueError, match="unknown reward 'shaped'.*'typical', 'enhanced'"):
        make_reward("shaped")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['k_x'\].*allowed"):
        make_reward("enhanced", k_x=1.0)
