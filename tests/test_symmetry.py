"""The mirror symmetry x -> W - x: a mirrored start and mirrored actions give mirrored observations."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import own, target

from marine_zoo.own_ship import OwnShipEnv

SCENARIO = {
    "own_ship": own(170, 40, heading=1.3),
    "obstacles": [{"position": [150, 200], "radius": 20}],
    "targets": [target(320, 220, 2.5), target(60, 120, -0.4)],
}


def mirrored(scenario):
    def flip(item):
        item = dict(item, position=[400 - item["position"][0], item["position"][1]])
        if "heading" in item:
            item["heading"] = math.pi - item["heading"]
        return item

    return {k: (flip(v) if isinstance(v, dict) else [flip(i) for i in v]) for k, v in scenario.items()}


@pytest.mark.parametrize("obs_type", ["kinematics", "lidar", "pixels"])
def test_a_mirrored_episode_observes_the_mirror_image(obs_type):
    env, twin = OwnShipEnv(task="D", obs_type=obs_type), OwnShipEnv(task="D", obs_type=obs_type)
    symmetry = env.symmetry
    obs, _ = env.reset(seed=0, options={"scenario": SCENARIO})
    other, _ = twin.reset(seed=0, options={"scenario": mirrored(SCENARIO)})
    rng = np.random.default_rng(0)
    for step in range(25):
        image = obs.copy()
        symmetry.observations(image)
        if obs_type == "pixels":  # anti-aliased edges may round to the next gray level
            assert np.abs(image.astype(int) - other.astype(int)).mean() < 0.5, step
        else:
            np.testing.assert_allclose(image, other, atol=1e-5, err_msg=f"step {step}")
        action = int(rng.integers(7))
        obs, reward, terminated, truncated, info = env.step(action)
        other, reward_twin, terminated_twin, _, info_twin = twin.step(int(symmetry.actions[action]))
        assert reward == pytest.approx(reward_twin) and info["event"] == info_twin["event"]
        if terminated or truncated:
            break


def test_mirrored_actions_turn_the_other_way_at_the_same_speed():
    actions = gym.make("marine_zoo/TaskA-v0").unwrapped.symmetry.actions
    assert actions.tolist() == [6, 5, 4, 3, 2, 1, 0]


def test_no_symmetry_with_learning_targets():
    env = OwnShipEnv(task="C", learning_targets=1, target_policy=lambda obs: 3)
    assert env.symmetry is None


def test_the_learner_mirrors_only_envs_that_declare_it_on_their_own_observations():
    from agents.dqn import _symmetry

    env = gym.make("marine_zoo/TaskD-v0")
    assert _symmetry(env) is env.unwrapped.symmetry
    assert _symmetry(gym.make("CartPole-v1")) is None
    stacked = gym.wrappers.FrameStackObservation(gym.make("marine_zoo/TaskD-v0"), 2)
    assert _symmetry(stacked) is None  # the observations are no longer the ones the mirror knows


def test_mirror_augmentation_trains_on_mirrored_transitions():
    from agents import DQNAgent, DQNConfig

    env = gym.make("marine_zoo/TaskD-v0")
    config = DQNConfig.cpu().replace(
        buffer_size=500, batch_size=64, learning_starts=100, mirror_augment=True, hidden_sizes=(8,)
    )
    agent = DQNAgent(env.observation_space, env.action_space, config, seed=0, device="cpu")
    agent.learn(env, 150, progress=False)
    seen = []
    original = agent.replay.sample

    def spy(*args):
        batch = original(*args)
        stored = {tuple(o) for o in agent.replay.obs[: len(agent.replay)]}
        seen.append(np.mean([tuple(o) in stored for o in batch.obs]))
        return batch

    agent.replay.sample = spy
    agent._update()
    # after the update the batch arrays hold what was trained on: about half are mirror images
    trained = agent.replay._obs
    stored = {tuple(o) for o in agent.replay.obs[: len(agent.replay)]}
    share = np.mean([tuple(o) in stored for o in trained])
    assert seen == [1.0] and 0.25 < share < 0.75
