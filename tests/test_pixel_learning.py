"""Learning from pixels: PQN and the replay DQN on batched pixel worlds resume exactly (in process and after
a SIGKILL), the frame replay keeps one frame per transition, a pixel curriculum transfers, and the paper's
GPU script runs its smoke mode."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

import marine_zoo
from agents import DQNAgent, DQNConfig
from agents.metrics_log import read_csv_rows

PQN = DQNConfig.pqn().replace(num_envs=4, rollout_steps=8, num_minibatches=2, exploration_steps=500,
                              lr_final_fraction=1.0)  # fmt: skip
BATCHED = DQNConfig.batched_cpu().replace(
    num_envs=4,
    train_freq=4,
    batch_size=8,
    buffer_size=2_000,
    learning_starts=100,
    exploration_steps=500,
    lr_final_fraction=1.0,
)


def pixels(config, task="A"):
    return marine_zoo.vector_env(task, config.num_envs, obs_type="pixels", autoreset_mode="same_step")


def new_agent(config):
    envs = pixels(config)
    return DQNAgent(envs.single_observation_space, envs.single_action_space, config, seed=0, device="cpu")


@pytest.mark.parametrize("config", [PQN, BATCHED], ids=["pqn", "batched-dqn"])
def test_n_steps_save_load_m_steps_equals_n_plus_m_straight_from_pixels(tmp_path, config):
    straight = new_agent(config)
    assert straight.config.network == "mnih2013" and straight.observation_space.shape == (4, 84, 84)
    straight.learn(pixels(config), 512, tmp_path / "a", progress=False, checkpoint_every=256)
    split = new_agent(config)
    split.learn(pixels(config), 256, tmp_path / "b", progress=False, checkpoint_every=256)
    resumed = DQNAgent.load(tmp_path / "b" / "checkpoint.pt", device="cpu")
    resumed.learn(pixels(config), 512, tmp_path / "b", progress=False, checkpoint_every=256)
    assert straight.updates == resumed.updates > 0
    for a, b in zip(straight.q_net.parameters(), resumed.q_net.parameters(), strict=True):
        assert torch.equal(a, b)
    assert (tmp_path / "a" / "metrics.csv").read_text() == (tmp_path / "b" / "metrics.csv").read_text()


def test_the_frame_replay_of_batched_pixel_worlds_keeps_one_frame_per_transition():
    agent = new_agent(BATCHED)
    agent.learn(pixels(BATCHED), 800, progress=False)
    replay = agent.replay
    episodes = int(replay.ended[: replay.head].sum())
    # one new frame per transition, and the 4 frames of each episode's first stack
    assert replay.n_frames <= replay.head + 4 * (episodes + 1)
    per_transition = (replay.frames.nbytes + replay.obs_ids.nbytes + replay.next_ids.nbytes) / replay.capacity
    assert per_transition < 1.2 * 84 * 84 + 2 * 4 * 8 + 1  # about one 7 KB frame and 8 frame ids


def _train(out, steps):
    tiny = (
        "num_envs=4",
        "rollout_steps=8",
        "num_minibatches=2",
        "exploration_steps=500",
        "lr_final_fraction=1.0",
    )
    return [sys.executable, "-m", "curriculum.cli", "train", "--task", "A", "--obs", "pixels", "--preset",
            "pqn", *[f"--set={kv}" for kv in tiny], "--steps", str(steps), "--checkpoint-every", "128",
            "--threads", "1", "--no-progress", "--out", str(out)]  # fmt: skip


def test_a_pixel_pqn_run_killed_mid_run_resumes_to_the_uninterrupted_run(tmp_path):
    assert subprocess.run(_train(tmp_path / "a", 384), capture_output=True).returncode == 0
    proc = subprocess.Popen(_train(tmp_path / "b", 384), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    metrics = tmp_path / "b" / "metrics.csv"
    deadline = time.monotonic() + 300  # a wait on the run's files, not a guess at its speed
    while time.monotonic() < deadline and proc.poll() is None:
        rows = read_csv_rows(metrics) if metrics.is_file() else []
        if (tmp_path / "b" / "checkpoint.pt").is_file() and rows and int(rows[-1]["step"]) > 160:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (tmp_path / "b" / "final.pt").exists(), "killed before its end"
    assert subprocess.run(_train(tmp_path / "b", 384), capture_output=True).returncode == 0
    a, b = (DQNAgent.load(tmp_path / d / "final.pt", device="cpu") for d in ("a", "b"))
    for x, y in zip(a.q_net.parameters(), b.q_net.parameters(), strict=True):
        assert torch.equal(x, y)
    assert (tmp_path / "a" / "metrics.csv").read_text() == metrics.read_text()


def test_a_pixel_curriculum_runs_its_stages_and_a_pixel_expert_is_copied_and_consulted(tmp_path):
    from agents import TransferConfig
    from curriculum.config import CurriculumConfig
    from curriculum.runner import run

    config = CurriculumConfig.from_dict({
        "tasks": ["A", "C"], "preset": "pqn", "obs_type": "pixels", "steps": 512, "eval_episodes": 2,
        "checkpoint_every": 256, "probe_every": 256, "probe_episodes": 2, "stop_at": 0.0,
        "dqn": {"num_envs": 4, "rollout_steps": 8, "num_minibatches": 2, "exploration_steps": 300},
        "stage_dqn": {"C": {"gamma": 0.97}},
    })  # fmt: skip
    summary = run(config, tmp_path, progress=False)
    assert [row["task"] for row in summary["stages"]] == ["A", "C"]
    assert run(config, tmp_path, progress=False)["stages"] == summary["stages"]  # done stages stay done
    # the results exporter: the stages asked for, each with its own learner settings, evaluated from pixels
    sys.path.insert(0, os.fspath(os.path.dirname(os.path.dirname(__file__))))
    from benchmarks import pixel_results

    (exported,) = pixel_results.export(tmp_path, "tiny", "pqn", 2, None, tasks=["C"])
    assert exported["task"] == "C" and exported["obs"] == "pixels" and exported["steps"] == 512
    assert exported["dqn"]["gamma"] == 0.97 and exported["stage"]["run"] == tmp_path.name
    assert exported["final"]["episodes"] == 2 and 0.0 <= exported["success_rate"] <= 1.0
    assert [r["dqn"]["gamma"] for r in pixel_results.export(tmp_path, "tiny", "pqn", 2, None)] == [0.99, 0.97]
    # a tiny stage masters nothing, so the runner transfers nothing: the paths themselves, from its A policy
    expert = tmp_path / "stages" / "A" / "final.pt"
    transfer = TransferConfig(path=3, expert=str(expert), beta0=0.9, t_trans=200, t_expl=300)
    envs = pixels(PQN, task="C")
    student = DQNAgent(envs.single_observation_space, envs.single_action_space, config.dqn_config(), seed=1,
                       device="cpu", transfer=transfer)  # fmt: skip
    copied = DQNAgent.load(expert, device="cpu")
    for a, b in zip(student.q_net.parameters(), copied.q_net.parameters(), strict=True):
        assert torch.equal(a, b)  # L-Path2/3 start from the expert's network
    student.learn(envs, 256, progress=False)
    assert student.totals["transfer"] > 0 and student.totals["explore"] + student.totals["exploit"] > 0


def test_the_papers_gpu_script_runs_its_smoke_mode_on_the_cpu(tmp_path):
    sys.path.insert(0, os.fspath(os.path.dirname(os.path.dirname(__file__))))
    from benchmarks import paper_gpu

    assert paper_gpu.main(["--smoke", "--smoke-frames", "300", "--eval-episodes", "2", "--out",
                           str(tmp_path)]) == 0  # fmt: skip
    import json

    result = json.loads((tmp_path / "evaluation.json").read_text())
    assert (
        result["frames"] == 300 and result["pipeline"] == "paper" and result["dqn"]["network"] == "mnih2013"
    )
    assert result["dqn"]["batch_size"] == 32 and result["dqn"]["gamma"] == 0.99 and result["smoke"]
    assert set(result) >= {"agent", "random", "straight", "planner"}
    assert np.isfinite(result["agent"]["success_rate"]["value"])
    with pytest.raises(SystemExit, match=r"other settings \(task\)"):  # never resumed as another run
        paper_gpu.main(["--smoke", "--smoke-frames", "300", "--task", "B", "--out", str(tmp_path)])


def test_the_packaged_pixel_curriculum_is_the_default_plan_from_pixels_with_the_papers_network():
    from pathlib import Path

    import curriculum
    from curriculum.config import CurriculumConfig
    from curriculum.manager import CurriculumManager
    from curriculum.runner import check_stages

    config = CurriculumConfig.load(Path(curriculum.__file__).parent / "configs" / "pixels.toml")
    assert config.obs_type == "pixels" and config.tasks == ("A", "B", "C", "D")
    dqn = config.dqn_config()
    assert dqn.network == "mnih2013" and dqn == DQNConfig.pqn_pixels() and dqn.pixel_input == "ink"
    plan = CurriculumManager(list(config.tasks), config.weights, config.policy).plan()
    check_stages(config, plan)  # every stage's run spec and batched pixel env build


def test_the_documented_results_table_reads_every_committed_pixel_result():
    """`benchmarks/learning.py --report docs/results/pixels` (docs/agents.md): a run whose wall time an older
    checkpoint lost is shown as "-", not a crash, and each row's seeds are the committed JSONs'."""
    import json
    from pathlib import Path

    sys.path.insert(0, os.fspath(Path(__file__).resolve().parent.parent))
    from benchmarks import learning

    folder = Path(__file__).resolve().parent.parent / "docs" / "results" / "pixels"
    table = learning.report(folder)
    runs = [json.loads(f.read_text()) for f in sorted(folder.glob("pqn-pixels-curriculum-D-s*.json"))]
    assert any(r["train_seconds"] is None for r in runs)  # the case the table must survive
    (row,) = [line for line in table.splitlines() if line.startswith("| pqn-pixels-curriculum | D |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == " / ".join(f"{r['final']['success_rate']['value']:.3f}" for r in runs)
    assert cells[-1].split(" / ") == ["-" if r["train_seconds"] is None else f"{r['train_seconds']:.0f}"
                                      for r in runs]  # fmt: skip
