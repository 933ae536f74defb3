"""PQN from pixels with an auxiliary kinematics head (`DQNConfig.aux_kinematics`): the head learns to estimate
the batched env's kinematics rows from the frames, the term shapes the CNN, a checkpoint keeps the head and
resumes exactly, acting never reads it, and what cannot work is refused by name."""

import json

import numpy as np
import pytest
import torch
from conftest import assert_resumes_exactly

import marine_zoo
from agents import DQNAgent, DQNConfig
from agents.networks import build_q_network, kinematics_view_space
from curriculum.run_spec import RunSpec
from marine_zoo.observations.kinematics import turn_rows

PQN = DQNConfig.pqn_pixels().replace(
    num_envs=4, rollout_steps=8, num_minibatches=2, exploration_steps=500, lr_final_fraction=1.0
)  # a constant rate: a split run is the same run


def pixels(n=4, view=True):
    return marine_zoo.vector_env("D", n, obs_type="pixels", autoreset_mode="same_step",
                                 **({"kinematics_view": {}} if view else {}))  # fmt: skip


def agent(aux=1.0, config=PQN, seed=0):
    envs = pixels(config.num_envs)
    cfg = config.replace(aux_kinematics=aux)
    return DQNAgent(envs.single_observation_space, envs.single_action_space, cfg, seed=seed, device="cpu")


def estimate_error(student, frames, rows) -> float:
    with torch.no_grad():
        return float(((student.q_net.forward_with_aux(frames)[1] - rows) ** 2).mean())


def test_the_head_is_as_wide_as_the_kinematics_rows_and_acting_does_not_read_it():
    student, plain = agent(1.0), agent(0.0)
    width = student.q_net.aux.out_features
    assert kinematics_view_space() == pixels().kinematics_space and width == 44
    assert plain.q_net.aux is None
    frames = torch.from_numpy(pixels().reset(seed=5)[0])
    q, estimate = student.q_net.forward_with_aux(frames)
    assert estimate.shape == (4, 44) and torch.equal(q, student.q_net(frames))
    # the same seed builds the same torso and dueling head with or without the head beside them
    for name, value in plain.q_net.state_dict().items():
        assert torch.equal(value, student.q_net.state_dict()[name]), name


@pytest.mark.parametrize("frame", ["ship", "goal"])
def test_the_auxiliary_term_teaches_the_head_the_rows_of_unseen_worlds(frame):
    probe, frames, rows = pixels(32), [], []
    probe.reset(seed=99)
    for step in range(6):  # states from the first steps of 32 worlds it never trained in
        frames.append(torch.from_numpy(probe.step(np.full(32, step % 7))[0]))
        rows.append(torch.from_numpy(probe.kinematics_rows().copy()))
    frames, rows = torch.cat(frames), turn_rows(torch.cat(rows), "ship", frame)  # the head's targets
    student = agent(10.0, config=PQN.replace(update_epochs=4, aux_kinematics=10.0, aux_frame=frame))
    before = estimate_error(student, frames, rows)
    student.learn(pixels(), 2048, progress=False)
    after = estimate_error(student, frames, rows)
    assert after < 0.25 * before, (before, after)  # an untrained head's error stays near its start's


def test_an_auxiliary_run_saved_and_loaded_goes_on_as_the_uninterrupted_run(tmp_path):
    resumed = assert_resumes_exactly(agent, pixels, tmp_path, 512, 256)
    assert resumed.config.aux_kinematics == 1.0 and resumed.q_net.aux is not None


def test_a_run_spec_with_the_head_trains_on_a_viewed_batch():
    spec = RunSpec(task="D", steps=64, obs_type="pixels", dqn=PQN.replace(aux_kinematics=0.5))
    envs = spec.make_training_env()
    envs.reset(seed=0)
    assert envs.kinematics_rows().shape == (4, 44)


def test_what_the_auxiliary_head_cannot_serve_is_refused_by_name():
    with pytest.raises(ValueError, match="aux_kinematics"):
        PQN.replace(aux_kinematics=-1.0)
    with pytest.raises(ValueError, match="unknown DQNConfig.aux_frame 'north'; allowed: 'ship', 'goal'"):
        PQN.replace(aux_frame="north")
    with pytest.raises(ValueError, match="aux_frame 'goal' is the frame of the auxiliary head's targets"):
        PQN.replace(aux_frame="goal")  # no head: the frame would be silently ignored
    with pytest.raises(
        ValueError, match="aux_kinematics 1.0 is a term of PQN's update: algo='pqn', got 'dqn"
    ):
        DQNConfig.batched_cpu().replace(aux_kinematics=1.0)
    with pytest.raises(ValueError, match="an auxiliary head is for a CNN reading pixels"):
        build_q_network(marine_zoo.vector_env("D", 2).single_observation_space, 7, (64,), aux_outputs=44)
    with pytest.raises(ValueError, match="rows from pixels; this run reads 'kinematics'"):
        RunSpec(task="D", steps=64, dqn=DQNConfig.pqn().replace(aux_kinematics=1.0)).make_training_env()
    with pytest.raises(ValueError, match="aux_kinematics reads kinematics rows: train on a batched pixel"):
        agent().learn(pixels(view=False), 64, progress=False)


def test_a_cnn_head_sits_between_the_head_and_the_features_the_estimate_reads(tmp_path):
    student = agent(1.0, config=PQN.replace(cnn_head_sizes=(32, 16)))
    net = student.q_net
    assert net.aux.in_features == 256 and net.head.value.in_features == 16
    assert [m.out_features for m in net.layers()[2:-1]] == [256, 32, 16]  # fc, then the MLP
    frames = torch.from_numpy(pixels().reset(seed=5)[0])
    q, estimate = net.forward_with_aux(frames)
    features = net.torso[: net.aux_at](net._input(frames))
    assert features.shape == (4, 256) and torch.equal(estimate, net.aux(features))
    assert torch.equal(q, net(frames))
    student.save(tmp_path / "head.pt")
    loaded = DQNAgent.load(tmp_path / "head.pt")
    assert loaded.config.cnn_head_sizes == (32, 16) and torch.equal(loaded.q_net(frames), q)
    written = json.loads(json.dumps(student.config.to_dict()))  # a run's config.json compares equal on resume
    assert written == student.config.to_dict() and DQNConfig.from_dict(written) == student.config


def test_a_cnn_head_is_refused_where_it_cannot_be_built():
    with pytest.raises(ValueError, match=r"cnn_head_sizes\[1\] must be"):
        PQN.replace(cnn_head_sizes=(32, 0))
    with pytest.raises(ValueError, match="cnn_head_sizes is for a CNN reading pixels"):
        build_q_network(marine_zoo.vector_env("D", 2).single_observation_space, 7, (64,), cnn_head_sizes=(8,))


def test_copy_expert_refuses_a_student_whose_cnn_head_differs(tmp_path):
    from agents.transfer import Expert

    expert_agent = agent(0.0, config=PQN.replace(cnn_head_sizes=(8,)))
    expert_agent.save(tmp_path / "expert.pt")
    expert, student = Expert.load(tmp_path / "expert.pt"), agent(0.0)
    space, actions = pixels().single_observation_space, pixels().single_action_space
    expert.check_student(space, actions, expert_agent.config)  # the same network: accepted
    with pytest.raises(ValueError, match=r"has cnn_head_sizes \(8,\), the student \(\)"):
        expert.check_student(space, actions, student.config)
