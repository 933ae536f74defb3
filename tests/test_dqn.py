"""DQNAgent: config validation, exact resume, run-dir files, space checks, pixels, real learning on Task A."""

import csv
import io

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

import marine_zoo  # noqa: F401  (registers the envs)
from agents import DQNAgent, DQNConfig, StopWhenMastered, evaluate
from agents.metrics_log import COLUMNS, Progress, read_metrics

TINY = DQNConfig.cpu().replace(
    buffer_size=2_000,
    batch_size=16,
    learning_starts=100,
    target_update_interval=50,
    exploration_steps=400,
    hidden_sizes=(32, 32),
)


def task_a():
    return gym.make("marine_zoo/TaskA-v0", obs_type="kinematics")


def weights(agent):
    return {k: v.clone() for k, v in agent.q_net.state_dict().items()}


# ----------------------------------------------------------------------------------------- config
def test_paper_preset_is_table_3():
    c = DQNConfig.paper()
    assert (c.buffer_size, c.batch_size, c.gamma, c.learning_rate) == (50_000, 32, 0.99, 1e-4)
    assert (c.eps_start, c.eps_end, c.exploration_steps, c.train_freq) == (1.0, 0.01, 1_000_000, 1)
    assert c.double == "target" and c.reward_scale == 1.0


def test_every_preset_name_builds_and_the_pixel_one_is_pqn_with_more_updates():
    from agents.dqn_config import PRESETS

    built = {name: DQNConfig.preset(name) for name in PRESETS}
    pixels, pqn = built["pqn-pixels"], built["pqn"]
    assert pixels.algo == "pqn" and pixels.pixel_input == "ink" and pixels.network == "mnih2013"
    assert (pixels.learning_rate, pixels.num_minibatches, pixels.exploration_steps) == (2.5e-4, 16, 150_000)
    assert pixels.replace(learning_rate=pqn.learning_rate, num_minibatches=pqn.num_minibatches,
                          exploration_steps=pqn.exploration_steps) == pqn  # fmt: skip
    with pytest.raises(ValueError, match="unknown preset 'pixels'; allowed: 'cpu', 'paper', 'batched'"):
        DQNConfig.preset("pixels")


@pytest.mark.parametrize(
    "changes, name",
    [({"gamma": 1.5}, "gamma"), ({"batch_size": 0}, "batch_size"), ({"learning_rate": -1.0}, "learning_rate"),
     ({"eps_end": 0.5, "eps_start": 0.1}, "eps_end"), ({"hidden_sizes": ()}, "hidden_sizes"),
     ({"double": "triple"}, "double"), ({"batch_size": 64, "buffer_size": 32}, "batch_size")],
)  # fmt: skip
def test_invalid_config_values_raise_naming_the_field(changes, name):
    with pytest.raises(ValueError, match=name):
        DQNConfig.from_dict(changes)


def test_unknown_config_keys_are_named():
    with pytest.raises(ValueError, match="'lr'"):
        DQNConfig.from_dict({"lr": 0.1})
    with pytest.raises(ValueError, match="unknown preset 'gpu'"):
        DQNConfig.preset("gpu")
    assert DQNConfig.from_dict(DQNConfig.cpu().to_dict()) == DQNConfig.cpu()


def test_spaces_the_learner_cannot_take_are_refused():
    with pytest.raises(ValueError, match="Discrete"):
        DQNAgent(spaces.Box(-1, 1, (3,)), spaces.Box(-1, 1, (2,)), TINY)


def test_a_soft_target_update_moves_the_target_net_by_tau():
    agent = DQNAgent(task_a().observation_space, task_a().action_space, TINY.replace(tau=0.25), device="cpu")
    with torch.no_grad():
        for p, t in zip(agent.q_net.parameters(), agent.target_net.parameters()):
            p.fill_(1.0)
            t.fill_(0.0)
    agent._update_target()
    assert all(torch.all(t == 0.25) for t in agent.target_net.parameters())
    with pytest.raises(ValueError, match="tau"):
        DQNConfig(tau=1.5)


# ----------------------------------------------------------------------------------------- resume
@pytest.mark.parametrize(
    "changes",
    [
        {"double": "target"},
        {"double": "two_networks"},
        {"n_step": 1, "mirror_augment": False},
        {"n_step": 3, "mirror_augment": True},
    ],
)
def test_n_steps_save_load_m_steps_equals_n_plus_m_straight(tmp_path, changes):
    # a constant rate: an annealed one depends on the budget, so learn(n) then learn(n + m) differs from
    # learn(n + m) by design (its resume is tested below, at one budget)
    config = TINY.replace(lr_final_fraction=1.0, **changes)
    straight = DQNAgent(task_a().observation_space, task_a().action_space, config, seed=3, device="cpu")
    rows_straight = []
    straight.learn(task_a(), 700, callback=lambda a, r: rows_straight.append(r), progress=False)

    # split a few steps into an episode past the learning start, so the replayed episode is exercised
    split = next(r["step"] for r in rows_straight if r["step"] > config.learning_starts) + 3
    first = DQNAgent(task_a().observation_space, task_a().action_space, config, seed=3, device="cpu")
    rows_split = []
    first.learn(task_a(), split, callback=lambda a, r: rows_split.append(r), progress=False)
    assert first._episode.actions, "the split should fall mid-episode"
    first.save(tmp_path / "mid.pt")
    second = DQNAgent.load(tmp_path / "mid.pt", env=task_a(), device="cpu")
    second.learn(task_a(), 700, callback=lambda a, r: rows_split.append(r), progress=False)

    assert rows_split == rows_straight
    for (k, a), b in zip(weights(straight).items(), weights(second).values()):
        assert torch.equal(a, b), k
    assert second.rng.bit_generator.state == straight.rng.bit_generator.state
    assert (second.step, second.episode, second.updates) == (
        straight.step,
        straight.episode,
        straight.updates,
    )


def test_an_annealed_learning_rate_falls_to_its_final_fraction_and_resumes_on_schedule(tmp_path):
    config = TINY.replace(lr_final_fraction=0.0, learning_rate=1e-3)
    straight = DQNAgent(task_a().observation_space, task_a().action_space, config, seed=3, device="cpu")
    straight.learn(task_a(), 700, progress=False)
    # the last update came at step 700 - (700 % train_freq): its rate is 1e-3 x (1 - step / 700)
    last = 700 - 700 % config.train_freq
    assert straight.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * (1 - last / 700))
    # killed at an episode's end past step 300 of the same 700-step budget, then resumed
    first = DQNAgent(task_a().observation_space, task_a().action_space, config, seed=3, device="cpu")
    first.learn(task_a(), 700, callback=lambda agent, row: row["step"] < 300, progress=False)
    assert 300 <= first.step < 700
    first.save(tmp_path / "mid.pt")
    second = DQNAgent.load(tmp_path / "mid.pt", env=task_a(), device="cpu")
    second.learn(task_a(), 700, progress=False)
    for (k, a), b in zip(weights(straight).items(), weights(second).values()):
        assert torch.equal(a, b), k
    with pytest.raises(ValueError, match="lr_final_fraction"):
        DQNConfig(lr_final_fraction=1.5)


def test_total_steps_is_a_target_so_rerunning_does_nothing_more():
    agent = DQNAgent(task_a().observation_space, task_a().action_space, TINY, device="cpu")
    agent.learn(task_a(), 200, progress=False)
    before = weights(agent)
    agent.learn(task_a(), 200, progress=False)
    assert agent.step == 200 and all(torch.equal(before[k], v) for k, v in weights(agent).items())


def test_a_killed_run_resumes_from_its_checkpoint_without_counting_an_episode_twice(tmp_path):
    agent = DQNAgent(task_a().observation_space, task_a().action_space, TINY, device="cpu")
    agent.learn(task_a(), 600, run_dir=tmp_path, progress=False, checkpoint_every=300)
    rows = read_metrics(tmp_path / "metrics.csv")
    assert list(rows[0]) == list(COLUMNS) and len(rows) == agent.episode
    # simulate a kill after step 600: rows written past the checkpoint, checkpoint still at 600
    with open(tmp_path / "metrics.csv", "a", newline="") as f:
        csv.DictWriter(f, COLUMNS).writerow({**rows[-1], "episode": agent.episode, "step": 650})
    resumed = DQNAgent.load(tmp_path / "checkpoint.pt", env=task_a(), device="cpu")
    resumed.learn(task_a(), 900, run_dir=tmp_path, progress=False)
    episodes = [int(r["episode"]) for r in read_metrics(tmp_path / "metrics.csv")]
    assert episodes == list(range(resumed.episode))
    steps = [int(r["step"]) for r in read_metrics(tmp_path / "metrics.csv")]
    assert steps == sorted(steps) and steps[-1] <= 900


def test_loading_against_an_env_with_other_spaces_says_which(tmp_path):
    agent = DQNAgent(task_a().observation_space, task_a().action_space, TINY, device="cpu")
    agent.save(tmp_path / "a.pt")
    with pytest.raises(ValueError, match="observation space shape differs"):
        DQNAgent.load(tmp_path / "a.pt", env=gym.make("CartPole-v1"))
    with pytest.raises(ValueError, match="observation space"):
        agent.learn(gym.make("CartPole-v1"), 10, progress=False)
    with pytest.raises(FileNotFoundError):
        DQNAgent.load(tmp_path / "missing.pt")


# ------------------------------------------------------------------------------------ pixels, bar
class Blobs(gym.Env):
    """A tiny image env of our own: a bright blob on the left or right; the right action earns 1."""

    observation_space = spaces.Box(0, 255, (4, 36, 36), np.uint8)
    action_space = spaces.Discrete(2)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._draw(), {}

    def _draw(self):
        self.side = int(self.np_random.integers(2))
        img = np.zeros((4, 36, 36), np.uint8)
        img[:, 10:26, (2, 20)[self.side] : (2, 20)[self.side] + 14] = 255
        return img

    def step(self, action):
        reward = float(action == self.side)
        self.t += 1
        return self._draw(), reward, False, self.t >= 8, {}


def test_pixel_learner_trains_saves_and_loads(tmp_path):
    config = TINY.replace(learning_starts=32, batch_size=8, buffer_size=200)
    agent = DQNAgent(Blobs.observation_space, Blobs.action_space, config, device="cpu")
    agent.learn(Blobs(), 80, progress=False)
    assert type(agent.replay).__name__ == "FrameReplay" and agent.updates > 0
    agent.save(tmp_path / "p.pt")
    loaded = DQNAgent.load(tmp_path / "p.pt", env=Blobs())
    obs, _ = Blobs().reset(seed=0)
    assert loaded.predict(obs) == agent.predict(obs) and isinstance(agent.predict(obs), int)


def test_progress_line_shows_steps_per_second_and_eta():
    out = io.StringIO()
    bar = Progress(0, 1000, enabled=True, stream=out)
    bar.update(250, 7, [1, 0, 1, 1], force=True)
    line = out.getvalue()
    assert "250/1,000" in line and "steps/s" in line and "ETA" in line and "ep 7" in line and "75%" in line


def test_callback_returning_false_stops_after_that_episode():
    agent = DQNAgent(task_a().observation_space, task_a().action_space, TINY, device="cpu")
    rows = []
    agent.learn(task_a(), 5_000, callback=lambda a, r: rows.append(r) or len(rows) < 3, progress=False)
    assert len(rows) == 3 and agent.step == rows[-1]["step"]


# ---------------------------------------------------------------------------------------- learning
def test_a_few_seconds_of_training_on_task_a_improve_the_return():
    env = task_a()
    # The cpu preset with the quicker, less steady settings of an earlier tuning round (docs/agents.md):
    # it learns within seconds, which is what this test can afford.
    quick = DQNConfig.cpu().replace(
        buffer_size=50_000, batch_size=64, learning_rate=5e-4, target_update_interval=1_000, max_grad_norm=10
    )
    agent = DQNAgent(env.observation_space, env.action_space, quick, seed=0, device="cpu")
    rows = []
    agent.learn(env, 12_000, callback=lambda a, r: rows.append(r), progress=False)
    early = np.mean([r["return"] for r in rows[:50]])
    late = np.mean([r["return"] for r in rows[-50:]])
    assert late > early + 50, (early, late)


#: DESIGN's learning numbers: (budget, success over seeds 0..499) per task, from scratch, no early stop
LEARNING_TARGETS = {"A": (60_000, 0.98), "B": (60_000, 0.97), "C": (200_000, 0.93), "D": (300_000, 0.90)}


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("task", list(LEARNING_TARGETS))
def test_cpu_preset_learns_each_task_from_scratch_without_collapse(task, seed):
    """The cpu preset, trained its whole budget (no stop at mastery), greedy on seeds 0..499; its final
    policy within 0.03 of its best probe (200 episodes on seeds 10000.. every 25,000 steps). Minutes per
    case: benchmarks/learning.py measures the same (docs/agents.md)."""
    steps, target = LEARNING_TARGETS[task]
    env = gym.make(f"marine_zoo/Task{task}-v0")
    agent = DQNAgent(env.observation_space, env.action_space, DQNConfig.cpu(), seed=seed, device="cpu")
    probe = StopWhenMastered(gym.make(f"marine_zoo/Task{task}-v0"), threshold=None, every=25_000)
    agent.learn(env, steps, callback=probe, progress=False)
    probe.final(agent)
    result = evaluate(agent, env, episodes=500, seed=0)
    assert result.success_rate.value >= target, (result.success_rate, probe.history)
    assert probe.collapse <= 0.03, probe.history


def test_the_own_ship_pixel_env_stores_each_frame_once():
    env = gym.make("marine_zoo/TaskA-v0", obs_type="pixels")
    config = DQNConfig.paper().replace(buffer_size=1_000, learning_starts=10**6)
    agent = DQNAgent(env.observation_space, env.action_space, config, device="cpu")
    agent.learn(env, 300, progress=False)
    episodes_started = agent.episode + 1
    assert agent.replay.n_frames == 300 + 4 * episodes_started  # one new frame a step, 4 per reset
    b = agent.replay.sample(config.batch_size, np.random.default_rng(0))
    assert b.obs.shape == (32, 4, 84, 84) and np.array_equal(b.obs[:, 1:], b.next_obs[:, :-1])
