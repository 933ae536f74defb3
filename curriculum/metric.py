"""The paper's task complexity and inter-task similarity (Eqs. 1-3).

A task sits at a point (OD, NO, VD) of the complexity space: obstacle dynamics (1 static, 2 moving),
the number of obstacles and target ships, and vehicle dynamics (1 small own ship, 2 large). Complexity
is the weighted length of that vector; similarity is 1 / (1 + the weighted distance between two points).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from marine_zoo.spec import TaskSpec, get_task

#: The paper's weights (lambda_1, lambda_2, lambda_3) for (OD, NO, VD): moving targets weigh most.
PAPER_WEIGHTS = (3.0, 1.5, 1.0)
#: Equal weights turn Eq. 3 into Eq. 2.
EQUAL_WEIGHTS = (1.0, 1.0, 1.0)

Features = tuple[float, float, float]
TaskLike = str | TaskSpec | Sequence[float]


def _three_numbers(what: str, value) -> Features:
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be three numbers, got {value!r}") from None
    if len(numbers) != 3 or not all(math.isfinite(v) and v >= 0 for v in numbers):
        raise ValueError(f"{what} must be three finite numbers >= 0, got {value!r}")
    return numbers  # type: ignore[return-value]


def features_of(task: TaskLike) -> Features:
    """(OD, NO, VD) of a task name (``marine_zoo.TASKS``), a ``TaskSpec``, or a features triple."""
    if isinstance(task, str):
        return _three_numbers("features", get_task(task).features)
    if isinstance(task, TaskSpec):
        return _three_numbers("features", task.features)
    return _three_numbers("features (OD, NO, VD)", task)


def check_weights(weights: Sequence[float]) -> Features:
    """The weights as floats; three finite numbers >= 0, not all zero, or a ValueError naming them."""
    w = _three_numbers("weights (lambda_1, lambda_2, lambda_3)", weights)
    if not any(w):
        raise ValueError(f"weights must not all be zero, got {weights!r}")
    return w


def complexity(features: TaskLike, weights: Sequence[float] = PAPER_WEIGHTS) -> float:
    """Eq. 1: sqrt(l1 OD^2 + l2 NO^2 + l3 VD^2). ``complexity("A") == complexity((1, 1, 1)) == 2.345...``"""
    f, w = features_of(features), check_weights(weights)
    return math.sqrt(math.fsum(wi * fi * fi for wi, fi in zip(w, f, strict=True)))


def similarity(a: TaskLike, b: TaskLike, weights: Sequence[float] = PAPER_WEIGHTS) -> float:
    """Eq. 3: 1 / (1 + sqrt(l1 dOD^2 + l2 dNO^2 + l3 dVD^2)); ``weights=EQUAL_WEIGHTS`` gives Eq. 2."""
    fa, fb, w = features_of(a), features_of(b), check_weights(weights)
    return 1.0 / (1.0 + math.sqrt(math.fsum(wi * (x - y) ** 2 for wi, x, y in zip(w, fa, fb, strict=True))))


def similarity_matrix(tasks: Sequence[TaskLike], weights: Sequence[float] = PAPER_WEIGHTS) -> np.ndarray:
    """The symmetric matrix of ``similarity`` between every pair of ``tasks`` (ones on the diagonal)."""
    if len(tasks) == 0:
        raise ValueError("similarity_matrix needs at least one task, got none")
    feats = [features_of(t) for t in tasks]
    return np.array([[similarity(a, b, weights) for b in feats] for a in feats])
