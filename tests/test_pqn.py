"""PQN on the batched env: its returns, an exact resume, the transfer paths, and what it refuses."""

import gymnasium as gym
import pytest
import torch

import marine_zoo
from agents import DQNAgent, DQNConfig, TransferConfig, evaluate
from agents.metrics_log import read_metrics
from agents.pqn import lambda_returns

TINY = DQNConfig.pqn().replace(num_envs=8, rollout_steps=16, hidden_sizes=(32, 32), exploration_steps=2_000)


def vector(config=TINY, task="C"):
    return marine_zoo.vector_env(task, config.num_envs, autoreset_mode="same_step")


def new_agent(config=TINY, seed=0, **kwargs):
    envs = vector(config)
    return DQNAgent(envs.single_observation_space, envs.single_action_space, config, seed=seed, device="cpu",
                    **kwargs)  # fmt: skip


def weights(agent):
    return [p.detach().clone() for p in agent.q_net.parameters()]


def test_lambda_returns_by_hand():
    # one world, four steps: r = 1, 2, 3, 4; step 1 ends truncated (boot 10), step 3 terminates
    r = torch.tensor([[1.0], [2.0], [3.0], [4.0]])
    term = torch.tensor([[False], [False], [False], [True]])
    ended = torch.tensor([[False], [True], [False], [True]])
    boot = torch.tensor([[5.0], [10.0], [7.0], [99.0]])
    g, lam = 0.5, 0.25
    got = lambda_returns(r, term, ended, boot, g, lam)
    g3 = 4.0  # terminated: no bootstrap
    g2 = 3.0 + g * (lam * g3 + (1 - lam) * 7.0)
    g1 = 2.0 + g * 10.0  # ended: its own bootstrap, not the next episode's return
    g0 = 1.0 + g * (lam * g1 + (1 - lam) * 5.0)
    torch.testing.assert_close(got[:, 0], torch.tensor([g0, g1, g2, g3]))
    # lambda 0 is the one-step target; lambda 1 within an episode is the discounted Monte Carlo return
    torch.testing.assert_close(
        lambda_returns(r, term, ended, boot, g, 0.0)[:, 0], r[:, 0] + g * boot[:, 0] * ~term[:, 0]
    )
    torch.testing.assert_close(
        lambda_returns(r, term, ended, boot, g, 1.0)[2, 0], torch.tensor(3.0 + g * 4.0)
    )


def test_a_run_learns_counts_its_steps_and_logs_every_episode(tmp_path):
    agent = new_agent()
    rows = []
    agent.learn(vector(), 4_000, tmp_path, callback=lambda a, row: rows.append(row), progress=False)
    per_round = TINY.num_envs * TINY.rollout_steps
    assert agent.step == -(-4_000 // per_round) * per_round  # whole rounds: the budget rounded up
    assert agent.updates == (agent.step // per_round) * TINY.update_epochs * TINY.num_minibatches
    logged = read_metrics(tmp_path / "metrics.csv")
    assert len(logged) == len(rows) == agent.episode > 0
    assert sum(int(r["length"]) for r in logged) <= agent.step
    assert {r["event"] for r in logged} <= {"goal", "collision", "out_of_bounds", "truncated"}
    assert agent.totals["explore"] + agent.totals["exploit"] == sum(int(r["length"]) for r in logged)


def test_n_steps_save_load_m_steps_equals_n_plus_m_straight(tmp_path):
    config = TINY.replace(lr_final_fraction=1.0)  # an annealed rate falls over each learn() budget
    straight = new_agent(config)
    straight.learn(vector(), 3_000, tmp_path / "a", progress=False, checkpoint_every=1_000)
    split = new_agent(config)
    split.learn(vector(), 1_500, tmp_path / "b", progress=False, checkpoint_every=1_000)
    resumed = DQNAgent.load(tmp_path / "b" / "checkpoint.pt", device="cpu")
    resumed.learn(vector(), 3_000, tmp_path / "b", progress=False, checkpoint_every=1_000)
    for a, b in zip(weights(straight), weights(resumed), strict=True):
        assert torch.equal(a, b)
    assert (straight.step, straight.episode, straight.updates) == (
        resumed.step,
        resumed.episode,
        resumed.updates,
    )
    assert straight.rng.bit_generator.state == resumed.rng.bit_generator.state
    assert (tmp_path / "a" / "metrics.csv").read_text() == (tmp_path / "b" / "metrics.csv").read_text()


def test_the_learned_agent_is_an_ordinary_agent_for_evaluation_and_as_an_expert(tmp_path):
    expert = new_agent()
    expert.learn(vector(), 2_000, progress=False)
    expert.save(tmp_path / "expert.pt", include_replay=False)
    result = evaluate(expert, gym.make("marine_zoo/TaskC-v0"), episodes=5, seed=0)
    assert 0.0 <= result.success_rate.value <= 1.0
    # copy expert: the student starts with the expert's weights; consult expert: it acts as Eq. 11 says
    copied = new_agent(transfer=TransferConfig(path=2, expert=str(tmp_path / "expert.pt")))
    assert all(torch.equal(a, b) for a, b in zip(weights(copied), weights(expert), strict=True))
    consult = TransferConfig(
        path=3, expert=str(tmp_path / "expert.pt"), beta0=0.9, t_trans=2_000, t_expl=3_000
    )
    student = new_agent(transfer=consult)
    rows = []
    student.learn(vector(), 3_000, callback=lambda a, row: rows.append(row), progress=False)
    assert student.totals["transfer"] > 0 and all(r["p1"] > 0 for r in rows if r["step"] <= 1_000)
    # past T_trans no action is the expert's: an episode that began after it (8 worlds: 8 global steps a
    # step of its own) has no transfer actions
    late = [r for r in rows if r["step"] - 8 * r["length"] >= 2_000]
    assert late and all(r["p1"] == 0.0 and r["n_transfer"] == 0 for r in late)


def test_what_pqn_and_dqn_refuse_is_named():
    agent = new_agent()
    with pytest.raises(ValueError, match="algo='pqn' learns from a batched env"):
        agent.learn(gym.make("marine_zoo/TaskC-v0"), 100, progress=False)
    with pytest.raises(ValueError, match="the env has 4 worlds; DQNConfig.num_envs is 8"):
        agent.learn(marine_zoo.vector_env("C", 4, autoreset_mode="same_step"), 100, progress=False)
    with pytest.raises(ValueError, match="autoreset_mode='same_step'"):
        agent.learn(marine_zoo.vector_env("C", 8), 100, progress=False)
    dqn = DQNAgent(agent.observation_space, agent.action_space, DQNConfig.cpu(), device="cpu")
    with pytest.raises(ValueError, match="algo='dqn' on a batched env needs autoreset_mode='same_step'"):
        dqn.learn(marine_zoo.vector_env("C", 8), 100, progress=False)
    with pytest.raises(ValueError, match="num_minibatches \\(64\\) exceeds"):
        TINY.replace(num_envs=2, rollout_steps=2, num_minibatches=64)
    with pytest.raises(ValueError, match="DQNConfig.algo"):
        TINY.replace(algo="ppo")


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pqn_learns_task_d_past_straight_in_a_minute_or_two(seed):
    """The pqn preset, 1.5M env steps of Task D (about 1.5 minutes on a free core): >= 0.90 on seeds 0..199,
    where sailing straight gets 0.68 (docs/agents.md, "PQN")."""
    torch.set_num_threads(1)
    config = DQNConfig.pqn()
    space = vector(config).single_observation_space
    agent = DQNAgent(space, gym.spaces.Discrete(7), config, seed=seed, device="cpu")
    agent.learn(marine_zoo.vector_env("D", 32, autoreset_mode="same_step"), 1_500_000, progress=False)
    assert evaluate(agent, gym.make("marine_zoo/TaskD-v0"), episodes=200, seed=0).success_rate.value >= 0.90


def test_a_pqn_curriculum_runs_its_stages_with_transfer_and_resumes(tmp_path):
    from curriculum.config import CurriculumConfig
    from curriculum.runner import run

    config = CurriculumConfig.from_dict({
        "tasks": ["A", "C"], "preset": "pqn", "steps": 4_096, "eval_episodes": 8, "checkpoint_every": 2_048,
        "probe_every": 1_024, "probe_episodes": 4, "threshold": 0.01, "stop_at": 0.0,
        "dqn": {"num_envs": 8, "rollout_steps": 16, "hidden_sizes": [32, 32], "exploration_steps": 1_000},
    })  # fmt: skip
    summary = run(config, tmp_path, progress=False)
    stages = {row["task"]: row for row in summary["stages"]}
    assert set(stages) == {"A", "C"} and stages["C"]["expert"] == "A" and stages["C"]["path"] == 3
    student = DQNAgent.load(tmp_path / "stages" / "C" / "checkpoint.pt", device="cpu")
    assert student.config.algo == "pqn" and student.step == 4_096 and student.totals["transfer"] > 0
    assert run(config, tmp_path, progress=False)["stages"] == summary["stages"]  # done stages stay done
