"""Worlds of several tasks in one batch (`marine_zoo.mixed_vector_env`): Gymnasium's vector layout, each
part's worlds exactly its task's own batched env from the same seeds, a state that resumes, clear refusals."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_pqn_resumes_exactly
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.utils.passive_env_checker import check_obs

import marine_zoo
from marine_zoo.spec import TASKS
from marine_zoo.vector import MarineZooVectorEnv
from marine_zoo.vector_mix import MixedVectorEnv

WORLDS = {"A": 3, "C": 4, "D": 5}


def mix(mode="same_step", **kwargs):
    return marine_zoo.mixed_vector_env(WORLDS, autoreset_mode=mode, **kwargs)


def test_the_mix_has_its_tasks_spaces_and_gymnasium_layout():
    envs = mix()
    single = marine_zoo.vector_env("D", 1)
    assert isinstance(envs, gym.vector.VectorEnv) and isinstance(envs, MixedVectorEnv)
    assert envs.num_envs == 12 and list(envs.parts) == ["A", "C", "D"]
    assert [(s.start, s.stop) for s in envs.slices.values()] == [(0, 3), (3, 7), (7, 12)]
    for task in TASKS:  # the spaces do not depend on the task
        other = marine_zoo.vector_env(task, 1)
        assert other.single_observation_space == single.single_observation_space
        assert other.single_action_space == single.single_action_space
    assert envs.single_observation_space == single.single_observation_space
    assert envs.single_action_space == single.single_action_space
    assert envs.observation_space == gym.vector.utils.batch_space(envs.single_observation_space, 12)
    assert envs.action_space == gym.vector.utils.batch_space(envs.single_action_space, 12)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    assert mix("next_step").metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert envs.symmetry is envs.parts["A"].symmetry is not None
    assert mix(action_type="continuous").symmetry is None  # as the batched env's
    obs, infos = envs.reset(seed=0)
    check_obs(obs, envs.observation_space, "reset")
    assert infos == {}
    for _ in range(50):
        obs, rewards, terminations, truncations, infos = envs.step(envs.action_space.sample())
        check_obs(obs, envs.observation_space, "step")
        assert rewards.shape == terminations.shape == truncations.shape == (12,)
        assert rewards.dtype == np.float64 and terminations.dtype == truncations.dtype == bool
    envs.close()


def compare_infos(joined: dict, parts: list[tuple[slice, dict]]) -> None:
    """The mix's infos are its parts' along the worlds; a part that reported nothing has masks False."""
    for part, info in parts:
        for key, value in joined.items():
            if isinstance(value, dict):
                compare_infos(value, [(part, info.get(key, {}))])
            elif key in info:
                np.testing.assert_array_equal(value[part], info[key], err_msg=key)
            elif key.startswith("_"):
                assert not value[part].any(), key
        assert set(info) <= set(joined)


@pytest.mark.parametrize("mode", ["same_step", "next_step"])
def test_each_parts_worlds_are_its_tasks_batched_env_from_the_same_seeds(mode):
    envs, rng = mix(mode), np.random.default_rng(0)
    own = {task: marine_zoo.vector_env(task, n, autoreset_mode=mode) for task, n in WORLDS.items()}
    seed, ended = 11, 0
    obs, _ = envs.reset(seed=seed)
    for task, part in envs.slices.items():
        np.testing.assert_array_equal(obs[part], own[task].reset(seed=seed + part.start)[0], err_msg=task)
    for step in range(400):
        actions = np.where(rng.random(12) < 0.5, 3, rng.integers(0, 7, 12))  # half straight: longer episodes
        results = envs.step(actions)
        theirs = [(part, own[task].step(actions[part])) for task, part in envs.slices.items()]
        for part, expected in theirs:
            for got, want in zip(results[:4], expected[:4], strict=True):
                np.testing.assert_array_equal(got[part], want, err_msg=f"step {step + 1}")
        assert bool(results[4]) == any(bool(e[4]) for _, e in theirs)
        compare_infos(results[4], [(part, e[4]) for part, e in theirs])
        ended += int((results[2] | results[3]).sum())
    assert ended > 12  # autoresets of every kind of end were compared


def test_a_seed_reproduces_the_mix_and_the_worlds_differ():
    def rollout(seed):
        envs, rng = mix(), np.random.default_rng(1)
        out = [envs.reset(seed=seed)]
        out += [envs.step(rng.integers(0, 7, 12)) for _ in range(120)]
        return out

    assert data_equivalence(rollout(5), rollout(5), exact=True)
    assert not data_equivalence(rollout(5), rollout(6))
    first = rollout(5)[0][0]
    assert len({row.tobytes() for row in first}) == 12  # every world its own start, none a copy


def test_get_state_set_state_puts_the_mix_back_exactly():
    envs, rng = mix(), np.random.default_rng(2)
    envs.reset(seed=3)
    for _ in range(60):
        envs.step(rng.integers(0, 7, 12))
    state = envs.get_state()
    assert state["rng"].shape[0] == 12 and all(k.split(".")[0] in WORLDS for k in state["arrays"])
    actions = [rng.integers(0, 7, 12) for _ in range(200)]
    expected = [envs.step(a) for a in actions]
    again = mix()
    again.set_state(state)
    assert data_equivalence([again.step(a) for a in actions], expected, exact=True)


def test_a_state_of_another_batch_is_refused_by_name():
    envs = mix()
    envs.reset(seed=0)
    plain = marine_zoo.vector_env("A", 12)
    plain.reset(seed=0)
    with pytest.raises(ValueError, match=r"state holds no worlds of task 'A'; this mix's tasks are"):
        envs.set_state(plain.get_state())
    other = marine_zoo.mixed_vector_env({"A": 2, "C": 4}, autoreset_mode="same_step")
    other.reset(seed=0)
    with pytest.raises(ValueError, match="state 'rng' has 6 worlds' generators; this mix has 12"):
        envs.set_state(other.get_state())


def test_pqn_on_the_mix_n_steps_save_load_m_steps_equals_n_plus_m_straight(tmp_path):
    assert_pqn_resumes_exactly(mix, tmp_path, total=2_304, every=768, exploration_steps=1_000)


@pytest.mark.parametrize(
    ("worlds", "kwargs", "match"),
    [
        ({}, {}, "worlds must be a dict of task -> number of worlds, got {}"),
        ([("A", 2)], {}, "worlds must be a dict"),
        ({"A": 2, TASKS["A"]: 3}, {}, "worlds names task 'A' twice"),
        ({"A": 2, "Q": 3}, {}, r"worlds\['Q'\]: unknown task 'Q'"),
        ({"A": 0}, {}, r"worlds\['A'\]: num_envs must be"),
        ({"A": 2, "Coast": 2}, {"imazu_case": 3}, r"worlds\['A'\]: .*imazu_case"),
        ({"A": 2}, {"task": "B"}, r"\['task'\]: the mix's worlds give each part's task"),
    ],
)
def test_what_the_mix_cannot_build_is_refused_by_name(worlds, kwargs, match):
    with pytest.raises(ValueError, match=match):
        marine_zoo.mixed_vector_env(worlds, **kwargs)


def test_parts_whose_spaces_differ_are_refused(monkeypatch):
    # no built-in task differs in its spaces (above); a task to come might
    class Wider(MarineZooVectorEnv):
        def __init__(self, num_envs, task, **kwargs):
            super().__init__(num_envs, task=task, **kwargs)
            if self.task.name == "C":
                self.single_observation_space = gym.spaces.Box(-1.0, 1.0, (9,), np.float32)

    monkeypatch.setattr("marine_zoo.vector_mix.MarineZooVectorEnv", Wider)
    wanted = r"task 'C''s single_observation_space Box\(-1.0, 1.0, \(9,\), float32\) differs from task 'A''s"
    with pytest.raises(ValueError, match=wanted + " .* one learner cannot act in both"):
        marine_zoo.mixed_vector_env({"A": 2, "C": 2})


def test_bad_actions_and_reset_options_are_refused_before_any_world_changes():
    envs = mix()
    with pytest.raises(ValueError, match=r"before reset\(\)"):
        envs.step(np.full(12, 3))
    obs, _ = envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"one action per world \(12 rows\), got shape \(5,\)"):
        envs.step(np.full(5, 3))
    bad = np.full(12, 3)
    bad[9] = 7  # a world of D
    with pytest.raises(ValueError, match=r"actions\[7:12\] \(task 'D'\): actions must be 5 ints in 0..6"):
        envs.step(bad)
    with pytest.raises(TypeError, match=r"actions\[0:3\] \(task 'A'\)"):
        envs.step(np.full(12, "a"))
    with pytest.raises(ValueError, match=r"random starts only, got reset options \['scenarios'\]"):
        envs.reset(options={"scenarios": []})
    with pytest.raises(ValueError, match="seed must be an int >= 0"):
        envs.reset(seed=-1)
    after, *_ = envs.step(np.full(12, 3))  # nothing refused moved a world: the mix goes on from obs
    twin = mix()
    twin.reset(seed=0)
    np.testing.assert_array_equal(after, twin.step(np.full(12, 3))[0])
    np.testing.assert_array_equal(obs, twin.reset(seed=0)[0])
