"""BeliefSchedule against Eq. 11 (the learner's draws against it are in test_transfer.py)."""

import pytest

from agents.schedule import BeliefSchedule


def test_probabilities_follow_eq_11_at_zero_inside_at_and_after_t_trans():
    s = BeliefSchedule(beta0=0.9, t_trans=700, t_expl=1000, eps_start=1.0, eps_end=0.01, concavity=2)
    eps = lambda t: 0.01 + 0.99 * (1 - (t / 1000) ** 2)  # noqa: E731
    assert s.probabilities(0) == pytest.approx((0.9, 0.0 * 0.1 + 1.0 * 0.1, 0.0))
    p1 = 0.9 * (1 - 350 / 700)
    assert s.probabilities(350) == pytest.approx((p1, eps(350) * (1 - p1), (1 - eps(350)) * (1 - p1)))
    assert s.probabilities(700) == pytest.approx((0.0, eps(700), 1 - eps(700)))
    assert s.probabilities(900) == pytest.approx((0.0, eps(900), 1 - eps(900)))
    assert s.probabilities(5000) == pytest.approx((0.0, 0.01, 0.99))
    for t in range(0, 1200, 7):
        assert sum(s.probabilities(t)) == pytest.approx(1.0)


def test_concavity_one_is_linear_and_two_stays_higher_early():
    linear = BeliefSchedule(0.0, 0, 100, 1.0, 0.0, concavity=1)
    concave = BeliefSchedule(0.0, 0, 100, 1.0, 0.0, concavity=2)
    assert [linear.epsilon(t) for t in (0, 25, 50, 100)] == pytest.approx([1.0, 0.75, 0.5, 0.0])
    assert concave.epsilon(50) == pytest.approx(0.75)
    assert BeliefSchedule.scratch(100, 1.0, 0.0) == linear


def test_p1_is_clipped_to_a_probability():
    assert BeliefSchedule(5.0, 100, 100).probabilities(0)[0] == 1.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"beta0": 0.5, "t_trans": 10, "t_expl": 5}, "t_expl >= t_trans"),
        ({"beta0": -0.1, "t_trans": 1, "t_expl": 5}, "beta0"),
        ({"beta0": 0.5, "t_trans": -1, "t_expl": 5}, "t_trans"),
        ({"beta0": 0.5, "t_trans": 1, "t_expl": 5, "eps_end": 0.5, "eps_start": 0.2}, "eps_end"),
        ({"beta0": 0.5, "t_trans": 1, "t_expl": 5, "concavity": 0}, "concavity"),
    ],
)
def test_invalid_schedules_are_refused_naming_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BeliefSchedule(**kwargs)


def test_negative_step_is_refused():
    with pytest.raises(ValueError, match="step t"):
        BeliefSchedule(0.5, 10, 10).probabilities(-1)
