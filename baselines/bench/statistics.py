"""The suite's statistics: per-seed scores, interquartile means, bootstrap CIs, probability of improvement.

Every number that ``soc-bench report``, ``plot``, the claim checks of
:mod:`baselines.bench.analysis` and the README's results table show comes from here, so
they agree with each other by construction.

The unit of evidence is the **seed**: a run's curve is first reduced to one number per seed
(the mean of its last :data:`LAST_EPOCHS` epochs, the last half of runs shorter than 20
epochs, or its mean over every epoch, the area under the curve per epoch), and the intervals
are over those per-seed numbers:

- :func:`interval`: a statistic (mean, or :func:`iqm`, the interquartile mean) with its
  95% percentile bootstrap confidence interval (``scipy.stats.bootstrap``, seeds resampled
  with replacement);
- :func:`probability_of_improvement`: ``P(X > Y) + P(X = Y) / 2`` for a seed X of one method
  and a seed Y of another (the Mann-Whitney U statistic over ``n * m``), with a two-sample
  bootstrap CI that resamples each method's seeds on their own (stratified by method);
- :func:`difference`: ``mean(X) - mean(Y)`` with the same two-sample bootstrap;
- :func:`curve_band`: per epoch, the mean over seeds and its bootstrap CI (the figures' bands).

The bootstrap draws from a generator seeded with :data:`BOOTSTRAP_SEED` on every call, so a
report is a pure function of its results.csv. Fewer than :data:`MIN_SEEDS` finite seeds give
no interval (``low`` and ``high`` are NaN): with 2 seeds against 2 no test reaches 5%
(the smallest one-sided permutation p-value is 1/6), so a claim needs 3 or more.
NaN epochs (an evaluation with no completed episode) are skipped inside a seed's mean; a seed
with no finite epoch at all is dropped.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
"""Confidence level of every interval."""
N_RESAMPLES = 4000
"""Bootstrap resamples per interval (percentile intervals; 4000 keeps the 2.5% tail's
Monte Carlo error near 0.25 percentage points)."""
BOOTSTRAP_SEED = 0
"""Seed of the bootstrap's generator, fresh on every call."""
LAST_EPOCHS = 10
"""The "final" score of a seed is its mean over this many last epochs (:func:`final_epochs`)."""
MIN_SEEDS = 3
"""Finite seeds a method needs for an interval (and so for a claim verdict)."""
IQM_CUT = 0.25
"""The interquartile mean drops this share of the values at each end (``scipy.stats.trim_mean``)."""


@dataclass(frozen=True)
class Interval:
    """A point estimate over seeds with its bootstrap confidence interval.

    Attributes:
        value: the statistic on the seeds (NaN with no finite seed).
        low, high: the ``CONFIDENCE`` interval's ends; NaN with fewer than :data:`MIN_SEEDS` seeds.
        n: finite seeds behind it (for a two-sample statistic, the smaller sample).
    """

    value: float
    low: float
    high: float
    n: int

    @property
    def has_ci(self) -> bool:
        """Whether the interval exists (enough seeds)."""
        return not (math.isnan(self.low) or math.isnan(self.high))

    def above(self, other: Interval) -> bool:
        """This interval lies wholly above ``other`` (both exist and do not overlap)."""
        return self.has_ci and other.has_ci and self.low > other.high

    def text(self, digits: int = 2) -> str:
        """``value [low, high]``, or ``value (n seeds: no CI)``."""
        if math.isnan(self.value):
            return "-"
        if not self.has_ci:
            return f"{self.value:.{digits}f} ({self.n} seed{'s' if self.n != 1 else ''}: no CI)"
        return f"{self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


def _finite(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float).ravel()
    return values[np.isfinite(values)]


def _nanmean(table: np.ndarray, axis: int) -> np.ndarray:
    with warnings.catch_warnings():  # an all-NaN slice is NaN, as intended
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmean(table, axis=axis)


def final_epochs(epochs: int) -> int:
    """Epochs averaged into a seed's final score.

    :data:`LAST_EPOCHS`, or the last half of a run shorter than twice that (so a 15-epoch quick
    run's final score is not its whole curve).
    """
    return max(1, min(LAST_EPOCHS, int(epochs) // 2))


def per_seed_final(table: np.ndarray, last: int | None = None) -> np.ndarray:
    """``float[seeds]``: each seed's mean over its last ``last`` epochs of ``table`` ``[seeds, epochs]``.

    ``last`` defaults to :func:`final_epochs` of the table's epochs.
    """
    table = np.asarray(table, dtype=float)
    if table.ndim != 2:
        raise ValueError(f"a curve table is [seeds, epochs], got shape {table.shape}")
    if table.shape[1] == 0:
        return np.full(table.shape[0], np.nan)
    last = final_epochs(table.shape[1]) if last is None else max(1, int(last))
    return _nanmean(table[:, -last:], axis=1)


def per_seed_auc(table: np.ndarray) -> np.ndarray:
    """``float[seeds]``: each seed's mean over every epoch (the area under its curve per epoch)."""
    table = np.asarray(table, dtype=float)
    if table.ndim != 2:
        raise ValueError(f"a curve table is [seeds, epochs], got shape {table.shape}")
    return _nanmean(table, axis=1)


def iqm(values: np.ndarray, axis: int = -1) -> np.ndarray | float:
    """Interquartile mean: the mean of the values left after dropping 25% at each end."""
    return stats.trim_mean(values, IQM_CUT, axis=axis)


def _mean(values: np.ndarray, axis: int = -1) -> np.ndarray | float:
    return np.mean(values, axis=axis)


def _bootstrap(data: tuple[np.ndarray, ...], statistic: Callable[..., np.ndarray]) -> tuple[float, float]:
    result = stats.bootstrap(
        data,
        statistic,
        n_resamples=N_RESAMPLES,
        vectorized=True,
        confidence_level=CONFIDENCE,
        method="percentile",
        rng=np.random.default_rng(BOOTSTRAP_SEED),
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def interval(values: np.ndarray, statistic: str = "mean") -> Interval:
    """The mean (``statistic="mean"``) or the :func:`iqm` (``"iqm"``) of per-seed ``values`` with its CI."""
    if statistic not in ("mean", "iqm"):
        raise ValueError(f"statistic must be 'mean' or 'iqm', got {statistic!r}")
    return _estimate((values,), _mean if statistic == "mean" else iqm)


def _estimate(samples: tuple[np.ndarray, ...], function: Callable[..., np.ndarray]) -> Interval:
    """``function`` of the finite values of ``samples`` (each resampled on its own) with its CI."""
    samples = tuple(_finite(x) for x in samples)
    n = min(len(x) for x in samples)
    if n == 0:
        return Interval(math.nan, math.nan, math.nan, 0)
    value = float(function(*samples))
    if n < MIN_SEEDS:
        return Interval(value, math.nan, math.nan, n)
    if all(np.all(x == x[0]) for x in samples):  # every resample is the same: the interval is the point
        return Interval(value, value, value, n)
    low, high = _bootstrap(samples, function)
    return Interval(value, low, high, n)


def _improvement(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    x, y = np.moveaxis(x, axis, -1), np.moveaxis(y, axis, -1)
    greater = (x[..., :, None] > y[..., None, :]).mean(axis=(-2, -1))
    equal = (x[..., :, None] == y[..., None, :]).mean(axis=(-2, -1))
    return greater + 0.5 * equal


def _mean_difference(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> Interval:
    """``P(X > Y) + P(X = Y) / 2`` over per-seed values ``x`` (one method) and ``y`` (another), with its CI.

    0.5 means no difference; an interval wholly above 0.5 says X's method is better on this
    measure at the 95% level, wholly below that it is worse.
    """
    return _estimate((x, y), _improvement)


def difference(x: np.ndarray, y: np.ndarray) -> Interval:
    """``mean(x) - mean(y)`` of two methods' per-seed values, with its two-sample bootstrap CI."""
    return _estimate((x, y), _mean_difference)


def curve_band(table: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per epoch of ``table`` ``[seeds, epochs]``: the mean over seeds and its CI, three ``float[epochs]``.

    With fewer than :data:`MIN_SEEDS` seeds the band's ends are NaN (a figure draws no band).
    An epoch with NaN entries gets the interval of its finite seeds (:func:`interval`).
    """
    table = np.asarray(table, dtype=float)
    mean = _nanmean(table, axis=0)
    low, high = np.full(table.shape[1], np.nan), np.full(table.shape[1], np.nan)
    if table.shape[0] < MIN_SEEDS or table.shape[1] == 0:
        return mean, low, high
    complete = np.isfinite(table).all(axis=0)
    constant = complete & np.all(table == table[:1], axis=0)
    low[constant], high[constant] = mean[constant], mean[constant]
    varying = complete & ~constant
    if varying.any():
        result = stats.bootstrap(
            (table[:, varying],),
            _mean,
            n_resamples=N_RESAMPLES,
            vectorized=True,
            axis=0,
            confidence_level=CONFIDENCE,
            method="percentile",
            rng=np.random.default_rng(BOOTSTRAP_SEED),
        )
        low[varying], high[varying] = result.confidence_interval.low, result.confidence_interval.high
    for epoch in np.flatnonzero(~complete):
        estimate = interval(table[:, epoch])
        low[epoch], high[epoch] = estimate.low, estimate.high
    return mean, low, high
