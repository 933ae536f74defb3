"""Single own-ship envs behind the batched env's interface (`marine_zoo.vector_singles`), for the tasks the
batched env refuses (Coast): Gymnasium's sync env step for step, the batched env's end infos and refusals, a
state that resumes, and a mix that rehearses Coast through them."""

import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import assert_pqn_resumes_exactly
from gymnasium.utils.env_checker import data_equivalence

import marine_zoo
from marine_zoo import OwnShipEnv
from marine_zoo.vector import END_INFO_KEYS
from marine_zoo.vector_singles import SinglesVectorEnv

MODES = {"next_step": gym.vector.AutoresetMode.NEXT_STEP, "same_step": gym.vector.AutoresetMode.SAME_STEP}


def sync(n, mode, **kwargs):
    return gym.vector.SyncVectorEnv(
        [lambda: OwnShipEnv(task="Coast", **kwargs) for _ in range(n)], autoreset_mode=MODES[mode]
    )


@pytest.mark.parametrize("mode", list(MODES))
def test_singles_are_gymnasiums_sync_env_step_for_step_with_the_batched_envs_end_infos(mode):
    envs, reference = SinglesVectorEnv(3, task="Coast", autoreset_mode=mode), sync(3, mode)
    assert envs.single_observation_space == marine_zoo.vector_env("D", 1).single_observation_space
    obs, _ = envs.reset(seed=5)
    np.testing.assert_array_equal(obs, reference.reset(seed=5)[0])
    rng, ends = np.random.default_rng(0), 0
    for _ in range(300):
        actions = rng.integers(0, 7, 3)
        got, want = envs.step(actions), reference.step(actions)
        assert data_equivalence(got[:4], want[:4], exact=True)
        if not got[4]:
            assert not (got[2] | got[3]).any()
            continue
        info, theirs = got[4], want[4]
        if mode == "same_step":
            info, theirs = info["final_info"], theirs["final_info"]
        ended = got[2] | got[3]
        assert set(info) == set(END_INFO_KEYS) | {f"_{k}" for k in END_INFO_KEYS}
        for key in END_INFO_KEYS:
            np.testing.assert_array_equal(info[f"_{key}"], ended)
            assert list(info[key][ended]) == list(theirs[key][ended])
        if mode == "same_step":
            np.testing.assert_array_equal(got[4]["final_obs"][ended], np.stack(want[4]["final_obs"][ended]))
        ends += int(ended.sum())
    assert ends >= 10  # Coast's straight-ahead headland ends random episodes often


def test_get_state_set_state_resumes_exactly_and_another_tasks_state_is_refused():
    envs, rng = SinglesVectorEnv(2, task="Coast", autoreset_mode="same_step"), np.random.default_rng(1)
    envs.reset(seed=0)
    for _ in range(40):
        envs.step(rng.integers(0, 7, 2))
    state = envs.get_state()
    assert state["rng"].shape == (2, 6) and state["arrays"]["envs"].dtype == np.uint8
    actions = [rng.integers(0, 7, 2) for _ in range(150)]
    expected = [envs.step(a) for a in actions]
    again = SinglesVectorEnv(2, task="Coast", autoreset_mode="same_step")
    again.set_state(state)
    assert data_equivalence([again.step(a) for a in actions], expected, exact=True)
    with pytest.raises(ValueError, match=r"state holds 2 envs of task \['Coast'\]; these are 2 of 'Imazu'"):
        SinglesVectorEnv(2, task="Imazu").set_state(state)
    with pytest.raises(ValueError, match="state holds 2 worlds' generators; these singles are 3"):
        SinglesVectorEnv(3, task="Coast").set_state(state)
    batched = marine_zoo.vector_env("D", 2)
    batched.reset(seed=0)
    with pytest.raises(ValueError, match=r"state holds no single envs \(arrays \[.*'x'"):
        SinglesVectorEnv(2, task="Coast").set_state(batched.get_state())


def test_bad_input_is_refused_as_the_batched_env_refuses_it():
    envs = SinglesVectorEnv(2, task="Coast")
    with pytest.raises(ValueError, match=r"before reset\(\)"):
        envs.step(np.full(2, 3))
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"must be 2 ints in 0..6 \(shape \(2,\)\), got .* range 3..7"):
        envs.step(np.array([3, 7]))
    with pytest.raises(TypeError, match="actions must be 2 ints"):
        envs.step(np.array(["a", "b"]))
    with pytest.raises(ValueError, match=r"unknown keyword\(s\) \['colreg'\] for a batch's single envs"):
        SinglesVectorEnv(2, task="Coast", colreg=True)
    with pytest.raises(ValueError, match="num_envs must be an int in 1..65536"):
        SinglesVectorEnv(70_000, task="Coast")
    with pytest.raises(ValueError, match="random starts only"):
        envs.reset(options={"scenarios": []})


def test_a_mix_runs_coast_in_single_envs_beside_batched_worlds_and_pqn_resumes_on_it(tmp_path):
    worlds = {"D": 4, "Coast": 2}

    def mix():
        return marine_zoo.mixed_vector_env(worlds, autoreset_mode="same_step")

    envs = mix()
    assert type(envs.parts["Coast"]) is SinglesVectorEnv and envs.slices["Coast"] == slice(4, 6)
    obs, _ = envs.reset(seed=0)
    alone, _ = SinglesVectorEnv(2, task="Coast").reset(seed=4)  # world i of the mix: seed 0 + i
    np.testing.assert_array_equal(obs[4:], alone)
    assert_pqn_resumes_exactly(mix, tmp_path, total=1_152, every=384, exploration_steps=500)


def test_the_coast_probe_writes_a_run_per_seed_and_tables_them(tmp_path, capsys):
    from benchmarks import coast_probe

    coast_probe.main(
        ["--steps", "1024", "--worlds", "2", "--episodes", "3", "--seeds", "0", "--out", str(tmp_path)]
    )
    saved = json.loads((tmp_path / "coast-typical-s0.json").read_text())
    assert saved["steps"] >= 1024 and saved["reward"] == "typical" and saved["worlds_each"] == 2
    assert set(saved["final"]) == {"Coast", "D"} and saved["final"]["Coast"]["success_rate"]["value"] in (
        0,
        1 / 3,
        2 / 3,
        1,
    )
    mtime = (tmp_path / "coast-typical-s0.json").stat().st_mtime_ns
    coast_probe.main(["--seeds", "0", "--out", str(tmp_path)])  # done: skipped, tabled again
    assert (tmp_path / "coast-typical-s0.json").stat().st_mtime_ns == mtime
    printed = capsys.readouterr().out.splitlines()
    assert printed[-2].startswith("| typical | 0 | ") and printed[-1].startswith("| typical | mean of 1 |")
