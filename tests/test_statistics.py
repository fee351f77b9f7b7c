"""The statistics module: known values, CI coverage on synthetic data, degenerate inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from baselines.bench import statistics as st


def test_iqm_drops_a_quarter_at_each_end():
    assert st.iqm(np.array([1.0, 2.0, 3.0, 4.0, 100.0])) == pytest.approx(3.0)
    assert st.iqm(np.arange(8.0)) == pytest.approx(np.mean([2, 3, 4, 5]))


def test_per_seed_final_and_auc():
    table = np.array([np.arange(30.0), np.full(30, 2.0)])
    assert st.per_seed_final(table).tolist() == [pytest.approx(np.mean(np.arange(20, 30))), 2.0]
    assert st.per_seed_auc(table).tolist() == [pytest.approx(14.5), 2.0]
    # runs shorter than 20 epochs: the last half
    assert st.final_epochs(8) == 4 and st.final_epochs(15) == 7 and st.final_epochs(300) == 10
    assert st.final_epochs(1) == 1
    with pytest.raises(ValueError, match="seeds, epochs"):
        st.per_seed_final(np.zeros(3))


def test_nan_epochs_are_skipped_and_empty_seeds_dropped():
    table = np.array([[1.0, np.nan, 3.0, np.nan], [np.nan] * 4, [2.0, 2.0, 2.0, 2.0], [0.0, 1.0, 2.0, 3.0]])
    finals = st.per_seed_final(table)  # last 2 epochs
    assert finals[0] == 3.0 and math.isnan(finals[1]) and finals[2] == 2.0 and finals[3] == 2.5
    estimate = st.interval(finals)
    assert estimate.n == 3 and estimate.value == pytest.approx(2.5) and estimate.has_ci


def test_one_or_two_seeds_give_no_interval():
    one = st.interval([0.7])
    assert one.value == 0.7 and one.n == 1 and not one.has_ci
    assert "no CI" in one.text()
    two = st.interval([0.1, 0.3])
    assert two.value == pytest.approx(0.2) and not two.has_ci
    assert math.isnan(st.interval([]).value) and st.interval([]).text() == "-"
    assert not st.probability_of_improvement([1.0, 2.0], [0.0, 0.5, 0.2]).has_ci
    mean, low, high = st.curve_band(np.array([[1.0, 2.0]]))
    assert mean.tolist() == [1.0, 2.0] and np.isnan(low).all() and np.isnan(high).all()


def test_constant_values_give_a_point_interval():
    flat = st.interval([1.0, 1.0, 1.0, 1.0])
    assert (flat.value, flat.low, flat.high) == (1.0, 1.0, 1.0)
    same = st.probability_of_improvement([1.0] * 4, [1.0] * 4)
    assert (same.value, same.low, same.high) == (0.5, 0.5, 0.5)
    mean, low, high = st.curve_band(np.ones((4, 3)))
    assert mean.tolist() == low.tolist() == high.tolist() == [1.0, 1.0, 1.0]


def test_probability_of_improvement_known_values():
    assert st.probability_of_improvement([3.0, 4.0, 5.0], [0.0, 1.0, 2.0]).value == 1.0
    assert st.probability_of_improvement([0.0, 1.0, 2.0], [3.0, 4.0, 5.0]).value == 0.0
    # ties count half: x = [1, 3, 5] vs y = [3, 3, 3]: 3 of 9 pairs above, 3 tied
    assert st.probability_of_improvement([1.0, 3.0, 5.0], [3.0, 3.0, 3.0]).value == pytest.approx(0.5)
    separated = st.probability_of_improvement([10.0, 11.0, 12.0, 13.0], [0.0, 1.0, 2.0])
    assert separated.low == separated.high == 1.0  # every resample keeps every pair ordered
    difference = st.difference([3.0, 4.0, 5.0], [0.0, 1.0, 2.0])
    assert difference.value == pytest.approx(3.0) and difference.low <= 3.0 <= difference.high


def test_intervals_are_deterministic():
    values = np.random.default_rng(3).normal(size=7)
    assert st.interval(values) == st.interval(values)
    assert st.interval(values, "iqm") != st.interval(values)
    with pytest.raises(ValueError, match="statistic"):
        st.interval(values, "median")


def test_mean_interval_covers_the_true_mean_about_95_percent():
    rng = np.random.default_rng(0)
    trials = 300
    hits = 0
    for _ in range(trials):
        estimate = st.interval(rng.normal(2.0, 1.0, size=12))
        hits += estimate.low <= 2.0 <= estimate.high
    # a percentile bootstrap under-covers a little at n = 12 (about 92%); far off means a bug
    assert 0.86 <= hits / trials <= 0.99


def test_probability_of_improvement_interval_covers_the_true_value():
    rng = np.random.default_rng(1)
    truth = norm.cdf(1.0 / math.sqrt(2.0))  # P(X > Y) for X ~ N(1, 1), Y ~ N(0, 1)
    trials = 200
    hits = sum(
        (e := st.probability_of_improvement(rng.normal(1.0, 1.0, 15), rng.normal(0.0, 1.0, 15))).low
        <= truth
        <= e.high
        for _ in range(trials)
    )
    assert 0.85 <= hits / trials <= 0.99


def test_curve_band_contains_the_mean_and_shrinks_with_seeds():
    rng = np.random.default_rng(2)
    few = rng.normal(size=(4, 50))
    many = rng.normal(size=(40, 50))
    for table in (few, many):
        mean, low, high = st.curve_band(table)
        assert np.all(low <= mean) and np.all(mean <= high)
    width = lambda t: np.mean(st.curve_band(t)[2] - st.curve_band(t)[1])  # noqa: E731
    assert width(many) < 0.6 * width(few)
    nan_epoch = few.copy()
    nan_epoch[0, 5] = np.nan
    mean, low, high = st.curve_band(nan_epoch)
    assert np.isfinite(mean[5]) and np.isfinite(low[5])
