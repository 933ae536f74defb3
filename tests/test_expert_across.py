"""Experts across observations: a pixel batch's kinematics view is the kinematics batch of the same worlds; a
pixel student consults a kinematics expert (the shipped ``zoo:D``) through Eq. 11 without copying it, distils
its Q-values (PQN), resumes exactly with it, and what cannot work is refused by name."""

import numpy as np
import pytest
import torch
from conftest import assert_resumes_exactly

import marine_zoo
from agents import DQNAgent, DQNConfig, TransferConfig
from agents.zoo import weights
from marine_zoo.vector import MarineZooVectorEnv

EXPERT = str(weights("D"))  # zoo:D, PQN on kinematics: success 0.99 on Task D's evaluation seeds
PQN = DQNConfig.pqn_pixels().replace(num_envs=4, rollout_steps=8, num_minibatches=2, exploration_steps=500,
                                     gamma=0.97, lr_final_fraction=1.0)  # fmt: skip


def pixels(n=4, view=True, task="D"):
    return marine_zoo.vector_env(task, n, obs_type="pixels", autoreset_mode="same_step",
                                 **({"kinematics_view": {}} if view else {}))  # fmt: skip


def across(beta0=0.5, distill=0.0, t_trans=100_000, config=PQN, seed=0):
    envs = pixels(config.num_envs)
    t = TransferConfig(path=3, expert=EXPERT, beta0=beta0, t_trans=t_trans, t_expl=t_trans,
                       expert_obs="kinematics", distill=distill)  # fmt: skip
    return DQNAgent(envs.single_observation_space, envs.single_action_space, config, seed=seed, device="cpu",
                    transfer=t)  # fmt: skip


def test_a_pixel_batchs_kinematics_view_is_the_kinematics_batch_of_the_same_worlds():
    viewed, plain = pixels(8), pixels(8, view=False)
    kin = marine_zoo.vector_env("D", 8, autoreset_mode="same_step")
    first = [e.reset(seed=11)[0] for e in (viewed, plain, kin)]
    assert np.array_equal(viewed.kinematics_rows(), first[2]) and np.array_equal(first[0], first[1])
    assert viewed.kinematics_space == kin.single_observation_space
    rng, ends = np.random.default_rng(3), 0
    for _ in range(300):  # random steering: collisions and departures, so worlds restart anew
        a = rng.integers(7, size=8)
        (o1, r1, t1, *_), (o2, r2, t2, *_), (o3, r3, t3, *_) = (e.step(a) for e in (viewed, plain, kin))
        assert np.array_equal(viewed.kinematics_rows(), o3) and np.array_equal(o1, o2)
        assert np.array_equal(r1, r3) and np.array_equal(t1, t3)
        ends += int(t1.sum())
    assert ends > 8


def test_a_kinematics_view_is_refused_where_it_means_nothing():
    with pytest.raises(ValueError, match=r"kinematics_view \{\}: a second view is for obs_type='pixels'"):
        marine_zoo.vector_env("D", 2, kinematics_view={})
    plain = pixels(2, view=False)
    plain.reset(seed=0)
    with pytest.raises(ValueError, match="no kinematics rows: make it with kinematics_view"):
        plain.kinematics_rows()
    with pytest.raises(ValueError, match="k_nearest"):
        MarineZooVectorEnv(2, "D", obs_type="pixels", kinematics_view={"k_nearest": 0})


@pytest.mark.parametrize(
    "kwargs, message",
    [({"expert_obs": "lidar"}, "unknown TransferConfig.expert_obs .lidar.; allowed: .kinematics."),
     ({"expert_obs": "kinematics", "path": 2}, "takes path 3 and a checkpoint"),
     ({"expert_obs": "kinematics", "expert": "planner"}, "takes path 3 and a checkpoint"),
     ({"distill": -1.0}, "distill"), ({"distill": 1.5}, "distill"),
     ({"distill": 1.0, "path": 2}, "regresses onto a network expert's Q-values"),
     ({"distill": 1.0, "expert": "planner"}, "regresses onto a network expert's Q-values"),
     ({"distill_margin": 0.05}, "is part of the distillation: give distill > 0 too"),
     ({"distill": 1.0, "distill_margin": -0.1}, "distill_margin")],
)  # fmt: skip
def test_transfer_configs_across_observations_that_cannot_work_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        TransferConfig(**{"path": 3, "expert": EXPERT, "t_trans": 100, "t_expl": 100, **kwargs})


def test_a_student_across_observations_needs_a_batched_learner_and_a_viewed_env():
    with pytest.raises(ValueError, match="the student learns batched"):
        across(config=DQNConfig.cpu())
    with pytest.raises(ValueError, match="is a term of PQN's update"):
        across(distill=1.0, config=DQNConfig.batched_cpu().replace(network="mnih2013", pixel_input="ink"))
    with pytest.raises(ValueError, match="train on a batched pixel env made with kinematics_view"):
        across().learn(pixels(view=False), 64, progress=False)
    fewer = marine_zoo.vector_env("D", 4, obs_type="pixels", autoreset_mode="same_step",
                                  kinematics_view={"k_nearest": 2})  # fmt: skip
    with pytest.raises(ValueError, match="does not read the env's kinematics_view"):
        across().learn(fewer, 64, progress=False)  # rows of 2 nearest objects: 26 values, zoo:D reads 44


def test_the_train_command_refuses_an_expert_across_observations_for_a_kinematics_student(tmp_path, capsys):
    from curriculum.cli import main

    code = main(["train", "--task", "D", "--obs", "kinematics", "--preset", "pqn", "--expert", "zoo:D",
                 "--expert-obs", "kinematics", "--steps", "64", "--out", str(tmp_path / "r"),
                 "--no-progress"])  # fmt: skip
    error = capsys.readouterr().err
    assert code != 0
    assert "expert_obs='kinematics' is for a pixel student; this run reads 'kinematics'" in error


def test_a_pixel_student_consults_the_kinematics_expert_and_keeps_its_own_network(tmp_path):
    student = across(beta0=1.0)
    scratch = DQNAgent(student.observation_space, student.action_space, PQN, seed=0, device="cpu")
    for a, b in zip(student.q_net.parameters(), scratch.q_net.parameters(), strict=True):
        assert torch.equal(a, b)  # nothing copied: a kinematics MLP has no layer a CNN could take
    rows = []
    student.learn(pixels(), 400, run_dir=tmp_path, callback=lambda a, row: rows.append(row), progress=False)
    # p1 is about 1: zoo:D steers from the rows of the worlds the student sees as pixels, and sails them home
    steps = sum(r["length"] for r in rows)
    assert len(rows) >= 4 and sum(r["n_transfer"] for r in rows) >= 0.98 * steps
    assert sum(r["event"] == "goal" for r in rows) >= 0.9 * len(rows)
    again = DQNAgent.load(tmp_path / "checkpoint.pt", device="cpu")
    assert again.expert.across and again.transfer.expert_obs == "kinematics"


def q_distance(agent, expert_rows, frames):
    with torch.no_grad():
        return float(((agent.q_net(frames) - agent.expert.q(expert_rows)) ** 2).mean())


def test_distillation_pulls_the_pixel_students_q_values_onto_the_experts():
    probe = pixels(32)
    frames = torch.from_numpy(probe.reset(seed=99)[0])
    rows = torch.from_numpy(probe.kinematics_rows().copy())
    distances = {}
    for weight in (0.0, 1.0):
        student = across(beta0=0.5, distill=weight, config=PQN.replace(update_epochs=4))
        student.learn(pixels(), 1024, progress=False)
        distances[weight] = q_distance(student, rows, frames)
    assert distances[1.0] < 0.5 * distances[0.0], distances


def test_a_distilling_run_saved_and_loaded_goes_on_as_the_uninterrupted_run(tmp_path):
    assert_resumes_exactly(lambda: across(distill=1.0, t_trans=400), pixels, tmp_path, 512, 256)


def test_the_margin_term_asks_the_experts_greedy_action_to_lead_by_the_margin():
    from agents.pqn import _distillation

    expert = torch.tensor([[0.50, 0.45, 0.10], [0.20, 0.90, 0.88]])  # leads of 0.05 and 0.02
    assert float(_distillation(expert, expert, 0.0)) == 0.0
    # the first row's lead meets a 0.05 margin; the second falls 0.03 short: mean (0 + 0.03) / 2
    assert float(_distillation(expert, expert, 0.05)) == pytest.approx(0.015, abs=1e-6)
    student = torch.tensor([[0.40, 0.45, 0.10], [0.20, 0.90, 0.88]])  # row 0 prefers action 1 by 0.05
    margin_part = float(_distillation(student, expert, 0.05)) - float(_distillation(student, expert, 0.0))
    assert margin_part == pytest.approx((0.10 + 0.03) / 2, abs=1e-6)
