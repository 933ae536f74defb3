"""The batched env's pixels: the same uint8 stacks as N own-ship envs from the same placements, step for
step and bit for bit, stacks that restart per world on autoreset, and the settings it refuses by name."""

import gymnasium as gym
import numpy as np
import pytest

import marine_zoo
from marine_zoo.placements import sample_placement, to_scenario
from marine_zoo.spec import TASKS, get_task
from marine_zoo.vector import vector_env


def starts(task, n, seed=200):
    return [
        to_scenario(sample_placement(get_task(task), 0, np.random.default_rng(seed + i))) for i in range(n)
    ]


@pytest.mark.parametrize(
    ("task", "kwargs"),
    [(name, {}) for name in TASKS] + [("D", {"frame_stack": 2, "obs_options": {"supersample": 2}})],
)
def test_the_pixel_batch_equals_own_ship_envs_from_the_same_placements(task, kwargs):
    n, rng = 8, np.random.default_rng(1)
    scenarios = starts(task, n)
    singles = [gym.make(f"marine_zoo/Task{task}-v0", obs_type="pixels", **kwargs) for _ in range(n)]
    first = [e.reset(seed=0, options={"scenario": s})[0] for e, s in zip(singles, scenarios, strict=True)]
    envs = vector_env(task, n, obs_type="pixels", **kwargs)
    obs, _ = envs.reset(seed=0, options={"scenarios": scenarios})
    stack = kwargs.get("frame_stack", 4)
    assert obs.dtype == np.uint8 and obs.shape == (n, stack, 84, 84) == (
        n,
        *envs.single_observation_space.shape,
    )
    np.testing.assert_array_equal(obs, first)
    live, events = np.ones(n, dtype=bool), set()
    for step in range(300):
        actions = np.where(rng.random(n) < 0.5, 3, rng.integers(0, 7, n))
        obs, rewards, terms, truncs, infos = envs.step(actions)
        for i in np.flatnonzero(live):
            o, r, te, tr, info = singles[i].step(int(actions[i]))
            np.testing.assert_array_equal(obs[i], o, err_msg=f"world {i} at step {step + 1}")
            assert (rewards[i], terms[i], truncs[i]) == (r, te, tr)
            if te or tr:
                events.add(info["event"])
                live[i] = False
        if not live.any():
            break
    assert not live.any() and events, "every episode should end within 300 steps"


@pytest.mark.parametrize("mode", ["same_step", "next_step"])
def test_a_world_that_starts_anew_starts_its_stack_anew_and_the_others_play_on(mode):
    envs = vector_env("D", 4, obs_type="pixels", autoreset_mode=mode)
    obs, _ = envs.reset(seed=3)
    assert all((o == o[0]).all() for o in obs)  # an episode starts with its first frame repeated
    ended = None
    for _ in range(500):
        previous = obs
        obs, _, terms, truncs, infos = envs.step(np.full(4, 3))
        if mode == "next_step" and ended is not None:
            break
        if (terms | truncs).any():
            ended = terms | truncs
            if mode == "same_step":
                break
    assert ended is not None
    for i in range(4):
        if ended[i]:
            assert (obs[i] == obs[i][0]).all(), f"world {i}'s new stack is its first frame, four times"
            if mode == "same_step":
                np.testing.assert_array_equal(infos["final_obs"][i][:-1], previous[i][1:])
        else:
            np.testing.assert_array_equal(obs[i][:-1], previous[i][1:])  # shifted by one frame


def test_a_pixel_batch_put_back_from_its_state_plays_on_the_same():
    envs, twin = (vector_env("C", 3, obs_type="pixels") for _ in range(2))
    envs.reset(seed=5)
    for _ in range(7):
        envs.step(np.full(3, 3))
    twin.reset(seed=0)
    twin.set_state(envs.get_state())
    for _ in range(30):
        a = envs.step(np.full(3, 2))[0]
        b = twin.step(np.full(3, 2))[0]
        np.testing.assert_array_equal(a, b)


def test_make_vec_serves_pixels_and_refuses_what_it_cannot_draw():
    envs = gym.make_vec("marine_zoo/TaskA-v0", num_envs=2, obs_type="pixels")
    assert envs.single_observation_space.shape == (4, 84, 84)
    assert envs.reset(seed=0)[0].shape == (2, 4, 84, 84)
    with pytest.raises(ValueError, match="'fast' pipeline only, got pipeline 'paper'"):
        vector_env("A", 2, obs_type="pixels", obs_options={"pipeline": "paper"})
    with pytest.raises(ValueError, match="stacks pixel frames only"):
        vector_env("A", 2, frame_stack=4)
    with pytest.raises(ValueError, match=r"frame_stack must be an int in 1\.\.64"):
        vector_env("A", 2, obs_type="pixels", frame_stack=65)
    with pytest.raises(ValueError, match="supersample must be an int in 1..16"):
        marine_zoo.vector_env("A", 2, obs_type="pixels", obs_options={"supersample": 17})
