"""Did transfer help? Learning-curve metrics of transfer runs against scratch runs, over seeds.

A curve is ``(steps, values)``: a performance measure (success rate by default) against the global step,
piecewise linear between its points. ``curve_from_metrics`` makes one from a run's ``metrics.csv``.
All curves of a comparison are judged over their common step range [start, end], so that a longer run
gets no credit for the steps the others did not take. Per run:

- initial performance: the value at ``start``; transfer minus scratch is the *jumpstart*;
- time to threshold: the first step at which the curve reaches ``threshold``; a run that never does
  within ``end`` counts as ``end`` (censored: the report says how many runs reached it);
- area under the curve over [start, end] divided by its length: the mean performance over training,
  also given as the ratio of the transfer mean to the scratch mean;
- final performance: the value at ``end``.

Each comes with a 95% Student-t interval per side and Welch's interval for transfer minus scratch.
Transfer is flagged *negative* on a metric when that interval lies wholly on the worse side of zero.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np

from .stats import Interval, difference_interval, mean_interval, ratio_interval


class Curve(NamedTuple):
    steps: np.ndarray  # strictly increasing global steps
    values: np.ndarray  # the measure at each step


def as_curve(curve: Curve | tuple[Sequence[float], Sequence[float]], what: str = "curve") -> Curve:
    """A validated ``Curve`` from any ``(steps, values)`` pair."""
    steps, values = (np.asarray(a, dtype=np.float64) for a in curve)
    if steps.ndim != 1 or steps.shape != values.shape or steps.size == 0:
        raise ValueError(
            f"{what} needs 1-D steps and values of one equal, non-zero length; "
            f"got shapes {steps.shape} and {values.shape}"
        )
    if not (np.isfinite(steps).all() and np.isfinite(values).all()):
        raise ValueError(f"{what} holds a non-finite step or value")
    if (np.diff(steps) <= 0).any():
        i = int(np.argmax(np.diff(steps) <= 0))
        raise ValueError(f"{what} steps must strictly increase; step {steps[i + 1]:g} follows {steps[i]:g}")
    return Curve(steps, values)


def curve_from_metrics(path: str | os.PathLike, column: str = "success", window: int = 100) -> Curve:
    """The moving average of ``column`` over the last ``window`` episodes, against the global step.

    ``path`` is a run's ``metrics.csv`` or the run directory holding it. A point is made at every episode
    from the ``window``-th on, so every value averages a full window. Rows with an empty ``column``
    (say, ``loss`` before learning starts) are left out. Episodes that end on the same step (the worlds
    of a batched env) give one point there: the average after the last of them.
    """
    if window < 1:
        raise ValueError(f"window must be >= 1 episode, got {window!r}")
    path = os.fspath(path)
    if os.path.isdir(path):
        path = os.path.join(path, "metrics.csv")
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        header = reader.fieldnames or []
        for needed in ("step", column):
            if needed not in header:
                raise ValueError(f"{path} has no column {needed!r}; its columns: {header}")
        rows = [(r["step"], r[column]) for r in reader if r[column] not in ("", None)]
    if len(rows) < window:
        raise ValueError(
            f"{path} has {len(rows)} episodes with a {column!r} value, fewer than window={window}"
        )
    steps = np.array([float(s) for s, _ in rows])
    values = np.array([float(v) for _, v in rows])
    sums = np.cumsum(np.concatenate([[0.0], values]))
    averages = (sums[window:] - sums[:-window]) / window
    steps = steps[window - 1 :]
    last = np.append(steps[1:] != steps[:-1], True)  # the last episode of each step
    return as_curve((steps[last], averages[last]), what=path)


def common_range(curves: Sequence[Curve]) -> tuple[float, float]:
    """[start, end]: the steps every curve covers."""
    start, end = max(c.steps[0] for c in curves), min(c.steps[-1] for c in curves)
    if not start < end:
        raise ValueError(
            f"the curves share no step range: the latest start {start:g} >= the earliest end {end:g}"
        )
    return float(start), float(end)


def common_grid(curves: Sequence, points: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """(grid, values): ``points`` evenly spaced steps over the common range, and each curve on it (rows)."""
    if points < 2:
        raise ValueError(f"points must be >= 2, got {points!r}")
    checked = [as_curve(c, what=f"curve {i}") for i, c in enumerate(curves)]
    if not checked:
        raise ValueError("common_grid needs at least one curve, got none")
    grid = np.linspace(*common_range(checked), points)
    return grid, np.stack([resample(c, grid) for c in checked])


def resample(curve: Curve, grid: np.ndarray) -> np.ndarray:
    """The curve's values at ``grid`` (linear between points); the grid must lie inside the curve."""
    grid = np.asarray(grid, dtype=np.float64)
    if grid.min() < curve.steps[0] or grid.max() > curve.steps[-1]:
        raise ValueError(
            f"grid [{grid.min():g}, {grid.max():g}] leaves the curve's steps "
            f"[{curve.steps[0]:g}, {curve.steps[-1]:g}]"
        )
    return np.interp(grid, curve.steps, curve.values)


def _clip(curve: Curve, start: float, end: float) -> Curve:
    """The piece of ``curve`` over [start, end], with interpolated end points."""
    inside = (curve.steps > start) & (curve.steps < end)
    steps = np.concatenate([[start], curve.steps[inside], [end]])
    return Curve(steps, np.interp(steps, curve.steps, curve.values))


def _time_to(curve: Curve, threshold: float, end: float) -> tuple[float, bool]:
    """First step (linear between points) at which ``curve`` reaches ``threshold``, or (end, False)."""
    steps, values = curve
    keep = steps <= end
    steps, values = np.append(steps[keep], end), np.append(values[keep], np.interp(end, *curve))
    above = np.flatnonzero(values >= threshold)
    if above.size == 0:
        return end, False
    i = int(above[0])
    if i == 0:
        return float(steps[0]), True
    s0, s1, v0, v1 = steps[i - 1], steps[i], values[i - 1], values[i]
    return float(s0 + (threshold - v0) / (v1 - v0) * (s1 - s0)), True


def _mean_over_steps(curve: Curve) -> float:
    """The area under the piecewise-linear curve divided by its step span (the trapezoid rule, exact)."""
    steps, values = curve
    area = 0.5 * float(np.sum((values[1:] + values[:-1]) * np.diff(steps)))
    return area / float(steps[-1] - steps[0])


@dataclass(frozen=True)
class Comparison:
    """One metric: transfer and scratch (mean, lo, hi) over seeds, and transfer - scratch."""

    name: str
    transfer: Interval
    scratch: Interval
    difference: Interval
    higher_is_better: bool

    @property
    def negative(self) -> bool:
        """Transfer is worse than scratch beyond the interval of the difference."""
        _, lo, hi = self.difference
        return hi < 0 if self.higher_is_better else lo > 0


def _compare(
    name: str, transfer: list[float], scratch: list[float], higher: bool, conf: float, bounds=None
) -> Comparison:
    """Each side's mean interval kept in ``bounds`` (the range the values can take), and Welch's interval
    of the difference."""
    return Comparison(
        name,
        mean_interval(transfer, conf, bounds),
        mean_interval(scratch, conf, bounds),
        difference_interval(transfer, scratch, conf),
        higher,
    )


@dataclass(frozen=True)
class TransferReport:
    """The four metrics (and the AUC ratio) of transfer runs against scratch runs."""

    jumpstart: Comparison  # initial performance; its difference is the jumpstart
    time_to_threshold: Comparison
    auc: Comparison
    auc_ratio: Interval  # mean transfer AUC / mean scratch AUC; nan where a curve goes below 0
    final: Comparison
    threshold: float
    reached: tuple[int, int]  # runs that reached the threshold: (transfer, scratch)
    runs: tuple[int, int]  # (transfer, scratch)
    start: float
    end: float
    confidence: float

    @property
    def comparisons(self) -> tuple[Comparison, ...]:
        return tuple(getattr(self, name) for name in _COMPARISONS)

    @property
    def negative_transfer(self) -> bool:
        """Worse than scratch beyond the interval on any of the four metrics."""
        return any(c.negative for c in self.comparisons)

    def table(self) -> str:
        """A Markdown table: each metric's transfer, scratch and difference, with intervals."""

        def fmt(iv: Interval, steps: bool) -> str:
            f = (lambda x: f"{x:,.0f}") if steps else (lambda x: f"{x:.3f}")
            return f"{f(iv[0])} [{f(iv[1])}, {f(iv[2])}]"

        pct = f"{self.confidence:.0%}"
        lines = [
            f"| metric ({self.runs[0]} transfer vs {self.runs[1]} scratch runs, {pct} intervals) "
            "| transfer | scratch | transfer - scratch | negative |",
            "|---|---|---|---|---|",
        ]
        for c in self.comparisons:
            steps = c is self.time_to_threshold
            label = c.name
            if steps:
                label += (
                    f" (reached by {self.reached[0]}/{self.runs[0]} and {self.reached[1]}/{self.runs[1]})"
                )
            cells = [fmt(c.transfer, steps), fmt(c.scratch, steps), fmt(c.difference, steps)]
            lines.append(f"| {label} | " + " | ".join(cells) + f" | {'yes' if c.negative else 'no'} |")
        lines.append(f"| AUC ratio (transfer / scratch) | {fmt(self.auc_ratio, False)} | | | |")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.table()

    def to_dict(self) -> dict:
        """Plain data for JSON (infinite and nan bounds become None)."""

        def clean(x):
            if isinstance(x, float):
                return x if math.isfinite(x) else None
            if isinstance(x, (list, tuple)):
                return [clean(v) for v in x]
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            return x

        data = asdict(self)
        for name in _COMPARISONS:
            data[name]["negative"] = getattr(self, name).negative
        data["negative_transfer"] = self.negative_transfer
        return clean(data)


_COMPARISONS = ("jumpstart", "time_to_threshold", "auc", "final")


def transfer_report(
    transfer: Sequence,
    scratch: Sequence,
    threshold: float = 0.9,
    confidence: float = 0.95,
    bounds: tuple[float, float] | None = (0.0, 1.0),
) -> TransferReport:
    """Compare transfer runs' curves with scratch runs' curves (one curve per seed, ``(steps, values)``).

    ``bounds`` is the range the measure can take ((0, 1): a success rate; None: unbounded): each side's
    interval of the initial, mean and final values stays inside it, and the time to the threshold inside
    the compared range of steps."""
    if not math.isfinite(threshold):
        raise ValueError(f"threshold must be a finite number, got {threshold!r}")
    if len(transfer) == 0 or len(scratch) == 0:
        raise ValueError(
            f"transfer_report needs at least one transfer and one scratch curve, got {len(transfer)} "
            f"and {len(scratch)}"
        )
    t_curves = [as_curve(c, f"transfer curve {i}") for i, c in enumerate(transfer)]
    s_curves = [as_curve(c, f"scratch curve {i}") for i, c in enumerate(scratch)]
    start, end = common_range(t_curves + s_curves)

    def per_run(curves: list[Curve]) -> dict[str, list]:
        clipped = [_clip(c, start, end) for c in curves]
        times = [_time_to(c, threshold, end) for c in curves]
        return {
            "initial": [float(c.values[0]) for c in clipped],
            "time": [t for t, _ in times],
            "reached": [r for _, r in times],
            "auc": [_mean_over_steps(c) for c in clipped],
            "final": [float(c.values[-1]) for c in clipped],
        }

    t, s = per_run(t_curves), per_run(s_curves)
    nonneg = min(t["auc"] + s["auc"]) >= 0
    return TransferReport(
        jumpstart=_compare("initial performance", t["initial"], s["initial"], True, confidence, bounds),
        time_to_threshold=_compare(
            f"steps to {threshold:g}", t["time"], s["time"], False, confidence, (start, end)
        ),
        auc=_compare("area under the curve", t["auc"], s["auc"], True, confidence, bounds),
        auc_ratio=ratio_interval(t["auc"], s["auc"], confidence) if nonneg else (math.nan,) * 3,
        final=_compare("final performance", t["final"], s["final"], True, confidence, bounds),
        threshold=float(threshold),
        reached=(sum(t["reached"]), sum(s["reached"])),
        runs=(len(t_curves), len(s_curves)),
        start=start,
        end=end,
        confidence=confidence,
    )
