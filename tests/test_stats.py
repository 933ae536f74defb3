"""agents.stats: the quantiles and intervals agree with scipy, and the edge cases stay sane."""

import math

import numpy as np
import pytest
from scipy import stats as sps

from agents.stats import (
    difference_interval,
    mean_interval,
    normal_ppf,
    ratio_interval,
    t_cdf,
    t_ppf,
    wilson_interval,
)

DFS = [0.5, 1, 2, 3, 4.5, 9, 30, 200, 1e5]
PS = [1e-6, 0.01, 0.025, 0.3, 0.5, 0.8, 0.95, 0.975, 0.995, 1 - 1e-6]


@pytest.mark.parametrize("df", DFS)
def test_t_quantile_and_cdf_match_scipy(df):
    for p in PS:
        assert t_ppf(p, df) == pytest.approx(sps.t.ppf(p, df), rel=1e-9, abs=1e-9)
    for x in [-40.0, -2.5, -0.3, 0.0, 0.7, 1.96, 12.0]:
        assert t_cdf(x, df) == pytest.approx(sps.t.cdf(x, df), abs=1e-10)


def test_normal_quantile_matches_scipy():
    for p in PS:
        assert normal_ppf(p) == pytest.approx(sps.norm.ppf(p), rel=1e-12)


@pytest.mark.parametrize("bad", [0.0, 1.0, -0.1, 1.5])
def test_quantiles_reject_probabilities_outside_the_open_unit_interval(bad):
    with pytest.raises(ValueError, match="probability"):
        t_ppf(bad, 3)
    with pytest.raises(ValueError, match="probability"):
        normal_ppf(bad)


@pytest.mark.parametrize("df", [0, -1, math.inf, math.nan])
def test_t_rejects_bad_degrees_of_freedom(df):
    with pytest.raises(ValueError, match="degrees of freedom"):
        t_ppf(0.9, df)


@pytest.mark.parametrize("k, n", [(0, 1), (0, 20), (3, 10), (250, 500), (499, 500), (20, 20)])
def test_wilson_matches_scipy(k, n):
    z = sps.norm.ppf(0.975)
    expected = sps.binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson_interval(k, n, z=z)
    assert (lo, hi) == pytest.approx((expected.low, expected.high), abs=1e-12)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_is_exact_at_the_ends():
    assert wilson_interval(0, 50)[0] == 0.0
    assert wilson_interval(50, 50)[1] == 1.0


@pytest.mark.parametrize("k, n, z", [(-1, 10, 1.96), (11, 10, 1.96), (0, 0, 1.96), (1, 2, 0.0)])
def test_wilson_rejects_bad_counts(k, n, z):
    with pytest.raises(ValueError, match=r"successes|n must|z must"):
        wilson_interval(k, n, z)


def test_mean_interval_matches_scipy_t_interval():
    values = np.random.default_rng(0).normal(3.0, 2.0, size=7)
    mean, lo, hi = mean_interval(values, confidence=0.9)
    exp_lo, exp_hi = sps.t.interval(0.9, len(values) - 1, loc=values.mean(), scale=sps.sem(values))
    assert (mean, lo, hi) == pytest.approx((values.mean(), exp_lo, exp_hi), rel=1e-9)


def test_mean_interval_of_one_value_is_that_value():
    assert mean_interval([0.42]) == (0.42, 0.42, 0.42)


def test_mean_interval_rejects_empty_nonfinite_and_bad_confidence():
    with pytest.raises(ValueError, match="at least one value"):
        mean_interval([])
    with pytest.raises(ValueError, match="finite"):
        mean_interval([1.0, math.nan])
    with pytest.raises(ValueError, match="confidence"):
        mean_interval([1.0, 2.0], confidence=95)


def test_difference_interval_matches_scipy_welch():
    rng = np.random.default_rng(1)
    a, b = rng.normal(1.0, 1.0, size=5), rng.normal(0.0, 3.0, size=9)
    diff, lo, hi = difference_interval(a, b)
    ci = sps.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert (diff, lo, hi) == pytest.approx((a.mean() - b.mean(), ci.low, ci.high), rel=1e-9)


def test_difference_interval_with_one_seed_a_side_claims_nothing():
    assert difference_interval([1.0], [0.0, 0.5]) == (0.75, -math.inf, math.inf)


def test_difference_interval_without_spread_is_a_point():
    assert difference_interval([1.0, 1.0], [0.25, 0.25, 0.25]) == (0.75, 0.75, 0.75)


def test_ratio_interval_is_the_log_scale_welch_interval():
    rng = np.random.default_rng(2)
    a, b = rng.uniform(0.5, 1.0, size=6), rng.uniform(0.2, 0.6, size=4)
    ratio, lo, hi = ratio_interval(a, b)
    assert ratio == pytest.approx(a.mean() / b.mean())
    # symmetric on the log scale, and with the delta-method width
    assert lo * hi == pytest.approx(ratio**2)
    se2a, se2b = a.var(ddof=1) / (6 * a.mean() ** 2), b.var(ddof=1) / (4 * b.mean() ** 2)
    df = (se2a + se2b) ** 2 / (se2a**2 / 5 + se2b**2 / 3)
    assert math.log(hi / ratio) == pytest.approx(sps.t.ppf(0.975, df) * math.sqrt(se2a + se2b))


def test_ratio_interval_edge_cases():
    assert ratio_interval([0.0, 0.0], [0.5, 0.7]) == (0.0, 0.0, 0.0)
    ratio, lo, hi = ratio_interval([0.3, 0.4], [0.0, 0.0])
    assert ratio == math.inf and math.isnan(lo) and math.isnan(hi)
    assert ratio_interval([0.4], [0.2, 0.2]) == pytest.approx((2.0, 0.0, math.inf))
    with pytest.raises(ValueError, match="non-negative"):
        ratio_interval([0.5, -0.1], [0.3, 0.3])


def test_mean_interval_stays_in_the_physical_range_it_is_given():
    values = [0.99, 1.0, 0.93]  # success rates near 1: the t interval reaches past it
    mean, lo, hi = mean_interval(values)
    assert hi > 1.0
    assert mean_interval(values, bounds=(0.0, 1.0)) == (mean, lo, 1.0)
