"""Bad input and broken files of runs (issue 15, section 3): each gives one clear line naming the bad value
or file (the CLI: exit status 2, no traceback), and nothing of a run is lost. Also the validation module.

Every CLI case goes through ``curriculum.cli.main(argv)``, the console script's own entry: a traceback
would escape it and fail the test, so a returned 2 with the message is what a user sees.
"""

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest
import torch

import marine_zoo  # noqa: F401  (registers the envs)
from agents import DQNAgent, DQNConfig, StopWhenMastered
from agents.checkpoint import FORMAT
from agents.dqn import COUNTERS, SOURCES
from agents.evaluation import Estimate, evaluate
from agents.metrics_log import read_metrics
from agents.policies import StraightPolicy
from curriculum.cli import main
from curriculum.config import CurriculumConfig
from curriculum.manager import CurriculumManager
from curriculum.rundir import RunDir, claim
from marine_zoo.spec import STRAIGHT_ACTION
from marine_zoo.validation import check_choice, check_finite, check_int, check_keys

#: a train run of a few steps: no update happens (learning starts later), so it takes a fraction of a second
TRAIN = ["train", "--task", "A", "--steps", "60", "--set", "buffer_size=500", "--no-progress"]
CURRICULUM = {"tasks": ["A"], "steps": 100, "eval_episodes": 2, "dqn": {"buffer_size": 500}}


def task_a():
    return gym.make("marine_zoo/TaskA-v0", obs_type="kinematics")


def error(capsys) -> str:
    """The error line the CLI printed (and nothing that looks like a traceback)."""
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.fixture(scope="module")
def train_run(tmp_path_factory):
    """A finished `marine-zoo train` run directory; copy it before damaging it."""
    out = tmp_path_factory.mktemp("train") / "run"
    assert main([*TRAIN, "--out", str(out)]) == 0
    return out


@pytest.fixture
def run_copy(train_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(train_run, copy)
    return copy


def curriculum_dir(path: Path) -> Path:
    """A curriculum run directory as the runner starts it (config.json, plan.json), before any stage."""
    config = CurriculumConfig.from_dict(CURRICULUM)
    RunDir(path).start(config, CurriculumManager(list(config.tasks)).plan())
    return path


def curriculum_toml(path: Path, **changes) -> Path:
    cfg = {**CURRICULUM, **changes}
    lines = [f"{k} = {json.dumps(v)}" for k, v in cfg.items() if not isinstance(v, dict)]
    for table, values in ((k, v) for k, v in cfg.items() if isinstance(v, dict)):
        lines += [f"[{table}]", *(f"{k} = {_toml(v)}" for k, v in values.items())]
    path.write_text("\n".join(lines) + "\n")
    return path


def _toml(value) -> str:
    """A TOML value: JSON's, but for NaN and the infinities, which TOML spells nan and inf."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return json.dumps(value)


# ------------------------------------------------------------------------------------ the validation module
def test_int_checks_refuse_bools_and_name_the_value():
    assert check_int("n", 3, 1) == 3
    for bad in (True, 2.0, "3", 0):
        with pytest.raises(ValueError, match=rf"^n must be an int >= 1, got {bad!r}$"):
            check_int("n", bad, 1)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, True, "0.5", None])
def test_finite_checks_refuse_nan_infinities_bools_and_strings(bad):
    with pytest.raises(ValueError, match=r"^x must be a number in \(0, 1\], got"):
        check_finite("x", bad, 0.0, 1.0, lo_open=True)
    with pytest.raises(ValueError, match=r"^x must be a finite number >= 0, got"):
        check_finite("x", bad, 0.0)
    assert check_finite("x", 1, 0.0, 1.0) == 1


def test_key_and_choice_checks_say_what_is_allowed():
    with pytest.raises(ValueError, match=r"^unknown thing key\(s\) \['c'\]; allowed: \['a', 'b'\]$"):
        check_keys("thing", {"a": 1, "c": 2}, ["a", "b"])
    with pytest.raises(ValueError, match=r"^unknown colour 'red'; allowed: 'green', 'blue'$"):
        check_choice("colour", "red", ("green", "blue"))


def test_a_target_update_that_never_moves_the_target_is_refused():
    with pytest.raises(ValueError, match=r"DQNConfig.tau must be a number in \(0, 1\], got 0"):
        DQNConfig(tau=0)
    with pytest.raises(ValueError, match="DQNConfig.buffer_size must be an int >= 1, got True"):
        DQNConfig(buffer_size=True)


# ------------------------------------------------------------------------------------------- run directories
def test_train_into_a_curriculum_directory_is_refused_and_changes_nothing(tmp_path, capsys):
    run = curriculum_dir(tmp_path / "c")
    before = {p.name: p.read_bytes() for p in run.iterdir()}
    assert main([*TRAIN, "--out", str(run)]) == 2
    assert "holds a curriculum run" in error(capsys)
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.name != ".lock"} == before


def test_a_curriculum_into_a_train_directory_is_refused(run_copy, tmp_path, capsys):
    config = (run_copy / "config.json").read_bytes()
    assert main(["curriculum", "run", str(curriculum_toml(tmp_path / "c.toml")), "--out", str(run_copy)]) == 2
    assert "holds a single-task run (marine-zoo train)" in error(capsys)
    assert (run_copy / "config.json").read_bytes() == config and not (run_copy / "plan.json").exists()


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"reward": "enhanced", "reward_options": {"w_g": math.nan}}, "reward_options.w_g must be a finite"),
        ({"reward_options": {"goal_reward": math.inf}}, "reward_options.goal_reward must be a finite"),
        ({"obs_type": "radar"}, "unknown obs_type 'radar'"),
        ({"obs_options": {"rays": 3}}, "unknown option(s) ['rays'] for obs_type 'kinematics'"),
        ({"reward": "sparse"}, "unknown reward 'sparse'"),
    ],
)
def test_a_bad_curriculum_config_is_refused_before_its_run_directory_is_written(
    tmp_path, capsys, changes, message
):
    out = tmp_path / "out"
    toml = curriculum_toml(tmp_path / "c.toml", **changes)
    assert main(["curriculum", "run", str(toml), "--out", str(out)]) == 2
    assert message in error(capsys)
    assert not out.exists()


def test_tasks_as_a_string_are_comma_separated_names(tmp_path):
    assert CurriculumConfig.load(curriculum_toml(tmp_path / "a.toml", tasks="A, B")).tasks == ("A", "B")
    assert CurriculumConfig.load(curriculum_toml(tmp_path / "b.toml", tasks="ALarge")).tasks == ("ALarge",)
    with pytest.raises(ValueError, match="unknown task 'AB'"):
        CurriculumConfig.load(curriculum_toml(tmp_path / "c.toml", tasks="AB"))


def test_a_second_run_in_a_held_directory_is_refused_until_the_holder_dies(tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom curriculum.rundir import claim\n"
         "with claim(sys.argv[1], 'train'):\n    print('held', flush=True)\n    time.sleep(120)", str(out)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main([*TRAIN, "--out", str(out)]) == 2
        assert "is in use by another run" in error(capsys)
        assert not (out / "config.json").exists()
    finally:
        holder.kill()
        holder.wait()
    with claim(out, "train"):  # the lock went with its process, even killed
        pass


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--seed", "-1"], "argument --seed: must be an int >= 0, got -1"),
        (["--threads", "0"], "argument --threads: must be an int >= 1, got 0"),
        (["--beta0", "nan"], "argument --beta0: must be a number in [0, 1], got nan"),
        (["--device", "tpu"], "unknown device 'tpu'; allowed: 'auto', 'cpu'"),
    ],
)
def test_bad_train_flags_are_named(tmp_path, capsys, argv, message):
    assert main([*TRAIN, "--out", str(tmp_path / "run"), *argv]) == 2
    assert message in error(capsys)
    assert not (tmp_path / "run").exists()


def test_an_out_that_is_a_file_or_cannot_be_written_is_refused(tmp_path, capsys):
    file = tmp_path / "file"
    file.write_text("keep me")
    assert main([*TRAIN, "--out", str(file)]) == 2
    assert "is a file; the run needs a directory there" in error(capsys)
    # under a file nothing can be created, whoever runs the test (root ignores permission bits)
    assert main([*TRAIN, "--out", str(file / "run")]) == 2
    assert "cannot be written" in error(capsys)
    toml = str(curriculum_toml(tmp_path / "c.toml"))
    assert main(["curriculum", "run", toml, "--out", str(file)]) == 2
    assert "is a file" in error(capsys)
    assert main(["record", "--policy", "straight", "--out", str(tmp_path)]) == 2
    assert "is a directory; give the .rrd file" in error(capsys)
    assert file.read_text() == "keep me"


# ------------------------------------------------------------------------------------------- damaged files
DAMAGE = {
    "truncated": lambda b: b[: len(b) // 2],
    "empty": lambda b: b"",
    "random bytes": lambda b: os.urandom(len(b)),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_checkpoint_is_named_by_evaluate_record_and_expert(run_copy, tmp_path, capsys, damage):
    final = run_copy / "final.pt"
    final.write_bytes(DAMAGE[damage](final.read_bytes()))
    for argv in (
        ["evaluate", str(run_copy), "--episodes", "1"],
        ["record", str(run_copy), "--episodes", "1", "--out", str(tmp_path / "r.rrd")],
        ["train", "--task", "B", "--expert", str(run_copy), "--steps", "20", "--out", str(tmp_path / "s")],
    ):
        assert main(argv) == 2, argv
        assert f"{str(final)!r} is not a readable checkpoint: the file is truncated" in error(capsys)


def test_a_damaged_checkpoint_is_not_resumed_and_its_run_is_kept(run_copy, capsys):
    resume = run_copy / "checkpoint.pt"
    resume.write_bytes(resume.read_bytes()[:1000])
    config = (run_copy / "config.json").read_bytes()
    assert main([*TRAIN, "--out", str(run_copy)]) == 2
    assert f"{str(resume)!r} is not a readable checkpoint" in error(capsys)
    assert (run_copy / "config.json").read_bytes() == config


def test_a_checkpoint_with_other_fields_is_named(tmp_path):
    path = tmp_path / "odd.pt"
    torch.save({"format": FORMAT, "config": {}}, path)
    with pytest.raises(ValueError, match=r"odd.pt' is not a checkpoint of this version: its checkpoint"):
        DQNAgent.load(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [("{not json", "is damaged: not valid JSON"), ("[1, 2]", "holds a list, not an object")],
)
def test_a_damaged_train_config_is_named(run_copy, capsys, text, message):
    (run_copy / "config.json").write_text(text)
    for argv in ([*TRAIN, "--out", str(run_copy)], ["evaluate", str(run_copy), "--episodes", "1"]):
        assert main(argv) == 2
        err = error(capsys)
        assert "config.json" in err and message in err


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ("{", "state.json' is damaged: not valid JSON"),
        ('{"stages": []}', "state.json' is not a curriculum state: it needs a 'stages' object"),
        ('{"stages": {"A": {"done": true}}}', "state.json': stage 'A' is missing ['stage', 'mastered'"),
    ],
)
def test_a_damaged_curriculum_state_is_named(tmp_path, capsys, state, message):
    run = curriculum_dir(tmp_path / "c")
    (run / "state.json").write_text(state)
    assert main(["curriculum", "run", str(curriculum_toml(tmp_path / "c.toml")), "--out", str(run)]) == 2
    assert message in error(capsys)
    assert (run / "state.json").read_text() == state


def test_a_damaged_curriculum_config_is_named(tmp_path, capsys):
    run = curriculum_dir(tmp_path / "c")
    (run / "config.json").write_text('{"tasks": ')
    assert main(["curriculum", "run", str(curriculum_toml(tmp_path / "c.toml")), "--out", str(run)]) == 2
    assert "config.json' is damaged: not valid JSON" in error(capsys)


def test_evaluate_and_record_on_a_curriculum_directory_point_to_its_stages(tmp_path, capsys):
    run = curriculum_dir(tmp_path / "c")
    for argv in (["evaluate", str(run)], ["record", str(run), "--out", str(tmp_path / "r.rrd")]):
        assert main(argv) == 2
        assert "is a curriculum run directory, with one learner per stage" in error(capsys)


@pytest.mark.parametrize(
    ("content", "message"), [(b"", "it is empty"), (b"hello\n", "it does not start as one does")]
)
def test_replay_refuses_a_file_that_is_no_recording(tmp_path, capsys, content, message):
    path = tmp_path / "x.rrd"
    path.write_bytes(content)
    assert main(["replay", str(path)]) == 2
    assert f"is not a rerun recording (.rrd): {message}" in error(capsys)


# ---------------------------------------------------------------------------------------- resume, metrics
def test_a_partial_last_metrics_row_is_dropped_on_resume_with_one_line_ending(tmp_path):
    config = DQNConfig.cpu().replace(buffer_size=1_000, learning_starts=100, batch_size=16)
    agent = DQNAgent(task_a().observation_space, task_a().action_space, config, device="cpu")
    agent.learn(task_a(), 300, run_dir=tmp_path, progress=False)
    with open(tmp_path / "metrics.csv", "a") as f:
        f.write(f"{agent.episode},3")  # a kill in the middle of writing a row
    resumed = DQNAgent.load(tmp_path / "checkpoint.pt", env=task_a(), device="cpu")
    resumed.learn(task_a(), 600, run_dir=tmp_path, progress=False)
    raw = (tmp_path / "metrics.csv").read_bytes()
    assert b"\r" not in raw and b"None" not in raw
    rows = read_metrics(tmp_path / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == list(range(resumed.episode))
    assert all(None not in r.values() and "" not in (r["step"], r["event"]) for r in rows)


def straight_agent():
    """A DQNAgent whose greedy action is a4 and which never updates: its probes have fixed outcomes."""
    env = task_a()
    config = DQNConfig.cpu().replace(learning_starts=10**6, buffer_size=1_000)
    agent = DQNAgent(env.observation_space, env.action_space, config, device="cpu")
    with torch.no_grad():
        agent.q_net.head.advantage.weight.zero_()
        agent.q_net.head.advantage.bias.copy_(torch.eye(7)[STRAIGHT_ACTION] * 10)
    return agent


def test_a_resumed_probe_probes_at_the_steps_of_an_uninterrupted_run(tmp_path):
    every, total = 150, 900
    straight = straight_agent()
    uninterrupted = StopWhenMastered(task_a(), None, every, episodes=3, log=tmp_path / "a.csv")
    straight.learn(task_a(), total, callback=uninterrupted, progress=False)
    # Split inside an episode that crosses a multiple of `every`: its end is where the probe falls.
    at = next(step for step, _ in uninterrupted.history if step % every)
    first = straight_agent()
    probe = StopWhenMastered(task_a(), None, every, episodes=3, log=tmp_path / "b.csv")
    first.learn(task_a(), at - 1, callback=probe, progress=False)
    first.save(tmp_path / "mid.pt")
    resumed = DQNAgent.load(tmp_path / "mid.pt", env=task_a(), device="cpu")
    probe = StopWhenMastered(
        task_a(), None, every, episodes=3, log=tmp_path / "b.csv", start_step=resumed.step
    )
    resumed.learn(task_a(), total, callback=probe, progress=False)
    assert probe.history == uninterrupted.history and len(probe.history) >= 3
    assert (tmp_path / "b.csv").read_text() == (tmp_path / "a.csv").read_text()


def test_a_run_its_probe_stopped_stays_stopped_after_a_kill(tmp_path):
    log = tmp_path / "probes.csv"
    log.write_text("step,success\n150,0.5\n310,0.99\n")
    assert StopWhenMastered(task_a(), 0.98, 150, log=log, start_step=310).mastered_at == 310
    assert StopWhenMastered(task_a(), 0.995, 150, log=log, start_step=310).mastered_at is None
    assert StopWhenMastered(task_a(), 0.98, 150, log=log, start_step=400).next_check == 450


def test_intervals_stay_inside_what_the_values_can_be():
    near_one = Estimate.mean([1.0] * 9 + [0.0], lo=0.0, hi=1.0)
    assert near_one.value == pytest.approx(0.9) and near_one.hi == 1.0 and near_one.lo > 0.5
    result = evaluate(StraightPolicy(), task_a(), episodes=6, seed=0)
    assert 0.0 < result.success_rate.value < 1.0  # some goals, some collisions: an efficiency near 0 and 1
    assert 0.0 <= result.efficiency.lo <= result.efficiency.hi <= 1.0
    assert result.goal_time.lo >= 0.0


# ------------------------------------------------------------------------------------------ the learner's API
class SourceLog(gym.Wrapper):
    """Records the learner's published source of each action it takes, at the step that takes it."""

    def __init__(self, env, agent):
        super().__init__(env)
        self.agent, self.sources = agent, []

    def step(self, action):
        self.sources.append(self.agent.last_source)
        return self.env.step(action)


def test_the_learner_publishes_each_actions_source_and_replayed_steps(tmp_path):
    config = DQNConfig.cpu().replace(buffer_size=1_000, learning_starts=10**6)
    agent = DQNAgent(task_a().observation_space, task_a().action_space, config, device="cpu")
    agent.learn(task_a(), 150, progress=False)
    in_progress = len(agent._episode.actions)
    agent.save(tmp_path / "a.pt")
    resumed = DQNAgent.load(tmp_path / "a.pt", device="cpu")
    env = SourceLog(task_a(), resumed)
    resumed.learn(env, 400, progress=False)
    assert in_progress > 0 and env.sources[:in_progress] == ["replayed"] * in_progress
    chosen = env.sources[in_progress:]
    assert len(chosen) == 250 and set(chosen) <= {"explore", "exploit"}  # no expert: no transfer

    def counted(learner, source):  # finished episodes' totals plus the episode in progress
        return learner.totals[source] + learner._episode.counts[COUNTERS.index(source)]

    for source in SOURCES:
        assert chosen.count(source) == counted(resumed, source) - counted(agent, source)


def test_marine_zoo_tasks_loads_neither_torch_nor_rerun_nor_opencv():
    code = (
        "import sys\nfrom curriculum.cli import main\nmain(['tasks'])\n"
        "print(sorted(m for m in ('torch', 'rerun', 'cv2') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "2.345" in out and "DLarge" in out and out.strip().endswith("[]")  # Table 4, and no torch


def test_a_kinematics_env_runs_without_opencv_and_pixels_load_it():
    code = (
        "import sys, marine_zoo\nenv = marine_zoo.parallel_env(task='D')\nenv.reset(seed=0)\n"
        "env.step({'own_ship': 3})\nprint('cv2' in sys.modules)\n"
        "marine_zoo.parallel_env(task='D', obs_type='pixels').reset(seed=0)\nprint('cv2' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "True"]
