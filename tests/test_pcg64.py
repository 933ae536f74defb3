"""`marine_zoo.pcg64`: numpy's PCG64 compiled, bit for bit: the draws of ``default_rng(seed).uniform`` and
``.integers(n)``, the state after them (a Generator made from it goes on identically), and the state dict's
round trip."""

import numba
import numpy as np
import pytest
from gymnasium.utils import seeding

from marine_zoo import pcg64


@numba.njit
def _uniforms(row, low, high, n):
    out = np.empty(n)
    for k in range(n):
        out[k] = pcg64.uniform(row, low, high)
    return out


@numba.njit
def _raw(row, n):
    out = np.empty(n, np.uint64)
    for k in range(n):
        out[k] = pcg64.next64(row)
    return out


def _bits(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("seed", [0, 1, 7, 12345, 2**40 + 3, 2**64 + 9])
def test_uniform_draws_are_numpys_to_the_bit_and_the_state_goes_on(seed):
    rng = np.random.default_rng(seed)
    row = pcg64.from_state(rng.bit_generator.state)
    for low, high in [(0.0, 1.0), (10.0, 390.0), (0.0, 2 * np.pi), (-3.5, 1e6), (5.0, 5.0)]:
        ours = _uniforms(row, low, high, 3000)
        theirs = [rng.uniform(low, high) for _ in range(3000)]
        np.testing.assert_array_equal(_bits(ours), _bits(theirs), err_msg=f"uniform({low}, {high})")
    np.testing.assert_array_equal(_raw(row, 1000), rng.bit_generator.random_raw(1000))
    assert pcg64.to_state(row) == rng.bit_generator.state
    after = np.random.default_rng()
    after.bit_generator.state = pcg64.to_state(row)
    np.testing.assert_array_equal(_bits(after.random(1000)), _bits(rng.random(1000)))


def test_numpys_buffered_32_bit_draw_survives_the_round_trip():
    rng = np.random.default_rng(3)
    rng.integers(0, 10, dtype=np.uint32)  # leaves half of a 64-bit draw buffered
    state = rng.bit_generator.state
    assert state["has_uint32"] == 1
    row = pcg64.from_state(state)
    assert pcg64.to_state(row) == state
    u = _uniforms(row, 0.0, 1.0, 1)[0]  # doubles take 64 fresh bits: the buffer stays as it was
    assert u == rng.random() and pcg64.to_state(row) == rng.bit_generator.state
    assert rng.integers(0, 2**32, dtype=np.uint32) == state["uinteger"]


def test_seeded_rows_are_default_rng_and_gymnasiums_seeding():
    rows = pcg64.seeded_rows(range(5, 9))
    assert rows.dtype == np.uint64 and rows.shape == (4, pcg64.WORDS)
    for k, seed in enumerate(range(5, 9)):
        assert pcg64.to_state(rows[k]) == np.random.default_rng(seed).bit_generator.state
        assert pcg64.to_state(rows[k]) == seeding.np_random(seed)[0].bit_generator.state
    fresh = pcg64.fresh_rows(3)
    assert fresh.shape == (3, pcg64.WORDS) and len({tuple(r) for r in fresh.tolist()}) == 3


def test_another_bit_generator_is_refused_by_name():
    with pytest.raises(ValueError, match="PCG64 generator's state, got 'MT19937'"):
        pcg64.from_state(np.random.Generator(np.random.MT19937(0)).bit_generator.state)


@numba.njit
def _mixed(row, bounds, kinds):
    out = np.empty(len(kinds))
    for k in range(len(kinds)):
        if kinds[k] == 0:
            out[k] = pcg64.integers(row, bounds[k])
        elif kinds[k] == 1:
            out[k] = pcg64.uniform(row, 0.2, 0.8)
        else:
            out[k] = pcg64.next_double(row)
    return out


@pytest.mark.parametrize("buffered", [False, True])
def test_bounded_integers_are_numpys_to_the_bit_interleaved_with_uniforms(buffered):
    """``integers(row, n)`` is ``rng.integers(n)``: 32-bit draws that use the buffered upper half (held
    across uniform draws, which take 64 fresh bits), redrawn as numpy redraws (the bounds near 2**32 reject
    up to half of the draws); the state dict, has_uint32 and uinteger included, is numpy's after each run."""
    choose = np.random.default_rng(99)
    bounds = [1, 2, 3, 5, 7, 10, 1000, 2**31 + 1, 3 * 2**30, 2**32 - 1, pcg64.MAX_BOUND]
    for seed in range(300):
        kinds, ns = choose.integers(0, 3, 40), choose.choice(bounds, 40)
        rng = np.random.default_rng(seed)
        if buffered:
            rng.integers(0, 10, dtype=np.uint32)
        row = pcg64.from_state(rng.bit_generator.state)
        ours = _mixed(row, ns, kinds)
        theirs = [
            rng.integers(int(n)) if kind == 0 else rng.uniform(0.2, 0.8) if kind == 1 else rng.random()
            for n, kind in zip(ns, kinds, strict=True)
        ]
        np.testing.assert_array_equal(_bits(ours), _bits(theirs), err_msg=f"seed {seed}")
        assert pcg64.to_state(row) == rng.bit_generator.state
    after = np.random.default_rng()
    after.bit_generator.state = pcg64.to_state(row)
    assert after.integers(3, size=100).tolist() == rng.integers(3, size=100).tolist()
