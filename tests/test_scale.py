"""Dense traffic: the state sized by the task, 50 targets and 20 obstacles, and no change to existing tasks.

The fingerprints pin every existing task's episodes to the bit: a SHA-256 over 200 steps of observations,
rewards, terminations, truncations, infos and ``state()`` from a fixed seed and fixed random actions,
computed before the scale work (issue 11, item 4; at commit c4bba4f) and asserted after it. They pin this
platform's float results (libm's cos, sin, hypot); on another platform recompute them at that commit.
"""

from __future__ import annotations

import functools
import hashlib
import math

import numpy as np
import pytest

import marine_zoo
import marine_zoo.behaviors
import marine_zoo.world
from marine_zoo.scenarios import harbour
from marine_zoo.spec import BENCHMARK_TASKS, TASKS, TaskSpec

STEPS = 200


def fingerprint(steps: int = STEPS, seed: int = 0, options: dict | None = None, **env_kwargs) -> str:
    """SHA-256 of an env's run: ``steps`` steps of seeded random actions, resetting (seed + episode) as
    episodes end; every observation's bytes, reward, termination, truncation, info and the global state."""
    env = marine_zoo.parallel_env(**env_kwargs)
    rng = np.random.default_rng(seed)
    h = hashlib.sha256()
    episode = 0
    obs, infos = env.reset(seed=seed, options=options)
    h.update(repr(sorted(infos.items())).encode())
    for _ in range(steps):
        if not env.agents:
            episode += 1
            obs, infos = env.reset(seed=seed + episode, options=options)
            h.update(repr(sorted(infos.items())).encode())
        actions = {a: int(rng.integers(7)) for a in env.agents}
        obs, rewards, terms, truncs, infos = env.step(actions)
        for a in sorted(obs):
            h.update(a.encode())
            h.update(np.ascontiguousarray(obs[a]).tobytes())
            h.update(repr((rewards[a], terms[a], truncs[a], sorted(infos[a].items()))).encode())
        h.update(env.state().tobytes())
    return h.hexdigest()[:16]


#: the most a task could hold before the scale work: 7 targets, 8 obstacles
BUSY = TASKS["B"].replace(name="Busy", n_targets=7, n_obstacles=8, obstacle_radius=12.0)
#: rule-aware traffic: every colreg target asks every other ship each step
COLREG_5 = TASKS["D"].replace(target_behavior="colreg", n_targets=5)

#: (name, env kwargs, reset options) -> fingerprint, computed before the scale work (the two with learning
#: targets re-pinned when a learning target's own state moved into its goal frame: `observations.base`; the
#: two Imazu ones when CPA distances became sqrt(dx^2 + dy^2) rather than hypot, shared with the batched env:
#: their COLREG encounter infos moved by at most 1e-15 relative, observations, rewards and events not at all)
PINNED = {
    "D-kinematics": ({"task": "D"}, None, "bfb23270847796ea"),
    "D-lidar": ({"task": "D", "obs_type": "lidar"}, None, "bb729da98702e65f"),
    "D-learning": ({"task": "D", "learning_targets": 1}, None, "f13954a6b0ff6fcb"),
    "D-enhanced": ({"task": "D", "reward": "enhanced"}, None, "5e8d1e20c34fe54e"),
    "A-kinematics": ({"task": "A"}, None, "c39f721d40d00287"),
    "B-lidar": ({"task": "B", "obs_type": "lidar"}, None, "33eb775f27afbbdf"),
    "C-kinematics": ({"task": "C"}, None, "167574e37e4e7ead"),
    "DLarge-kinematics": ({"task": "DLarge"}, None, "4d402b4a058972d7"),
    "Imazu-13": ({"task": "Imazu", "imazu_case": 13}, None, "3ee19c69bb8e206a"),
    "Imazu-22-lidar": ({"task": "Imazu", "imazu_case": 22, "obs_type": "lidar"}, None, "062f22955d251321"),
    "Coast-kinematics": ({"task": "Coast"}, None, "ef5961e5256faeb0"),
    "Coast-lidar": ({"task": "Coast", "obs_type": "lidar"}, None, "cd639e80a44cfc71"),
    "harbour": ({"task": "D"}, {"scenario": harbour()}, "15541d76e92459b2"),
    "D-random-walk": ({"task": TASKS["D"].replace(target_behavior="random_walk")}, None, "d43457d663dd9c06"),
    "colreg-5": ({"task": COLREG_5}, None, "b51ec522b9522cce"),
    "busy-kinematics": ({"task": BUSY, "obs_options": {"k_nearest": 6}}, None, "79e1f7117077728b"),
    "busy-lidar": ({"task": BUSY, "obs_type": "lidar"}, None, "313b97f42ef1c3e2"),
    "busy-learning": ({"task": BUSY, "learning_targets": 3}, None, "00cb9fef48998f54"),
    "Coast-traffic": ({"task": BENCHMARK_TASKS["Coast"].replace(n_targets=6)}, None, "15c015496ec56ebe"),
}


@pytest.mark.parametrize("name", list(PINNED))
def test_existing_tasks_are_step_for_step_as_before(name):
    kwargs, options, expected = PINNED[name]
    assert fingerprint(options=options, **kwargs) == expected


# ------------------------------------------------------------------ dense traffic, the state sized by task

#: dense traffic: 50 target ships and 20 static obstacles (radius 10) all over the water
DENSE = TaskSpec(
    "Dense", n_targets=50, n_obstacles=20, obstacle_radius=10.0, obstacle_region=(20.0, 380.0, 60.0, 340.0)
)
SHIP, OBSTACLE = 8, 4  # state() features per ship slot and per obstacle slot


def test_a_dense_task_resets_and_steps():
    env = marine_zoo.parallel_env(task=DENSE)
    assert env.state_slots == (51, 20)
    assert env.state_space.shape == (51 * SHIP + 20 * OBSTACLE,)
    task_d = marine_zoo.parallel_env(task="D")
    assert env.observation_space("own_ship") == task_d.observation_space("own_ship")  # fixed per obs type
    obs, _ = env.reset(seed=0)
    assert len(env.world.ships) == 51 and len(env.world.obstacles) == 20
    for _ in range(20):
        if not env.agents:
            obs, _ = env.reset()
        assert env.observation_space("own_ship").contains(obs["own_ship"])
        assert env.state_space.contains(env.state())
        obs, *_ = env.step({"own_ship": 3})


def test_the_state_holds_every_ship_and_obstacle_in_its_slot():
    env = marine_zoo.parallel_env(task=DENSE)
    env.reset(seed=1)
    for _ in range(3):
        env.step({"own_ship": 0})
    w, state = env.world, env.state()
    ships = state[: 51 * SHIP].reshape(51, SHIP)
    for k in (0, 1, 17, 39, 50):  # the own ship, then target k - 1 in slot k
        s = w.ships[k]
        expected = [1.0, s.x / 400, s.y / 400, math.cos(s.heading), math.sin(s.heading), s.speed / 40,
                    s.turn / 0.35, s.radius / 50]  # fmt: skip
        np.testing.assert_allclose(ships[k], np.clip(expected, -1, 1), rtol=1e-6, atol=1e-7)
    obstacles = state[51 * SHIP :].reshape(20, OBSTACLE)
    for j in (0, 19):
        o = w.obstacles[j]
        np.testing.assert_allclose(obstacles[j], [1.0, o.x / 400, o.y / 400, o.radius / 50], rtol=1e-6)


def test_the_state_keeps_its_size_through_a_switch_to_a_smaller_task():
    env = marine_zoo.parallel_env(task=DENSE)
    env.reset(seed=0, options={"task": "D"})
    state = env.state()
    assert state.shape == env.state_space.shape == (51 * SHIP + 20 * OBSTACLE,)
    assert state[3 * SHIP : 51 * SHIP].tolist() == [0.0] * (48 * SHIP)  # slots of ships D does not have
    assert not state[51 * SHIP :].any()


def _dense_scenario(n_targets=50, n_obstacles=20):
    """Targets on a grid over the upper water, heading east; obstacles in a row above the own ship's
    start. Target 39 (the 40th) sits right ahead of the own ship, heading south towards it."""
    cells = [(20.0 + 30.0 * (k % 13), 250.0 + 30.0 * (k // 13)) for k in range(n_targets)]
    targets = [{"position": list(p), "heading": 0.0, "speed": 1.0, "radius": 5.0} for p in cells]
    if n_targets > 39:
        targets[39] = {"position": [200.0, 75.0], "heading": -math.pi / 2, "speed": 20.0, "radius": 10.0}
    obstacles = [{"position": [15.0 + 18.0 * j, 150.0], "radius": 5.0} for j in range(n_obstacles)]
    return {"own_ship": {"position": [200.0, 30.0], "heading": math.pi / 2}, "targets": targets,
            "obstacles": obstacles}  # fmt: skip


def test_a_collision_with_the_40th_target_is_detected():
    env = marine_zoo.parallel_env(task=DENSE)
    env.reset(seed=0, options={"scenario": _dense_scenario()})
    assert len(env.world.live) == 51 and len(env.world.obstacles) == 20
    # 45 px apart, edge to edge 25: the own ship at 10 px/step and the target at 20 close it in this step
    _, rewards, terms, _, infos = env.step({"own_ship": 3})
    assert terms["own_ship"] and rewards["own_ship"] == -200.0
    assert infos["own_ship"]["event"] == "collision" and infos["own_ship"]["hit"] == "target_39"


@pytest.mark.parametrize(
    ("task", "counts", "message"),
    [
        ("D", (8, 0), r"scenario holds 8 targets and 0 obstacles; at most 7 targets and 8 obstacles fit"),
        ("D", (3, 9), r"scenario holds 3 targets and 9 obstacles; at most 7 targets and 8 obstacles fit"),
        (DENSE, (51, 20), r"scenario holds 51 targets and 20 obstacles; at most 50 targets and 20 obstacles"),
        (DENSE, (50, 21), r"scenario holds 50 targets and 21 obstacles; at most 50 targets and 20 obstacles"),
    ],
)
def test_a_scenario_beyond_the_envs_capacity_is_refused(task, counts, message):
    env = marine_zoo.parallel_env(task=task)
    with pytest.raises(ValueError, match=message + r" .*state\(\) has \d+ ship and \d+ obstacle slots"):
        env.reset(options={"scenario": _dense_scenario(*counts)})
    ships, obstacles = env.state_slots
    fits = _dense_scenario(min(counts[0], ships - 1), min(counts[1], obstacles))
    env.reset(options={"scenario": fits})


def test_a_dense_scenario_names_its_first_overlapping_pair():
    scenario = _dense_scenario()
    scenario["targets"][41]["position"] = [p + 3.0 for p in scenario["targets"][30]["position"]]
    scenario["obstacles"][12]["position"] = scenario["obstacles"][11]["position"]
    scenario["targets"][45]["position"] = [200.0, 36.0]  # on the own ship: own_ship comes first of all
    env = marine_zoo.parallel_env(task=DENSE)
    with pytest.raises(ValueError, match=r"objects own_ship and targets\[45\] overlap at the start"):
        env.reset(options={"scenario": scenario})
    scenario["targets"][45]["position"] = [380.0, 380.0]
    with pytest.raises(ValueError, match=r"objects targets\[30\] and targets\[41\] overlap at the start"):
        env.reset(options={"scenario": scenario})


def test_a_task_beyond_the_envs_capacity_is_refused():
    env = marine_zoo.parallel_env(task="D")
    with pytest.raises(ValueError, match=r"'Dense' holds 50 targets and 20 obstacles; at most 7 targets and"):
        env.reset(options={"task": DENSE})
    assert env.task.name == "D"


def test_task_counts_must_be_whole_numbers():
    with pytest.raises(ValueError, match=r"TaskSpec.n_targets must be an int >= 0, got 2.5"):
        TaskSpec("X", n_targets=2.5)


# ------------------------------------------------------------------ the fast paths do what the slow ones did


def test_a_batched_world_step_moves_the_ships_as_one_body_at_a_time(monkeypatch):
    """A world stepped through pymunk (shapes, or a behaviour the kernels do not know) moves the same floats
    whether its bodies go through `pymunk.batch` or one at a time."""
    task = TASKS["D"].replace(n_targets=6)
    monkeypatch.setattr(marine_zoo.world, "command_source", lambda behavior: None)  # through pymunk
    env = marine_zoo.parallel_env(task=task, learning_targets=2)
    env.reset(seed=0)
    assert not env.world.compiled
    monkeypatch.setattr(marine_zoo.world, "BATCH_SHIPS", 1)  # every world through pymunk.batch
    batched = fingerprint(steps=100, task=task, learning_targets=2)
    monkeypatch.setattr(marine_zoo.world, "BATCH_SHIPS", 10**9)  # none
    assert fingerprint(steps=100, task=task, learning_targets=2) == batched


@pytest.mark.parametrize(
    ("task", "kwargs"),
    [
        (TASKS["D"].replace(n_targets=8, target_boundary="leave"), {"learning_targets": 2}),
        (BUSY, {"learning_targets": 3, "obs_options": {"k_nearest": 6}, "reward": "enhanced"}),
        (DENSE, {"learning_targets": 10}),
        (COLREG_5, {}),
        (
            TASKS["D"].replace(target_behavior="colreg", n_targets=7, target_boundary="leave"),
            {"learning_targets": 1},
        ),
        (DENSE.replace(target_behavior="colreg"), {"learning_targets": 2}),
        (TASKS["D"].replace(target_behavior="random_walk", n_targets=6), {"learning_targets": 1}),
        (DENSE.replace(target_behavior="random_walk", target_boundary="leave"), {}),
    ],
)
def test_a_circle_world_steps_compiled_as_it_steps_through_pymunk(monkeypatch, task, kwargs):
    """The compiled world procedure (`marine_zoo.kernels._step_world`: scripted commands, motion, boundary,
    contacts, events, kinematics rows, for every agent) against the pymunk world and the Python observation,
    bit for bit, ``colreg`` and ``random_walk`` traffic included."""
    env = marine_zoo.parallel_env(task=task, **kwargs)
    env.reset(seed=0)
    assert env.world.compiled
    compiled = fingerprint(steps=150, task=task, **kwargs)
    monkeypatch.setattr(marine_zoo.world, "command_source", lambda behavior: None)  # through pymunk
    env.reset(seed=0)
    assert not env.world.compiled
    assert fingerprint(steps=150, task=task, **kwargs) == compiled


class _Drifting(marine_zoo.behaviors.Behavior):
    """A behaviour of a user's own: the kernels do not know its command."""

    def command(self, world, ship):
        return self.speed, 0.01


def test_a_behaviour_the_kernels_do_not_know_steps_through_pymunk(monkeypatch):
    monkeypatch.setitem(marine_zoo.behaviors.BEHAVIORS, "constant", _Drifting)
    env = marine_zoo.parallel_env(task="D")
    env.reset(seed=0)
    assert not env.world.compiled
    heading = env.world.ships[1].heading
    env.step({"own_ship": 3})
    assert env.world.ships[1].turn > 0.0 and env.world.ships[1].heading != heading  # its command was asked


def _every_row(kin, w, ship, c, s, x, y, vx, vy, r, moving, reflects):
    """(gap edge to edge, features) of one object: the old way worked out every object's whole row."""
    return math.hypot(x - ship.x, y - ship.y) - r, kin._features(
        w, ship, x, y, vx, vy, r, moving, reflects, c, s
    )


def test_kinematics_rows_are_the_k_nearest_of_all_rows():
    """The K rows chosen by their gaps alone are those of the old way: every object's row, sorted."""
    env = marine_zoo.parallel_env(task=DENSE, obs_options={"k_nearest": 6}, learning_targets=10)
    kin = env.obs_type
    for seed in range(5):
        env.reset(seed=seed)
        env.step({a: 1 for a in env.agents})
        w = env.world
        for ship in [s for s in w.live if s.goal is not None]:
            c, s = math.cos(ship.heading), math.sin(ship.heading)
            row = functools.partial(_every_row, kin, w, ship, c, s)
            rows = [row(o.x, o.y, o.vx, o.vy, o.radius, 1.0, o.behavior is not None and o.behavior.reflects)
                    for o in w.live if o is not ship]  # fmt: skip
            rows += [row(o.x, o.y, 0.0, 0.0, o.radius, 0.0, False) for o in w.circles]
            rows.sort(key=lambda r: r[0])
            expected = np.array([f for _, feats in rows[:6] for f in feats], np.float32)
            np.testing.assert_array_equal(kin.observe(w, ship)[8:], expected)


def test_uniform_points_are_the_generators_own():
    from marine_zoo.placements import _uniform_point

    a, b = np.random.default_rng(5), np.random.default_rng(5)
    bounds = [((10.0, 10.0), (390.0, 390.0)), ((80.0, 100.0), (320.0, 320.0)), ((0.1, -3.0), (0.2, 7.5))]
    for lo, hi in bounds:
        for _ in range(200):
            np.testing.assert_array_equal(_uniform_point(a, lo[0], hi[0], lo[1], hi[1]), b.uniform(lo, hi))
    assert a.bit_generator.state == b.bit_generator.state
