"""COLREG encounters: the classification on hand-made and mirrored pairs, rule-aware traffic, compliance
metrics on scripted episodes and the enhanced reward's colreg term."""

import math

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

import marine_zoo
from marine_zoo.colreg import SITUATIONS, Vessel, encounter
from marine_zoo.scenarios import imazu
from marine_zoo.spec import ACTIONS, STRAIGHT_ACTION

NORTH, EAST, SOUTH, WEST = math.pi / 2, 0.0, 1.5 * math.pi, math.pi
OWN = Vessel(0.0, 0.0, NORTH, 10.0, 10.0)
PORT_HARD, STARBOARD_HARD = 0, 6  # a1 and a7: (5, +0.35) and (5, -0.35)

PAIRS = {  # the other ship as the own ship (at the origin, north at 10 px/step) meets it
    "head-on": Vessel(0.0, 200.0, SOUTH, 10.0, 10.0),
    "crossing give-way": Vessel(150.0, 150.0, WEST, 10.0, 10.0),  # from starboard
    "crossing stand-on": Vessel(-150.0, 150.0, EAST, 10.0, 10.0),  # from port
    "overtaking": Vessel(0.0, 50.0, NORTH, 5.0, 10.0),  # slower, ahead on the same course
    "none": Vessel(0.0, -200.0, SOUTH, 10.0, 10.0),  # astern and opening
}


@pytest.mark.parametrize("situation", list(PAIRS))
def test_hand_made_pairs(situation):
    assert encounter(OWN, PAIRS[situation]).situation == situation


def test_the_risk_measures_of_a_head_on_pair():
    e = encounter(OWN, PAIRS["head-on"])
    # 200 px apart centre to centre, closing at 20 px/step: they would overlap fully at step 10
    assert e.bearing == 0.0 and e.range == pytest.approx(180.0)
    assert e.tcpa == pytest.approx(10.0) and e.dcpa == pytest.approx(-20.0)
    assert encounter(OWN, PAIRS["crossing give-way"]).bearing == pytest.approx(45.0)
    assert encounter(OWN, PAIRS["crossing stand-on"]).bearing == pytest.approx(315.0)


def test_being_overtaken_is_overtaking_seen_from_the_other_ship():
    slow, fast = OWN._replace(speed=5.0), Vessel(0.0, -50.0, NORTH, 10.0, 10.0)
    assert encounter(slow, fast).situation == "being overtaken"
    assert encounter(fast, slow).situation == "overtaking"


def test_the_two_ships_of_a_crossing_or_head_on_hold_opposite_or_equal_roles():
    assert encounter(PAIRS["crossing give-way"], OWN).situation == "crossing stand-on"
    assert encounter(PAIRS["crossing stand-on"], OWN).situation == "crossing give-way"
    assert encounter(PAIRS["head-on"], OWN).situation == "head-on"


def test_the_risk_gate():
    # the same crossing, offset so that the closest approach is 35 px (edge to edge): no risk
    offset = PAIRS["crossing give-way"]._replace(y=150.0 + 55.0 * math.sqrt(2))
    assert encounter(OWN, offset).dcpa > 30.0 and encounter(OWN, offset).situation == "none"
    far = Vessel(0.0, 620.0, SOUTH, 10.0, 10.0)  # head-on, but 30 steps away
    assert encounter(OWN, far).tcpa > 20.0 and encounter(OWN, far).situation == "none"
    abreast = Vessel(40.0, 0.0, NORTH, 10.0, 10.0)  # same velocity: never closer
    assert encounter(OWN, abreast).situation == "none"


@pytest.mark.parametrize(("course_off", "situation"), [(5.0, "head-on"), (8.0, "crossing give-way")])
def test_head_on_needs_a_nearly_reciprocal_course(course_off, situation):
    other = Vessel(0.0, 200.0, SOUTH - math.radians(course_off), 10.0, 10.0)  # bow swung to its starboard
    assert encounter(OWN, other).situation == situation


@pytest.mark.parametrize(("abaft", "situation"), [(120.0, "overtaking"), (100.0, "crossing give-way")])
def test_overtaking_starts_22_5_degrees_abaft_the_beam(abaft, situation):
    # The own ship lies `abaft` degrees (clockwise from the bow) from a slow ship heading north, and steers
    # 2 degrees to the left of it (so that the slow ship is fine on its starboard bow).
    slow = Vessel(0.0, 0.0, NORTH, 2.0, 10.0)
    bearing = math.radians(abaft)
    x, y = 100.0 * math.sin(bearing), 100.0 * math.cos(bearing)
    towards = math.atan2(-y, -x) + math.radians(2.0)
    assert encounter(Vessel(x, y, towards, 10.0, 10.0), slow).situation == situation


def mirror(v: Vessel) -> Vessel:
    """x -> -x: every heading theta -> pi - theta."""
    return v._replace(x=-v.x, heading=(math.pi - v.heading) % (2 * math.pi))


MIRRORED = {"crossing give-way": "crossing stand-on", "crossing stand-on": "crossing give-way"}


def test_mirrored_pairs_swap_port_and_starboard():
    assert encounter(OWN, mirror(PAIRS["crossing stand-on"])).situation == "crossing give-way"
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(20_000):
        a = Vessel(*rng.uniform(-100, 100, 2), rng.uniform(0, 2 * math.pi), rng.uniform(0, 10), 10.0)
        b = Vessel(*rng.uniform(-100, 100, 2), rng.uniform(0, 2 * math.pi), rng.uniform(0, 10), 10.0)
        e, m = encounter(a, b), encounter(mirror(a), mirror(b))
        seen.add(e.situation)
        assert m.situation == MIRRORED.get(e.situation, e.situation)
        assert m.bearing == pytest.approx((360.0 - e.bearing) % 360.0, abs=1e-9)
        assert (m.tcpa, m.dcpa, m.range) == pytest.approx((e.tcpa, e.dcpa, e.range))
    assert seen == set(SITUATIONS)  # the random pairs met every situation


def headings(env, steps, action=STRAIGHT_ACTION):
    """Every target's heading (degrees, compass, clockwise) after each of ``steps`` steps."""
    out = []
    for _ in range(steps):
        if env.agents:
            env.step({"own_ship": action})
        out.append([math.degrees(math.pi / 2 - s.heading) % 360.0 for s in env.world.ships[1:]])
    return np.array(out)


def test_colreg_ships_turn_to_starboard_when_they_give_way_and_resume_after():
    # Case 4: the target crosses from the own ship's port bow, so it gives way (the own ship stands on).
    env = marine_zoo.parallel_env(task="Imazu")
    env.reset(seed=0, options={"scenario": imazu(4, behavior="colreg")})
    course = headings(env, 33)[:, 0]
    assert course[0] == pytest.approx(45.0 + math.degrees(0.1))  # starboard from the first step
    assert course.max() == pytest.approx(45.0 + 30.0)  # a clear alteration, held ...
    assert course[-1] == pytest.approx(45.0)  # ... and back on course once the risk has passed
    assert env.world.ships[0].y > 360  # the own ship, standing on, got through


def test_colreg_ships_stand_on_when_the_other_must_give_way():
    # Case 2: the target crosses from starboard: the own ship must give way, the target keeps its course.
    env = marine_zoo.parallel_env(task="Imazu")
    env.reset(seed=0, options={"scenario": imazu(2, behavior="colreg")})
    assert headings(env, 10)[:, 0] == pytest.approx([270.0] * 10)


def test_head_on_colreg_ships_pass_a_straight_one():
    env = marine_zoo.parallel_env(task="Imazu")
    env.reset(seed=0, options={"scenario": imazu(1, behavior="colreg")})
    course = headings(env, 40)[:, 0]
    assert course.max() == pytest.approx(180.0 + 30.0)  # to starboard: west of south
    assert env.world.ships[0].y > 360 and course[-1] == pytest.approx(180.0)


def test_colreg_traffic_in_a_random_task():
    task = marine_zoo.TASKS["D"].replace(name="Dcolreg", target_behavior="colreg")
    parallel_api_test(marine_zoo.parallel_env(task=task), num_cycles=300)


def scripted(case, turn_action, turn_steps, **env_kwargs):
    """Case ``case`` with ``turn_action`` for the first steps, then straight ahead: the last own info."""
    env = marine_zoo.parallel_env(task="Imazu", imazu_case=case, **env_kwargs)
    env.reset(seed=0)
    step, infos = 0, None
    while env.agents:
        step += 1
        _, _, _, _, infos = env.step({"own_ship": turn_action if step <= turn_steps else STRAIGHT_ACTION})
    return infos["own_ship"]


def test_compliance_of_a_port_turn_in_a_head_on_situation():
    info = scripted(1, PORT_HARD, 3)
    c = info["compliance"]
    t = c["targets"]["target_0"]
    assert t["situation"] == "head-on" and t["first_risk"] == 0
    assert t["manoeuvre"] == "port" and t["manoeuvre_step"] == 1
    assert t["course_change"] == pytest.approx(-math.degrees(3 * ACTIONS[PORT_HARD, 1]))
    assert t["starboard"] is False and t["compliant"] is False and t["kept_course"] is None
    assert t["min_distance"] == info["min_distance"]  # the only ship it met
    assert c["first_manoeuvre"] == 1 and c["score"] == 0.0


def test_compliance_of_a_starboard_turn_and_of_standing_on():
    t = scripted(1, STARBOARD_HARD, 3)["compliance"]["targets"]["target_0"]
    assert t["manoeuvre"] == "starboard" and t["starboard"] is True and t["compliant"] is True
    kept = scripted(4, STRAIGHT_ACTION, 0)["compliance"]
    assert kept["targets"]["target_0"]["situation"] == "crossing stand-on"
    assert kept["targets"]["target_0"]["kept_course"] is True and kept["score"] == 1.0
    assert kept["first_manoeuvre"] is None
    turned = scripted(4, STARBOARD_HARD, 2)["compliance"]["targets"]["target_0"]
    assert turned["kept_course"] is False and turned["compliant"] is False


def test_the_colreg_reward_term_penalises_port_turns_where_starboard_is_due():
    def first_step(action, **reward_options):
        env = marine_zoo.parallel_env(task="Imazu", reward="enhanced", reward_options=reward_options)
        env.reset(seed=0)
        return env.step({"own_ship": action})[4]["own_ship"]["reward_components"]

    assert first_step(PORT_HARD, w_colreg=2.0)["colreg"] == pytest.approx(-2.0)  # the hardest port turn
    assert first_step(1, w_colreg=2.0)["colreg"] == pytest.approx(-2.0 * 0.2 / 0.35)  # a2, a milder one
    assert first_step(STARBOARD_HARD, w_colreg=2.0)["colreg"] == 0.0
    assert "colreg" not in first_step(PORT_HARD)  # off by default: the paper's reward
    with pytest.raises(ValueError, match="colreg=False but the reward has a colreg term"):
        marine_zoo.parallel_env(task="D", reward="enhanced", reward_options={"w_colreg": 1.0}, colreg=False)


def test_encounters_in_info_only_where_asked():
    env = marine_zoo.parallel_env(task="D")
    _, infos = env.reset(seed=0)
    assert "encounters" not in infos["own_ship"]
    assert "encounters" not in env.step({"own_ship": STRAIGHT_ACTION})[4]["own_ship"]
    env = marine_zoo.parallel_env(task="D", colreg=True)
    _, infos = env.reset(seed=0)
    assert set(infos["own_ship"]["encounters"]) == {"target_0", "target_1"}
    e = infos["own_ship"]["encounters"]["target_0"]
    assert set(e) == {"bearing", "tcpa", "dcpa", "range", "situation"} and e["situation"] in SITUATIONS
    assert all(type(v) is float for k, v in e.items() if k != "situation")


def test_the_compiled_traffic_classifies_encounters_as_encounter_does():
    """`classify` is one rule: compiled for the ``colreg`` traffic of a circle world, it gives the bearing,
    TCPA, DCPA and situation `encounter` gives, to the bit, over every situation."""
    from marine_zoo import kernels
    from marine_zoo.colreg import GIVE_WAY, THRESHOLDS, classify, gives_way

    compiled, gives = kernels.compiled(classify), kernels.compiled(gives_way)
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(4000):
        own = Vessel(200.0, 200.0, rng.uniform(0, 2 * math.pi), rng.uniform(0.5, 4), 5.0)
        d, b = rng.uniform(10, 80), rng.uniform(0, 2 * math.pi)
        # aimed near the own ship, or sailing its way, so that every situation, risk or none, comes up
        heading = b + math.pi if rng.random() < 0.5 else own.heading
        other = Vessel(200 + d * math.cos(b), 200 + d * math.sin(b), heading + rng.normal(0, 0.4),
                       rng.uniform(0.5, 4), 5.0)  # fmt: skip
        e = encounter(own, other)
        got = compiled(other.x - own.x, other.y - own.y, own.heading, own.speed, other.heading, other.speed,
                       own.radius + other.radius, THRESHOLDS.gate)  # fmt: skip
        assert got == (e.bearing, e.tcpa, e.dcpa, SITUATIONS.index(e.situation))
        assert gives(got[3]) == (e.situation in GIVE_WAY)
        seen.add(e.situation)
    assert seen == set(SITUATIONS)
