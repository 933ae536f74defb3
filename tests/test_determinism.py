"""The same seed gives the same episode, step for step (PettingZoo's seed test compares only one step)."""

import numpy as np
import pytest

import marine_zoo


def rollout(task, learning_targets, seed, steps=300):
    env = marine_zoo.parallel_env(task=task, learning_targets=learning_targets)
    rng = np.random.default_rng(seed)
    trace = []
    obs, _ = env.reset(seed=seed)
    episode = 0
    for _ in range(steps):
        if not env.agents:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
        actions = {a: int(rng.integers(7)) for a in env.agents}
        obs, rew, term, trunc, info = env.step(actions)
        trace.append((obs, rew, term, trunc, info))
    return trace


CASES = [(t, 0) for t in marine_zoo.TASKS] + [(t, 1) for t, s in marine_zoo.TASKS.items() if s.n_targets]


@pytest.mark.parametrize(("task", "learning_targets"), CASES)
def test_same_seed_same_episode(task, learning_targets):
    a = rollout(task, learning_targets, seed=7)
    b = rollout(task, learning_targets, seed=7)
    for (oa, ra, ta, tra, ia), (ob, rb, tb, trb, ib) in zip(a, b, strict=True):
        assert oa.keys() == ob.keys()
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
        assert (ra, ta, tra, ia) == (rb, tb, trb, ib)
    # ...and another seed gives another episode.
    c = rollout(task, learning_targets, seed=8)
    assert any(
        x[0].keys() != y[0].keys() or x[1] != y[1] or any(not np.array_equal(x[0][k], y[0][k]) for k in x[0])
        for x, y in zip(a, c)
    )
