"""The curriculum runner at tiny scale: the run directory, its summary, retention, resume after a kill, bad
configs."""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents import DQNAgent, evaluate
from agents.metrics_log import read_metrics
from agents.probes import PROBES_NAME
from curriculum import cli
from curriculum.config import CurriculumConfig
from curriculum.manager import Stage
from curriculum.run_plan import make_plan, pick_expert, planned_stages, stage_spec
from curriculum.rundir import RETENTION_DROP, forgetting, forgotten, retention_cell
from curriculum.runner import NoHooks, measure_retention, run, stage_env, train

TINY = dict(
    tasks=["A", "C"],
    steps=400,
    eval_episodes=4,
    checkpoint_every=100,
    dqn={"learning_starts": 100, "buffer_size": 2000},
)


def tiny_toml(path: Path, **changes) -> Path:
    cfg = {**TINY, **changes}
    lines = []
    for key, value in cfg.items():
        if isinstance(value, dict) and key != "dqn":  # an inline TOML table
            items = ", ".join(f"{k} = {json.dumps(v)}" for k, v in value.items())
            lines.append(f"{key} = {{ {items} }}")
        elif key != "dqn":
            lines.append(f"{key} = {json.dumps(value)}")
    lines.append("[dqn]")
    lines += [f"{k} = {json.dumps(v)}" for k, v in cfg["dqn"].items()]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    config = CurriculumConfig.from_dict(TINY)
    summary = run(config, out, progress=False)
    return out, config, summary


def test_run_writes_every_file_of_the_run_directory(tiny_run):
    out, _, _ = tiny_run
    for name in ("config.json", "plan.json", "state.json", "summary.json", "summary.md"):
        assert (out / name).is_file(), name
    for task in ("A", "C"):
        for name in ("checkpoint.pt", "final.pt", "metrics.csv", "evaluation.json"):
            assert (out / "stages" / task / name).is_file(), (task, name)
    plan = json.loads((out / "plan.json").read_text())
    assert [s["task"] for s in plan["stages"]] == ["A", "C"]
    assert "| task | expert |" in (out / "summary.md").read_text().replace("  ", " ").replace("  ", " ")


def test_summary_matches_the_stage_evaluations(tiny_run):
    out, config, summary = tiny_run
    assert summary == json.loads((out / "summary.json").read_text())
    assert [r["task"] for r in summary["stages"]] == ["A", "C"]
    for row in summary["stages"]:
        ev = json.loads((out / "stages" / row["task"] / "evaluation.json").read_text())
        assert row["success_rate"] == ev["agent"]["success_rate"]["value"]
        assert row["straight_success"] == ev["straight"]["success_rate"]["value"]
        assert row["random_success"] == ev["random"]["success_rate"]["value"]
        assert row["mastered"] == (row["success_rate"] >= config.threshold)
        assert row["steps"] == config.budget(row["task"])
        assert ev["agent"]["episodes"] == config.eval_episodes


@pytest.mark.parametrize(
    ("mastered", "expert", "path", "beta0"),
    [(True, "A", 3, 0.5), (False, None, 1, 0.0)],  # the plan's C <- A (0.366, beta0 0.5), or scratch
)
def test_only_a_mastered_stage_teaches(tiny_run, tmp_path, mastered, expert, path, beta0):
    # Whether 400 steps master A depends on the machine's float rounding; the runner's choice must not.
    # So the run is resumed with A's record set either way and C still to start: C picks its expert then.
    out, config, _ = tiny_run
    resumed = tmp_path / "run"
    shutil.copytree(out, resumed, ignore=lambda d, names: ["C"] if Path(d).name == "stages" else [])
    state = json.loads((resumed / "state.json").read_text())
    state["stages"]["A"]["mastered"] = mastered
    del state["stages"]["C"]
    (resumed / "state.json").write_text(json.dumps(state))
    a, c = run(config, resumed, progress=False)["stages"]
    assert a["mastered"] is mastered
    assert (c["expert"], c["path"], c["beta0"]) == (expert, path, beta0)
    assert c["similarity"] == (pytest.approx(0.366, abs=5e-4) if expert else None)


def test_rerun_of_a_finished_run_skips_every_stage(tiny_run, capsys):
    out, config, summary = tiny_run
    mtime = (out / "stages" / "A" / "final.pt").stat().st_mtime_ns
    assert run(config, out, progress=False) == summary
    assert (out / "stages" / "A" / "final.pt").stat().st_mtime_ns == mtime
    assert "A: done, skipped" in capsys.readouterr().out


def test_resume_with_another_config_is_refused(tiny_run):
    out, config, _ = tiny_run
    with pytest.raises(ValueError, match=r"another config \(differs in \['steps'\]\)"):
        run(CurriculumConfig.from_dict({**TINY, "steps": 500}), out, progress=False)


def test_transfer_stage_trains_from_the_expert(tiny_run, tmp_path):
    # The runner's path-3 wiring: the student starts from the expert's weights and consults it.
    out, config, _ = tiny_run
    stage = Stage("C", "A", 0.366, 3, 0.5, 0.5, 3.808, (2, 1, 1))
    tc = stage_spec(config, stage, out / "stages" / "A").transfer
    assert (tc.path, tc.beta0, tc.t_trans) == (3, 0.5, 200)  # half of the 400-step budget
    student, trained, _ = train(config, stage, tmp_path, out / "stages" / "A", False, NoHooks())
    rows = list(csv.DictReader(open(tmp_path / "metrics.csv")))
    assert sum(int(r["n_transfer"]) for r in rows) > 0
    assert student.step == trained == 400


def test_kill_and_resume(tmp_path):
    cfg = tiny_toml(tmp_path / "c.toml", tasks=["A", "B"], steps=1200, checkpoint_every=200)
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "curriculum.cli",
        "curriculum",
        "run",
        str(cfg),
        "--out",
        str(out),
        "--no-progress",
    ]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    ckpt, metrics = out / "stages" / "B" / "checkpoint.pt", out / "stages" / "B" / "metrics.csv"

    def past_the_first_checkpoint() -> bool:  # B has checkpointed at step 200 and played on after it
        return ckpt.is_file() and any(int(r["step"]) > 200 for r in read_metrics(metrics))

    deadline = time.monotonic() + 240  # a wait on the run's files, not a guess at its speed
    while not past_the_first_checkpoint() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert past_the_first_checkpoint(), "stage B never got past its first checkpoint"
    state = json.loads((out / "state.json").read_text())["stages"]
    assert state["A"]["done"] and not state["B"]["done"]

    assert subprocess.run(cmd, capture_output=True, env=env, timeout=300).returncode == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [r["task"] for r in summary["stages"]] == ["A", "B"]
    for task in ("A", "B"):
        rows = list(csv.DictReader(open(out / "stages" / task / "metrics.csv")))
        episodes = [int(r["episode"]) for r in rows]
        assert episodes == list(range(len(episodes))), f"{task}: an episode counted twice or lost"
        steps = [int(r["step"]) for r in rows]
        assert steps == sorted(steps) and steps[-1] <= 1200
        json.loads((out / "stages" / task / "evaluation.json").read_text())  # not corrupt
    assert DQNAgent.load(out / "stages" / "B" / "final.pt").step == 1200


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"budget": 3}, r"unknown config key\(s\) \['budget'\]"),
        ({"tasks": ["A", "Q"]}, "unknown task 'Q'"),
        ({"steps": -5}, "config steps must be an int >= 1, got -5"),
        ({"threshold": 1.5}, r"threshold must be a number in \(0, 1\]"),
        ({"dqn": {"lr": 0.1}}, r"unknown DQNConfig key\(s\) \['lr'\]"),
        ({"stage_steps": {"D": 10}}, "stage_steps names task 'D', which is not in tasks"),
        ({"stop_at": 2}, r"stop_at must be a number in \[0, 1\]"),
        ({"retention": "yes"}, "config retention must be true or false, got 'yes'"),
    ],
)
def test_bad_config_raises_naming_the_value(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        CurriculumConfig.from_dict({**TINY, **changes})
    path = tiny_toml(tmp_path / "bad.toml", **changes)
    with pytest.raises(ValueError, match=message):
        CurriculumConfig.load(path)


def test_stage_dqn_changes_one_stage_learner_settings_over_the_dqn_table(tmp_path):
    path = tiny_toml(tmp_path / "c.toml")
    path.write_text("stage_dqn = { C = { learning_rate = 2.5e-5, eps_end = 0.1 } }\n" + path.read_text())
    config = CurriculumConfig.load(path)
    plan = make_plan(config)
    a, c = (stage_spec(config, s, None if s.path == 1 else "expert").dqn for s in plan.stages)
    assert (a.learning_rate, a.eps_end, a.buffer_size) == (5e-4, 0.02, 2000)  # the preset, with [dqn]
    assert (c.learning_rate, c.eps_end, c.buffer_size) == (2.5e-5, 0.1, 2000)
    assert config.to_dict()["stage_dqn"] == {"C": {"learning_rate": 2.5e-5, "eps_end": 0.1}}
    assert "stage_dqn" not in CurriculumConfig.from_dict(TINY).to_dict()  # older runs resume


@pytest.mark.parametrize(
    ("stage_dqn", "message"),
    [
        ({"C": {"hidden_sizes": [64]}}, r"unknown config stage_dqn.C key\(s\) \[.hidden_sizes.\]; allowed"),
        ({"C": {"learning_rate": -1}}, r"config stage_dqn.C: DQNConfig.learning_rate must be a finite"),
        ({"D": {"gamma": 0.9}}, r"stage_dqn names task 'D', which is not in tasks \['A', 'C'\]"),
        ({"C": 0.5}, r"config stage_dqn.C must be a table of DQN settings, got 0.5"),
        ([1], r"config stage_dqn must be a table"),
    ],
)  # fmt: skip
def test_a_bad_stage_dqn_is_refused_naming_the_value(stage_dqn, message):
    with pytest.raises(ValueError, match=message):
        CurriculumConfig.from_dict({**TINY, "stage_dqn": stage_dqn})


def test_cli_reports_a_bad_config_clearly(tmp_path, capsys):
    path = tiny_toml(tmp_path / "bad.toml", steps=-5)
    assert cli.main(["curriculum", "run", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "error: config steps must be an int >= 1, got -5" in capsys.readouterr().err


def test_default_config_is_the_paper_curriculum():
    config = CurriculumConfig.load()
    assert config.tasks == ("A", "B", "C", "D") and config.obs_type == "kinematics" and config.preset == "pqn"
    dqn = CurriculumConfig.load(Path(cli.__file__).parent / "configs" / "dqn.toml")
    assert dqn.tasks == config.tasks and dqn.preset == "cpu" and dqn.dqn_config().algo == "dqn"
    assert dict(dqn.stage_steps) == {"A": 60_000, "B": 80_000, "C": 150_000, "D": 300_000}


def test_rerun_recording_of_a_tiny_curriculum(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))  # rerun's analytics files stay out of the real HOME
    from marine_zoo.recording.reader import read_text_events

    cfg = tiny_toml(tmp_path / "c.toml", steps=300)
    out = tmp_path / "run"
    assert cli.main(["curriculum", "run", str(cfg), "--out", str(out), "--no-progress", "--rerun"]) == 0
    path = out / "recording.rrd"
    events = read_text_events(path, "/curriculum", timeline="global_step")
    stages = [(text, times["global_step"]) for entity, text, times in events if entity == "/curriculum/stage"]
    assert [text.split(",")[0] for text, _ in stages] == ["stage 1: A", "stage 2: C"]
    assert [step for _, step in stages] == [0, 300]  # the stages share one global_step axis
    evaluations = [text for entity, text, _ in events if entity == "/curriculum/evaluation"]
    assert [e.split(":")[0] for e in evaluations] == ["A", "C"]
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(path)])
    assert verify.returncode == 0


def test_a_stage_can_consult_the_planner(tmp_path):
    config = CurriculumConfig.from_dict({**TINY, "tasks": ["C"], "experts": {"C": "planner"}})
    summary = run(config, tmp_path, progress=False)
    (row,) = summary["stages"]
    assert (row["task"], row["expert"], row["similarity"], row["path"]) == ("C", "planner", None, 3)
    state = json.loads((tmp_path / "state.json").read_text())
    assert state["stages"]["C"]["stage"]["beta0"] == config.planner_beta0
    metrics = list(csv.DictReader((tmp_path / "stages" / "C" / "metrics.csv").open()))
    assert sum(int(r["n_transfer"]) for r in metrics) > 0
    refusal = r"unknown experts.A 'C'; allowed: 'planner' or a stage before 'A' in the plan \['A', 'C'\]"
    with pytest.raises(ValueError, match=refusal):
        CurriculumConfig.from_dict({**TINY, "experts": {"A": "C"}})
    with pytest.raises(ValueError, match="experts names task 'D', which is not in tasks"):
        CurriculumConfig.from_dict({**TINY, "experts": {"D": "planner"}})


def test_a_stage_can_take_an_earlier_stage_other_than_the_most_similar_as_its_expert():
    # the plan gives C the expert A (similarity 0.366 against B's 0.320); the override gives it B, with the
    # policy row of B's similarity, once B is mastered, and the plan's pick among the mastered before then
    config = CurriculumConfig.from_dict({**TINY, "tasks": ["A", "B", "C"], "experts": {"C": "B"}})
    plan = make_plan(config)
    assert plan.stage("C").expert == "A"
    stage = pick_expert(config, plan, plan.stage("C"), ["A", "B"])
    assert (stage.expert, round(stage.similarity, 3), stage.path, stage.beta0) == ("B", 0.32, 3, 0.5)
    assert stage == planned_stages(config, plan)[2]  # what `curriculum plan` shows
    assert pick_expert(config, plan, plan.stage("C"), ["A"]).expert == "A"  # B not mastered
    with pytest.raises(ValueError, match=r"unknown experts.B 'C'; allowed: 'planner' or a stage before 'B'"):
        CurriculumConfig.from_dict({**TINY, "tasks": ["A", "B", "C"], "experts": {"B": "C"}})


def test_each_stage_records_its_probe_curve_and_collapse(tmp_path):
    config = CurriculumConfig.from_dict({**TINY, "tasks": ["A"], "stop_at": 0, "probe_every": 150,
                                         "probe_episodes": 3})  # fmt: skip
    summary = run(config, tmp_path, progress=False)
    rows = list(csv.DictReader((tmp_path / "stages" / "A" / "probes.csv").open()))
    steps = [int(r["step"]) for r in rows]
    assert steps[-1] == 400 and len(steps) >= 3 and steps == sorted(steps)  # the last probes the final policy
    rates = [float(r["success"]) for r in rows]
    (row,) = summary["stages"]
    assert row["best_probe"] == max(rates) and row["collapse"] == pytest.approx(max(rates) - rates[-1])


def test_a_stage_its_probe_stopped_is_not_trained_on_after_a_kill(tmp_path):
    # The probe at step 200 reached stop_at, training stopped and checkpointed there, and the process
    # was killed before the stage was marked done. The resumed stage must end where it stopped.
    config = CurriculumConfig.from_dict({**TINY, "tasks": ["A"], "stop_at": 0.9, "probe_every": 200})
    stage = Stage("A", None, None, 1, 0.0, 0.0, 2.345, (1, 1, 1))
    env = stage_env(config, "A")
    agent = DQNAgent(env.observation_space, env.action_space, config.dqn_config(), config.seed)
    agent.learn(env, 200, run_dir=tmp_path, progress=False)
    (tmp_path / PROBES_NAME).write_text("step,success\n200,1.0\n")
    agent, trained, probe = train(config, stage, tmp_path, None, False, NoHooks())
    assert (agent.step, trained, probe.mastered_at, probe.history) == (200, 0, 200, [(200, 1.0)])


# ---------------------------------------------------------------------------------------------- retention
def _states(out: Path) -> dict:
    return json.loads((out / "state.json").read_text())["stages"]


def _without_stage(out: Path, dest: Path, task: str) -> Path:
    """A copy of the finished run ``out`` in which stage ``task`` has not started."""
    shutil.copytree(out, dest, ignore=lambda d, names: [task] if Path(d).name == "stages" else [])
    state = json.loads((dest / "state.json").read_text())
    del state["stages"][task]
    (dest / "state.json").write_text(json.dumps(state))
    return dest


def test_each_stage_measures_its_retention_of_the_earlier_tasks(tiny_run):
    out, config, summary = tiny_run
    state = _states(out)
    assert state["A"]["retention"] == {}  # the first stage has no earlier task
    ((task, retained),) = state["C"]["retention"].items()
    success = retained["success"]
    assert task == "A" and success["lo"] <= success["value"] <= success["hi"]
    own = state["A"]["evaluation"]["agent"]["success_rate"]["value"]
    assert retained["drop"] == round(own - retained["success"]["value"], 9)
    # what C's final policy scores on A under the evaluation protocol, measured here again
    with stage_env(config, "A") as env:
        again = evaluate(DQNAgent.load(out / "stages" / "C" / "final.pt"), env, config.eval_episodes,
                         config.eval_seed)  # fmt: skip
    assert retained["success"] == again.to_dict()["success_rate"]

    a, c = summary["stages"]
    assert a["retention"] == {} and c["retention"]["A"]["drop"] == retained["drop"]
    assert c["retention"]["A"]["success"] == retained["success"]["value"]
    assert summary["retention_drop"] == RETENTION_DROP == 0.05
    flagged = [{"stage": "C", "task": "A", "drop": retained["drop"]}] if retained["drop"] > 0.05 else []
    assert summary["forgetting"] == flagged
    text = (out / "summary.md").read_text()
    change = retained["success"]["value"] - own + 0.0
    assert f"| A {retained['success']['value']:.3f} ({change:+.3f}){'!' if flagged else ''} " in text
    assert "| retention " in text and "Retention: each earlier stage's task evaluated again" in text


def test_forgetting_flags_a_drop_over_the_threshold_only():
    rows = [
        {"task": "A", "retention": {}},
        {"task": "B", "retention": {"A": {"success": 0.95, "drop": 0.05}}},  # exactly 0.05: kept
        {"task": "C", "retention": {"A": {"success": 0.9, "drop": 0.1}, "B": {"skipped": "another space"}}},
        {"task": "D"},  # a stage finished before retention was measured
    ]
    assert [forgotten(r.get("retention", {})) for r in rows] == [[], [], ["A"], []]
    assert forgetting(rows) == [{"stage": "C", "task": "A", "drop": 0.1}]
    assert retention_cell(rows[2]["retention"]) == "A 0.900 (-0.100)!, B skipped"
    assert retention_cell(rows[1]["retention"]) == "A 0.950 (-0.050)"
    assert retention_cell({"A": {"success": 1.0, "drop": 0.0}}) == "A 1.000 (+0.000)"
    assert retention_cell({}) == retention_cell(None) == "-"


def _circling(final: Path) -> None:
    """Overwrite the policy in ``final`` with one whose every Q-value is 0: its greedy action is always
    a1 (turn left), so it circles near the start and never reaches the goal."""
    agent = DQNAgent.load(final)
    for p in agent.q_net.parameters():
        p.data.zero_()
    agent.save(final, include_replay=False)


def test_a_stage_that_forgets_an_earlier_task_is_flagged(tiny_run, tmp_path, capsys):
    # C is left as a kill between its evaluation and its retention leaves it (judged, not done), with a
    # final policy that fails A; A's own success is set to 1, so the loss is certain whatever A learned.
    out, config, _ = tiny_run
    resumed = tmp_path / "run"
    shutil.copytree(out, resumed)
    state = json.loads((resumed / "state.json").read_text())
    state["stages"]["A"]["evaluation"]["agent"]["success_rate"]["value"] = 1.0
    c = state["stages"]["C"]
    del c["retention"]
    c["done"] = False
    (resumed / "state.json").write_text(json.dumps(state))
    _circling(resumed / "stages" / "C" / "final.pt")
    metrics = (resumed / "stages" / "C" / "metrics.csv").read_text()

    summary = run(config, resumed, progress=False)
    printed = capsys.readouterr().out
    assert "C: trained and evaluated before, its retention is left" in printed and "C: FORGOTTEN A" in printed
    assert (resumed / "stages" / "C" / "metrics.csv").read_text() == metrics  # not trained again
    retained = _states(resumed)["C"]["retention"]["A"]
    assert retained["success"]["value"] == 0.0 and retained["drop"] == 1.0
    assert summary["forgetting"] == [{"stage": "C", "task": "A", "drop": 1.0}]
    text = (resumed / "summary.md").read_text()
    assert "A 0.000 (-1.000)!" in text and "**Forgotten** (stage, earlier task): (C, A) -1.000." in text


def test_resume_after_a_kill_before_the_retention_gives_the_same_summary(tiny_run, tmp_path, monkeypatch):
    out, config, summary = tiny_run
    resumed = _without_stage(out, tmp_path / "run", "C")

    class Killed(BaseException):  # not an Exception: nothing on the way may catch it
        pass

    def killed(*args):
        raise Killed

    monkeypatch.setattr("curriculum.runner.measure_retention", killed)
    with pytest.raises(Killed):
        run(config, resumed, progress=False)
    c = _states(resumed)["C"]
    assert c["done"] is False and "evaluation" in c and "retention" not in c  # judged: only retention left
    final = resumed / "stages" / "C" / "final.pt"
    mtime = final.stat().st_mtime_ns

    monkeypatch.undo()
    again = run(config, resumed, progress=False)
    assert final.stat().st_mtime_ns == mtime  # C was not trained again
    for s in (again, summary):
        s["stages"][1].pop("wall_s")  # C's training time, the one thing two runs of it do not share
    assert again == summary
    assert _states(resumed)["C"]["retention"] == _states(out)["C"]["retention"]


def test_retention_false_measures_nothing(tmp_path, monkeypatch):
    def never(*args):
        raise AssertionError("retention measured with retention = false")

    monkeypatch.setattr("curriculum.runner.measure_retention", never)  # even the first stage's empty one
    config = CurriculumConfig.from_dict({**TINY, "tasks": ["A"], "steps": 200, "retention": False})
    summary = run(config, tmp_path, progress=False)
    assert all("retention" not in r for r in [*_states(tmp_path).values(), *summary["stages"]])
    assert "forgetting" not in summary and "retention" not in (tmp_path / "summary.md").read_text().lower()
    assert json.loads((tmp_path / "config.json").read_text())["retention"] is False
    with pytest.raises(ValueError, match=r"another config \(differs in \['retention'\]\)"):
        run(CurriculumConfig.from_dict({**TINY, "tasks": ["A"], "steps": 200}), tmp_path, progress=False)


def test_a_task_of_another_space_is_skipped_and_said_so(tiny_run):
    out, config, _ = tiny_run
    lidar = CurriculumConfig.from_dict({**TINY, "obs_type": "lidar"})  # C's policy reads kinematics
    retention = measure_retention(lidar, out / "stages" / "C" / "final.pt", {"A": _states(out)["A"]})
    assert retention == {"A": {"skipped": retention["A"]["skipped"]}}
    assert "does not fit the env: observation space shape differs" in retention["A"]["skipped"]


def test_a_damaged_retention_record_is_refused(tiny_run, tmp_path):
    out, config, _ = tiny_run
    shutil.copytree(out, tmp_path / "run")
    state = json.loads((tmp_path / "run" / "state.json").read_text())
    state["stages"]["C"]["retention"] = {"A": {"drop": "big"}}
    (tmp_path / "run" / "state.json").write_text(json.dumps(state))
    with pytest.raises(ValueError, match=r"stage 'C' has a damaged retention record \(A: "):
        run(config, tmp_path / "run", progress=False)
