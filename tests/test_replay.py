"""Replay: flat vectors, pixel frames stored once with exact stack reconstruction, bootstrapping."""

import numpy as np
import pytest
import torch

from agents.networks import double_dqn_target
from agents.replay import FrameReplay, VectorReplay

C, H, W = 4, 36, 36


def frame(k: int) -> np.ndarray:
    return np.full((H, W), k % 251, np.uint8)


def stacked_episodes(lengths, start=0):
    """What a frame-stacking wrapper returns: the reset frame repeated, then one new frame per step.

    Yields (obs, next_obs, key, terminated); frame values are unique per step, so a stack that mixed
    two episodes or shifted by one would show.
    """
    k, key = start, 0
    for n in lengths:
        stack = np.stack([frame(k)] * C)
        for i in range(n):
            k += 1
            nxt = np.concatenate([stack[1:], frame(k)[None]])
            yield stack, nxt, key, i == n - 1
            stack, key = nxt, key + 1


def fill(buf, transitions):
    originals = {}
    for obs, nxt, key, done in transitions:
        buf.add(obs, key, float(key), nxt, done, False)
        originals[key] = (obs, nxt, done)
    return originals


def check_every_sample(buf, originals, rng):
    for _ in range(20):
        b = buf.sample(32, rng)
        for j, key in enumerate(b.actions):
            obs, nxt, done = originals[int(key)]
            assert np.array_equal(b.obs[j], obs) and np.array_equal(b.next_obs[j], nxt)
            assert b.rewards[j] == key and b.terminated[j] == done


def test_vector_replay_keeps_the_latest_capacity_transitions():
    buf = VectorReplay((2,), capacity=5, batch_size=4)
    for i in range(8):
        buf.add(np.array([i, i], np.float32), i, float(i), np.array([i + 1, i + 1], np.float32), False, False)
    assert len(buf) == 5
    b = buf.sample(4, np.random.default_rng(0))
    assert set(b.actions) <= {3, 4, 5, 6, 7}
    assert np.array_equal(b.next_obs[:, 0], b.obs[:, 0] + 1) and np.array_equal(b.rewards, b.actions)


def test_frame_stacks_are_rebuilt_exactly_across_episode_boundaries():
    buf = FrameReplay((C, H, W), capacity=200, batch_size=32)
    originals = fill(buf, stacked_episodes([7, 1, 12, 3]))
    check_every_sample(buf, originals, np.random.default_rng(0))
    # each episode stores its C reset frames once, then one frame per step
    assert buf.n_frames == 4 * C + (7 + 1 + 12 + 3)


def test_frames_survive_the_ring_wrapping_many_times():
    buf = FrameReplay((C, H, W), capacity=40, batch_size=32)
    originals = fill(buf, stacked_episodes([3, 9, 1, 25, 2, 30, 5, 1, 1, 17, 40, 6]))
    assert 0 < len(buf) <= 40
    held = {int(buf.actions[i % 40]) for i in range(buf.tail, buf.head)}
    check_every_sample(buf, {k: originals[k] for k in held}, np.random.default_rng(1))


def test_observations_that_are_not_frame_stacks_are_stored_whole():
    rng = np.random.default_rng(2)
    buf = FrameReplay((C, H, W), capacity=10, batch_size=32)
    originals = {}
    obs = rng.integers(0, 255, (C, H, W), dtype=np.uint8)
    for key in range(6):
        nxt = rng.integers(0, 255, (C, H, W), dtype=np.uint8)
        buf.add(obs, key, float(key), nxt, False, False)
        originals[key] = (obs, nxt, False)
        obs = nxt
    check_every_sample(buf, originals, rng)


def test_terminated_transitions_do_not_bootstrap_and_truncated_ones_do():
    buf = VectorReplay((1,), capacity=3, batch_size=3)
    ones = np.ones(1, np.float32)
    buf.add(ones, 0, 1.0, ones, True, False)  # terminated: the episode really ended
    buf.add(ones, 1, 1.0, ones, False, True)  # truncated: cut by the time limit
    buf.add(ones, 2, 1.0, ones, False, False)
    b = buf.sample(3, np.random.default_rng(0))
    next_q = torch.full((3, 2), 10.0)
    y = double_dqn_target(torch.from_numpy(b.rewards), torch.from_numpy(b.terminated), 0.9, next_q, next_q)
    expected = {0: 1.0, 1: 1.0 + 0.9 * 10.0, 2: 1.0 + 0.9 * 10.0}
    assert [float(v) for v in y] == pytest.approx([expected[int(a)] for a in b.actions])


def test_pixel_replay_of_50000_transitions_fits_in_400_mb():
    buf = FrameReplay((4, 84, 84), capacity=50_000, batch_size=32)
    assert buf.nbytes <= 400e6, buf.nbytes


@pytest.mark.parametrize("kind", ["vector", "frames"])
def test_state_dict_round_trip_samples_the_same(kind):
    if kind == "vector":
        make = lambda: VectorReplay((3,), capacity=20, batch_size=32)  # noqa: E731
        transitions = [
            (np.full(3, i, np.float32), np.full(3, i + 1, np.float32), i, i % 5 == 4) for i in range(30)
        ]
    else:
        make = lambda: FrameReplay((C, H, W), capacity=20, batch_size=32)  # noqa: E731
        transitions = list(stacked_episodes([5, 11, 14]))
    a, b = make(), make()
    fill(a, transitions)
    b.load_state_dict(a.state_dict())
    sa, sb = a.sample(32, np.random.default_rng(3)), b.sample(32, np.random.default_rng(3))
    for x, y in zip(sa, sb):
        assert np.array_equal(x, y)


def test_n_step_returns_match_a_hand_computed_sequence():
    """Episode 1: 4 steps, terminated; episode 2: 3 steps, truncated; then 2 steps still running."""
    gamma = 0.5
    buf = VectorReplay((1,), capacity=16, batch_size=9, n_step=3, gamma=gamma)
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0]
    ends = [(False, False), (False, False), (False, False), (True, False),  # terminated
            (False, False), (False, False), (False, True),  # truncated
            (False, False), (False, False)]  # fmt: skip
    for i, (r, (term, trunc)) in enumerate(zip(rewards, ends)):
        buf.add(np.array([i], np.float32), i, r, np.array([i + 1], np.float32), term, trunc)
    b = buf.sample(9, np.random.default_rng(0))
    # key -> (n-step return, terminated, bootstrap state, discount)
    expected = {
        0: (1 + 0.5 * 2 + 0.25 * 4, False, 3, 0.125),
        1: (2 + 0.5 * 4 + 0.25 * 8, True, 4, 0.125),  # ends on the terminal step: no bootstrap
        2: (4 + 0.5 * 8, True, 4, 0.25),
        3: (8, True, 4, 0.5),
        4: (16 + 0.5 * 32 + 0.25 * 64, False, 7, 0.125),  # truncated at its third step: bootstraps
        5: (32 + 0.5 * 64, False, 7, 0.25),
        6: (64, False, 7, 0.5),
        7: (128 + 0.5 * 256, False, 9, 0.25),  # the newest transition cuts the return short
        8: (256, False, 9, 0.5),
    }
    for j, key in enumerate(b.actions):
        ret, term, state, discount = expected[int(key)]
        assert b.rewards[j] == pytest.approx(ret) and bool(b.terminated[j]) == term, key
        assert b.next_obs[j, 0] == state and b.discounts[j] == pytest.approx(discount), key
        assert b.obs[j, 0] == key


def test_one_step_batches_discount_by_gamma():
    buf = VectorReplay((1,), capacity=4, batch_size=4, n_step=1, gamma=0.9)
    for i in range(4):
        buf.add(np.array([i], np.float32), i, 1.0, np.array([i + 1], np.float32), i == 1, False)
    b = buf.sample(4, np.random.default_rng(0))
    assert np.allclose(b.discounts, 0.9) and np.array_equal(b.next_obs[:, 0], b.obs[:, 0] + 1)


def test_frame_replay_builds_the_same_n_step_targets_as_vector_replay():
    transitions = list(stacked_episodes([5, 11, 4]))
    frames = FrameReplay((C, H, W), capacity=32, batch_size=32, n_step=3, gamma=0.9)
    flat = VectorReplay((C, H, W), capacity=32, batch_size=32, dtype=np.uint8, n_step=3, gamma=0.9)
    fill(frames, transitions)
    fill(flat, transitions)
    a, b = frames.sample(32, np.random.default_rng(5)), flat.sample(32, np.random.default_rng(5))
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


def test_n_step_must_be_a_positive_int():
    with pytest.raises(ValueError, match="n_step must be an int >= 1, got 0"):
        VectorReplay((1,), capacity=4, batch_size=2, n_step=0)
