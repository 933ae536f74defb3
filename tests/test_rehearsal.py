"""Rehearsal in the curriculum (config ``rehearsal``): the key's checks and its refusal for a single-env
learner, how a stage's worlds are split among the earlier tasks, and a tiny PQN curriculum that rehearses,
records its retention, evaluates on the stage's own task, and resumes after a kill as the same run."""

import json

import numpy as np
import pytest
import torch

import marine_zoo
from agents import DQNAgent, evaluate
from agents.batched_run import BatchedRun
from curriculum import cli
from curriculum.config import DEFAULT_CONFIG, CurriculumConfig
from curriculum.manager import CurriculumManager
from curriculum.run_plan import plan_dict, plan_table, planned_stages, rehearsal_worlds, stage_spec
from curriculum.run_spec import RunSpec
from curriculum.rundir import RunDir
from curriculum.runner import run, stage_env
from marine_zoo.spec import TaskSpec
from marine_zoo.vector_mix import MixedVectorEnv

#: a PQN curriculum of two tiny stages; 8 worlds, so rehearsal 0.25 gives C's stage 2 worlds of A
TINY = {
    "tasks": ["A", "C"], "preset": "pqn", "steps": 4_096, "eval_episodes": 8, "checkpoint_every": 2_048,
    "probe_every": 2_048, "probe_episodes": 4, "threshold": 0.01, "stop_at": 0.0, "rehearsal": 0.25,
    "dqn": {"num_envs": 8, "rollout_steps": 16, "hidden_sizes": [32, 32], "exploration_steps": 1_000},
}  # fmt: skip


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"rehearsal": 1.0}, r"config rehearsal must be a number in \[0, 1\), got 1.0"),
        ({"rehearsal": -0.1}, r"config rehearsal must be a number in \[0, 1\)"),
        ({"rehearsal": "some"}, r"config rehearsal must be a number in \[0, 1\), got 'some'"),
        ({"rehearsal": float("nan")}, r"config rehearsal must be a number in \[0, 1\)"),
        ({"tasks": ["A", "B", "C", "D"]}, "rehearsal = 0.25 of 8 worlds is 2: it must leave the stage's own "
                                          "task at least one world and give each of the 3 tasks that stage"),
        ({"rehearsal": 0.95}, "rehearsal = 0.95 of 8 worlds is 8: it must leave the stage's own task"),
        ({"rehearsal_tasks": ["Imazu"]}, "unknown config rehearsal_tasks task 'Imazu'; allowed: 'B', 'D', "),
        ({"rehearsal_tasks": ["A"]}, "unknown config rehearsal_tasks task 'A'"),  # a stage of the plan
        ({"rehearsal_tasks": ["Empty", "Empty"]}, r"rehearsal_tasks \['Empty', 'Empty'\] names a task "),
        ({"rehearsal": 0.0, "rehearsal_tasks": ["Empty"]}, r"rehearsal = 0 gives none: set rehearsal > 0"),
        ({"rehearsal": 0.125, "rehearsal_tasks": ["Empty"]},
         r"of 8 worlds is 1: .* the 2 tasks that stage 'C' rehearses \(earlier ones and rehearsal_tasks\)"),
        ({"stage_rehearsal": {"C": 1.0}}, r"config stage_rehearsal.C must be a number in \[0, 1\), got 1.0"),
        ({"stage_rehearsal": {"D": 0.5}}, r"stage_rehearsal names task 'D', which is not in tasks"),
        ({"stage_rehearsal": 0.5}, r"config stage_rehearsal must be a table"),
        ({"stage_rehearsal": {"C": 0.95}}, r"config stage_rehearsal.C = 0.95 of 8 worlds is 8: it must"),
        ({"rehearsal": 0.0, "stage_rehearsal": {"C": 0.05}},  # C's share rounds to no world: none for A
         r"config stage_rehearsal.C = 0.05 of 8 worlds is 0"),
        ({"rehearsal_weights": {"D": 2}},
         "rehearsal_weights names task 'D', which is neither in tasks nor in rehearsal_tasks; allowed: 'A'"),
        ({"rehearsal_weights": {"A": 0}}, r"config rehearsal_weights.A must be a finite number > 0, got 0"),
        ({"rehearsal_weights": {"A": float("inf")}}, r"rehearsal_weights.A must be a finite number > 0"),
        ({"rehearsal_weights": {"A": "x"}}, r"rehearsal_weights.A must be a finite number > 0, got 'x'"),
        ({"rehearsal_weights": [2]}, r"config rehearsal_weights must be a table"),
        ({"rehearsal": 0.0, "rehearsal_weights": {"A": 2}}, r"rehearsal = 0 gives none: set rehearsal > 0"),
    ],
)  # fmt: skip
def test_a_bad_rehearsal_is_refused_naming_the_value(changes, message):
    with pytest.raises(ValueError, match=message):
        CurriculumConfig.from_dict({**TINY, **changes})


@pytest.mark.parametrize("preset", ["cpu", "paper"])
def test_rehearsal_is_refused_by_name_for_a_single_env_learner(preset, tmp_path, capsys):
    config = {**TINY, "preset": preset, "dqn": {}}
    refusal = f"config rehearsal = 0.25 .* preset '{preset}' .* learns on a single env: use preset 'pqn' or "
    with pytest.raises(ValueError, match=refusal + r"\[dqn\] batched = true"):
        CurriculumConfig.from_dict(config)
    assert CurriculumConfig.from_dict({**config, "dqn": {"batched": True}}).rehearsal == 0.25  # batched DQN
    dqn_toml = str(DEFAULT_CONFIG.parent / "dqn.toml")  # preset cpu
    assert cli.main(["curriculum", "run", dqn_toml, "--rehearsal", "0.25", "--out", str(tmp_path / "o")]) == 2
    assert "config rehearsal = 0.25" in capsys.readouterr().err and not (tmp_path / "o").exists()
    spec = RunSpec("C", 100, rehearsal={"A": 2})
    with pytest.raises(ValueError, match=r"rehearsal \{'A': 2\} runs other tasks in a batched env's worlds"):
        spec.make_training_env()


def test_rehearsal_off_is_the_default_and_left_out_of_config_json():
    assert CurriculumConfig().rehearsal == 0.0
    assert "rehearsal" not in CurriculumConfig.load().to_dict()  # runs from before rehearsal resume
    assert CurriculumConfig.from_dict(TINY).to_dict()["rehearsal"] == 0.25
    off = CurriculumConfig.from_dict({**TINY, "rehearsal": 0})
    assert rehearsal_worlds(off, "C") == {} and "rehearsal" not in RunSpec("C", 1).to_dict()


def test_a_stage_rehearses_every_earlier_task_of_the_plan_split_evenly():
    config = CurriculumConfig.load(rehearsal=0.25)  # the default PQN curriculum: 32 worlds, 8 rehearse
    order = CurriculumManager(list(config.tasks)).plan().tasks
    assert order == ["A", "B", "C", "D"]
    assert [rehearsal_worlds(config, t) for t in order] == [
        {}, {"A": 8}, {"A": 4, "B": 4}, {"A": 3, "B": 3, "C": 2},  # the first tasks take the remainder
    ]  # fmt: skip
    plan = CurriculumManager(list(config.tasks)).plan()
    spec = stage_spec(config, plan.stages[3], "expert")
    assert spec.rehearsal == {"A": 3, "B": 3, "C": 2} and spec.to_dict()["rehearsal"] == spec.rehearsal
    envs = spec.make_training_env()
    assert isinstance(envs, MixedVectorEnv) and envs.num_envs == 32
    assert {t: e.num_envs for t, e in envs.parts.items()} == {"D": 24, "A": 3, "B": 3, "C": 2}
    table = plan_table(config, plan)
    assert "rehearsal (worlds)" in table and "| A 3, B 3, C 2 " in table
    assert [s["rehearsal"] for s in plan_dict(config, plan)["stages"]][1] == {"A": 8}
    assert stage_spec(config, plan.stages[0]).rehearsal == {}


def test_rehearsal_weights_split_the_worlds_in_proportion_each_task_keeping_one():
    config = CurriculumConfig.load(rehearsal=0.5, rehearsal_weights={"C": 3})  # 32 worlds, 16 rehearse
    assert config.rehearsal_worlds(["A", "B"]) == {"A": 8, "B": 8}  # C not rehearsed yet: even
    assert config.rehearsal_worlds(["A", "B", "C"]) == {"A": 3, "B": 3, "C": 10}  # 3.2 / 3.2 / 9.6
    heavy = CurriculumConfig.load(rehearsal=0.25, rehearsal_weights={"C": 100})  # 8 rehearse
    assert heavy.rehearsal_worlds(["A", "B", "C"]) == {"A": 1, "B": 1, "C": 6}  # never below one world
    assert heavy.to_dict()["rehearsal_weights"] == {"C": 100}
    assert "rehearsal_weights" not in CurriculumConfig.load(rehearsal=0.5).to_dict()  # older runs resume
    even = CurriculumConfig.load(rehearsal=0.25, rehearsal_weights={"A": 1, "B": 1, "C": 1})
    assert even.rehearsal_worlds(["A", "B", "C"]) == {"A": 3, "B": 3, "C": 2}  # weights of 1: the even split


def test_stage_rehearsal_sets_one_stage_share_of_the_worlds_and_the_rest_keep_rehearsal():
    # 32 worlds: D's stage rehearses 24 (weights A 1, B 1, C 4), the others rehearsal's 8
    config = CurriculumConfig.load(rehearsal=0.25, stage_rehearsal={"D": 0.75}, rehearsal_weights={"C": 4})
    assert [rehearsal_worlds(config, t) for t in ("A", "B", "C", "D")] == [
        {}, {"A": 8}, {"A": 4, "B": 4}, {"A": 4, "B": 4, "C": 16},
    ]  # fmt: skip
    plan = CurriculumManager(list(config.tasks)).plan()
    envs = stage_spec(config, plan.stages[3], "expert").make_training_env()
    assert {t: e.num_envs for t, e in envs.parts.items()} == {"D": 8, "A": 4, "B": 4, "C": 16}
    assert "| A 4, B 4, C 16 " in plan_table(config, plan)
    assert config.to_dict()["stage_rehearsal"] == {"D": 0.75}
    assert "stage_rehearsal" not in CurriculumConfig.load(rehearsal=0.25).to_dict()  # older runs resume
    # only the last stage rehearses: rehearsal 0 elsewhere, and the learner check still applies
    last = CurriculumConfig.load(stage_rehearsal={"D": 0.5})
    assert last.rehearses and rehearsal_worlds(last, "B") == {}
    assert rehearsal_worlds(last, "D") == {"A": 6, "B": 5, "C": 5}
    with pytest.raises(ValueError, match=r"config rehearsal = 0 \(stage_rehearsal \{'D': 0.5\}\) runs"):
        CurriculumConfig.load(stage_rehearsal={"D": 0.5}, preset="cpu")
    assert not CurriculumConfig.load(stage_rehearsal={"D": 0.0}).rehearses
    note = RunDir.summary_markdown({"threshold": 0.9, "eval_episodes": 8, "stages": [], "rehearsal": 0.25,
                                    "stage_rehearsal": {"D": 0.75}})  # fmt: skip
    assert "Rehearsal: 0.25 of the worlds of every stage after the first but D (0.75) trained on" in note


def test_rehearsal_tasks_join_the_earlier_tasks_in_every_stage_after_the_first(tmp_path):
    config = CurriculumConfig.from_dict({**TINY, "rehearsal_tasks": "Empty"})  # the command line's form
    assert config.rehearsal_tasks == ("Empty",) and config.to_dict()["rehearsal_tasks"] == ["Empty"]
    assert rehearsal_worlds(config, "A") == {} and rehearsal_worlds(config, "C") == {"A": 1, "Empty": 1}
    assert "rehearsal_tasks" not in CurriculumConfig.from_dict(TINY).to_dict()  # older runs resume
    plan = CurriculumManager(list(config.tasks)).plan()
    envs = stage_spec(config, plan.stages[1], "expert").make_training_env()
    assert {t: e.num_envs for t, e in envs.parts.items()} == {"C": 6, "A": 1, "Empty": 1}
    obs, _ = envs.reset(seed=0)
    empty = envs.parts["Empty"]
    assert empty.task.n_obstacles == 0 and empty.task.n_targets == 0
    # the empty sea's world sees nothing but the own ship: every object row of its observation is padding
    alone, _ = marine_zoo.vector_env(TaskSpec("Empty"), 1).reset(seed=7)
    assert np.array_equal(obs[envs.slices["Empty"]], alone)


@pytest.fixture(scope="module")
def rehearsed(tmp_path_factory):
    out = tmp_path_factory.mktemp("rehearsal")
    config = CurriculumConfig.from_dict(TINY)
    return out, config, run(config, out, progress=False)


def test_a_rehearsing_curriculum_trains_on_the_mix_and_records_retention(rehearsed, capsys):
    out, config, summary = rehearsed
    assert summary["rehearsal"] == 0.25
    assert "Rehearsal: 0.25 of the worlds" in (out / "summary.md").read_text()
    rows = {row["task"]: row for row in summary["stages"]}
    assert rows["A"]["retention"] == {} and set(rows["C"]["retention"]) == {"A"}

    # C's stage trained on 6 worlds of C and 2 of A (its checkpoint holds both parts' worlds); A's on A alone
    def worlds(task):
        saved = DQNAgent.load(out / "stages" / task / "checkpoint.pt", device="cpu").rollout["env"]
        return {key: len(saved[key]) for key in ("x", "A.x", "C.x") if key in saved}

    assert worlds("A") == {"x": 8} and worlds("C") == {"A.x": 2, "C.x": 6}
    # the stage is judged on its own task alone: its final policy on C's env, the config's seeds
    state = json.loads((out / "state.json").read_text())["stages"]
    final = DQNAgent.load(out / "stages" / "C" / "final.pt", device="cpu")
    again = evaluate(final, stage_env(config, "C"), config.eval_episodes, config.eval_seed).to_dict()
    assert state["C"]["evaluation"]["agent"]["success_rate"] == again["success_rate"]
    retained = evaluate(final, stage_env(config, "A"), config.eval_episodes, config.eval_seed).to_dict()
    assert state["C"]["retention"]["A"]["success"] == retained["success_rate"]


def test_a_rehearsing_stage_killed_midway_resumes_as_the_same_run(rehearsed, tmp_path, monkeypatch):
    out, config, summary = rehearsed

    class Killed(BaseException):  # not an Exception: nothing on the way may catch it
        pass

    save = BatchedRun.save

    def save_then_die(self):
        save(self)
        if self.run_dir.name == "C" and self.learner.step < config.steps:
            raise Killed

    monkeypatch.setattr(BatchedRun, "save", save_then_die)
    with pytest.raises(Killed):
        run(config, tmp_path, progress=False)
    monkeypatch.undo()
    resumed = run(config, tmp_path, progress=False)

    def without_wall_time(s):
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in s["stages"]]

    assert without_wall_time(resumed) == without_wall_time(summary)
    for name in ("metrics.csv", "probes.csv"):
        assert (tmp_path / "stages" / "C" / name).read_text() == (out / "stages" / "C" / name).read_text()
    assert run(config, tmp_path, progress=False)["stages"] == resumed["stages"]  # done stages stay done


def test_a_coast_stage_trains_on_single_envs_and_rehearses_in_the_same_batch(tmp_path):
    # Coast's polygons are not in the batched env: its stage's worlds are single envs in a mix
    config = CurriculumConfig.from_dict({**TINY, "tasks": ["A", "Coast"], "reward": "enhanced"})
    plan = CurriculumManager(list(config.tasks)).plan()
    assert plan.tasks == ["A", "Coast"] and plan.stages[1].features == (1, 8, 1)  # 2 islets, 6 coast shapes
    envs = stage_spec(config, plan.stages[1], "expert").make_training_env()
    assert {t: type(e).__name__ for t, e in envs.parts.items()} == {
        "Coast": "SinglesVectorEnv", "A": "MarineZooVectorEnv"
    }  # fmt: skip
    assert (
        RunSpec("Coast", 100, dqn=config.dqn_config()).make_training_env().num_envs == 8
    )  # no rehearsal too
    summary = run(config, tmp_path, progress=False)
    rows = {row["task"]: row for row in summary["stages"]}
    assert set(rows["Coast"]["retention"]) == {"A"} and rows["Coast"]["steps"] >= 4_096
    saved = DQNAgent.load(tmp_path / "stages" / "Coast" / "checkpoint.pt", device="cpu").rollout["env"]
    assert saved["Coast.envs"].dtype == torch.uint8 and len(saved["A.x"]) == 2  # the pickled single envs


def test_the_generalist_coast_config_learns_coast_last_beside_every_earlier_task():
    config = CurriculumConfig.load(DEFAULT_CONFIG.parent / "generalist-coast.toml")
    plan = CurriculumManager(list(config.tasks), weights=config.weights).plan()
    assert plan.tasks[-1] == "Coast" and plan.stages[-1].expert == "B" and config.reward == "enhanced"
    # the most similar stage is B, whose network never saw D or the Large twins: the config names DLarge
    assert planned_stages(config, plan)[-1].expert == "DLarge"
    worlds = rehearsal_worlds(config, "Coast")
    assert set(worlds) == {*plan.tasks[:-1], "Empty", "Encounters"} and sum(worlds.values()) == 24  # of 32
    assert worlds["DLarge"] == 10 and worlds["Encounters"] == 4  # its hardest seas (docs/results/generalist)
    assert sum(rehearsal_worlds(config, "DLarge").values()) == 16  # the other stages rehearse half
    assert config.dqn_config("Coast").hidden_sizes == (256, 256)
