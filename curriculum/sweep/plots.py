"""A sweep's figures, drawn from its result rows: learning curves (success and training return against
the step and against the episode, the student's greedy probes where it probed) and the final bars."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from curriculum.sweep.curves import CURVE_POINTS, MASTERY, WINDOW
from curriculum.sweep.results import over_seeds, summary
from marine_zoo.fileio import atomic_write

SUCCESS = f"success (last {WINDOW} episodes)"
RETURN = f"training return (last {WINDOW} episodes)"


def figures(out: Path, rows: list[dict], references: dict) -> None:
    """curves.png: each setting's mean training success against the step with its 95% band over seeds,
    and the mean greedy probe (with its interval) where the trials probed; returns.png: the training
    return against the step; episodes.png: success and return against the episode (the paper's axis),
    the mastery threshold marked; bars.png: final success and goal time per setting with 95% intervals,
    the references as lines. The curves older trials did not record are left out (returns.png and
    episodes.png are drawn when any trial has them)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    _curves(ax, rows, "curve", 1, _first_grid, (0.0, 1.0), probes=0)
    ax.set(xlabel="training step", ylabel=SUCCESS, ylim=(0, 1.02))
    ax.legend(fontsize=8)
    _save(fig, out / "curves.png")

    if any("return_curve" in r for r in rows):
        fig, ax = plt.subplots(figsize=(7, 4))
        _curves(ax, rows, "return_curve", 1, _first_grid, (-math.inf, math.inf))
        ax.set(xlabel="training step", ylabel=RETURN)
        ax.legend(fontsize=8)
        _save(fig, out / "returns.png")

    if any("episode_curve" in r for r in rows):
        fig, axes = plt.subplots(1, 2, figsize=(12, 4))
        _curves(axes[0], rows, "episode_curve", 1, _shared_grid, (0.0, 1.0), probes=1)
        axes[0].axhline(MASTERY, ls=":", color="gray", lw=1, label=f"mastery ({MASTERY})")
        axes[0].set(xlabel="training episode", ylabel=SUCCESS, ylim=(0, 1.02))
        _curves(axes[1], rows, "episode_curve", 2, _shared_grid, (-math.inf, math.inf))
        axes[1].set(xlabel="training episode", ylabel=RETURN)
        for ax in axes:
            ax.legend(fontsize=7)
        fig.tight_layout()
        _save(fig, out / "episodes.png")

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    entries = summary(rows)
    x = np.arange(len(entries))
    panels = ((axes[0], "success_rate", "success"), (axes[1], "goal_time", "goal time (steps)"))
    for ax, metric, name in panels:
        mean = np.array([e[metric][0] for e in entries])
        err = np.array([[e[metric][0] - e[metric][1], e[metric][2] - e[metric][0]] for e in entries]).T
        # an unbounded side (goal time over one seed) is drawn up to the tallest bar's finite reach
        top = np.nanmax(np.where(np.isfinite(err[1]), mean + err[1], mean), initial=0.0)
        err = np.where(np.isinf(err), np.clip(top - mean, 0, None), np.nan_to_num(err))
        ax.bar(x, np.nan_to_num(mean), yerr=err, capsize=4, color="tab:blue", alpha=0.8)
        labels = [e["label"] if e["n"][metric] == e["seeds"] else f"{e['label']} (n={e['n'][metric]})"
                  for e in entries]  # fmt: skip
        ax.set_xticks(x, labels, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(name)
    for task, refs in references.items():
        for (name, r), style in zip(refs.items(), (":", "--", "-.")):
            rate = r["success_rate"]["value"]
            axes[0].axhline(rate, ls=style, color="gray", lw=1, label=f"{name} ({task})")
    axes[0].set_ylim(0, 1.02)
    if references:  # the reference lines are the only labelled artists
        axes[0].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, out / "bars.png")


def _first_grid(curves: list) -> np.ndarray:
    """The first trial's x: the step curves all end at the budget, so it spans what every trial has."""
    return np.asarray(curves[0][0])


def _shared_grid(curves: list) -> np.ndarray:
    """The x range every trial covers (a trial that plays more episodes in its budget reaches further)."""
    start, end = max(c[0][0] for c in curves), min(c[0][-1] for c in curves)
    return np.linspace(start, max(start, end), CURVE_POINTS)


def _curves(ax, rows: list[dict], key: str, measure: int, grid_of, bounds: tuple[float, float],
            probes: int | None = None) -> None:  # fmt: skip
    """Per setting, the mean over its trials of row[key]'s ``measure`` row against its x row, with the 95%
    t band inside ``bounds``; with ``probes`` (the x row of the probes: 0 steps, 1 episodes), the mean of
    each greedy probe over the trials that probed, with its interval."""
    from agents.stats import t_ppf

    for label in dict.fromkeys(r["label"] for r in rows):
        mine = [r for r in rows if r["label"] == label]
        curves = [r[key] for r in mine if key in r]
        if not curves:
            continue
        grid = grid_of(curves)
        values = np.array([np.interp(grid, c[0], c[measure]) for c in curves])
        mean = values.mean(axis=0)
        shown = label if len(curves) == len(mine) else f"{label} (n={len(curves)})"  # older trials lack it
        (line,) = ax.plot(grid, mean, label=shown)
        if len(values) > 1:
            half = t_ppf(0.975, len(values) - 1) * values.std(axis=0, ddof=1) / math.sqrt(len(values))
            ax.fill_between(grid, np.clip(mean - half, *bounds), np.clip(mean + half, *bounds), alpha=0.2)
        probed = [r["probes"] for r in mine if "probes" in r]
        if probes is not None and probed:
            count = min(len(p[0]) for p in probed)  # the probes every trial made
            x = np.mean([p[probes][:count] for p in probed], axis=0)
            at = [over_seeds([p[2][i] for p in probed], (0.0, 1.0)) for i in range(count)]
            mid = np.array([a[0] for a in at])
            err = np.array([[a[0] - a[1] for a in at], [a[2] - a[0] for a in at]])
            ax.errorbar(x, mid, yerr=err, fmt="o", ms=4, capsize=3, color=line.get_color(),
                        label=f"{label}: greedy probe")  # fmt: skip


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    atomic_write(path, lambda f: fig.savefig(f, dpi=110, format="png"))
    plt.close(fig)
