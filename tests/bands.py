"""How far a re-run may land from shipped runs, for a stated false-failure rate.

A training run is bit-reproducible on one machine only: on another processor torch picks other
floating-point kernels, thousands of updates amplify their last-bit differences, and a re-run of
a shipped seed becomes a fresh draw of the same recipe. A test that re-runs part of a shipped
result therefore compares it with the distribution of the shipped runs, in a band wide enough
that a fresh draw falls outside it with a probability the test states (at most 1 in 1 000), and
no wider.

:func:`median_band` is that band for the median of ``m`` re-runs of a quantity that is
log-normal across seeds (steps to solve: positive, skewed, spread by factors). With the shipped
values' log mean and standard deviation, the median of ``m`` fresh logs lies in

    mean +- t(n - 1, 1 - rate / 2) * sd * sqrt(c_m / m + 1 / n)

with probability ``1 - rate``: Student's t for the estimated spread, ``1 / n`` for the estimated
mean, and ``c_m / m`` the variance of the median of ``m`` standard normal draws.
``tests/test_bands.py`` checks the rate by simulation.
"""

import math

import numpy as np


def _t_pdf(x, df):
    log_norm = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    return np.exp(log_norm - (df + 1) / 2 * np.log1p(x * x / df))


def t_cdf(x, df):
    """Student's t distribution function at ``x >= 0`` (Simpson's rule on the density)."""
    grid = np.linspace(0.0, x, 20_001)
    y = _t_pdf(grid, df)
    h = grid[1] - grid[0]
    area = h / 3 * (y[0] + y[-1] + 4 * y[1:-1:2].sum() + 2 * y[2:-1:2].sum())
    return 0.5 + area


def t_quantile(p, df):
    """The ``p`` quantile (``p > 0.5``) of Student's t with ``df`` degrees of freedom."""
    low, high = 0.0, 1_000.0
    for _ in range(80):  # bisection: 1 000 / 2 ** 80 is far below any rounding that matters
        middle = (low + high) / 2
        low, high = (middle, high) if t_cdf(middle, df) < p else (low, middle)
    return (low + high) / 2


def median_variance(m):
    """``c_m``: ``m`` times the variance of the median of ``m`` standard normal draws (odd ``m``).

    From the density of the middle order statistic, ``m! / (k!)^2 F^k (1 - F)^k phi`` with
    ``k = (m - 1) / 2``; 1 for one draw, about 1.43 for five, ``pi / 2`` for many.
    """
    if m % 2 != 1:
        raise ValueError(f"m must be odd (the median is one of the draws), got {m}")
    k = (m - 1) // 2
    x = np.linspace(-10.0, 10.0, 200_001)
    phi = np.exp(-x * x / 2) / math.sqrt(2 * math.pi)
    cdf = 0.5 * (1 + np.vectorize(math.erf)(x / math.sqrt(2)))
    weight = math.factorial(m) / math.factorial(k) ** 2
    density = weight * cdf**k * (1 - cdf) ** k * phi
    return m * float(np.trapezoid(x * x * density, x))


def median_band(shipped, m, rate):
    """The band the median of ``m`` fresh draws falls outside of with probability ``rate``.

    Args:
        shipped: the shipped values (positive), one per seed.
        m: how many fresh draws are re-run (odd).
        rate: the false-failure rate, e.g. ``1e-3``.

    Returns:
        tuple: ``(low, high)``, in the units of ``shipped``.
    """
    logs = np.log(np.asarray(shipped, dtype=float))
    n = len(logs)
    half = t_quantile(1 - rate / 2, n - 1) * logs.std(ddof=1)
    half *= math.sqrt(median_variance(m) / m + 1 / n)
    return float(np.exp(logs.mean() - half)), float(np.exp(logs.mean() + half))
