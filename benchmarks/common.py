"""Shared helpers for the benchmark scripts: fair thread settings, a rate timer, a Markdown table."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence


def single_threaded() -> None:
    """One thread per library: the machine's cores are shared, and vector envs bring their own processes."""
    import cv2
    import torch

    cv2.setNumThreads(1)
    torch.set_num_threads(1)


def per_second(call: Callable[[], object], seconds: float, warmup: int = 20) -> float:
    """Calls of ``call`` per second of wall time, timed over at least ``seconds`` after a warm-up."""
    for _ in range(warmup):
        call()
    n, batch = 0, 16
    start = time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for _ in range(batch):
            call()
        n += batch
    return n / elapsed


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Rows as a Markdown table (what docs/benchmarks.md holds, pasted as printed)."""
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)
