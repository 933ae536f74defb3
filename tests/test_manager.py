"""curriculum.manager: the plan's order, experts and transfer settings, re-picking, JSON, bad input."""

import json

import pytest

from curriculum.manager import DEFAULT_POLICY, CurriculumManager, Plan, PolicyRow, Stage
from curriculum.metric import EQUAL_WEIGHTS
from marine_zoo.spec import TaskSpec


def experts(plan: Plan) -> dict[str, str | None]:
    return {s.task: s.expert for s in plan.stages}


def scratch(plan: Plan, task: str) -> Stage:
    """What a stage of ``plan`` looks like when it learns ``task`` from scratch."""
    s = plan.stage(task)
    return Stage(task, None, None, 1, 0.0, 0.0, s.complexity, s.features)


def test_paper_tasks_plan():
    plan = CurriculumManager(["D", "B", "C", "A"]).plan()
    assert plan.tasks == ["A", "B", "C", "D"]
    assert experts(plan) == {"A": None, "B": "A", "C": "A", "D": "C"}
    a, b, c, d = plan.stages
    assert (a.path, a.similarity, a.beta0, a.t_trans_fraction) == (1, None, 0.0, 0.0)
    # high similarity (0.449): consult with a high belief; low (0.366): a lower belief
    assert (b.path, round(b.similarity, 3), b.beta0, b.t_trans_fraction) == (3, 0.449, 0.9, 0.7)
    assert (c.path, round(c.similarity, 3), c.beta0, c.t_trans_fraction) == (3, 0.366, 0.5, 0.7)
    assert (d.path, round(d.similarity, 3), d.beta0) == (3, 0.449, 0.9)
    assert [round(s.complexity, 3) for s in plan.stages] == [2.345, 3.162, 3.808, 4.359]


def test_a_given_order_keeps_the_tasks_order_and_picks_experts_among_the_stages_before():
    plan = CurriculumManager(["A", "C", "B", "D"], order="given").plan()
    assert plan.tasks == ["A", "C", "B", "D"]
    # B's most similar earlier stage is now A or C (0.449 to A); D still consults C, the more similar
    assert experts(plan) == {"A": None, "C": "A", "B": "A", "D": "C"}
    assert [round(s.complexity, 3) for s in plan.stages] == [2.345, 3.808, 3.162, 4.359]
    with pytest.raises(ValueError, match=r"unknown order 'random'; allowed: 'complexity', 'given'"):
        CurriculumManager(["A", "B"], order="random")


def test_large_twins_plan_like_the_small_ones():
    plan = CurriculumManager(["ALarge", "BLarge", "CLarge", "DLarge"]).plan()
    assert plan.tasks == ["ALarge", "BLarge", "CLarge", "DLarge"]
    assert experts(plan) == {"ALarge": None, "BLarge": "ALarge", "CLarge": "ALarge", "DLarge": "CLarge"}


def test_whole_cube_pairs_each_large_task_with_its_small_twin():
    plan = CurriculumManager(["DLarge", "CLarge", "BLarge", "ALarge", "D", "C", "B", "A"]).plan()
    assert plan.tasks == ["A", "ALarge", "B", "BLarge", "C", "CLarge", "D", "DLarge"]
    for name in ("ALarge", "BLarge", "CLarge", "DLarge"):
        assert plan.stage(name).expert == name.removesuffix("Large")


def test_subset_plan():
    plan = CurriculumManager(["D", "B"]).plan()
    assert experts(plan) == {"B": None, "D": "B"}
    assert round(plan.stage("D").similarity, 3) == 0.366
    assert experts(CurriculumManager(["C"]).plan()) == {"C": None}


def test_similarity_ties_go_to_the_more_complex_expert():
    # Open water (1, 0, 1) and B (1, 2, 1) are both 0.320 from C; B is the more complex.
    plan = CurriculumManager([TaskSpec("Open"), "B", "C"]).plan()
    assert plan.tasks == ["Open", "B", "C"]
    assert experts(plan)["C"] == "B"


def test_full_ties_go_to_the_later_stage_and_complexity_ties_keep_the_given_order():
    # Equal weights: B and C have equal complexity and are both 0.5 from D.
    plan = CurriculumManager(["A", "C", "B", "D"], weights=EQUAL_WEIGHTS).plan()
    assert plan.tasks == ["A", "C", "B", "D"]
    assert experts(plan)["D"] == "B"


def test_expert_for_repicks_among_mastered_tasks():
    plan = CurriculumManager(["A", "B", "C", "D"]).plan()
    # C (D's planned expert) was not mastered: D falls back on B (0.366, low band).
    stage = plan.expert_for("D", mastered={"A", "B"})
    assert (stage.expert, round(stage.similarity, 3), stage.path, stage.beta0) == ("B", 0.366, 3, 0.5)
    assert plan.expert_for("D", mastered={"A"}).expert == "A"
    # Only earlier tasks count, and none mastered means scratch.
    assert plan.expert_for("B", mastered={"C", "D"}) == scratch(plan, "B")
    assert plan.expert_for("D", mastered=set()).path == 1


def test_expert_for_rejects_unknown_tasks():
    plan = CurriculumManager(["A", "B"]).plan()
    with pytest.raises(ValueError, match="'C' is not in this plan"):
        plan.expert_for("C", mastered={"A"})
    with pytest.raises(ValueError, match=r"\['Z'\] are not in this plan"):
        plan.expert_for("B", mastered={"A", "Z"})


def test_custom_policy_bands():
    policy = [
        {"min_similarity": 0.0, "path": 1},
        {"min_similarity": 0.35, "path": 2},
        {"min_similarity": 0.45, "path": 3, "beta0": 1.0, "t_trans_fraction": 0.3},
    ]
    plan = CurriculumManager(["A", "B", "C", "D", "ALarge"], policy=policy).plan()
    # ALarge from A: 0.5 -> path 3; B from A: 0.449 -> path 2; C from A: 0.366 -> path 2
    assert plan.stage("ALarge").path == 3 and plan.stage("ALarge").t_trans_fraction == 0.3
    assert [plan.stage(t).path for t in "BCD"] == [2, 2, 2]
    # A band that says "scratch" drops the expert.
    plan = CurriculumManager(["A", "D"], policy=policy).plan()
    assert plan.stage("D") == scratch(plan, "D")


def test_table_lists_every_stage():
    text = str(CurriculumManager(["A", "B", "C", "D"]).plan())
    lines = text.splitlines()
    assert len(lines) == 2 + 4 and lines[0].startswith("| stage")
    assert "| D    | (2, 2, 1) | 4.359      | C      | 0.449      | L-Path3 | 0.9   | 70% of budget |" in text
    assert "| A    | (1, 1, 1) | 2.345      | -      | -          | L-Path1 | -     | -" in text


def test_plan_round_trips_through_json():
    plan = CurriculumManager(["B", "D", "ALarge", "C"], weights=(2, 1, 1)).plan()
    again = Plan.from_dict(json.loads(json.dumps(plan.to_dict())))
    assert again == plan
    assert again.expert_for("D", {"ALarge"}) == plan.expert_for("D", {"ALarge"})


def test_plan_from_dict_rejects_bad_data():
    data = CurriculumManager(["A", "B"]).plan().to_dict()
    with pytest.raises(ValueError, match=r"unknown plan key\(s\) \['extra'\]"):
        Plan.from_dict({**data, "extra": 1})
    with pytest.raises(ValueError, match=r"missing key\(s\) \['policy'\]"):
        Plan.from_dict({k: v for k, v in data.items() if k != "policy"})
    stage = {**data["stages"][1], "path": 4}
    with pytest.raises(ValueError, match="path must be one of"):
        Plan.from_dict({**data, "stages": [data["stages"][0], stage]})


@pytest.mark.parametrize(
    "tasks, match",
    [
        ([], "non-empty"),
        ("A", "non-empty"),
        (["A", "E"], "unknown task 'E'"),
        (["A", "B", "A"], r"duplicate task\(s\) \['A'\]"),
        (["A", 3], "task name or a TaskSpec, got 3"),
    ],
)
def test_bad_tasks_raise_naming_them(tasks, match):
    with pytest.raises(ValueError, match=match):
        CurriculumManager(tasks)


@pytest.mark.parametrize(
    "policy, match",
    [
        ([], "at least one row"),
        ([{"min_similarity": 0.5, "path": 2}], "cover similarity 0"),
        ([{"min_similarity": 0.0, "path": 2}, {"min_similarity": 0.0, "path": 1}], "distinct"),
        ([{"min_similarity": 0.0, "path": 4}], "path must be one of"),
        ([{"min_similarity": 1.5, "path": 2}], "min_similarity must be in"),
        ([{"min_similarity": 0.0, "path": 3, "beta0": 0.9}], "t_trans_fraction must be in"),
        ([{"min_similarity": 0.0, "path": 3, "beta0": -1, "t_trans_fraction": 0.5}], "beta0 must be"),
        ([{"min_similarity": 0.0, "path": 2, "beta0": 0.9}], "does not consult"),
        ([{"min_similarity": 0.0, "path": 2, "belief": 0.9}], r"unknown policy row key\(s\) \['belief'\]"),
    ],
)
def test_bad_policy_raises_naming_it(policy, match):
    with pytest.raises(ValueError, match=match):
        CurriculumManager(["A"], policy=policy)


def test_default_policy_is_valid_and_replaceable():
    assert CurriculumManager(["A"], policy=DEFAULT_POLICY).policy == DEFAULT_POLICY
    row = PolicyRow(0.0, 2)
    assert CurriculumManager(["A", "B"], policy=[row]).plan().stage("B").path == 2


def test_bad_weights_raise():
    with pytest.raises(ValueError, match="weights"):
        CurriculumManager(["A", "B"], weights=(0, 0, 0))


def test_expert_for_wants_a_collection_of_names():
    plan = CurriculumManager(["A", "ALarge"]).plan()
    with pytest.raises(ValueError, match="collection of task names, got the string 'A'"):
        plan.expert_for("ALarge", mastered="A")
