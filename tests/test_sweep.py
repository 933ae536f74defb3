"""`marine-zoo sweep`: a tiny sweep on the local pool, its files, a kill and resume, bad configs."""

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

from agents.metrics_log import read_csv_rows
from curriculum.cli import main
from curriculum.sweep import SweepConfig, trial_spec

TINY = """
name = "tiny"
seeds = [0, 1]
eval_episodes = 3
[base]
task = "A"
steps = 400
checkpoint_every = 100
[base.dqn]
learning_starts = 100
buffer_size = 1000
exploration_steps = 300
hidden_sizes = [32, 32]
[grid]
"dqn.learning_rate" = [0.001, 0.0005]
"""


def test_a_tiny_sweep_writes_every_file_and_its_results_are_the_trials(tmp_path, capsys):
    cfg, out = tmp_path / "s.toml", tmp_path / "out"
    cfg.write_text(TINY.replace("seeds = [0, 1]", "seeds = [0]"))
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "2"]) == 0
    assert {p.name for p in out.iterdir()} >= {"sweep.json", "results.csv", "results.json", "references.json",
                                               "summary.json", "curves.png", "returns.png", "episodes.png",
                                               "bars.png", "trials"}  # fmt: skip
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["trial"], r["dqn.learning_rate"]) for r in rows] == [("000-s0", "0.001"), ("001-s0", "0.0005")]
    for r in rows:
        ev = json.loads((out / "trials" / r["trial"] / "evaluation.json").read_text())
        assert float(r["success_rate"]) == ev["evaluation"]["success_rate"]["value"]
        assert int(r["steps"]) == ev["steps"] == 400 and ev["evaluation"]["episodes"] == 3
        # a few training episodes: no full window of 100, so mastery is not reached (nor imputed)
        assert int(r["episodes"]) == ev["episodes"] and r["episodes_to_mastery"] == ""
    assert "learning_rate=0.0005" in capsys.readouterr().out
    # the figures and the table come back from results.json alone
    figures = ("curves.png", "returns.png", "episodes.png", "bars.png")
    for png in figures:
        (out / png).unlink()
    assert main(["sweep", "report", str(out)]) == 0
    assert all((out / png).stat().st_size > 0 for png in figures)
    assert "| learning_rate=0.001 " in capsys.readouterr().out


def test_a_killed_sweep_resumes_and_runs_no_trial_twice(tmp_path):
    cfg, out = tmp_path / "s.toml", tmp_path / "out"
    cfg.write_text(TINY.replace('"dqn.learning_rate" = [0.001, 0.0005]', '"dqn.learning_rate" = [0.001]'))
    cmd = [sys.executable, "-m", "curriculum.cli", "sweep", str(cfg), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    first, second = out / "trials" / "000-s0", out / "trials" / "000-s1"

    def mid_second_trial() -> bool:  # the first is done, the second has checkpointed and played on
        rows = read_csv_rows(second / "metrics.csv") if (second / "metrics.csv").is_file() else []
        return (
            (first / "evaluation.json").is_file()
            and (second / "checkpoint.pt").is_file()
            and any(int(r["step"]) > 100 for r in rows)
        )

    deadline = time.monotonic() + 240  # a wait on the sweep's files, not a guess at its speed
    while not mid_second_trial() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)  # the pool's worker too
    proc.wait()
    assert mid_second_trial() and not (second / "evaluation.json").is_file()
    done_at = (first / "evaluation.json").stat().st_mtime_ns

    assert subprocess.run(cmd, capture_output=True, timeout=300).returncode == 0
    assert (first / "evaluation.json").stat().st_mtime_ns == done_at  # not run again
    episodes = [int(r["episode"]) for r in read_csv_rows(second / "metrics.csv")]
    assert episodes == list(range(len(episodes)))  # resumed: no episode counted twice or lost
    assert len(list(csv.DictReader(open(out / "results.csv")))) == 2


def test_a_sweep_restored_from_its_small_files_runs_only_what_is_missing(tmp_path, capsys):
    # what `sweep export` keeps (and docs/results commits) of a study: sweep.json, the results and
    # references, each trial's trial.json and evaluation.json; no checkpoints, no experts
    cfg, out = tmp_path / "s.toml", tmp_path / "out"
    study = TINY.replace("[base.dqn]", 'expert = "A"\nexpert_steps = 300\npath = 2\n[base.dqn]')
    cfg.write_text(study.replace('"dqn.learning_rate" = [0.001, 0.0005]', '"dqn.learning_rate" = [0.001]'))
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0
    before = json.loads((out / "results.json").read_text())["rows"]
    kept = tmp_path / "kept"
    assert main(["sweep", "export", str(out), "--out", str(kept)]) == 0
    assert not list(kept.rglob("*.pt")) and not (kept / "experts").exists()
    shutil.rmtree(out)
    shutil.copytree(kept, out)
    capsys.readouterr()
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0  # all done: nothing trains
    assert "2 jobs already done (skipped); 0 to run" in capsys.readouterr().out
    assert not (out / "experts").exists()
    (out / "trials" / "000-s1" / "evaluation.json").unlink()
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0
    assert "1 jobs already done (skipped); 2 to run" in capsys.readouterr().out  # seed 1's expert and trial
    assert sorted(p.name for p in (out / "experts").iterdir()) == ["A-s1"]
    after = json.loads((out / "results.json").read_text())["rows"]
    assert [r["success_rate"] for r in after] == [r["success_rate"] for r in before]


def test_a_sweep_grows_by_seeds_keeping_its_trials_and_refuses_any_other_change(tmp_path, capsys):
    cfg, out = tmp_path / "s.toml", tmp_path / "out"
    one_lr = TINY.replace('"dqn.learning_rate" = [0.001, 0.0005]', '"dqn.learning_rate" = [0.001]')
    cfg.write_text(one_lr.replace("seeds = [0, 1]", "seeds = [0]"))
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0
    done_at = (out / "trials" / "000-s0" / "evaluation.json").stat().st_mtime_ns
    cfg.write_text(one_lr)  # seeds [0] -> [0, 1]: seed 0's trial kept, seed 1's run
    capsys.readouterr()
    assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 0
    assert "1 jobs already done (skipped); 1 to run" in capsys.readouterr().out
    assert (out / "trials" / "000-s0" / "evaluation.json").stat().st_mtime_ns == done_at
    assert json.loads((out / "sweep.json").read_text())["seeds"] == [0, 1]
    assert [r["trial"] for r in csv.DictReader(open(out / "results.csv"))] == ["000-s0", "000-s1"]
    for change, message in (
        (("seeds = [0, 1]", "seeds = [1]"), "(differs in ['seeds']) (seeds may only grow: [0, 1] -> [1]"),
        (("steps = 400", "steps = 500"), "another config (differs in ['base']); choose another --out"),
    ):
        cfg.write_text(one_lr.replace(*change))
        assert main(["sweep", str(cfg), "--out", str(out), "--workers", "1"]) == 2
        assert message in capsys.readouterr().err


def test_the_ray_backend_gives_the_local_results(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text(TINY.replace("seeds = [0, 1]", "seeds = [0]"))
    for backend in ("local", "ray"):
        assert main(["sweep", str(cfg), "--out", str(tmp_path / backend), "--backend", backend]) == 0
    local, ray = (list(csv.DictReader(open(tmp_path / b / "results.csv"))) for b in ("local", "ray"))
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in local] == [
        {k: v for k, v in r.items() if k != "wall_s"} for r in ray
    ]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"seeds": [0], "colour": 1}, r"unknown sweep key\(s\) \['colour'\]"),
        ({"grid": {"dqn.learning_rate": []}}, r"grid axis 'dqn.learning_rate' must be a non-empty list"),
        ({"grid": {"speed": [1]}}, r"unknown sweep key 'speed'"),
        (
            {"grid": {"reward_options.w_dev": ["high"]}},
            r"setting 'w_dev=high'.*w_dev must be a finite number",
        ),
        ({"grid": {"steps": [1.5]}}, r"setting 'steps=1.5'.*steps must be an int"),
        ({"base": {"task": "Z"}}, r"unknown task 'Z'"),
    ],
)
def test_bad_sweep_configs_are_refused_with_the_key_named(change, message):
    data = {"seeds": [0], "base": {"task": "A", "reward": "enhanced"}, **change}
    with pytest.raises(ValueError, match=message):
        SweepConfig.from_dict(data)


def test_a_grid_over_how_the_expert_is_used_trains_one_expert_per_seed(tmp_path):
    from curriculum.sweep import plan

    config = SweepConfig.from_dict({
        "seeds": [0, 1], "base": {"task": "B", "expert": "A", "expert_steps": 500, "steps": 500, "path": 3},
        "grid": {"beta0": [0.1, 0.5], "t_trans_fraction": [0.3, 0.7]}, "baseline": {"path": 2},
    })  # fmt: skip
    experts, trials = plan(config, tmp_path)
    assert [Path(e["dir"]).name for e in experts] == ["A-s0", "A-s1"]
    assert len(trials) == 5 * 2


def test_the_report_pairs_each_setting_with_its_reference_of_the_same_task_and_seed():
    from curriculum.sweep import paired

    def row(label, task, seed, success, goal, auc, **grid):
        return {"label": label, "task": task, "seed": seed, "success_rate": success, "goal_time": goal,
                "auc": auc, **grid}  # fmt: skip

    rows = [row("path=1", "B", s, 0.5 + 0.1 * s, 40.0, 0.3, path=1) for s in range(3)]
    rows += [row("path=2", "B", s, 0.6 + 0.1 * s, 36.0, 0.3 + 0.01 * s, path=2) for s in range(3)]
    rows += [row("path=2", "D", 0, 0.9, 30.0, 0.5, path=2)]  # no D reference: left out
    (entry,) = paired(rows, "path=1")
    assert entry["label"] == "path=2" and entry["pairs"] == 3
    assert entry["success_rate"][0] == pytest.approx(0.1)  # the same +0.1 on every seed
    assert entry["success_rate"][1] == pytest.approx(0.1) and entry["success_rate"][2] == pytest.approx(0.1)
    assert entry["goal_time_ratio"][0] == pytest.approx(0.9)
    assert entry["auc"][0] == pytest.approx(0.01)
    with pytest.raises(ValueError, match="'path=3' matches no trial"):
        paired(rows, "path=3")


def test_the_packaged_case_studies_are_valid_sweeps_of_the_papers_settings():
    from pathlib import Path

    import curriculum

    folder = Path(curriculum.__file__).parent / "configs" / "case-studies"
    studies = {f.stem: SweepConfig.load(f) for f in sorted(folder.glob("*.toml"))}
    assert set(studies) == {f"{n}{s}" for n in ("reward", "copy-expert", "transfer-period", "transfer-belief")
                            for s in ("", "-mastery", "-paper")}  # fmt: skip
    for name, study in studies.items():
        scaled = name.endswith(("-mastery", "-paper"))
        assert len(study.seeds) == (10 if scaled else 5) and study.eval_episodes == 500
        preset = {s.values["preset"] for s in study.settings}
        assert preset == {"batched" if name.endswith("-mastery") else "pqn" if scaled else "cpu"}
        if name.endswith("-paper"):  # Table 3: epsilon over 1M frames, T_trans in frames of it
            assert {s.values["dqn"]["exploration_steps"] for s in study.settings} == {1_000_000}
            assert {s.values["steps"] for s in study.settings} == {2_500_000}
    paper_period = studies["transfer-period-paper"]
    spec = [trial_spec(s.values, 0, "x") for s in paper_period.settings if s.values["path"] == 3]
    assert sorted({s.transfer.t_trans for s in spec}) == [150_000, 300_000, 700_000, 1_000_000]
    period = studies["transfer-period"]
    assert [s.label for s in period.settings][-2:] == ["baseline, task=B", "baseline, task=D"]
    assert {s.values["path"] for s in period.settings} == {1, 3}
    belief = studies["transfer-belief"]  # against the paper's L-Path2 baseline
    assert [(s.values["path"], s.values["beta0"]) for s in belief.settings][-2:] == [(3, 0.9), (2, 0.9)]
    assert [s.values["reward_options"].get("w_dev") for s in studies["reward"].settings] == [
        0.0, 0.5, 1.0, 1.5, 2.0, None
    ]  # fmt: skip


BATCHED = {
    "pqn": """
[base.dqn]
num_envs = 8
rollout_steps = 16
exploration_steps = 1000
hidden_sizes = [32, 32]
""",
    "batched": """
[base.dqn]
num_envs = 4
learning_starts = 100
buffer_size = 1000
exploration_steps = 500
hidden_sizes = [32, 32]
""",
}


@pytest.mark.parametrize("preset", sorted(BATCHED))
def test_a_sweep_of_a_batched_learner_trains_on_the_batched_env_with_transfer_local_and_on_ray(
    tmp_path, preset
):
    """PQN and the replay DQN on batched worlds learn from `marine_zoo.vector_env`: a trial whose learner
    refused the own-ship env would fail here; the expert is copied and consulted (path 3) on it too."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(f"""
name = "batched"
seeds = [0]
eval_episodes = 3
[base]
task = "B"
preset = "{preset}"
steps = 1024
expert = "A"
expert_steps = 1024
checkpoint_every = 512
[grid]
path = [1, 3]
{BATCHED[preset]}""")
    for backend in ("local", "ray"):
        out = tmp_path / backend
        assert main(["sweep", str(cfg), "--out", str(out), "--backend", backend, "--workers", "2"]) == 0
    local, ray = (list(csv.DictReader(open(tmp_path / b / "results.csv"))) for b in ("local", "ray"))
    assert [{k: v for k, v in r.items() if k != "wall_s"} for r in local] == [
        {k: v for k, v in r.items() if k != "wall_s"} for r in ray
    ]
    for r in local:
        assert int(r["steps"]) >= 1024
        rows = read_csv_rows(tmp_path / "local" / "trials" / r["trial"] / "metrics.csv")
        transferred = sum(int(row["n_transfer"]) for row in rows)
        assert (transferred > 0) == (r["path"] == "3")  # the consulted expert steered some steps
    config = json.loads((tmp_path / "local" / "trials" / "001-s0" / "trial.json").read_text())["settings"]
    assert config["preset"] == preset


def _fails_first(job: dict) -> dict:
    """A trial that fails at once (the first) or leaves a mark and takes a while (the others)."""
    if job["n"] == 0:
        raise ValueError("trial 0 failed")
    Path(job["dir"], f"ran-{job['n']}").touch()
    time.sleep(0.5)
    return {}


def test_a_failing_trial_stops_the_sweep_at_once_instead_of_after_every_other_trial(tmp_path):
    from curriculum.sweep import execute

    jobs = [{"n": n, "dir": str(tmp_path)} for n in range(8)]
    with pytest.raises(ValueError, match="trial 0 failed"):
        execute(jobs, _fails_first, "local", 1, None, lambda job, result: None)
    ran = len(list(tmp_path.glob("ran-*")))
    # at most those the pool had handed its worker already (one running, workers + 1 queued): not all 7
    assert ran <= 3, f"{ran} trials ran after the failure"
