"""Shared helpers for the benchmark scripts: fair thread settings, a rate timer, a Markdown table."""

from __future__ import annotations

import ast
import time
from collections.abc import Callable, Sequence


def parse_overrides(items: list[str]) -> dict:
    """``--set key=value`` items as a dict, each value a Python literal (``lr=1e-3``, ``sizes=(64, 64)``)."""
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = ast.literal_eval(value)
    return out


def single_threaded() -> None:
    """One thread per library: the machine's cores are shared, and vector envs bring their own processes."""
    import cv2
    import torch

    cv2.setNumThreads(1)
    torch.set_num_threads(1)


def per_second(
    call: Callable[[], object],
    seconds: float,
    repeats: int = 3,
    warmup: int = 20,
    clock: Callable[[], float] = time.process_time,
) -> float:
    """Calls of ``call`` per second of ``clock``: the best of ``repeats`` windows sharing ``seconds``.

    The default clock is this process's CPU time, so other processes on a shared machine do not count
    against it (what a dedicated core would give); pass ``time.perf_counter`` for anything whose work runs
    in other processes. The best window, as ``timeit`` advises: interference only ever slows a window.
    """
    for _ in range(warmup):
        call()
    best, batch = 0.0, 16
    for _ in range(repeats):
        n = 0
        start = clock()
        while (elapsed := clock() - start) < seconds / repeats:
            for _ in range(batch):
                call()
            n += batch
        best = max(best, n / elapsed)
    return best


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Rows as a Markdown table (what docs/benchmarks.md holds, pasted as printed)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
