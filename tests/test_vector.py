"""The batched env: equal to N single envs step for step, Gymnasium's vector layout and autoreset, random
starts from the single env's distribution, seeds that reproduce, and clear errors."""

import math

import gymnasium as gym
import numpy as np
import pytest

import marine_zoo
from marine_zoo.scenario import sample_placement, to_scenario
from marine_zoo.spec import TASKS, TaskSpec, get_task
from marine_zoo.vector import MarineZooVectorEnv, batched_twin, vector_env

OWN = "own_ship"
#: dense traffic: 50 target ships and 20 obstacles (the scale the batched env must also run)
DENSE = TaskSpec(
    "Dense", n_targets=50, n_obstacles=20, obstacle_radius=10.0, obstacle_region=(20.0, 380.0, 60.0, 340.0)
)


def placements(task, n, seed=100):
    return [sample_placement(get_task(task), 0, np.random.default_rng(seed + i)) for i in range(n)]


@pytest.mark.parametrize(
    ("task", "kwargs"),
    [(name, {}) for name in TASKS]
    + [
        ("B", {"reward": "enhanced"}),
        ("D", {"action_type": "continuous"}),
        ("C", {"obs_options": {"k_nearest": 1}}),
        (DENSE, {"obs_options": {"k_nearest": 8}}),
    ],
)
def test_the_batch_equals_single_envs_started_from_the_same_placements(task, kwargs):
    n, rng = 16, np.random.default_rng(0)
    starts = [to_scenario(p) for p in placements(task, n)]
    singles = [marine_zoo.parallel_env(task=task, **kwargs) for _ in range(n)]
    first = [e.reset(seed=0, options={"scenario": s})[0][OWN] for e, s in zip(singles, starts, strict=True)]
    envs = vector_env(task, n, **kwargs)
    obs, infos = envs.reset(seed=0, options={"scenarios": starts})
    assert infos == {} and obs.dtype == np.float32 and obs.shape == (n, *envs.single_observation_space.shape)
    np.testing.assert_array_equal(obs, first)
    live, events = np.ones(n, dtype=bool), []
    for step in range(300):
        if kwargs.get("action_type") == "continuous":
            actions = np.stack([rng.uniform(0, 10, n), rng.uniform(-0.35, 0.35, n)], axis=1)
        else:
            actions = np.where(
                rng.random(n) < 0.5, 3, rng.integers(0, 7, n)
            )  # half straight: longer episodes
        obs, rewards, terms, truncs, infos = envs.step(actions)
        for i in np.flatnonzero(live):
            o, r, te, tr, info = (d[OWN] for d in singles[i].step({OWN: actions[i]}))
            where = f"world {i} at step {step + 1}"
            np.testing.assert_array_equal(obs[i], o, err_msg=where)
            assert (rewards[i], terms[i], truncs[i]) == (r, te, tr), where
            if te or tr:
                assert infos["_event"][i] and infos["event"][i] == info["event"], where
                got = (infos["hit"][i], infos["steps"][i], infos["min_distance"][i], infos["efficiency"][i])
                assert got == (info["hit"], info["steps"], info["min_distance"], info["efficiency"]), where
                events.append((info["event"], info["hit"]))
                live[i] = False
        if not live.any():
            break
    assert not live.any(), "every episode should end within 300 steps"
    if task is DENSE:  # every world collides, with targets and with obstacles
        assert {hit.split("_")[0] for _, hit in events} == {"target", "obstacle"}, events
    else:
        assert len({e for e, _ in events}) >= 2, f"the worlds should end in more than one way, got {events}"


def test_a_task_whose_objects_cannot_be_placed_is_refused_at_reset():
    crowded = TASKS["B"].replace(name="Crowded", n_obstacles=40, obstacle_region=(150.0, 250.0, 150.0, 250.0))
    envs = vector_env(crowded, 4)
    with pytest.raises(ValueError, match="could not place an object in task 'Crowded' without overlap"):
        envs.reset(seed=0)


def run_until_one_ends(envs, twin=None):
    """Step straight ahead until some world's episode ends: (that world, its step's results[, the twin's])."""
    actions = np.full(envs.num_envs, 3)
    for _ in range(500):
        results = envs.step(actions)
        expected = None if twin is None else twin.step(actions)
        ended = np.flatnonzero(results[2] | results[3])
        if ended.size:
            return int(ended[0]), results, expected
    raise AssertionError("no episode ended")


def test_autoreset_next_step_starts_a_finished_world_at_the_following_step():
    envs = vector_env("A", 4)
    start, _ = envs.reset(seed=0)
    w, (obs, rewards, terms, truncs, infos), _ = run_until_one_ends(envs)
    assert infos["_event"][w] and infos["event"][w] in ("goal", "collision")
    obs, rewards, terms, truncs, infos = envs.step(np.full(4, 3))
    assert (rewards[w], terms[w], truncs[w]) == (0.0, False, False)
    assert not infos or not infos["_event"][w]
    np.testing.assert_array_equal(obs[w, :8], start[w, :8])  # the own ship back at its start, at rest
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_autoreset_same_step_returns_the_new_start_and_keeps_the_last_observation():
    envs, twin = vector_env("A", 4, autoreset_mode="same_step"), vector_env("A", 4)
    start, _ = envs.reset(seed=0)
    twin.reset(seed=0)
    w, (obs, rewards, terms, truncs, infos), expected = run_until_one_ends(envs, twin)
    assert infos["_final_obs"][w] and infos["final_info"]["event"][w] == expected[4]["event"][w]
    np.testing.assert_array_equal(infos["final_obs"][w], expected[0][w])
    assert rewards[w] == expected[1][w] != 0.0 and terms[w] == expected[2][w]
    np.testing.assert_array_equal(obs[w, :8], start[w, :8])
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP


def _ks(a, b) -> float:
    """The two-sample Kolmogorov-Smirnov statistic."""
    grid = np.sort(np.concatenate([a, b]))
    cdf = lambda v: np.searchsorted(np.sort(v), grid, side="right") / len(v)  # noqa: E731
    return float(np.abs(cdf(a) - cdf(b)).max())


@pytest.mark.parametrize("task", ["B", "D"])
def test_random_starts_follow_the_single_envs_distribution(task):
    n = 3000
    single = placements(task, n, seed=0)
    envs = vector_env(task, n)
    envs.reset(seed=0)
    t = get_task(task)
    columns = {}
    for k in range(t.n_obstacles):
        columns[f"obstacle {k} x"] = ([p.obstacles[k].vertices[0][0] for p in single], envs.ox[:, k])
        columns[f"obstacle {k} y"] = ([p.obstacles[k].vertices[0][1] for p in single], envs.oy[:, k])
    for k in range(t.n_targets):
        columns[f"target {k} x"] = ([p.targets[k].position[0] for p in single], envs.x[:, k + 1])
        columns[f"target {k} y"] = ([p.targets[k].position[1] for p in single], envs.y[:, k + 1])
        columns[f"target {k} heading"] = ([p.targets[k].heading for p in single], envs.heading[:, k + 1])
    critical = 1.95 * math.sqrt(2 / n)  # alpha = 0.001 for each column
    for name, (a, b) in columns.items():
        assert _ks(np.asarray(a), b) < critical, name
    # and the placement rules hold in every world: nothing overlaps, targets keep their distance
    xy = np.stack([np.concatenate([envs.x, envs.ox], 1), np.concatenate([envs.y, envs.oy], 1)], axis=2)
    r = np.concatenate([envs.radius, envs.orad], 1)
    gaps = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=3) - (r[:, :, None] + r[:, None])
    gaps[:, np.arange(r.shape[1]), np.arange(r.shape[1])] = np.inf
    assert gaps.min() > 0
    if t.n_targets:
        start = np.array(t.own_start)
        assert (
            np.linalg.norm(xy[:, 1 : 1 + t.n_targets] - start, axis=2) >= t.target_min_start_distance
        ).all()


def test_a_seed_reproduces_a_batched_run_through_its_resets():
    def run(seed):
        envs, rng, out = vector_env("D", 8), np.random.default_rng(1), []
        out.append(envs.reset(seed=seed)[0])
        for _ in range(120):  # several episodes per world
            obs, rewards, terms, truncs, _ = envs.step(rng.integers(0, 7, 8))
            out += [obs, rewards, terms, truncs]
        return out

    a, b, c = run(7), run(7), run(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_make_vec_builds_the_batched_env():
    envs = gym.make_vec("marine_zoo/TaskDLarge-v0", num_envs=3)
    assert isinstance(envs, MarineZooVectorEnv) and envs.num_envs == 3 and envs.task.name == "DLarge"
    assert envs.observation_space.shape == (3, 44) and envs.action_space.shape == (3,)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"task": "Coast"}, "fixed obstacles"),
        ({"task": "Imazu"}, "use the single env"),
        ({"task": TASKS["D"].replace(target_behavior="colreg")}, "'colreg'"),
        ({"obs_type": "lidar"}, "obs_type"),
        ({"obs_type": "pixels", "obs_options": {"pipeline": "paper"}}, "'fast' pipeline only"),
        ({"num_envs": 0}, "num_envs"),
        ({"reward": "enhanced", "reward_options": {"w_colreg": 1.0}}, "COLREG"),
        ({"autoreset_mode": "disabled"}, "autoreset_mode"),
    ],
)
def test_what_the_batched_env_cannot_run_is_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MarineZooVectorEnv(**{"num_envs": 2, **kwargs})


def test_bad_actions_and_scenarios_are_refused():
    envs = vector_env("C", 2)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=r"2 ints in 0..6 \(shape \(2,\)\), got shape \(3,\)"):
        envs.step(np.array([0, 1, 2]))
    with pytest.raises(ValueError, match="range 0..7"):
        envs.step(np.array([0, 7]))
    with pytest.raises(ValueError, match="has 1 scenarios; num_envs is 2"):
        envs.reset(options={"scenarios": [to_scenario(placements("C", 1)[0])]})
    with pytest.raises(ValueError, match="unknown reset option"):
        envs.reset(options={"scenario": {}})
    with pytest.raises(ValueError, match="has 2 targets"):
        envs.reset(options={"scenarios": [to_scenario(p) for p in placements("D", 2)]})


def test_a_batched_twin_takes_the_single_envs_settings_and_plays_its_episodes():
    env = gym.make("marine_zoo/TaskD-v0", reward="enhanced", obs_options={"k_nearest": 2}, max_cycles=50)
    twin = batched_twin(env, 3)
    settings = (twin.task.name, twin.max_cycles, twin.obs_type.k, type(twin.reward_fn).__name__)
    assert settings == ("D", 50, 2, "EnhancedReward")
    starts = []
    for seed in range(3):
        env.reset(seed=seed)
        starts.append(env.unwrapped.par.placement)
    obs, _ = twin.reset(options={"scenarios": starts})
    np.testing.assert_array_equal(obs[2], env.reset(seed=2)[0])
    for _ in range(5):
        obs, rewards, *_ = twin.step(np.full(3, 3))
        single, reward, *_ = env.step(3)
        np.testing.assert_array_equal(obs[2], single)
        assert rewards[2] == reward


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"obs_type": "lidar"}, "obs_type"),
        ({"learning_targets": 1, "target_policy": lambda obs: 3}, "learning targets"),
        ({"reward": "enhanced", "reward_options": {"w_colreg": 1.0}}, "COLREG"),
    ],
)
def test_a_batched_twin_of_what_the_batched_env_cannot_run_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        batched_twin(gym.make("marine_zoo/TaskD-v0", **kwargs), 2)
