"""The pixels and lidar observations: what a learner sees, checked on real envs and hand-placed scenes."""

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from conftest import NORTH, own, target
from pettingzoo.test import parallel_api_test

import marine_zoo
from marine_zoo.kernels import compiled
from marine_zoo.observations import make_observation
from marine_zoo.observations.base import OWN_FEATURES
from marine_zoo.observations.kinematics import OBJECT_FEATURES, turn_rows
from marine_zoo.observations.pixels import AGREEMENT
from marine_zoo.rendering import GRAY_PALETTE
from marine_zoo.rules import reflected_cpa

K = 84 / 400  # pixels per world px at the default size
EGO, OTHER = GRAY_PALETTE["ego"], GRAY_PALETTE["other"]


def at_pixel(col, row):
    """The world position whose image lies exactly on the centre of 84 x 84 pixel (row, col)."""
    return (col + 0.5) / K, 400 - (row + 0.5) / K


# ------------------------------------------------------------------ pixels
@pytest.mark.parametrize("pipeline", ["fast", "paper"])
@pytest.mark.parametrize("task", ["A", "D"])
def test_pixels_shape_dtype_bounds(task, pipeline):
    env = marine_zoo.parallel_env(task=task, obs_type="pixels", obs_options={"pipeline": pipeline})
    observations, _ = env.reset(seed=0)
    space = env.observation_space("own_ship")
    assert space.shape == (84, 84) and space.dtype == np.uint8
    for _ in range(5):
        obs = observations["own_ship"]
        assert obs.shape == (84, 84) and obs.dtype == np.uint8 and space.contains(obs)
        assert obs[0, 40] == GRAY_PALETTE["goal"] and obs[60, 2] == GRAY_PALETTE["water"]
        assert (np.abs(obs.astype(int) - EGO) <= 2).any()  # the own ship is in view
        observations, *_ = env.step({"own_ship": 3})


def test_pixels_returns_a_fresh_array_each_step():
    env = marine_zoo.parallel_env(task="A", obs_type="pixels")
    first = env.reset(seed=0)[0]["own_ship"]
    kept = first.copy()
    second = env.step({"own_ship": 3})[0]["own_ship"]
    assert second is not first and not np.shares_memory(first, second)
    np.testing.assert_array_equal(first, kept)  # the next step did not draw over it


@pytest.mark.parametrize("pipeline", ["fast", "paper"])
def test_observing_ship_is_drawn_in_its_own_intensity(pipeline):
    # Ship centres sit on pixel centres; the pixel behind each (away from its heading slice) lies wholly
    # inside its hull, so it shows exactly the ship's intensity in both pipelines.
    own_xy, target_xy = at_pixel(41, 70), at_pixel(20, 30)
    scenario = {
        "own_ship": own(*own_xy, heading=NORTH),
        "targets": [target(*target_xy, heading=0.0)],  # heading east
    }
    env = marine_zoo.parallel_env(
        task="C", obs_type="pixels", obs_options={"pipeline": pipeline}, learning_targets=1
    )
    observations, _ = env.reset(seed=0, options={"scenario": scenario})
    mine, theirs = observations["own_ship"], observations["target_0"]
    own_rear, target_rear = (71, 41), (30, 19)  # one pixel south of the own ship, west of the target
    # (within 2 levels: the anti-aliased edge of the heading slice's apex may reach that pixel)
    assert abs(int(mine[own_rear]) - EGO) <= 2 and abs(int(mine[target_rear]) - OTHER) <= 2
    assert abs(int(theirs[own_rear]) - OTHER) <= 2 and abs(int(theirs[target_rear]) - EGO) <= 2
    assert EGO - OTHER > 20


@pytest.mark.parametrize("pipeline", ["fast", "paper"])
def test_heading_slice_shows_which_way_the_ship_points(pipeline):
    def frame(heading):
        env = marine_zoo.parallel_env(task="A", obs_type="pixels", obs_options={"pipeline": pipeline})
        scenario = {"own_ship": own(*at_pixel(41, 70), heading=heading), "obstacles": []}
        return env.reset(seed=0, options={"scenario": scenario})[0]["own_ship"].astype(int)

    north, south = frame(NORTH), frame(-NORTH)
    ahead, behind = (69, 41), (71, 41)
    assert north[ahead] < south[ahead] - 20 and south[behind] < north[behind] - 20


def test_paper_pipeline_is_the_rendered_window_downsized_then_gray():
    # The paper's preprocessing, applied to exactly the window render() shows.
    env = marine_zoo.parallel_env(
        task="D", obs_type="pixels", obs_options={"pipeline": "paper"}, render_mode="rgb_array"
    )
    obs = env.reset(seed=4)[0]["own_ship"]
    for _ in range(3):
        small = cv2.resize(env.render(), (84, 84), interpolation=cv2.INTER_AREA)
        np.testing.assert_array_equal(obs, cv2.cvtColor(small, cv2.COLOR_RGB2GRAY))
        obs = env.step({"own_ship": 1})[0]["own_ship"]


def _ego_centroid(frame):
    rows, cols = np.nonzero(frame == EGO)
    return rows.mean(), cols.mean()


def test_frame_moves_when_the_ship_moves():
    env = marine_zoo.parallel_env(task="A", obs_type="pixels")
    scenario = {"own_ship": own(), "obstacles": [{"position": [300, 300], "radius": 20}]}
    before = env.reset(seed=0, options={"scenario": scenario})[0]["own_ship"]
    for _ in range(3):  # a4: 10 px/step north
        after = env.step({"own_ship": 3})[0]["own_ship"]
    (r0, c0), (r1, c1) = _ego_centroid(before), _ego_centroid(after)
    assert r0 - r1 == pytest.approx(30 * K, abs=1.0)  # 30 px north is 6.3 rows up
    assert c1 == pytest.approx(c0, abs=0.5)
    obstacle = (slice(14, 24), slice(58, 68))  # around (300, 300), which did not move
    np.testing.assert_array_equal(before[obstacle], after[obstacle])


def _random_worlds():
    """Varied states of every task: seeded resets, then a random number of random actions."""
    rng = np.random.default_rng(0)
    for task in ["A", "B", "C", "D", "DLarge"]:
        env = marine_zoo.parallel_env(task=task)
        for seed in range(25):
            env.reset(seed=seed)
            for _ in range(rng.integers(0, 25)):
                env.step({"own_ship": int(rng.integers(7))})
                if not env.agents:
                    env.reset(seed=seed)
            yield env.world


def test_fast_and_paper_pipelines_agree_within_the_stated_bound():
    fast = make_observation("pixels", 400, 400, {"pipeline": "fast"})
    paper = make_observation("pixels", 400, 400, {"pipeline": "paper"})
    diffs = []
    for world in _random_worlds():
        for ship in world.live:  # every ship's view: the ego colour moves with the observer
            d = np.abs(fast.observe(world, ship).astype(np.int16) - paper.observe(world, ship))
            assert d.mean() <= AGREEMENT["mean"]
            diffs.append(d)
    assert len(diffs) >= 150
    assert np.percentile(np.stack(diffs), 99.9) <= AGREEMENT["p99.9"]


def test_pixel_options_are_checked():
    with pytest.raises(ValueError, match="'sharp'.*'fast', 'paper'"):
        marine_zoo.parallel_env(obs_type="pixels", obs_options={"pipeline": "sharp"})
    with pytest.raises(ValueError, match="supersample"):
        marine_zoo.parallel_env(obs_type="pixels", obs_options={"supersample": 0})
    with pytest.raises(ValueError, match="n_rays"):
        marine_zoo.parallel_env(obs_type="pixels", obs_options={"n_rays": 8})


@pytest.mark.parametrize(
    "obs_type, options",
    [("pixels", {}), ("pixels", {"pipeline": "paper"}), ("lidar", {}), ("lidar", {"n_rays": 16})],
)
def test_every_task_shares_one_observation_space(obs_type, options):
    # The curriculum copies networks between tasks: their input shapes must match.
    spaces = [
        marine_zoo.parallel_env(task=t, obs_type=obs_type, obs_options=options).observation_space("own_ship")
        for t in marine_zoo.TASKS
    ]
    assert all(s == spaces[0] for s in spaces)


@pytest.mark.parametrize(
    "obs_type, options", [("pixels", {}), ("pixels", {"pipeline": "paper"}), ("lidar", {})]
)
def test_parallel_api_with_a_learning_target(obs_type, options):
    env = marine_zoo.parallel_env(task="D", obs_type=obs_type, obs_options=options, learning_targets=1)
    parallel_api_test(env, num_cycles=100)


# ------------------------------------------------------------------ lidar
def lidar_obs(scenario, task="A", **options):
    env = marine_zoo.parallel_env(task=task, obs_type="lidar", obs_options={"max_range": 400.0, **options})
    observations, _ = env.reset(seed=0, options={"scenario": scenario})
    return env, observations["own_ship"]


def test_lidar_layout_and_space():
    env, obs = lidar_obs({"own_ship": own()}, n_rays=32)
    assert obs.shape == (32 + 8,) and obs.dtype == np.float32
    assert env.observation_space("own_ship").contains(obs)
    assert obs[32:34].tolist() == pytest.approx([0.5, 30 / 400])  # own state follows the rays


def test_lidar_ranges_to_an_obstacle_and_the_walls():
    # Own ship at (200, 30) heading north; 8 rays, counter-clockwise from straight ahead.
    _, obs = lidar_obs({"own_ship": own(), "obstacles": [{"position": [200, 200], "radius": 20}]}, n_rays=8)
    expected_px = [
        150.0,  # ahead: the obstacle's near edge at y = 180
        200 * math.sqrt(2),  # north-west: the left wall, the obstacle missed
        200.0,  # west: the left wall
        30 * math.sqrt(2),  # south-west: the bottom wall
        30.0,  # behind: the bottom wall
        30 * math.sqrt(2),
        200.0,  # east: the right wall
        200 * math.sqrt(2),
    ]
    np.testing.assert_allclose(obs[:8] * 400, expected_px, rtol=1e-5)


def test_lidar_ray_grazing_an_obstacle_off_centre():
    # The ray x = 200 meets the circle (x - 210)^2 + (y - 200)^2 = 20^2 at y = 200 - sqrt(300).
    _, obs = lidar_obs({"own_ship": own(), "obstacles": [{"position": [210, 200], "radius": 20}]}, n_rays=4)
    assert obs[0] * 400 == pytest.approx(200 - math.sqrt(300) - 30, rel=1e-5)


def test_lidar_rays_turn_with_the_ship_and_see_ships():
    # Heading east: ray 0 points east, ray 1 (counter-clockwise) north. A target ship due north of it.
    scenario = {"own_ship": own(100, 100, heading=0.0), "targets": [target(100, 250, heading=0.0)]}
    env, obs = lidar_obs(scenario, task="C", n_rays=4)
    assert obs[:4] * 400 == pytest.approx([300.0, 140.0, 100.0, 100.0], rel=1e-5)
    assert env.obs_type.angles == pytest.approx([0, math.pi / 2, math.pi, 3 * math.pi / 2])  # ship frame


def test_lidar_clips_at_max_range():
    _, obs = lidar_obs({"own_ship": own()}, n_rays=4, max_range=100.0)
    assert obs[:4].tolist() == pytest.approx([1.0, 1.0, 0.3, 1.0])


def test_lidar_reads_zero_from_inside_a_circle_or_outside_the_area():
    env, _ = lidar_obs({"own_ship": own(), "obstacles": [{"position": [200, 200], "radius": 20}]}, n_rays=8)
    ship = env.world.ships[0]
    ship.x, ship.y = 205.0, 195.0  # inside the obstacle
    assert not env.obs_type.observe(env.world, ship)[:8].any()
    ship.x, ship.y = -5.0, 100.0  # past the left edge
    assert not env.obs_type.observe(env.world, ship)[:8].any()


def test_lidar_options_are_checked():
    for bad in ({"n_rays": 0}, {"n_rays": 2.5}, {"max_range": -1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            marine_zoo.parallel_env(obs_type="lidar", obs_options=bad)


def _first_row(scenario_target, action=3):
    env = marine_zoo.parallel_env(task="C")
    env.reset(seed=0, options={"scenario": {"own_ship": own(), "targets": [scenario_target]}})
    obs = env.step({"own_ship": action})[0]["own_ship"]
    return dict(zip(OBJECT_FEATURES, obs[len(OWN_FEATURES) : len(OWN_FEATURES) + len(OBJECT_FEATURES)]))


def test_kinematics_layout_is_8_own_features_then_k_rows_of_9():
    space = marine_zoo.parallel_env(task="D").observation_space("own_ship")
    assert space.shape == (8 + 4 * 9,) and len(OWN_FEATURES) == 8 and len(OBJECT_FEATURES) == 9


def test_tcpa_and_dcpa_of_a_head_on_target():
    # After one a4 step the own ship is at (200, 40) doing 10 px/step north; the target at (200, 110)
    # does 20 px/step south: closing at 30 px/step from 70 px, centres meet in 7/3 steps.
    row = _first_row(target(200, 130, -NORTH))
    assert row["tcpa"] == pytest.approx((70 / 30) / 20, abs=1e-6)
    assert row["dcpa"] == pytest.approx(-20 / 100, abs=1e-6)  # centres meet: -(10 + 10) px


def test_tcpa_and_dcpa_of_a_crossing_target():
    # Target from (300, 100) west at 20 px/step: relative position (80, 60), velocity (-20, -10).
    row = _first_row(target(300, 100, math.pi))
    t = (80 * 20 + 60 * 10) / (20**2 + 10**2)
    assert row["tcpa"] == pytest.approx(t / 20, abs=1e-6)
    assert row["dcpa"] == pytest.approx((math.hypot(80 - 20 * t, 60 - 10 * t) - 20) / 100, abs=1e-6)


def test_a_target_moving_away_has_negative_tcpa_and_its_current_gap_as_dcpa():
    # ahead, running away faster than we follow, and 23 steps from the top wall (past the horizon)
    row = _first_row(target(200, 100, NORTH, speed=12))
    assert row["tcpa"] < 0
    assert row["dcpa"] == pytest.approx((112 - 40 - 20) / 100, abs=1e-6)


def test_a_target_about_to_bounce_back_reads_as_closing_and_does_hit():
    # Target at (380, 140) after one step, sailing east at 20 px/step: the right wall (x = 390) turns it
    # west after half a step, and it crosses x = 200 at t = 10, where the own ship (200, 40 + 10 t) is.
    # Sailing straight on, its CPA would lie in the past (it looks to be running away).
    row = _first_row(target(360, 140, 0.0))
    assert row["tcpa"] == pytest.approx(10 / 20, abs=1e-6)
    assert row["dcpa"] == pytest.approx(-20 / 100, abs=1e-6)
    env = marine_zoo.parallel_env(task="C")
    env.reset(seed=0, options={"scenario": {"own_ship": own(), "targets": [target(360, 140, 0.0)]}})
    for _ in range(11):
        _, _, terminations, _, infos = env.step({"own_ship": 3})
        if terminations["own_ship"]:
            break
    assert infos["own_ship"]["event"] == "collision" and infos["own_ship"]["steps"] == 11


def _fold(u, lo, hi):
    m = np.mod(u - lo, 2 * (hi - lo))
    return lo + np.where(m <= hi - lo, m, 2 * (hi - lo) - m)


def _folded_gap(t, ship, x, y, vx, vy, r, size, horizon):
    """Edge-to-edge gap at times t between ship (straight on) and an object on the world's mirrored path
    up to the horizon, straight on after it (as `reflected_cpa` extends its last piece)."""
    lo, hi, e = r, size - r, 1e-6

    def at(u, v, s):
        return _fold(u + v * s, lo, hi)

    tb, late = np.minimum(t, horizon), np.maximum(t - horizon, 0.0)
    ux = (at(x, vx, horizon + e) - at(x, vx, horizon)) / e
    uy = (at(y, vy, horizon + e) - at(y, vy, horizon)) / e
    px, py = at(x, vx, tb) + ux * late, at(y, vy, tb) + uy * late
    return np.hypot(px - (ship.x + ship.vx * t), py - (ship.y + ship.vy * t)) - (r + ship.radius)


def test_reflected_cpa_is_the_closest_approach_on_the_folded_path():
    rng = np.random.default_rng(0)
    horizon, r, size = 20.0, 10.0, 400.0
    t = np.arange(0.0, horizon + 300.0, 0.002)
    cases = []
    for _ in range(200):
        ship = SimpleNamespace(x=rng.uniform(0, 400), y=rng.uniform(0, 400), radius=10.0,
                               vx=rng.uniform(-10, 10), vy=rng.uniform(-10, 10))  # fmt: skip
        x, y = rng.uniform(r, size - r, 2)
        vx, vy = rng.uniform(-20, 20, 2)
        case = (ship.x, ship.y, ship.vx, ship.vy, ship.radius, x, y, vx, vy, r, size, size, horizon)
        tcpa, dcpa = reflected_cpa(*case)
        cases.append((case, tcpa, dcpa))
        args = (ship, x, y, vx, vy, r, size, horizon)
        assert dcpa == pytest.approx(_folded_gap(t, *args).min(), abs=0.02)
        assert _folded_gap(np.array([max(tcpa, 0.0)]), *args)[0] == pytest.approx(dcpa, abs=1e-3)
    # the rule as numba compiles it for the batched env gives the same bits
    batched = compiled(reflected_cpa)
    assert [batched(*case) for case, _, _ in cases] == [(t, d) for _, t, d in cases]


def test_rows_turned_into_the_goal_frame_are_the_world_offsets_and_velocities_and_turn_back():
    """The own ship's goal frame is the world's axes: a turned row's offsets and relative velocities are
    the targets' world ones over the scales, whatever the own ship's heading (it turned for 5 steps)."""
    env = marine_zoo.parallel_env(task="D")
    env.reset(seed=3)
    for step in range(5):
        obs = env.step({"own_ship": step % 7})[0]["own_ship"]
    world = env.world
    me, diag = world.ships[0], math.hypot(world.width, world.height)
    goal = turn_rows(obs[None], "ship", "goal")[0]
    by_gap = sorted(world.ships[1:], key=lambda o: math.hypot(o.x - me.x, o.y - me.y) - o.radius)
    for k, o in enumerate(by_gap):
        dx, dy, dvx, dvy = (8 + 9 * k + OBJECT_FEATURES.index(n) for n in ("dx", "dy", "dvx", "dvy"))
        assert goal[[dx, dy]] == pytest.approx([(o.x - me.x) / diag, (o.y - me.y) / diag], abs=1e-6)
        assert goal[[dvx, dvy]] == pytest.approx([(o.vx - me.vx) / 40, (o.vy - me.vy) / 40], abs=1e-6)
    assert not np.allclose(goal, obs)  # the turn made the two frames differ
    assert np.allclose(turn_rows(goal[None], "goal", "ship")[0], obs, atol=1e-6)
    with pytest.raises(ValueError, match="turn_rows target 'north'; allowed: 'ship', 'goal'"):
        turn_rows(obs[None], "ship", "north")


def test_kinematics_scales_are_checked():
    with pytest.raises(ValueError, match="tcpa_scale must be a finite number > 0, got 0"):
        marine_zoo.parallel_env(task="A", obs_options={"tcpa_scale": 0})


# ------------------------------------------------------------------ the goal frame
@pytest.mark.parametrize("obs_type", ["kinematics", "lidar"])
def test_every_ship_sees_its_own_state_in_its_goal_frame(obs_type):
    """Four ships at the four edges, each facing the opposite one (its goal), a quarter turn apart about
    the centre: every ship must see what the own ship sees, step after step while all take the same
    actions. In world coordinates a target sailing east and the own ship sailing north read differently,
    and a shared network could not tell which way its goal lies."""
    task = marine_zoo.TASKS["D"].replace(n_targets=3)
    env = marine_zoo.parallel_env(task=task, learning_targets=3, end_on_own_done=False, obs_type=obs_type)
    ships = [
        own(200, 30),
        target(30, 200, heading=0.0, speed=0),
        target(370, 200, heading=math.pi, speed=0),
        target(200, 370, heading=-NORTH, speed=0),
    ]
    observations, _ = env.reset(seed=0, options={"scenario": {"own_ship": ships[0], "targets": ships[1:]}})
    assert [env.unwrapped.world.ships[i].goal for i in range(4)] == ["top", "right", "left", "bottom"]
    n_own = len(OWN_FEATURES)
    for step in range(12):
        mine = observations["own_ship"]
        for agent, seen in observations.items():
            if obs_type == "lidar":  # the rays, then the own state: all in the ship's own frame
                np.testing.assert_allclose(seen, mine, atol=1e-5, err_msg=f"{agent} at step {step}")
            else:  # own state, then rows whose order among equal gaps follows the ships' indices
                np.testing.assert_allclose(seen[:n_own], mine[:n_own], atol=1e-5, err_msg=agent)
                rows = sorted(map(tuple, seen[n_own:].reshape(-1, len(OBJECT_FEATURES)).round(5)))
                assert rows == sorted(map(tuple, mine[n_own:].reshape(-1, len(OBJECT_FEATURES)).round(5)))
        observations, *_ = env.step({agent: (step * 3) % 7 for agent in env.agents})
    assert observations["own_ship"][:2].tolist() != mine[:2].tolist()  # they moved
