"""Statistics over seeds (Agarwal et al., 2021, "Deep RL at the edge of the statistical precipice"):
the interquartile mean with a 95 % bootstrap confidence interval, and the probability of improvement.

Computed with ``scipy.stats`` (``trim_mean``, ``bootstrap`` with the percentile method, the one
rliable uses) rather than rliable itself, whose ``arch`` and ``seaborn`` requirements would come
with every torchhand install for three functions. rliable's stratified bootstrap resamples runs
within each task; a row of torchhand's reports is one task, so stratifying is resampling its seeds.
With 4 seeds a CI is wide: it says how little 4 seeds pin down, which is the point of reporting it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 10_000


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % (``scipy.stats.trim_mean(x, 0.25)``).

    Examples:
        >>> iqm([1.0, 2.0, 3.0, 100.0])  # the middle two of four
        2.5
    """
    from scipy.stats import trim_mean

    return float(trim_mean(np.asarray(values, dtype=np.float64), 0.25))


def _along_axis(statistic):
    """``statistic`` over the last axis of a batch of resamples. The IQM is ``trim_mean``'s own axis
    (one call for all 10,000 resamples); any other statistic falls back to a Python loop over them,
    which costs ~1000x more (seconds per CI against ~10 ms)."""
    if statistic is iqm:
        from scipy.stats import trim_mean

        return lambda s, axis=-1: trim_mean(s, 0.25, axis=axis)
    return lambda s, axis=-1: np.apply_along_axis(statistic, axis, s)


def bootstrap_ci(values: Sequence[float], statistic=iqm, *, confidence: float = CONFIDENCE, resamples: int = RESAMPLES,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of ``statistic`` over ``values`` (NaN, NaN for fewer than 2 values)."""
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=np.float64)
    if len(x) < 2:
        return math.nan, math.nan
    if np.all(x == x[0]):
        return float(x[0]), float(x[0])
    res = bootstrap((x,), _along_axis(statistic), confidence_level=confidence, n_resamples=resamples,
                    method="percentile", random_state=np.random.default_rng(seed), vectorized=True)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def probability_of_improvement(x: Sequence[float], y: Sequence[float]) -> float:
    """P(X > Y) for a seed of X against a seed of Y, ties counted half (the Mann-Whitney statistic
    over all pairs, as rliable's ``probability_of_improvement`` for one task).

    Examples:
        >>> probability_of_improvement([3.0, 4.0], [1.0, 3.0])  # pairs: >, =, >, > -> 3.5 / 4
        0.875
    """
    a, b = np.asarray(x, dtype=np.float64)[:, None], np.asarray(y, dtype=np.float64)[None, :]
    return float(((a > b) + 0.5 * (a == b)).mean())


def probability_of_improvement_ci(x, y, *, confidence: float = CONFIDENCE, resamples: int = RESAMPLES, seed: int = 0):
    """Percentile bootstrap CI of :func:`probability_of_improvement`, each side's seeds resampled apart."""
    from scipy.stats import bootstrap

    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x) < 2 or len(y) < 2:
        return math.nan, math.nan

    def stat(a, b, axis=-1):
        a, b = np.moveaxis(a, axis, -1), np.moveaxis(b, axis, -1)
        return ((a[..., :, None] > b[..., None, :]) + 0.5 * (a[..., :, None] == b[..., None, :])).mean(axis=(-2, -1))

    res = bootstrap((x, y), stat, confidence_level=confidence, n_resamples=resamples, method="percentile",
                    random_state=np.random.default_rng(seed), vectorized=True, paired=False)
    low, high = res.confidence_interval
    return float(low), float(high)


def seed_summary(values: Sequence[float]) -> dict:
    """Every seed's value, mean ± std (population std, as the per-seed spread), IQM and its 95 % CI."""
    x = [float(v) for v in values]
    low, high = bootstrap_ci(x)
    return {"seeds": x, "n": len(x), "mean": float(np.mean(x)), "std": float(np.std(x)) if len(x) > 1 else 0.0,
            "iqm": iqm(x), "iqm_ci_low": low, "iqm_ci_high": high}
