"""numpy's PCG64 (the bit generator of ``np.random.default_rng``) compiled by numba over a state row: compiled
loops draw the very numbers a `np.random.Generator` draws, without taking a Generator as an argument (numba
unboxes one in about 48 us a call, too much for a reset).

PCG64 is the XSL-RR 128/64 generator: a 128-bit LCG, ``state = state * MULTIPLIER + inc`` (mod 2**128), whose
output is the 64-bit ``rotr64(high ^ low, high >> 58)`` of the new state. A state row is `WORDS` uint64: the
state and the increment as (high, low) halves, then numpy's buffered 32-bit draw (``has_uint32``,
``uinteger``: the upper half of a 64-bit draw whose lower half `next32` gave, given at its next call), which
`next_double` neither reads nor changes; `to_state` gives it back, so a Generator's state survives the round
trip whole. numba has no 128-bit integers: the product is built from 64-bit halves, and its high half from
32-bit limbs.

    row = pcg64.from_state(rng.bit_generator.state)   # or seeded_rows([seed]) / fresh_rows(n)
    u = pcg64.uniform(row, 0.0, 10.0)                 # in compiled code: rng.uniform(0.0, 10.0)
    k = pcg64.integers(row, 3)                        # in compiled code: rng.integers(3)
    rng.bit_generator.state = pcg64.to_state(row)     # rng goes on where the row left off
"""

from __future__ import annotations

import numba
import numpy as np

#: a state row's words
STATE_HI, STATE_LO, INC_HI, INC_LO, HAS_UINT32, UINTEGER = range(6)
WORDS = 6
#: PCG's default 128-bit multiplier (numpy's ``PCG_DEFAULT_MULTIPLIER_128``), as (high, low)
_MULT_HI = np.uint64(0x2360ED051FC65DA4)
_MULT_LO = np.uint64(0x4385DF649FCCF645)
_LOW32 = np.uint64(0xFFFFFFFF)
#: the largest ``n`` of `integers`: numpy draws wider ranges from 64-bit draws, which `integers` does not
MAX_BOUND = 1 << 32
_MASK64 = (1 << 64) - 1
# shift counts as uint64: numba types an int literal as int64, and uint64 mixed with int64 is float64
_U11, _U32, _U58, _U63 = np.uint64(11), np.uint64(32), np.uint64(58), np.uint64(63)
_ONE = np.uint64(1)


@numba.njit
def _mul_high(a, b):
    """The high 64 bits of the 128-bit product of two uint64."""
    a_lo, a_hi, b_lo, b_hi = a & _LOW32, a >> _U32, b & _LOW32, b >> _U32
    lo_lo, hi_lo, lo_hi = a_lo * b_lo, a_hi * b_lo, a_lo * b_hi
    cross = (lo_lo >> _U32) + (hi_lo & _LOW32) + lo_hi  # < 2**64: no carry is lost
    return (hi_lo >> _U32) + (cross >> _U32) + a_hi * b_hi


@numba.njit
def next64(row):
    """The next 64 random bits (numpy's ``pcg64_next64``): the LCG's step, then the output of its state."""
    hi, lo = row[STATE_HI], row[STATE_LO]
    # (hi, lo) * (MULT_HI, MULT_LO) mod 2**128: lo * MULT_LO in full, the cross terms into the high half
    new_lo = lo * _MULT_LO
    new_hi = _mul_high(lo, _MULT_LO) + hi * _MULT_LO + lo * _MULT_HI
    inc_lo = row[INC_LO]
    new_lo += inc_lo
    new_hi += row[INC_HI] + (_ONE if new_lo < inc_lo else np.uint64(0))  # the carry of the low half
    row[STATE_HI], row[STATE_LO] = new_hi, new_lo
    x, rot = new_hi ^ new_lo, new_hi >> _U58
    return (x >> rot) | (x << ((np.uint64(64) - rot) & _U63))


@numba.njit
def next_double(row):
    """A double uniform in [0, 1) (numpy's ``pcg64_next_double``): 53 random bits times 2**-53."""
    return np.float64(next64(row) >> _U11) * (1.0 / 9007199254740992.0)


@numba.njit
def uniform(row, low, high):
    """``Generator.uniform(low, high)`` of two scalars, to the bit: numpy's ``random_uniform`` computes
    ``low + (high - low) * next_double``."""
    return low + (high - low) * next_double(row)


@numba.njit
def next32(row):
    """The next 32 random bits (numpy's ``pcg64_next32``): the buffered upper half of the last 64-bit draw if
    one is held, else the lower half of a new one, whose upper half is held."""
    if row[HAS_UINT32]:
        row[HAS_UINT32] = 0
        return row[UINTEGER]  # ``uinteger`` keeps its value: numpy's state dict shows it after use too
    bits = next64(row)
    row[HAS_UINT32], row[UINTEGER] = 1, bits >> _U32
    return bits & _LOW32


@numba.njit
def integers(row, n):
    """``Generator.integers(n)`` for a scalar 1 <= n <= `MAX_BOUND`, to the bit and the state: numpy's
    ``buffered_bounded_lemire_uint32`` (Lemire's multiply-shift of a 32-bit draw, redrawn while the product's
    low half falls below ``2**32 mod n``, so that every value is equally likely); n = 1 draws nothing, n =
    2**32 is the draw itself."""
    m = np.uint64(n)
    if m == _ONE:
        return 0
    if m == np.uint64(MAX_BOUND):
        return np.int64(next32(row))
    product = next32(row) * m  # both below 2**32: no bit is lost
    if product & _LOW32 < m:  # n bounds the threshold: only then is it worth its division
        threshold = (np.uint64(MAX_BOUND) - m) % m
        while product & _LOW32 < threshold:
            product = next32(row) * m
    return np.int64(product >> _U32)


def from_state(state: dict) -> np.ndarray:
    """The state row of a PCG64 ``bit_generator.state`` dict (ValueError for another bit generator)."""
    if state.get("bit_generator") != "PCG64":
        raise ValueError(f"a state row holds a PCG64 generator's state, got {state.get('bit_generator')!r}")
    s, inc = state["state"]["state"], state["state"]["inc"]
    words = (s >> 64, s & _MASK64, inc >> 64, inc & _MASK64, state["has_uint32"], state["uinteger"])
    return np.array(words, dtype=np.uint64)


def to_state(row: np.ndarray) -> dict:
    """The ``bit_generator.state`` dict of a state row (what `from_state` read)."""
    w = row.tolist()  # Python ints
    return {
        "bit_generator": "PCG64",
        "state": {"state": w[STATE_HI] << 64 | w[STATE_LO], "inc": w[INC_HI] << 64 | w[INC_LO]},
        "has_uint32": w[HAS_UINT32],
        "uinteger": w[UINTEGER],
    }


def seeded_rows(seeds) -> np.ndarray:
    """One state row per seed, each that of ``np.random.default_rng(seed)`` (a seed: an int, a
    `np.random.SeedSequence`, or what else ``PCG64`` takes)."""
    return np.array([from_state(np.random.PCG64(seed).state) for seed in seeds], dtype=np.uint64).reshape(
        -1, WORDS
    )


def fresh_rows(n: int) -> np.ndarray:
    """``n`` state rows from fresh entropy: independent streams (children of one new `SeedSequence`)."""
    return seeded_rows(np.random.SeedSequence().spawn(n))
