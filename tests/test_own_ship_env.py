"""The own ship alone as a Gymnasium env: the checker on every id, frame stacking, vector envs, seeds."""

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import marine_zoo

IDS = [f"marine_zoo/Task{name}-v0" for name in marine_zoo.TASKS]
OBS = {
    "kinematics": {"obs_type": "kinematics"},
    "lidar": {"obs_type": "lidar"},
    "pixels-fast": {"obs_type": "pixels"},
    "pixels-paper": {"obs_type": "pixels", "obs_options": {"pipeline": "paper"}},
}


def test_every_task_has_a_registered_id():
    benchmarks = [f"marine_zoo/Task{name}-v0" for name in marine_zoo.BENCHMARK_TASKS]
    assert sorted(IDS + benchmarks) == sorted(i for i in gym.registry if i.startswith("marine_zoo/"))
    assert "marine_zoo/TaskALarge-v0" in IDS and "marine_zoo/TaskD-v0" in IDS
    assert "marine_zoo/TaskImazu-v0" in benchmarks and "marine_zoo/TaskCoast-v0" in benchmarks


def test_the_batched_tasks_are_decided_once_for_make_vec_and_the_batched_env():
    # `TaskSpec.batch_refusal` decides: the ids with a batched entry point are exactly the tasks it accepts
    batched = {n for n in (*marine_zoo.TASKS, *marine_zoo.BENCHMARK_TASKS)
               if gym.spec(f"marine_zoo/Task{n}-v0").vector_entry_point is not None}  # fmt: skip
    assert batched == set(marine_zoo.BATCHED_TASKS) == {*marine_zoo.TASKS, "Empty", "Encounters"}
    envs = gym.make_vec("marine_zoo/TaskEmpty-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, marine_zoo.MarineZooVectorEnv)
    obs, _ = envs.reset(seed=0)
    single, _ = marine_zoo.OwnShipEnv(task="Empty").reset(seed=1)
    assert np.array_equal(obs[1], single)  # world i from seed s + i, as the single env
    for name in ("Coast", "Imazu"):
        refusal = marine_zoo.BENCHMARK_TASKS[name].batch_refusal()
        with pytest.raises(ValueError, match=re.escape(refusal)):
            marine_zoo.vector_env(name, 2)


@pytest.mark.parametrize("env_id", [f"marine_zoo/Task{name}-v0" for name in ("Imazu", "Coast", "Empty")])
def test_the_benchmark_tasks_pass_gymnasiums_checker(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("obs", list(OBS))
@pytest.mark.parametrize("env_id", IDS)
def test_check_env_every_id_every_observation(env_id, obs):
    env = gym.make(env_id, render_mode="rgb_array", **OBS[obs])
    check_env(env.unwrapped)
    env.close()


def test_check_env_with_a_learning_target_driven_by_a_policy():
    class Straight:  # anything with predict(obs), such as a loaded DQNAgent
        def predict(self, obs):
            return marine_zoo.STRAIGHT_ACTION

    check_env(gym.make("marine_zoo/TaskC-v0", learning_targets=1, target_policy=Straight()).unwrapped)
    env = gym.make("marine_zoo/TaskD-v0", learning_targets=2, target_policy=lambda obs: 0)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(3)
    assert "event" in info and not (terminated or truncated)


def test_a_target_policy_sees_stacked_frames_like_the_own_ship():
    # So a policy trained as the own ship (on stacked pixels) can drive a learning target.
    seen = []

    def policy(obs):
        seen.append(obs.copy())
        return marine_zoo.STRAIGHT_ACTION

    env = gym.make("marine_zoo/TaskC-v0", obs_type="pixels", learning_targets=1, target_policy=policy)
    env.reset(seed=0)
    for _ in range(3):
        env.step(marine_zoo.STRAIGHT_ACTION)
    assert all(obs.shape == env.observation_space.shape == (4, 84, 84) for obs in seen)
    np.testing.assert_array_equal(seen[2][:3], seen[1][1:])  # the target's own stack rolls forward
    assert not np.array_equal(seen[2][-1], seen[0][-1])


def test_learning_targets_without_a_policy_are_refused():
    with pytest.raises(ValueError, match="target_policy"):
        gym.make("marine_zoo/TaskC-v0", learning_targets=1)
    with pytest.raises(ValueError, match="'speed'.*allowed"):
        gym.make("marine_zoo/TaskA-v0", speed=3)


def test_pixels_are_stacked_four_deep_newest_last():
    stacked = gym.make("marine_zoo/TaskD-v0", obs_type="pixels")
    single = gym.make("marine_zoo/TaskD-v0", obs_type="pixels", frame_stack=1)
    assert stacked.observation_space.shape == (4, 84, 84) and stacked.observation_space.dtype == np.uint8
    obs, _ = stacked.reset(seed=5)
    frames = [single.reset(seed=5)[0]] * 4  # an episode starts with its first frame repeated
    np.testing.assert_array_equal(obs, np.stack(frames))
    for action in [3, 0, 0, 6, 3]:
        obs, *_ = stacked.step(action)
        frames = frames[1:] + [single.step(action)[0]]
        np.testing.assert_array_equal(obs, np.stack(frames))


def test_vector_observations_are_not_stacked_unless_asked():
    assert gym.make("marine_zoo/TaskA-v0").observation_space.shape == (44,)
    env = gym.make("marine_zoo/TaskA-v0", obs_type="lidar", frame_stack=3)
    assert env.observation_space.shape == (3, 40)
    assert env.reset(seed=0)[0].shape == (3, 40)


def test_info_carries_the_own_ships_outcome():
    env = gym.make("marine_zoo/TaskA-v0")
    env.reset(seed=0, options={"scenario": {"own_ship": {"position": [200, 30]}}})
    for _ in range(100):  # nothing in the way: full ahead reaches the goal band
        _, reward, terminated, truncated, info = env.step(marine_zoo.STRAIGHT_ACTION)
        if terminated or truncated:
            break
    assert terminated and info["event"] == "goal" and reward == 200.0
    assert info["steps"] == 35 and info["efficiency"] == pytest.approx(1.0)  # 350 px at 10 px/step
    assert set(info["reward_components"]) >= {"terminal"}


def _rollout(env, seed, steps):
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        step = env.step(int(rng.integers(7)))
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())  # unseeded: continues the seeded stream
    return out


def _assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _assert_same(a[k], b[k])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_same(x, y)
    else:
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("obs", ["kinematics", "pixels-fast", "lidar"])
def test_seeded_episodes_reproduce_step_for_step(obs):
    runs = [_rollout(gym.make("marine_zoo/TaskD-v0", **OBS[obs]), seed=7, steps=150) for _ in range(2)]
    _assert_same(runs[0], runs[1])
    other = _rollout(gym.make("marine_zoo/TaskD-v0", **OBS[obs]), seed=8, steps=1)
    assert not np.array_equal(runs[0][0][0], other[0][0])


@pytest.mark.parametrize("vector", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_envs_step_reset_and_keep_final_infos(vector):
    envs = vector([lambda: gym.make("marine_zoo/TaskD-v0") for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (2, 44)
        since_end = {}  # copy -> steps since its first episode ended
        for _ in range(300):  # full ahead: each copy meets its end (goal or a target ship) in time
            obs, rewards, terminated, truncated, infos = envs.step(np.full(2, marine_zoo.STRAIGHT_ACTION))
            assert obs.shape == (2, 44) and rewards.shape == (2,)
            for i in list(since_end):
                since_end[i] += 1
                if since_end[i] == 1:  # the step after an end resets that copy: its info is the reset's
                    assert not infos["_steps"][i] and not terminated[i]
                elif since_end[i] == 2:
                    assert infos["steps"][i] == 1
            for i in np.flatnonzero(terminated | truncated):
                if i not in since_end:  # the step that ends an episode reports its final info
                    assert infos["_event"][i] and infos["event"][i] in ("goal", "collision", "out_of_bounds")
                    assert infos["_efficiency"][i] and 0.0 <= infos["efficiency"][i] <= 1.0
                    since_end[i] = 0
            if len(since_end) == 2 and min(since_end.values()) >= 2:
                break
        assert sorted(since_end) == [0, 1] and min(since_end.values()) >= 2
    finally:
        envs.close()


def test_async_vector_env_of_stacked_pixels():
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("marine_zoo/TaskC-v0", obs_type="pixels")] * 2)
    try:
        obs, _ = envs.reset(seed=1)
        assert obs.shape == (2, 4, 84, 84) and obs.dtype == np.uint8
        obs, *_ = envs.step(np.array([3, 0]))
        assert not np.array_equal(obs[0, -1], obs[1, -1])  # different seeds, different scenes
    finally:
        envs.close()
