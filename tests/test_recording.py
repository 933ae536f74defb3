"""Rerun recordings, read back with RrdReader: what a viewer would show. Every file passes `rrd verify`."""

import math
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from rerun.chunk import RrdReader

import marine_zoo
from agents import DQNAgent, DQNConfig, StraightPolicy, TransferConfig
from agents.dqn import SOURCES
from agents.metrics_log import read_metrics
from agents.training_recording import RunRecorder, TrainingRecorder
from curriculum.cli import main
from marine_zoo import OwnShipEnv
from marine_zoo.recording.env_wrappers import RecordEpisodes, RecordParallelEpisodes, record_episodes
from marine_zoo.recording.layout import blueprint, observation_kind
from marine_zoo.recording.reader import read_text_events
from marine_zoo.recording.writer import Recording
from marine_zoo.rendering import RGB_PALETTE

RERUN = Path(sys.executable).parent / "rerun"
SCENE = ["/world/boundary", "/world/goal", "/world/obstacles", "/world/ships", "/world/headings",
         "/world/trails"]  # fmt: skip


@pytest.fixture(autouse=True)
def rerun_home(tmp_path_factory, monkeypatch):
    """The rerun binary writes analytics files under HOME on its first run: keep them out of the real one."""
    monkeypatch.setenv("HOME", str(tmp_path_factory.mktemp("home")))


def verify(path) -> None:
    result = subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def rows(path, entity: str, component: str, timeline: str = "step") -> list[dict]:
    """The rows of one entity that hold ``component``, joined across chunks, ordered by ``timeline``.

    A viewer joins an entity's components latest-at, so a component logged once (a ship's radius) is
    shown with every later row of the others (its positions)."""
    out = []
    for chunk in RrdReader(Path(path)).stream().to_chunks():
        if chunk.entity_path == entity:
            table = chunk.to_record_batch().to_pydict()
            out += [{k: v[i] for k, v in table.items()} for i in range(chunk.num_rows)]
    return sorted((r for r in out if r.get(component) is not None), key=lambda r: r.get(timeline, 0))


def rgba(rgb) -> int:
    """A colour as rerun stores it: 0xRRGGBBAA."""
    r, g, b = rgb
    return r << 24 | g << 16 | b << 8 | 0xFF


def entities(path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(Path(path)).stream().to_chunks()}


def record_straight(path, obs_type="kinematics", episodes=1, task="D"):
    """Record StraightPolicy's episodes; return the env, the own ship's position after the reset and each
    step (per episode), every step's info and the last observation."""
    env = OwnShipEnv(task=task, obs_type=obs_type)
    positions, infos = [], []
    with Recording(path, blueprint(observation_kind(env.par.obs_type))) as rec:
        wrapped = RecordEpisodes(env, rec)
        for seed in range(episodes):
            wrapped.reset(seed=seed)
            positions.append([(env.par.world.ships[0].x, env.par.world.ships[0].y)])
            done = False
            while not done:
                obs, _, terminated, truncated, info = wrapped.step(StraightPolicy().predict(None))
                positions[-1].append((env.par.world.ships[0].x, env.par.world.ships[0].y))
                infos.append(info)
                done = terminated or truncated
    return env, positions, infos, obs


def test_an_episode_is_one_scene_row_per_step_with_the_envs_positions(tmp_path):
    path = tmp_path / "d.rrd"
    env, positions, infos, last_obs = record_straight(path, episodes=2)
    verify(path)
    assert set(SCENE) | {"/world", "/obs/vector", "/agent/action", "/agent/source", "/reward/total",
                         "/event"} <= entities(path)  # fmt: skip
    ships = rows(path, "/world/ships", "Points2D:positions")
    assert len(ships) == sum(len(p) for p in positions)  # the start plus one row per step, per episode
    assert [r["step"] for r in ships] == list(range(len(ships)))  # episodes follow each other on `step`
    logged_own = [tuple(r["Points2D:positions"][0]) for r in ships]
    expected = [p for episode in positions for p in episode]
    np.testing.assert_allclose(logged_own, expected, rtol=1e-6)  # float32 in the file
    assert [r["episode"] for r in ships] == [e for e, p in enumerate(positions) for _ in p]
    # Task D: the own ship and two target ships, each with a heading arrow of its own.
    assert all(len(r["Points2D:positions"]) == 3 for r in ships)
    sizes = rows(path, "/world/ships", "Points2D:radii")  # logged once per episode, shown with every step
    assert [r["Points2D:radii"] for r in sizes] == [[10.0, 10.0, 10.0]] * 2
    assert sizes[0]["Points2D:labels"] == ["own_ship", "target_0", "target_1"]
    colours = rows(path, "/world/ships", "Points2D:colors")  # green own ship, red targets, all episode
    green, red = (rgba(RGB_PALETTE[role]) for role in ("ego", "other"))
    assert [r["Points2D:colors"] for r in colours] == [[green, red, red]] * 2
    # Each env step's action sits on the scene row it led to (not on the episodes' start rows).
    starts = {ships[0]["step"], ships[len(positions[0])]["step"]}
    actions = rows(path, "/agent/action", "Scalars:scalars")
    assert [r["step"] for r in actions] == [r["step"] for r in ships if r["step"] not in starts]
    assert {r["Scalars:scalars"][0] for r in actions} == {3.0}
    observed = rows(path, "/obs/vector", "Scalars:scalars")  # the kinematics vector, one series per value
    assert [r["step"] for r in observed] == [r["step"] for r in ships]
    np.testing.assert_array_equal(observed[-1]["Scalars:scalars"], last_obs)
    assert all(len(r["Arrows2D:vectors"]) == 3 for r in rows(path, "/world/headings", "Arrows2D:vectors"))
    ends = read_text_events(path, "/event")
    assert len(ends) == 2 and ends[0][1].startswith(f"episode 0: {infos[len(positions[0]) - 2]['event']}")
    sources = [r["TextLog:text"][0] for r in rows(path, "/agent/source", "TextLog:text")]
    assert sources == ["exploit"] * len(infos)
    for name in {name for info in infos for name in info["reward_components"]}:
        logged = [r["Scalars:scalars"][0] for r in rows(path, f"/reward/{name}", "Scalars:scalars")]
        assert logged == [i["reward_components"][name] for i in infos if name in i["reward_components"]]


def test_the_trail_holds_the_path_so_far(tmp_path):
    path = tmp_path / "a.rrd"
    _, positions, _, _ = record_straight(path, task="A")
    last = rows(path, "/world/trails", "LineStrips2D:strips")[-1]
    np.testing.assert_allclose(last["LineStrips2D:strips"][0], positions[0], rtol=1e-6)


def test_pixels_are_logged_as_the_newest_frame(tmp_path):
    path = tmp_path / "p.rrd"
    _, positions, _, obs = record_straight(path, obs_type="pixels", task="A")
    verify(path)
    images = rows(path, "/obs/image", "Image:buffer")
    assert len(images) == len(positions[0])
    assert "/obs/vector" not in entities(path) and "/obs/rays" not in entities(path)
    assert obs.shape == (4, 84, 84)  # the wrapper stacks frames; the newest is logged
    stored = np.frombuffer(bytes(images[-1]["Image:buffer"][0]), dtype=np.uint8)
    np.testing.assert_array_equal(stored, obs[-1].ravel())


def test_lidar_is_logged_as_rays_from_the_own_ship(tmp_path):
    path = tmp_path / "l.rrd"
    env, positions, _, obs = record_straight(path, obs_type="lidar", task="B")
    verify(path)
    sensor, own = env.par.obs_type, env.par.world.ships[0]
    strips = rows(path, "/obs/rays", "LineStrips2D:strips")
    assert len(strips) == len(positions[0])
    last = np.array(strips[-1]["LineStrips2D:strips"])  # (rays, 2 points, xy)
    assert last.shape == (sensor.n_rays, 2, 2)
    np.testing.assert_allclose(last[:, 0], [(own.x, own.y)] * sensor.n_rays, rtol=1e-6)
    length = np.linalg.norm(last[:, 1] - last[:, 0], axis=1)
    expected = np.minimum(sensor.ranges(env.par.world, own), sensor.max_range)
    np.testing.assert_allclose(length, expected, rtol=1e-4, atol=1e-3)
    ray0 = last[0, 1] - last[0, 0]  # ray 0 points along the heading
    assert math.isclose(math.atan2(ray0[1], ray0[0]) % (2 * math.pi), own.heading, abs_tol=1e-4)


def test_the_parallel_env_records_its_learning_targets_too(tmp_path):
    path = tmp_path / "par.rrd"
    env = marine_zoo.parallel_env(task="D", learning_targets=1)
    with Recording(path) as rec:
        wrapped = RecordParallelEpisodes(env, rec)
        wrapped.reset(seed=4)
        positions, steps = [[(s.x, s.y) for s in env.world.ships]], 0
        while wrapped.agents:
            wrapped.step({agent: 3 for agent in wrapped.agents})
            positions.append([(s.x, s.y) for s in env.world.ships])
            steps += 1
    verify(path)
    ships = rows(path, "/world/ships", "Points2D:positions")
    np.testing.assert_allclose([r["Points2D:positions"] for r in ships], positions, rtol=1e-6)
    assert len(rows(path, "/agent/action", "Scalars:scalars")) == steps
    assert len(read_text_events(path, "/event")) == 1
    with Recording(tmp_path / "x.rrd") as rec, pytest.raises(ValueError, match="marine_zoo ParallelEnv"):
        RecordParallelEpisodes(OwnShipEnv(task="A"), rec)


def test_only_every_nth_episode_is_recorded(tmp_path):
    path = tmp_path / "n.rrd"
    env = OwnShipEnv(task="D")
    with Recording(path) as rec:
        wrapped = RecordEpisodes(env, rec, every=2, first_episode=3)
        events = record_episodes(StraightPolicy(), wrapped, episodes=4, seed=0)
    ends = read_text_events(path, "/event")
    assert [text.split(":")[0] for _, text, _ in ends] == ["episode 4", "episode 6"]
    assert [text.split(": ")[1].split(" ")[0] for _, text, _ in ends] == [events[1], events[3]]


def test_an_episode_cut_short_keeps_its_steps(tmp_path):
    path = tmp_path / "cut.rrd"
    env = OwnShipEnv(task="A")
    with Recording(path) as rec:
        wrapped = RecordEpisodes(env, rec)
        for seed in (0, 1):  # reset again before the first episode ended, then close mid-episode
            wrapped.reset(seed=seed)
            for _ in range(5):
                wrapped.step(3)
    verify(path)
    actions = rows(path, "/agent/action", "Scalars:scalars")
    assert [r["episode"] for r in actions] == [0] * 5 + [1] * 5
    assert read_text_events(path, "/event") == []


def tiny_agent(env):
    config = DQNConfig.cpu().replace(learning_starts=50, buffer_size=1000, batch_size=16, hidden_sizes=(32,))
    return DQNAgent(env.observation_space, env.action_space, config, seed=0, device="cpu")


def test_training_recording_has_one_row_per_episode_and_the_stage_events(tmp_path):
    torch.set_num_threads(1)
    env = OwnShipEnv(task="A")
    agent = tiny_agent(env)
    seen = []
    with RunRecorder(tmp_path, env, episode_every=2) as recorder:
        recorder.stage("stage 0: A from scratch", step_offset=1000)
        recorder.event("evaluation", "expert: none")

        def callback(agent, row):
            seen.append(row)
            recorder.callback(agent, row)

        agent.learn(recorder.training_env(env, agent), total_steps=400, callback=callback, progress=False)
        recorder.record_evaluation(agent, OwnShipEnv(task="A"), seed=7, label="evaluation A")
        recorder.event("evaluation", "A: success 0.00")
        recorder.event("promotion", "A mastered")
    path = tmp_path / "recording.rrd"
    verify(path)
    returns = rows(path, "/train/return", "Scalars:scalars", "global_step")
    assert len(returns) == len(seen) == agent.episode
    assert [r["global_step"] for r in returns] == [1000 + row["step"] for row in seen]
    assert [r["Scalars:scalars"][0] for r in returns] == pytest.approx([row["return"] for row in seen])
    for name in ("length", "success", "success_rate", "epsilon", "p1", "steps_per_s"):
        assert len(rows(path, f"/train/{name}", "Scalars:scalars")) == len(seen), name
    assert len(rows(path, "/train/loss", "Scalars:scalars")) == sum(row["loss"] != "" for row in seen)
    curriculum = read_text_events(path, "/curriculum", timeline="global_step")
    assert [(e, t, times) for e, t, times in curriculum] == [
        ("/curriculum/stage", "stage 0: A from scratch", {"global_step": 1000}),
        ("/curriculum/evaluation", "expert: none", {"global_step": 1000}),
        ("/curriculum/evaluation", "A: success 0.00", {"global_step": 1400}),  # where training stopped
        ("/curriculum/promotion", "A mastered", {"global_step": 1400}),
    ]
    ends = [text for _, text, _ in read_text_events(path, "/event")]
    recorded = [f"training episode {i}:" for i in range(0, len(seen), 2)]
    assert [t.split(" ", 3)[:3] for t in ends] == [r.split(" ") for r in recorded] + [
        ["evaluation", "A", "episode"]
    ]
    # A recorded training episode's sources are the learner's (epsilon starts at 1: mostly explore).
    sources = {r["TextLog:text"][0] for r in rows(path, "/agent/source", "TextLog:text")}
    assert sources <= set(SOURCES) and "explore" in sources


def test_a_recorded_training_episode_logs_each_actions_source(tmp_path):
    torch.set_num_threads(1)
    env = OwnShipEnv(task="A")
    tiny_agent(env).save(tmp_path / "expert.pt", include_replay=False)
    transfer = TransferConfig(path=3, expert=str(tmp_path / "expert.pt"), beta0=0.5, t_trans=300, t_expl=300)
    config = tiny_agent(env).config
    student = DQNAgent(
        env.observation_space, env.action_space, config, seed=0, device="cpu", transfer=transfer
    )
    seen = []
    with RunRecorder(tmp_path, env, episode_every=1) as recorder:

        def callback(agent, row):
            seen.append(row)
            recorder.callback(agent, row)

        student.learn(recorder.training_env(env, student), total_steps=300, callback=callback, progress=False)
    logged = rows(tmp_path / "recording.rrd", "/agent/source", "TextLog:text")
    for row in seen:  # per finished episode, the logged sources count what the learner counted
        sources = [r["TextLog:text"][0] for r in logged if r["episode"] == row["episode"]]
        assert [sources.count(s) for s in SOURCES] == [row["n_transfer"], row["n_explore"], row["n_exploit"]]
    assert len(seen) >= 2 and all(sum(row[f"n_{s}"] for row in seen) > 0 for s in SOURCES)


def test_a_resumed_run_adds_to_its_recording(tmp_path):
    env = OwnShipEnv(task="A")
    for text in ("first", "second"):
        with RunRecorder(tmp_path, env) as recorder:
            recorder.record_evaluation(StraightPolicy(), env, seed=0)
            recorder.stage(text)
    path = tmp_path / "recording.rrd"
    verify(path)
    assert [t for _, t, _ in read_text_events(path, "/curriculum")] == ["first", "second"]
    ships = rows(path, "/world/ships", "Points2D:positions")
    assert [r["step"] for r in ships] == list(range(len(ships)))  # the second run's rows come after


def test_a_killed_runs_recording_is_carried_over(tmp_path):
    env = OwnShipEnv(task="A")
    live = Recording(tmp_path / "live.rrd")
    record_episodes(StraightPolicy(), RecordEpisodes(env, live), episodes=1)
    live.stream.flush()
    killed = tmp_path / "recording.rrd"
    shutil.copy(live.path, killed)  # what a killed run leaves: its messages so far, no footer
    live.close()
    with Recording(killed, keep_existing=True) as rec:
        record_episodes(StraightPolicy(), RecordEpisodes(env, rec, first_episode=1), episodes=1)
    verify(killed)
    assert [t.split(":")[0] for _, t, _ in read_text_events(killed, "/event")] == ["episode 0", "episode 1"]


def test_an_unreadable_recording_is_not_overwritten(tmp_path):
    path = tmp_path / "recording.rrd"
    path.write_bytes(b"not a recording")
    with pytest.raises(ValueError, match="unreadable"):
        Recording(path, keep_existing=True)
    assert path.read_bytes() == b"not a recording"


def test_bad_arguments_name_the_value(tmp_path):
    env = OwnShipEnv(task="A")
    with Recording(tmp_path / "x.rrd") as rec:
        with pytest.raises(ValueError, match="every must be an int >= 1, got 0"):
            RecordEpisodes(env, rec, every=0)
        with pytest.raises(ValueError, match="marine_zoo Gymnasium env"):
            RecordEpisodes(gym.make("CartPole-v1"), rec)
        with pytest.raises(ValueError, match="unknown event kind 'stages'; allowed: 'stage'"):
            TrainingRecorder(rec).event("stages", "x")
    with pytest.raises(ValueError, match="marine_zoo Gymnasium env"):
        RunRecorder(tmp_path, gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="unknown obs_kind 'rgb'"):
        blueprint("rgb")


def test_record_and_replay_commands(tmp_path, monkeypatch, capsys):
    out = tmp_path / "d.rrd"
    assert main(["record", "--policy", "straight", "--task", "D", "--episodes", "2", "--out", str(out)]) == 0
    verify(out)
    assert len(read_text_events(out, "/event")) == 2
    assert len(RrdReader(out).blueprints()) == 1  # the layout the viewer opens with
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["replay", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "no display" in printed and "verify passed" in printed and "episodes recorded: 2" in printed


def test_record_from_a_checkpoint(tmp_path):
    env = OwnShipEnv(task="A")
    agent = tiny_agent(env)
    agent.save(tmp_path / "a.pt", include_replay=False)
    out = tmp_path / "a.rrd"
    assert main(["record", str(tmp_path / "a.pt"), "--task", "A", "--episodes", "1", "--out", str(out)]) == 0
    verify(out)
    # a checkpoint that does not fit the env is refused with the mismatch named
    assert main(["record", str(tmp_path / "a.pt"), "--obs", "lidar", "--out", str(out)]) == 2


def test_record_takes_the_observation_from_a_run_directory(tmp_path):
    run = tmp_path / "run"
    assert main(["train", "--task", "A", "--obs", "lidar", "--steps", "60", "--out", str(run)]) == 0
    out = tmp_path / "l.rrd"
    assert main(["record", str(run), "--task", "B", "--episodes", "1", "--out", str(out)]) == 0
    assert "/obs/rays" in entities(out)


def test_record_needs_exactly_one_policy(tmp_path, capsys):
    assert main(["record", "--out", str(tmp_path / "x.rrd")]) == 2
    assert "give either a CHECKPOINT or --policy" in capsys.readouterr().err


def test_train_command_with_rerun_records_curves_and_an_evaluation_episode(tmp_path):
    out = tmp_path / "a"
    argv = ["train", "--task", "A", "--steps", "300", "--out", str(out), "--rerun", "--no-progress"]
    assert main([*argv, "--set", "learning_starts=100"]) == 0
    path = out / "recording.rrd"
    verify(path)
    episodes = len(read_metrics(out / "metrics.csv"))
    assert len(rows(path, "/train/return", "Scalars:scalars", "global_step")) == episodes
    ends = [text for _, text, _ in read_text_events(path, "/event")]
    assert ends[-1].startswith("evaluation A episode 0: ")
