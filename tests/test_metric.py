"""curriculum.metric: Eqs. 1-3 reproduce Table 4 (with DESIGN's corrections) and refuse bad input."""

import itertools
import math

import numpy as np
import pytest

from curriculum.cli import main
from curriculum.metric import EQUAL_WEIGHTS, complexity, features_of, similarity, similarity_matrix
from marine_zoo.spec import TASKS, TaskSpec

TABLE4_COMPLEXITY = {"A": 2.345, "B": 3.162, "C": 3.808, "D": 4.359}
TABLE4_SIMILARITY = {
    ("A", "B"): 0.449,
    ("A", "C"): 0.366,
    ("A", "D"): 0.320,
    ("B", "C"): 0.320,
    ("B", "D"): 0.366,
    ("C", "D"): 0.449,  # the paper prints 0.499; its own formula gives 0.449
}


def test_task_features_follow_the_paper_assumptions():
    assert features_of("A") == (1, 1, 1)
    assert features_of("B") == (1, 2, 1)
    assert features_of("C") == (2, 1, 1)
    assert features_of("D") == (2, 2, 1)  # the paper prints (2, 2, 2); its Table 4 needs VD = 1
    assert features_of("DLarge") == (2, 2, 2)


@pytest.mark.parametrize("task", "ABCD")
def test_table4_complexity(task):
    assert round(complexity(task), 3) == TABLE4_COMPLEXITY[task]
    assert complexity(task) == complexity(TASKS[task]) == complexity(TASKS[task].features)


@pytest.mark.parametrize("pair", list(TABLE4_SIMILARITY))
def test_table4_similarity(pair):
    a, b = pair
    assert round(similarity(a, b), 3) == TABLE4_SIMILARITY[pair]
    assert similarity(a, b) == similarity(b, a)


def test_similarity_matrix_is_table4():
    m = similarity_matrix(list("ABCD"))
    assert m.shape == (4, 4)
    np.testing.assert_array_equal(np.diag(m), 1.0)
    np.testing.assert_array_equal(m, m.T)
    for (a, b), value in TABLE4_SIMILARITY.items():
        assert round(m["ABCD".index(a), "ABCD".index(b)], 3) == value


def test_equal_weights_give_eq2():
    # Eq. 2: the plain Euclidean distance; A and D differ by (1, 1, 0).
    assert similarity("A", "D", weights=EQUAL_WEIGHTS) == pytest.approx(1 / (1 + math.sqrt(2)))
    assert complexity("D", weights=EQUAL_WEIGHTS) == pytest.approx(3.0)


def test_weights_change_the_metric():
    # Weighing OD alone: A and B (static either way) become identical, A and C far apart.
    assert similarity("A", "B", weights=(1, 0, 0)) == 1.0
    assert similarity("A", "C", weights=(1, 0, 0)) == 0.5


def test_similarity_is_one_only_for_the_same_point_of_the_cube():
    for a, b in itertools.combinations(TASKS, 2):
        assert 0 < similarity(a, b) < 1
    assert similarity("C", TaskSpec("OtherC", n_targets=1, target_speed=5.0)) == 1.0


def test_custom_taskspec_features():
    three = TaskSpec("Three", n_obstacles=3)
    assert features_of(three) == (1, 3, 1)
    assert complexity(three) == pytest.approx(math.sqrt(3 + 1.5 * 9 + 1))


@pytest.mark.parametrize(
    "bad",
    [(1, 1), (1, 1, 1, 1), (1, -1, 1), (1, math.nan, 1), ("x", 1, 1), 5, None],
)
def test_bad_features_raise_naming_them(bad):
    with pytest.raises(ValueError, match="features"):
        complexity(bad)
    with pytest.raises(ValueError, match="features"):
        similarity("A", bad)


def test_unknown_task_name_raises_naming_it():
    with pytest.raises(ValueError, match="'E'.*allowed"):
        complexity("E")


@pytest.mark.parametrize("bad", [(0, 0, 0), (1, 1), (3, -1.5, 1), (math.inf, 1, 1), "31"])
def test_bad_weights_raise_naming_them(bad):
    with pytest.raises(ValueError, match="weights"):
        complexity("A", weights=bad)
    with pytest.raises(ValueError, match="weights"):
        similarity_matrix(["A", "B"], weights=bad)


def test_similarity_matrix_needs_tasks():
    with pytest.raises(ValueError, match="at least one task"):
        similarity_matrix([])


def test_tasks_command_prints_features_complexity_and_the_matrix(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    assert "| D      | 2  | 2  | 1  | 4.359      |" in out
    assert "| DLarge | 2  | 2  | 2  | 4.690      |" in out
    assert "| C      | 0.366 | 0.320 | 1.000 | 0.449 |" in out  # Table 4's row for C, then C-D


def test_tasks_command_takes_tasks_and_weights(capsys):
    assert main(["tasks", "--tasks", "A, D", "--weights", "1,1,1"]) == 0
    out = capsys.readouterr().out
    assert "| D    | 2  | 2  | 1  | 3.000      |" in out
    assert "| A | 1.000 | 0.414 |" in out
    assert "ALarge" not in out


def test_tasks_command_reports_bad_input(capsys):
    assert main(["tasks", "--weights", "3,x,1"]) == 2
    assert "must be three numbers, got ['3', 'x', '1']" in capsys.readouterr().err
    assert main(["tasks", "--tasks", "A,E"]) == 2
    assert "unknown task 'E'" in capsys.readouterr().err
