"""The bands of ``tests/bands.py`` fail a fresh draw as rarely as they say, and not more rarely."""

import math

import numpy as np
import pytest
from bands import median_band, median_variance, t_quantile


def test_student_t_quantiles_are_the_tables():
    # two-sided 95% and 99.9% points of the tables (Abramowitz and Stegun 26.7)
    assert t_quantile(0.975, 19) == pytest.approx(2.093, abs=1e-3)
    assert t_quantile(0.9995, 19) == pytest.approx(3.883, abs=1e-3)
    assert t_quantile(0.975, 1_000) == pytest.approx(1.962, abs=1e-3)


def test_the_variance_of_a_median_of_normals():
    assert median_variance(1) == pytest.approx(1.0, abs=1e-6)
    assert median_variance(3) == pytest.approx(3 * 0.4487, abs=2e-3)  # Var(median of 3) = 0.4487
    assert 1.40 < median_variance(5) < 1.45
    assert median_variance(101) == pytest.approx(math.pi / 2, rel=0.02)
    with pytest.raises(ValueError, match="odd"):
        median_variance(4)


@pytest.mark.parametrize(("n", "m"), [(20, 5), (20, 1), (10, 3)])
def test_a_fresh_median_falls_outside_the_band_at_the_stated_rate(n, m):
    """400 000 simulated machines: shipped runs and re-runs drawn from the same log-normal."""
    rate, trials = 1e-3, 400_000
    rng = np.random.default_rng(0)
    shipped = rng.normal(9.2, 0.4, size=(trials, n))  # logs of steps, as a ladder stage's
    fresh = np.median(rng.normal(9.2, 0.4, size=(trials, m)), axis=1)
    half = t_quantile(1 - rate / 2, n - 1) * shipped.std(axis=1, ddof=1)
    half *= math.sqrt(median_variance(m) / m + 1 / n)
    outside = np.abs(fresh - shipped.mean(axis=1)) > half
    # 400 expected; the binomial's standard deviation is 20
    assert 0.75 * rate < outside.mean() < 1.25 * rate
    # and the function gives that band
    low, high = median_band(np.exp(shipped[0]), m, rate)
    assert math.log(low) == pytest.approx(shipped[0].mean() - half[0])
    assert math.log(high) == pytest.approx(shipped[0].mean() + half[0])
