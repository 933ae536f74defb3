"""render(): the 400 x 400 RGB window in the paper's colours, through PettingZoo's and Gymnasium's APIs."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import NORTH, own, target
from pettingzoo.test import render_test
from pettingzoo.utils.conversions import parallel_to_aec

import marine_zoo
from marine_zoo.rendering import GOAL, OTHER_COLOUR, OWN_COLOUR, SLICE_COLOUR, WATER

SCENE = {
    "own_ship": own(200.5, 30.5, heading=NORTH),
    "obstacles": [{"position": [100.5, 300.5], "radius": 20}],
    "targets": [target(300.5, 200.5, heading=0.0)],  # heading east
}


def rendered(scenario=SCENE, task="C"):
    env = marine_zoo.parallel_env(task=task, render_mode="rgb_array")
    env.reset(seed=0, options={"scenario": scenario})
    return env.render()


def pixel(img, x, y):
    """The colour at world point (x, y): rows are flipped, north is up."""
    return tuple(int(v) for v in img[int(400 - y), int(x)])


def test_pettingzoo_render_test():
    # render_test first builds a "human" env only to read its metadata; there is no human viewer (the
    # env refuses that mode), so that one probe gets no render mode. Every mode in metadata is then tested.
    def make(render_mode=None):
        mode = None if render_mode == "human" else render_mode
        return parallel_to_aec(marine_zoo.parallel_env(render_mode=mode))

    render_test(make)


def test_window_is_400_by_400_rgb():
    img = rendered()
    assert img.shape == (400, 400, 3) and img.dtype == np.uint8


def test_window_uses_the_papers_colours():
    img = rendered()
    assert pixel(img, 200, 395) == GOAL and pixel(img, 200, 381) == GOAL  # the top 20 px
    assert pixel(img, 200, 378) == WATER and pixel(img, 20, 100) == WATER
    assert pixel(img, 200, 25) == OWN_COLOUR  # the own ship behind its heading slice
    assert pixel(img, 200, 35) == SLICE_COLOUR  # ... and the slice pointing north
    assert pixel(img, 100, 300) == OTHER_COLOUR  # an obstacle: red, no slice
    assert pixel(img, 295, 200) == OTHER_COLOUR and pixel(img, 305, 200) == SLICE_COLOUR  # target east


def test_window_follows_the_ships():
    before = rendered()
    env = marine_zoo.parallel_env(task="C", render_mode="rgb_array")
    env.reset(seed=0, options={"scenario": SCENE})
    env.step({"own_ship": marine_zoo.STRAIGHT_ACTION})  # own ship 10 px north, target 20 px east
    after = env.render()
    assert pixel(after, 200, 35) == OWN_COLOUR != pixel(before, 200, 35)
    assert pixel(after, 315, 200) == OTHER_COLOUR and pixel(before, 315, 200) == WATER


def test_render_is_a_fresh_array():
    env = marine_zoo.parallel_env(task="A", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    first[:] = 0
    assert env.render().any()


def test_own_ship_env_renders_the_same_window():
    env = gym.make("marine_zoo/TaskC-v0", render_mode="rgb_array")
    env.reset(seed=0, options={"scenario": SCENE})
    np.testing.assert_array_equal(env.render(), rendered())


def test_no_render_mode_renders_nothing_and_bad_modes_are_refused():
    env = marine_zoo.parallel_env(task="A")
    env.reset(seed=0)
    assert env.render() is None
    with pytest.raises(ValueError, match="'human'"):
        marine_zoo.parallel_env(render_mode="human")
