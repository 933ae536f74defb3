"""Checks of user input, each raising a ValueError that names the bad value and what is allowed.

The lowest layer of the project (``curriculum -> agents -> marine_zoo``), so it imports nothing but the
standard library: every package can use it without pulling in the env, torch or rerun.

``bool`` is an ``int`` to Python, but ``steps=True`` is a mistake, never a count: the integer and number
checks refuse it. The number checks also refuse NaN and the infinities, which pass ``<`` / ``>`` tests in
surprising ways (``nan < 0`` and ``nan > 0`` are both False).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping


def check_int(name: str, value, minimum: int | None = None) -> int:
    """``value`` if it is an int (not a bool) >= ``minimum``, else a ValueError naming ``name``."""
    if not isinstance(value, int) or isinstance(value, bool) or (minimum is not None and value < minimum):
        wanted = "an int" if minimum is None else f"an int >= {minimum}"
        raise ValueError(f"{name} must be {wanted}, got {value!r}")
    return value


def check_positive_int(name: str, value) -> int:
    return check_int(name, value, 1)


def check_non_negative_int(name: str, value) -> int:
    return check_int(name, value, 0)


def is_number(value) -> bool:
    """An int or float, not a bool."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def check_finite(
    name: str,
    value,
    lo: float = -math.inf,
    hi: float = math.inf,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """``value`` if it is a finite number (not a bool) in the interval from ``lo`` to ``hi`` (closed ends
    unless ``lo_open`` / ``hi_open``), else a ValueError naming ``name`` and the interval."""
    ok = is_number(value) and math.isfinite(value)
    if ok:
        ok = (lo < value if lo_open else lo <= value) and (value < hi if hi_open else value <= hi)
    if not ok:
        raise ValueError(f"{name} must be {_interval(lo, hi, lo_open, hi_open)}, got {value!r}")
    return value


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    if math.isinf(lo) and math.isinf(hi):
        return "a finite number"
    if math.isinf(hi):
        return f"a finite number {'>' if lo_open else '>='} {lo:g}"
    if math.isinf(lo):
        return f"a finite number {'<' if hi_open else '<='} {hi:g}"
    return f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def check_bool(name: str, value) -> bool:
    """``value`` if it is True or False: ``"false"`` or ``0`` are not (``bool("false")`` is True)."""
    if not isinstance(value, bool):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return value


def check_keys(kind: str, data: Mapping, allowed: Iterable[str]) -> None:
    """Refuse keys of ``data`` outside ``allowed``: ``unknown <kind> key(s) [...]; allowed: [...]``."""
    allowed = list(allowed)
    unknown = sorted(set(data) - set(allowed), key=str)
    if unknown:
        raise ValueError(f"unknown {kind} key(s) {unknown}; allowed: {allowed}")


def check_choice(kind: str, value, allowed) -> None:
    """Raise a ValueError naming ``value`` and what is allowed, unless it is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"unknown {kind} {value!r}; allowed: {', '.join(map(repr, allowed))}")
