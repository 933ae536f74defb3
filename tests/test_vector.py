"""The batched env: equal to N single envs step for step, from the same placements and as Gymnasium's
SyncVectorEnv of the same ``make()`` from a seed (random starts and autoresets included), Gymnasium's vector
layout and autoreset, seeds that reproduce, a state put back, and clear errors."""

import gymnasium as gym
import numpy as np
import pytest

import marine_zoo
from marine_zoo import pcg64
from marine_zoo.placements import sample_placement, to_scenario
from marine_zoo.spec import TASKS, ObstacleShape, TaskSpec, get_task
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


def play_against_sync(task: str, n: int, steps: int, seed: int, **kwargs) -> np.ndarray:
    """Step ``gymnasium.make_vec(id, num_envs=n)`` (the batched env) and the same id's SyncVectorEnv over
    ``make()`` side by side from ``reset(seed=seed)`` with seeded random actions, asserting that
    observations, rewards, terminations, truncations and the end events are equal to the bit at every step;
    returns how many episodes each world ended."""
    env_id = f"marine_zoo/Task{task}-v0"
    envs = gym.make_vec(env_id, num_envs=n, **kwargs)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kwargs)
    assert isinstance(envs, MarineZooVectorEnv) and isinstance(sync, gym.vector.SyncVectorEnv)
    (obs, _), (expected, _) = envs.reset(seed=seed), sync.reset(seed=seed)
    np.testing.assert_array_equal(obs, expected)
    rng, ends = np.random.default_rng(seed), np.zeros(n, dtype=np.int64)
    for step in range(steps):
        actions = rng.integers(0, 7, n)
        (*got, infos), (*want, sync_infos) = envs.step(actions), sync.step(actions)
        for name, a, b in zip(("observations", "rewards", "terminations", "truncations"), got, want):
            np.testing.assert_array_equal(a, b, err_msg=f"{name} at step {step + 1}")
            assert a.dtype == b.dtype, name
        ended = got[2] | got[3]
        for i in np.flatnonzero(ended):
            assert infos["event"][i] == sync_infos["event"][i], f"world {i} at step {step + 1}"
        ends += ended
    return ends


@pytest.mark.parametrize("task", list(TASKS))
def test_the_batch_is_the_sync_vector_env_of_its_task_from_a_seed_through_its_autoresets(task):
    ends = play_against_sync(task, n=8, steps=400, seed=11)
    assert ends.min() >= 3, f"every world should start anew several times, got {ends}"


def test_the_encounter_task_batch_is_its_sync_vector_env_with_1_to_3_targets_a_start():
    """Encounters' starts are drawn by the single env's own procedure (`marine_zoo.encounters`, in Python)
    from each world's stream, then stepped compiled: to the bit the SyncVectorEnv, kinematics and pixels,
    through autoresets; a start with fewer targets than the 3 slots leaves the rest empty."""
    ends = play_against_sync("Encounters", n=8, steps=400, seed=11)
    assert ends.min() >= 3, f"every world should start anew several times, got {ends}"
    ends = play_against_sync("Encounters", n=3, steps=120, seed=2, obs_type="pixels")
    assert ends.min() >= 1, f"every world should start anew, got {ends}"
    envs = vector_env("Encounters", 64)
    envs.reset(seed=0)
    counts = envs.alive[:, 1:].sum(axis=1)
    assert set(counts) == {1, 2, 3}  # each count drawn uniformly
    assert np.all(envs.radius[:, 1:][~envs.alive[:, 1:]] == 0.0)


def test_the_pixel_batch_is_the_sync_vector_env_of_its_task_from_a_seed():
    ends = play_against_sync("D", n=4, steps=300, seed=5, obs_type="pixels")
    assert ends.min() >= 2, f"every world should start anew, got {ends}"


@pytest.mark.parametrize("task", ["B", "D", DENSE])
def test_world_i_of_a_seeded_batch_starts_as_the_single_env_seeded_with_seed_plus_i(task):
    n, seed = 300, 40
    envs = vector_env(task, n)
    envs.reset(seed=seed)
    rows = envs.get_state()["rng"]
    t = get_task(task)
    for i in range(n):
        rng = np.random.default_rng(seed + i)
        p = sample_placement(t, 0, rng)
        assert pcg64.from_state(rng.bit_generator.state).tolist() == rows[i].tolist(), f"world {i}"
        xy = [o.vertices[0] for o in p.obstacles]
        assert xy == list(zip(envs.ox[i].tolist(), envs.oy[i].tolist())), f"world {i}"
        ships = [(s.position[0], s.position[1], s.heading) for s in [p.own, *p.targets]]
        assert ships == list(zip(envs.x[i].tolist(), envs.y[i].tolist(), envs.heading[i].tolist())), i


class _NumpyOnly:
    """A PCG64 Generator's draws behind an object that is not one: `sample_placement` takes its numpy path."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.uniform, self.integers = rng.uniform, rng.integers


@pytest.mark.parametrize("task", ["A", "B", "D", DENSE])
def test_the_single_envs_compiled_and_numpy_placements_are_the_same_numbers(task):
    t = get_task(task)
    for seed in range(300 if task is not DENSE else 30):
        compiled, numpy = np.random.default_rng(seed), np.random.default_rng(seed)
        a, b = sample_placement(t, 0, compiled), sample_placement(t, 0, _NumpyOnly(numpy))
        assert a == b, f"seed {seed}"
        assert compiled.bit_generator.state == numpy.bit_generator.state, f"seed {seed}"


#: a circle world with fixed circles (given, sampled around) and room for learning targets on its edges
RINGED = TaskSpec(
    "Ringed",
    n_obstacles=2,
    n_targets=3,
    fixed_obstacles=(ObstacleShape.circle((100, 200), 20), ObstacleShape.circle((300, 120), 15)),
)


@pytest.mark.parametrize(("task", "learning"), [("D", 1), ("D", 2), (RINGED, 0), (RINGED, 2), (DENSE, 5)])
def test_learning_targets_and_fixed_circles_are_placed_by_the_same_numbers_both_ways(task, learning):
    """The compiled sampler's learning targets (an edge by ``integers(3)``, then a place on it) and fixed
    circles are the numpy procedure's, placements and generator state."""
    t = get_task(task)
    for seed in range(300 if task is not DENSE else 30):
        compiled, numpy = np.random.default_rng(seed), np.random.default_rng(seed)
        a, b = sample_placement(t, learning, compiled), sample_placement(t, learning, _NumpyOnly(numpy))
        assert a == b, f"seed {seed}"
        assert compiled.bit_generator.state == numpy.bit_generator.state, f"seed {seed}"
    assert a.obstacles[: len(t.fixed_obstacles)] == list(t.fixed_obstacles)


@pytest.mark.parametrize("task", ["B", "D"])
def test_random_starts_keep_the_placement_rules(task):
    n = 3000
    envs = vector_env(task, n)
    envs.reset(seed=0)
    t = get_task(task)
    # nothing overlaps
    xy = np.stack([np.concatenate([envs.x, envs.ox], 1), np.concatenate([envs.y, envs.oy], 1)], axis=2)
    r = np.concatenate([envs.radius, envs.orad], 1)
    gaps = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=3) - (r[:, :, None] + r[:, None])
    gaps[:, np.arange(r.shape[1]), np.arange(r.shape[1])] = np.inf
    assert gaps.min() > 0
    # obstacles in their region, keeping their clearance from the own ship and below the goal band
    x0, x1, y0, y1 = t.obstacle_region
    assert ((envs.ox >= x0) & (envs.ox <= x1) & (envs.oy >= y0) & (envs.oy <= y1)).all()
    assert (envs.oy + envs.orad + t.spawn_clearance <= t.height - t.goal_band).all()
    if t.n_obstacles:
        assert gaps[:, 0, 1 + t.n_targets :].min() > t.spawn_clearance
    # targets inside the area, far enough from the own ship
    if t.n_targets:
        targets = xy[:, 1 : 1 + t.n_targets]
        size = np.array([t.width, t.height])
        assert ((targets >= t.target_radius) & (targets <= size - t.target_radius)).all()
        assert (np.linalg.norm(targets - np.array(t.own_start), axis=2) >= t.target_min_start_distance).all()


def test_a_batch_never_seeded_draws_fresh_streams_per_world():
    a, b = vector_env("D", 4), vector_env("D", 4)
    a.reset()
    b.reset()
    rows = [a.get_state()["rng"], b.get_state()["rng"]]
    assert len({tuple(r) for r in rows[0].tolist()}) == 4  # every world its own stream
    assert not np.array_equal(rows[0], rows[1])
    a.reset()  # an unseeded reset goes on in each world's stream
    assert not np.array_equal(a.get_state()["rng"], rows[0])


def test_a_state_put_back_plays_on_the_same_and_old_or_bad_generator_states_are_handled():
    envs, twin = vector_env("D", 3), vector_env("D", 3)
    envs.reset(seed=2)
    twin.reset(seed=9)
    twin.set_state(envs.get_state())
    rng, ends = np.random.default_rng(0), 0
    for _ in range(150):  # through autoresets: each world's stream came back with it
        actions = rng.integers(0, 7, 3)
        a, b = envs.step(actions), twin.step(actions)
        for x, y in zip(a[:4], b[:4]):
            np.testing.assert_array_equal(x, y)
        ends += (a[2] | a[3]).sum()
    assert ends >= 3
    state = envs.get_state()
    old = {**state, "rng": np.random.default_rng(3).bit_generator.state}  # one generator for the batch
    runs = []
    for _ in range(2):
        twin.set_state(old)
        runs.append([twin.step(np.full(3, 1))[0] for _ in range(120)])
    np.testing.assert_array_equal(runs[0], runs[1])
    with pytest.raises(ValueError, match=r"state 'rng' is uint64 of shape \(2, 6\); .* shape \(3, 6\)"):
        twin.set_state({**state, "rng": state["rng"][:2]})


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
