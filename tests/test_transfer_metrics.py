"""agents.transfer_metrics: known answers on synthetic curves, metrics.csv reading, negative transfer."""

import csv
import json
import math

import numpy as np
import pytest

from agents.stats import difference_interval, mean_interval, ratio_interval
from agents.transfer_metrics import (
    as_curve,
    common_grid,
    curve_from_metrics,
    resample,
    transfer_report,
)

STEPS = np.linspace(0.0, 1000.0, 11)
COLUMNS = "episode,step,return,length,event,success,efficiency,epsilon,p1,n_transfer,n_explore,n_exploit,"
COLUMNS += "n_disagree,loss"


def flat(level: float, steps=STEPS):
    return steps, np.full_like(steps, level)


def ramp(at_zero: float, slope: float, steps=STEPS):
    return steps, np.clip(at_zero + slope * steps, 0.0, 1.0)


def test_flat_curves_give_their_levels_with_the_stats_intervals():
    transfer = [flat(v) for v in (0.6, 0.7, 0.8)]
    scratch = [flat(v) for v in (0.2, 0.3, 0.4)]
    report = transfer_report(transfer, scratch)
    for c in (report.jumpstart, report.auc, report.final):
        assert c.transfer == pytest.approx(mean_interval([0.6, 0.7, 0.8]))
        assert c.scratch == pytest.approx(mean_interval([0.2, 0.3, 0.4]))
        assert c.difference == pytest.approx(difference_interval([0.6, 0.7, 0.8], [0.2, 0.3, 0.4]))
        assert c.difference[0] == pytest.approx(0.4)
        assert not c.negative
    assert report.auc_ratio == pytest.approx(ratio_interval([0.6, 0.7, 0.8], [0.2, 0.3, 0.4]))
    assert report.auc_ratio[0] == pytest.approx(0.7 / 0.3)
    # nobody reaches 0.9: every run is censored at the end of the common range
    assert report.reached == (0, 0)
    assert report.time_to_threshold.transfer == (1000.0, 1000.0, 1000.0)
    assert not report.negative_transfer


def test_success_intervals_stay_between_0_and_1():
    transfer = [flat(v) for v in (0.95, 1.0, 0.90)]
    scratch = [flat(v) for v in (0.05, 0.0, 0.10)]
    report = transfer_report(transfer, scratch)
    for c in (report.jumpstart, report.auc, report.final):
        assert c.transfer[2] == 1.0 and c.scratch[1] == 0.0  # the raw t intervals pass 1 and 0
    assert transfer_report(transfer, scratch, bounds=None).final.transfer[2] > 1.0


def test_ramps_give_exact_times_areas_and_jumpstart():
    # transfer starts at 0.5 and gains 0.5 per 1000 steps: 0.9 at step 800, area 0.75
    # scratch starts at 0 and gains 1 per 1000 steps: 0.9 at step 900, area 0.5
    transfer = [ramp(0.5, 0.0005), ramp(0.4, 0.0006), ramp(0.6, 0.0004)]
    scratch = [ramp(0.0, 0.001), ramp(0.1, 0.0009), ramp(0.0, 0.0009)]
    report = transfer_report(transfer, scratch, threshold=0.9)
    assert report.jumpstart.transfer[0] == pytest.approx(0.5)
    assert report.jumpstart.difference[0] == pytest.approx(0.5 - 0.1 / 3)
    times_t = [800.0, 500 / 0.6, 750.0]
    times_s = [900.0, 800 / 0.9, 1000.0]
    # times stay in the compared range of steps [0, 1000]: scratch's t interval reaches past its end
    assert report.time_to_threshold.transfer == pytest.approx(mean_interval(times_t, bounds=(0, 1000)))
    assert report.time_to_threshold.scratch == pytest.approx(mean_interval(times_s, bounds=(0, 1000)))
    assert report.time_to_threshold.scratch[2] == 1000.0
    assert report.reached == (3, 3)
    assert report.auc.transfer[0] == pytest.approx(np.mean([0.75, 0.7, 0.8]))
    assert report.auc.scratch[0] == pytest.approx(np.mean([0.5, 0.55, 0.45]))
    assert report.final.transfer[0] == pytest.approx(1.0)
    assert report.final.scratch[0] == pytest.approx(np.mean([1.0, 1.0, 0.9]))
    assert not report.negative_transfer


def test_the_crossing_is_found_between_points():
    steps = np.array([0.0, 100.0, 200.0])
    report = transfer_report([(steps, [0.0, 0.5, 1.0])] * 2, [(steps, [0.0, 0.0, 0.6])] * 2, threshold=0.8)
    assert report.time_to_threshold.transfer[0] == pytest.approx(160.0)
    assert report.reached == (2, 0)


def test_only_the_common_step_range_counts():
    # A longer transfer run is judged over the scratch runs' 500 steps only.
    long = np.linspace(0, 2000, 21)
    transfer = [(long, np.where(long <= 500, 0.5, 1.0)), (long, np.where(long <= 500, 0.5, 1.0))]
    scratch = [flat(0.5, np.linspace(0, 500, 6)), flat(0.5, np.linspace(0, 500, 6))]
    report = transfer_report(transfer, scratch)
    assert (report.start, report.end) == (0.0, 500.0)
    assert report.auc.difference == (0.0, 0.0, 0.0)
    assert report.final.difference == (0.0, 0.0, 0.0)


def test_worse_than_scratch_beyond_the_interval_is_negative_transfer():
    transfer = [flat(v) for v in (0.2, 0.25, 0.3)]
    scratch = [ramp(0.7, 0.0002), ramp(0.75, 0.0002), ramp(0.8, 0.0002)]
    report = transfer_report(transfer, scratch, threshold=0.8)
    assert report.jumpstart.negative and report.auc.negative and report.final.negative
    # scratch reaches 0.8 (by step 500 at the latest), transfer never does: slower beyond the interval
    assert report.reached == (0, 3)
    assert report.time_to_threshold.negative
    assert report.negative_transfer
    assert report.auc_ratio[2] < 1.0


def test_overlapping_results_are_not_flagged():
    transfer = [flat(v) for v in (0.3, 0.6, 0.9)]
    scratch = [flat(v) for v in (0.5, 0.6, 0.7)]
    report = transfer_report(transfer, scratch)
    assert report.auc.difference[1] < 0 < report.auc.difference[2]
    assert not report.negative_transfer


def test_one_seed_a_side_never_claims_negative_transfer():
    report = transfer_report([flat(0.1)], [flat(0.9)])
    assert report.auc.difference == (pytest.approx(-0.8), -math.inf, math.inf)
    assert not report.negative_transfer


def test_report_table_and_json():
    report = transfer_report([ramp(0.5, 0.0005), ramp(0.4, 0.0006)], [ramp(0.0, 0.001), ramp(0.1, 0.0009)])
    text = report.table()
    assert "| initial performance |" in text and "| final performance |" in text
    assert "steps to 0.9 (reached by 2/2 and 2/2)" in text
    data = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    assert data["auc"]["difference"][0] == pytest.approx(report.auc.difference[0])
    assert data["negative_transfer"] is False and data["final"]["negative"] is False
    one_seed = transfer_report([flat(0.1)], [flat(0.9)]).to_dict()
    assert one_seed["auc"]["difference"][1:] == [None, None]  # infinite bounds are not valid JSON


def write_metrics(path, successes, losses=None, lengths=None):
    lengths = lengths or [10] * len(successes)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS.split(","))
        step = 0
        for i, (s, n) in enumerate(zip(successes, lengths, strict=True)):
            step += n
            loss = "" if losses is None else losses[i]
            w.writerow(
                [
                    i,
                    step,
                    200 if s else -200,
                    n,
                    "goal" if s else "collision",
                    s,
                    0.5 * s,
                    0.1,
                    0,
                    0,
                    0,
                    n,
                    0,
                    loss,
                ]
            )


def test_curve_from_metrics_is_a_full_window_moving_average(tmp_path):
    write_metrics(tmp_path / "metrics.csv", [0, 0, 1, 1, 1, 0, 1, 1], lengths=[5, 10, 5, 10, 5, 10, 5, 10])
    steps, values = curve_from_metrics(tmp_path, window=4)  # the run directory works as well as the file
    np.testing.assert_array_equal(steps, [30, 35, 45, 50, 60])
    np.testing.assert_allclose(values, [0.5, 0.75, 0.75, 0.75, 0.75])
    steps, values = curve_from_metrics(tmp_path / "metrics.csv", column="efficiency", window=1)
    np.testing.assert_allclose(values, 0.5 * np.array([0, 0, 1, 1, 1, 0, 1, 1]))


def test_episodes_that_end_on_one_step_give_one_point_there(tmp_path):
    """A batched env's worlds end episodes on the same global step: the curve keeps the last average."""
    write_metrics(tmp_path / "metrics.csv", [0, 0, 1, 1, 1, 0], lengths=[5, 5, 0, 5, 0, 5])  # steps 5..20
    steps, values = curve_from_metrics(tmp_path, window=2)
    np.testing.assert_array_equal(steps, [10, 15, 20])
    np.testing.assert_allclose(values, [0.5, 1.0, 0.5])


def test_curve_from_metrics_skips_empty_cells(tmp_path):
    write_metrics(tmp_path / "metrics.csv", [0] * 5, losses=["", "", "3.0", "1.0", "2.0"])
    steps, values = curve_from_metrics(tmp_path, column="loss", window=2)
    np.testing.assert_array_equal(steps, [40, 50])
    np.testing.assert_allclose(values, [2.0, 1.5])


def test_curves_from_metrics_feed_a_report(tmp_path):
    for name, pattern in (
        ("t0", [1, 1, 0, 1] * 10),
        ("t1", [1, 0, 1, 1] * 10),
        ("s0", [0, 0, 1, 0] * 10),
        ("s1", [0, 1, 0, 0] * 10),
    ):
        (tmp_path / name).mkdir()
        write_metrics(tmp_path / name / "metrics.csv", pattern)
    curves = {n: curve_from_metrics(tmp_path / n, window=20) for n in ("t0", "t1", "s0", "s1")}
    report = transfer_report([curves["t0"], curves["t1"]], [curves["s0"], curves["s1"]])
    assert report.final.difference[0] == pytest.approx(0.5)
    assert (report.start, report.end) == (200.0, 400.0)


def test_curve_from_metrics_rejects_bad_input(tmp_path):
    write_metrics(tmp_path / "metrics.csv", [1, 0, 1])
    with pytest.raises(ValueError, match="no column 'succes'.*episode"):
        curve_from_metrics(tmp_path, column="succes")
    with pytest.raises(ValueError, match="3 episodes .* fewer than window=100"):
        curve_from_metrics(tmp_path)
    with pytest.raises(ValueError, match="window must be >= 1"):
        curve_from_metrics(tmp_path, window=0)
    with pytest.raises(FileNotFoundError):
        curve_from_metrics(tmp_path / "nowhere")


def test_common_grid_puts_curves_on_shared_steps():
    a = (np.array([0.0, 100.0, 300.0]), np.array([0.0, 1.0, 1.0]))
    b = (np.array([50.0, 250.0]), np.array([0.0, 0.4]))
    grid, values = common_grid([a, b], points=3)
    np.testing.assert_allclose(grid, [50, 150, 250])
    np.testing.assert_allclose(values, [[0.5, 1.0, 1.0], [0.0, 0.2, 0.4]])
    with pytest.raises(ValueError, match="leaves the curve"):
        resample(as_curve(b), np.array([0.0, 100.0]))
    with pytest.raises(ValueError, match="points must be >= 2"):
        common_grid([a, b], points=1)


@pytest.mark.parametrize(
    "curve, match",
    [
        (([0, 1, 2], [0.1, 0.2]), "equal, non-zero length"),
        (([], []), "equal, non-zero length"),
        (([0, 2, 2], [0.1, 0.2, 0.3]), "strictly increase; step 2 follows 2"),
        (([0, 1, 2], [0.1, math.nan, 0.3]), "non-finite"),
    ],
)
def test_bad_curves_raise_naming_the_curve(curve, match):
    with pytest.raises(ValueError, match=match):
        transfer_report([curve], [flat(0.5)])


def test_report_needs_overlapping_curves_on_both_sides():
    with pytest.raises(ValueError, match="share no step range"):
        transfer_report([flat(0.5, np.array([0.0, 10.0]))], [flat(0.5, np.array([20.0, 30.0]))])
    with pytest.raises(ValueError, match="at least one transfer and one scratch curve"):
        transfer_report([flat(0.5)], [])
