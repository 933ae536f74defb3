"""Belief-based transfer: frozen expert, copy expert, consult expert draws (chi-square), paths, accounting."""

import gymnasium as gym
import numpy as np
import pytest
import torch
from scipy.stats import chisquare

import marine_zoo  # noqa: F401  (registers the envs)
from agents import DQNAgent, DQNConfig, Expert, TransferConfig
from agents.dqn import COUNTERS, EXPLOIT, EXPLORE, TRANSFER
from agents.metrics_log import read_metrics

CONFIG = DQNConfig.cpu().replace(
    buffer_size=2_000, batch_size=16, learning_starts=100, target_update_interval=50, exploration_steps=400,
    hidden_sizes=(16, 16),
)  # fmt: skip


def env(task="A"):
    return gym.make(f"marine_zoo/Task{task}-v0", obs_type="kinematics")


@pytest.fixture(scope="module")
def expert_file(tmp_path_factory):
    """An expert checkpoint: a (briefly) trained Task A agent. Transfer mechanics need no good expert."""
    path = tmp_path_factory.mktemp("expert") / "final.pt"
    agent = DQNAgent(env().observation_space, env().action_space, CONFIG, seed=7, device="cpu")
    agent.learn(env(), 300, progress=False)
    agent.save(path, include_replay=False)
    return path


def student(expert_file, task="B", **transfer):
    e = env(task)
    t = TransferConfig(
        expert=str(expert_file), **{"path": 3, "beta0": 0.9, "t_trans": 300, "t_expl": 600, **transfer}
    )
    return DQNAgent(e.observation_space, e.action_space, CONFIG, seed=1, device="cpu", transfer=t), e


def q_values(net, obs):
    with torch.no_grad():
        return net(torch.as_tensor(obs)[None])


def test_the_expert_is_frozen_and_unchanged_by_a_students_run(expert_file, tmp_path):
    before = torch.load(expert_file, weights_only=True)["q_net"]
    s, e = student(expert_file)
    expert_weights = {k: v.clone() for k, v in s.expert.nets[0].state_dict().items()}
    assert not any(p.requires_grad for p in s.expert.nets[0].parameters()) and not s.expert.nets[0].training
    s.learn(e, 500, run_dir=tmp_path, progress=False)
    assert s.updates > 0
    for k, v in s.expert.nets[0].state_dict().items():
        assert torch.equal(v, expert_weights[k]) and torch.equal(v, before[k]), k
    assert not any(p.requires_grad for p in s.expert.nets[0].parameters()) and not s.expert.nets[0].training


def test_copy_all_layers_reproduces_the_experts_q_values(expert_file):
    s, e = student(expert_file, path=2)
    expert = Expert.load(expert_file)
    obs, _ = e.reset(seed=0)
    assert torch.equal(q_values(s.q_net, obs), q_values(expert.nets[0], obs))
    assert torch.equal(q_values(s.target_net, obs), q_values(expert.nets[0], obs))
    assert s.schedule.beta0 == 0  # L-Path2 never consults the expert
    assert len(s.optimizer.state) == 0  # a fresh optimiser


def test_copy_first_n_layers_matches_those_and_not_the_rest(expert_file):
    s, _ = student(expert_file, path=2, copy_layers=2)
    expert = Expert.load(expert_file)
    same = [
        all(torch.equal(a, b) for a, b in zip(x.parameters(), y.parameters()))
        for x, y in zip(s.q_net.layers(), expert.nets[0].layers())
    ]
    assert same == [True, True, False]


def test_an_expert_for_other_spaces_is_refused_clearly(tmp_path):
    cart = gym.make("CartPole-v1")
    DQNAgent(cart.observation_space, cart.action_space, CONFIG, device="cpu").save(tmp_path / "cart.pt")
    with pytest.raises(ValueError, match="does not fit the student's env: observation space shape differs"):
        student(tmp_path / "cart.pt")


def test_an_expert_with_another_network_shape_is_refused(expert_file):
    e = env("B")
    transfer = TransferConfig(path=2, expert=str(expert_file))
    with pytest.raises(ValueError, match="hidden_sizes"):
        DQNAgent(e.observation_space, e.action_space, CONFIG.replace(hidden_sizes=(8,)), transfer=transfer)


@pytest.mark.parametrize(
    "kwargs, message",
    [({"path": 4}, "path must be one of"), ({"path": 2}, "give TransferConfig.expert"),
     ({"path": 1, "expert": "x.pt"}, "takes no expert"),
     ({"path": 3, "expert": "x", "copy_layers": 0}, "copy_layers"),
     ({"path": 3, "expert": "x", "t_trans": 10, "t_expl": 5}, "t_expl >= t_trans"),
     ({"path": 3, "expert": "x", "beta0": 1.5}, "beta0")],
)  # fmt: skip
def test_invalid_transfer_configs_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TransferConfig(**kwargs)


def test_seeded_action_sources_match_p1_p2_p3(expert_file):
    """100,000 draws of the learner's own action selection at four steps; chi-square, fixed seed."""
    s, e = student(expert_file, beta0=0.6, t_trans=1000, t_expl=2000)
    obs, _ = e.reset(seed=0)
    for t in (0, 300, 900, 1500):
        p = np.array(s.schedule.probabilities(t))
        counts = [0] * len(COUNTERS)
        for _ in range(25_000):
            s._select(obs, p[0], p[1], counts)
        observed = np.array([counts[TRANSFER], counts[EXPLORE], counts[EXPLOIT]])
        keep = p > 0  # after T_trans there is no transfer cell
        assert observed[~keep].sum() == 0
        result = chisquare(observed[keep], 25_000 * p[keep] / p[keep].sum())
        assert result.pvalue > 1e-3, (t, observed, p)


def test_action_sources_are_counted_per_episode_and_in_total(expert_file, tmp_path):
    s, e = student(expert_file)
    s.learn(e, 800, run_dir=tmp_path, progress=False)
    rows = read_metrics(tmp_path / "metrics.csv")
    for r in rows:
        assert int(r["n_transfer"]) + int(r["n_explore"]) + int(r["n_exploit"]) == int(r["length"])
        assert 0 <= int(r["n_disagree"]) <= int(r["length"])
    assert int(rows[0]["n_transfer"]) > 0  # early on the expert is consulted often (p1 near 0.9)
    assert all(int(r["n_transfer"]) == 0 for r in rows if int(r["step"]) - int(r["length"]) >= 300)
    assert sum(s.totals[k] for k in ("transfer", "explore", "exploit")) == sum(int(r["length"]) for r in rows)
    assert s.totals["transfer"] == sum(int(r["n_transfer"]) for r in rows)


def test_a_student_resumes_without_the_experts_file(expert_file, tmp_path):
    copy = tmp_path / "expert.pt"
    copy.write_bytes(expert_file.read_bytes())
    s, e = student(copy)
    s.learn(e, 200, progress=False)
    s.save(tmp_path / "student.pt")
    copy.unlink()
    resumed = DQNAgent.load(tmp_path / "student.pt", env=env("B"), device="cpu")
    assert resumed.expert is not None and resumed.schedule == s.schedule
    resumed.learn(env("B"), 400, progress=False)
    assert resumed.totals["transfer"] > s.totals["transfer"]


def test_a_batched_worlds_snapshot_is_its_single_env_twins():
    """World i of a batched env seeded s is the single env seeded s + i (tests/test_vector.py); its
    snapshot, what the planner reads, is that env's snapshot to the bit, and so is the planner's action."""
    from agents import PlannerPolicy
    from marine_zoo.vector import vector_env

    envs = vector_env("D", 4)
    envs.reset(seed=7)
    singles = [marine_zoo.parallel_env(task="D") for _ in range(4)]
    for i, single in enumerate(singles):
        single.reset(seed=7 + i)
    planner = PlannerPolicy(envs)
    live = [True] * 4
    while any(live):  # the planner sails each world to its end
        running = np.flatnonzero(live)
        expected = [PlannerPolicy(singles[i]).predict() for i in running]
        np.testing.assert_array_equal(planner.predict_worlds(running), expected)
        for i in running:
            assert envs.snapshot(i) == singles[i].snapshot()
        actions = np.full(4, 3)
        actions[running] = expected
        *_, terms, truncs, _ = envs.step(actions)
        for i, single in enumerate(singles):
            if live[i]:
                single.step({"own_ship": int(actions[i])})
                live[i] = not (terms[i] or truncs[i])
    with pytest.raises(ValueError, match=r"world index must be an int in 0..3, got 4"):
        envs.snapshot(4)
    with pytest.raises(ValueError, match=r"without COLREG memory .* got agent='own_ship', colreg=True"):
        PlannerPolicy(envs, colreg=True)


@pytest.mark.parametrize("preset", ["pqn", "batched"])
def test_the_planner_is_consulted_on_batched_worlds(preset, tmp_path):
    """PQN and the replay DQN on a batched env consult the planner through Eq. 11: it steers the worlds
    whose draw picks it, and only those are counted for disagreement; a rerun resumes with it."""
    from marine_zoo.vector import vector_env

    envs = vector_env("D", 8, autoreset_mode="same_step")
    config = DQNConfig.preset(preset).replace(num_envs=8, learning_starts=64, batch_size=32, buffer_size=2000)
    t = TransferConfig(path=3, expert="planner", beta0=1.0, t_trans=100_000, t_expl=100_000)
    agent = DQNAgent(envs.single_observation_space, envs.single_action_space, config, seed=0, transfer=t)
    rows = []
    agent.learn(envs, 800, run_dir=tmp_path, callback=lambda a, row: rows.append(row), progress=False)
    assert rows and all(r["event"] == "goal" for r in rows[:4])  # p1 about 1: the planner sails them home
    steps = sum(r["length"] for r in rows)
    assert sum(r["n_transfer"] for r in rows) >= 0.95 * steps
    assert sum(r["n_disagree"] for r in rows) <= sum(r["n_transfer"] for r in rows)
    again = DQNAgent.load(tmp_path / "checkpoint.pt")
    assert again.expert.source == "planner"
    again.learn(envs, 1_600, run_dir=tmp_path, progress=False)
    assert again.step >= 1_600


def test_the_planner_is_a_consult_only_expert(tmp_path):
    e = env("D")
    t = TransferConfig(path=3, expert="planner", beta0=1.0, t_trans=10_000, t_expl=10_000)
    agent = DQNAgent(e.observation_space, e.action_space, CONFIG, seed=1, device="cpu", transfer=t)
    rows = []
    agent.learn(e, 150, callback=lambda a, row: rows.append(row), progress=False)
    # p1 is about 0.99: the planner steered almost every step, and its episodes reach the goal
    assert len(rows) >= 2 and all(r["event"] == "goal" for r in rows)
    assert sum(r["n_transfer"] for r in rows) >= 0.95 * sum(r["length"] for r in rows)
    agent.save(tmp_path / "s.pt")
    again = DQNAgent.load(tmp_path / "s.pt")
    assert again.expert.source == "planner" and again.transfer.expert == "planner"
    with pytest.raises(ValueError, match="the planner has no network to copy"):
        TransferConfig(path=2, expert="planner")
