"""The Encounters task: random COLREG encounters drawn with their stated frequencies, every target a risk
of its situation, Imazu's cases held out, reproducible starts, the API checkers, a feasible task and clear
errors for bad settings."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test
from scipy.stats import chisquare

import marine_zoo
from agents import PlannerPolicy
from marine_zoo.colreg import SITUATIONS, THRESHOLDS, Vessel, encounter
from marine_zoo.encounters import (
    HELD_OUT,
    MEETING_DISTANCE,
    MEETING_TIME,
    draw,
    imazu_distance,
    imazu_distances,
)
from marine_zoo.placements import parse_scenario
from marine_zoo.scenarios import IMAZU_CASES, IMAZU_TASK, imazu
from marine_zoo.spec import ENCOUNTER_TYPES, Placement, get_task

TASK = get_task("Encounters")
DRAWS = 2000


@pytest.fixture(scope="module")
def draws():
    rng = np.random.default_rng(2024)
    return [draw(TASK, rng) for _ in range(DRAWS)]


def vessel(ship):
    return Vessel(*ship.position, ship.heading, ship.speed, ship.radius)


def test_the_situations_are_colregs_own():
    assert ENCOUNTER_TYPES == tuple(s for s in SITUATIONS if s != "none")
    assert TASK.encounters == ENCOUNTER_TYPES and TASK.features == (2, 3, 1)


def test_every_situation_and_target_count_is_drawn_with_its_frequency(draws):
    # Stated: 1, 2 or 3 targets, each count 1/3; each target's situation uniform over the five. A chi-square
    # test at the 0.1 % level (the draws are seeded, so the test is deterministic).
    counts = [sum(len(d.situations) == n for d in draws) for n in (1, 2, 3)]
    situations = [s for d in draws for s in d.situations]
    by_type = [situations.count(s) for s in ENCOUNTER_TYPES]
    assert chisquare(counts).pvalue > 1e-3, counts
    assert chisquare(by_type).pvalue > 1e-3, by_type
    assert all(abs(c / len(situations) - 0.2) < 0.02 for c in by_type), by_type


def test_every_target_is_a_risk_of_its_intended_situation_at_the_start(draws):
    for d in draws:
        own = d.placement.own
        assert len(d.placement.targets) == len(d.situations)
        for target, situation in zip(d.placement.targets, d.situations, strict=True):
            e = encounter(vessel(own), vessel(target))
            assert e.situation == situation
            assert MEETING_TIME[0] <= e.tcpa <= MEETING_TIME[1] <= THRESHOLDS.tcpa
            assert e.dcpa <= MEETING_DISTANCE - own.radius - target.radius < THRESHOLDS.dcpa
            assert target.behavior == "constant" and target.boundary == "leave"


def test_the_env_starts_where_the_sampler_draws_and_classifies_it_the_same():
    # The env's reset draws from its seeded generator; its own encounter info agrees with the intent.
    env = marine_zoo.parallel_env(task="Encounters", colreg=True)
    for seed in range(40):
        _, infos = env.reset(seed=seed)
        expected = draw(TASK, seeding.np_random(seed)[0])
        assert env.placement == expected.placement
        situations = [e["situation"] for e in infos["own_ship"]["encounters"].values()]
        assert situations == list(expected.situations)


def test_imazu_cases_are_held_out(draws):
    # The distance is a real one: each Imazu case (and mirror image) is at 0 from itself ...
    for case in IMAZU_CASES:
        for mirrored in (False, True):
            distances = imazu_distances(parse_scenario(imazu(case, mirrored=mirrored), IMAZU_TASK, 0))
            assert distances[f"{case}{' mirrored' * mirrored}"] == pytest.approx(0.0, abs=1e-9)
    # ... no draw comes within HELD_OUT of any, and yet the draws reach just outside: the Imazu situation
    # classes are sampled, their configurations are not.
    distances = [imazu_distance(d.placement) for d in draws]
    assert min(distances) > 1.0
    assert min(distances) < 1.5
    single = min(imazu_distances(d.placement)["1"] for d in draws if len(d.situations) == 1)
    assert 1.0 < single < 3.0  # the single head-on ship at equal speed, case 1's class


def test_the_hold_out_measures_each_tolerance():
    # Case 1 (one head-on ship) at a speed just inside the tolerance is held out, just beyond it is not.
    for change, held_out in ((0.9 * HELD_OUT.speed_ratio, True), (1.1 * HELD_OUT.speed_ratio, False)):
        scenario = imazu(1)
        (t,) = scenario["targets"]
        t["speed"] *= 1.0 + change
        t["position"][1] = 200.0 + 15 * t["speed"]  # still meeting the own ship at (200, 200) at step 15
        assert (imazu_distance(parse_scenario(scenario, IMAZU_TASK, 0)) <= 1.0) is held_out


def rollout(env, seed, actions):
    trace = []
    obs, info = env.reset(seed=seed)
    trace.append((obs, info))
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        trace.append((obs, reward, terminated, truncated, info["event"], info["min_distance"]))
        if terminated or truncated:
            break
    return trace


def test_the_same_seed_gives_the_same_encounter_step_for_step():
    actions = np.random.default_rng(0).integers(7, size=200)
    a, b = (rollout(gym.make("marine_zoo/TaskEncounters-v0"), 11, actions) for _ in range(2))
    assert len(a) == len(b) > 1
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:] == y[1:]
    c = rollout(gym.make("marine_zoo/TaskEncounters-v0"), 12, actions)
    assert not np.array_equal(a[0][0], c[0][0])


def test_pettingzoos_and_gymnasiums_checkers():
    parallel_api_test(marine_zoo.parallel_env(task="Encounters"), num_cycles=300)
    colreg = TASK.replace(target_behavior="colreg")  # the rule-aware traffic, as `--traffic colreg`
    parallel_api_test(marine_zoo.parallel_env(task=colreg), num_cycles=300)
    check_env(gym.make("marine_zoo/TaskEncounters-v0").unwrapped, skip_render_check=True)
    assert "marine_zoo/TaskEncounters-v0" in gym.registry


def test_the_planner_solves_the_encounters_and_ends_in_an_empty_sea():
    # Feasible: the privileged planner reaches the goal in (nearly) every start; after the encounters
    # the sea is empty: no target is a risk of collision over the last steps of each run. The 50 episodes
    # run in lockstep, the planner searching all their plans at once.
    envs = [marine_zoo.parallel_env(task="Encounters", colreg=True) for _ in range(50)]
    for seed, env in enumerate(envs):
        env.reset(seed=seed)
    planner = PlannerPolicy(envs[0])
    risky = {id(env): [] for env in envs}
    events = {}
    while live := [env for env in envs if env.agents]:
        for env, action in zip(live, planner.predict_batch(None, live), strict=True):
            _, _, _, _, infos = env.step({"own_ship": action})
            info = infos["own_ship"]
            risky[id(env)].append(any(e["situation"] != "none" for e in info["encounters"].values()))
            events[id(env)] = info["event"]
    goals = [key for key, event in events.items() if event == "goal"]
    calm = [risky[key][::-1].index(True) if any(risky[key]) else len(risky[key]) for key in goals]
    assert len(goals) >= 48
    assert min(calm) >= 5 and np.mean(calm) >= 10, calm


def test_the_batched_env_runs_the_task_and_refuses_a_start_it_cannot_hold():
    """The batched env runs Encounters (tests/test_vector.py holds it to the SyncVectorEnv); a scenario
    with no target, or more than its 3 slots, is refused naming the count and what fits."""
    envs = gym.make_vec("marine_zoo/TaskEncounters-v0", num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, marine_zoo.MarineZooVectorEnv)
    assert envs.reset(seed=0)[0].shape == (2, 44)
    start = draw(get_task("Encounters"), np.random.default_rng(0)).placement
    for targets in ([], [start.targets[0]] * 4):
        bad = Placement(start.own, targets)
        with pytest.raises(ValueError, match=rf"has {len(targets)} targets .* needs 1 to 3 and 0"):
            envs.reset(options={"scenarios": [bad, start]})


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"encounters": ("head on",)}, "unknown TaskSpec.encounters situation 'head on'; allowed: 'head-on'"),
        ({"encounters": "head-on"}, "must be a tuple of situation names"),
        ({"encounters": ("overtaking", "overtaking")}, "names a situation twice"),
        ({"n_targets": 0}, "needs n_targets >= 1 and no obstacles"),
        ({"n_obstacles": 1}, "needs n_targets >= 1 and no obstacles"),
        ({"own_speed": 0.0}, "own_speed must be > 0"),
    ],
)
def test_bad_settings_are_refused_naming_them(changes, match):
    with pytest.raises(ValueError, match=match):
        TASK.replace(**changes)


def test_learning_targets_and_a_cramped_area_are_refused():
    env = marine_zoo.parallel_env(task="Encounters", learning_targets=1)
    with pytest.raises(ValueError, match="learning_targets must be 0"):
        env.reset(seed=0)
    cramped = TASK.replace(own_start=(200.0, 20.0), encounters=("being overtaken",))  # no room astern
    with pytest.raises(ValueError, match="could not draw .*'being overtaken'.* no room"):
        draw(cramped, np.random.default_rng(0))


def test_one_situation_alone_and_the_colreg_traffic():
    task = TASK.replace(encounters=("crossing stand-on",), n_targets=1, target_behavior="colreg")
    rng = np.random.default_rng(5)
    for _ in range(50):
        d = draw(task, rng)
        assert d.situations == ("crossing stand-on",)
        (t,) = d.placement.targets
        assert t.behavior == "colreg"
        bearing = encounter(vessel(d.placement.own), vessel(t)).bearing
        assert 180.0 < bearing < 360.0  # on the own ship's port side
