"""`marine-zoo curriculum plan [CONFIG]`: what a config runs, its budgets, policy and expert overrides."""

import json

from curriculum.cli import main
from curriculum.config import CurriculumConfig
from curriculum.manager import CurriculumManager, Plan
from curriculum.metric import EQUAL_WEIGHTS
from curriculum.run_plan import make_plan, planned_stages

CUSTOM = """
tasks = ["A", "B", "D"]
steps = 40000
stage_steps = { D = 80000 }
experts = { D = "planner" }
planner_beta0 = 0.6
planner_t_trans_fraction = 0.3

[[policy]]
min_similarity = 0.0
path = 3
beta0 = 0.8
t_trans_fraction = 0.25
"""


def plan_rows(capsys, *argv: str) -> dict[str, list[str]]:
    """The printed table's rows by task, each a list of its cells."""
    assert main(["curriculum", "plan", *argv]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    rows = [
        dict(zip(header, (c.strip() for c in line.strip("|").split("|")), strict=True)) for line in lines[2:]
    ]
    return {row["task"]: row for row in rows}


def test_the_default_config_shows_its_own_transfer_period_and_budgets(capsys):
    rows = plan_rows(capsys)
    config = CurriculumConfig.load()
    assert list(rows) == make_plan(config).tasks == ["A", "B", "C", "D"]
    b = config.budget("B")
    assert (
        rows["B"]["T_trans"] == f"{round(0.15 * b):,} (15% of budget)"
    )  # the config's 15%, not the paper's 70%
    assert rows["B"]["budget"] == f"{b:,}"
    assert (rows["A"]["path"], rows["A"]["T_trans"]) == ("L-Path1", "-")
    assert (rows["D"]["expert"], rows["D"]["beta0"]) == ("C", "0.9")


def test_a_custom_config_shows_its_policy_budgets_and_planner_override(tmp_path, capsys):
    path = tmp_path / "custom.toml"
    path.write_text(CUSTOM)
    rows = plan_rows(capsys, str(path))
    assert list(rows) == ["A", "B", "D"]
    assert rows["B"]["budget"] == "40,000" and rows["D"]["budget"] == "80,000"
    assert (rows["B"]["expert"], rows["B"]["beta0"], rows["B"]["T_trans"]) == (
        "A",
        "0.8",
        "10,000 (25% of budget)",
    )
    d = rows["D"]
    assert (d["expert"], d["similarity"], d["path"], d["beta0"]) == ("planner", "-", "L-Path3", "0.6")
    assert d["T_trans"] == "24,000 (30% of budget)"


def test_the_plan_is_the_one_the_runner_starts_with(tmp_path, capsys):
    path = tmp_path / "custom.toml"
    path.write_text(CUSTOM)
    assert main(["curriculum", "plan", str(path), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    config = CurriculumConfig.load(path)
    plan = Plan.from_dict(printed["plan"])
    assert plan == make_plan(config)
    d = printed["stages"][-1]
    assert d["task"] == "D" and d["expert"] == "planner" and (d["budget"], d["t_trans"]) == (80_000, 24_000)
    assert [s["task"] for s in printed["stages"]] == [s.task for s in planned_stages(config, plan)]


def test_tasks_and_weights_replace_the_configs(capsys):
    assert main(["curriculum", "plan", "--tasks", "D,ALarge", "--weights", "1,1,1", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    config = CurriculumConfig.load()
    assert (
        Plan.from_dict(printed["plan"])
        == CurriculumManager(["D", "ALarge"], EQUAL_WEIGHTS, config.policy).plan()
    )
    budgets = {s["task"]: s["budget"] for s in printed["stages"]}
    assert budgets == {
        "D": config.stage_steps["D"],
        "ALarge": config.steps,
    }  # D's own budget; ALarge has none


def test_tasks_keep_the_per_stage_settings_of_the_tasks_they_name(capsys):
    generalist = "curriculum/configs/generalist-coast.toml"  # every per-stage table, naming DLarge and Coast
    assert main(["curriculum", "plan", generalist, "--tasks", "A,B,Coast", "--json"]) == 0
    stages = {s["task"]: s for s in json.loads(capsys.readouterr().out)["stages"]}
    assert stages["Coast"]["budget"] == 2_000_000 and stages["Coast"]["expert"] == "B"  # DLarge is not there
    assert sum(stages["Coast"]["rehearsal"].values()) == 24  # its stage_rehearsal, 0.75 of 32
    config = CurriculumConfig.load(generalist).on_tasks(["A", "B", "Coast"])
    assert config.rehearsal_weights == {"Encounters": 3} and config.experts == {}
    assert config.stage_rehearsal == {"Coast": 0.75} and config.dqn_config("Coast").hidden_sizes == (256, 256)
    assert CurriculumConfig.load(generalist).on_tasks(["A", "B"]).stage_rehearsal == {}


def test_bad_tasks_are_refused(capsys):
    assert main(["curriculum", "plan", "--tasks", "A,B,B"]) == 2
    assert "duplicate task(s) ['B']" in capsys.readouterr().err


def test_a_config_with_order_given_runs_its_stages_as_written(tmp_path, capsys):
    path = tmp_path / "given.toml"
    path.write_text('tasks = ["A", "C", "B"]\norder = "given"\n')
    rows = plan_rows(capsys, str(path))
    assert list(rows) == ["A", "C", "B"] and rows["B"]["expert"] == "A"
    assert CurriculumConfig.load(path).to_dict()["order"] == "given"
    assert "order" not in CurriculumConfig.load().to_dict()  # the default left out: older runs resume
    path.write_text('tasks = ["A", "C"]\norder = "shuffled"\n')
    assert main(["curriculum", "plan", str(path)]) == 2
    assert "unknown config order 'shuffled'; allowed: 'complexity', 'given'" in capsys.readouterr().err
