"""How sure a result over seeds is: bootstrap intervals, the interquartile mean, profiles.

The statistics of the chapter *Making DQN reliable*, after Agarwal et al. (2021), "Deep
reinforcement learning at the edge of the statistical precipice". Every function takes the
results of one experiment, one number per seed (a run's steps to solve, its final score),
as a 1-D sequence; a run that never solved can count as ``inf`` steps:

- :func:`interquartile_mean` -- the mean of the middle half of the runs;
- :func:`bootstrap_interval` -- a percentile bootstrap confidence interval of a statistic
  (:func:`scipy.stats.bootstrap`);
- :func:`ratio_interval` -- how two experiments on the same seeds compare: the ratio of a
  statistic of the one to the other's, with its paired bootstrap interval;
- :func:`performance_profile` -- the fraction of runs that score above each threshold.

Everything random takes a ``seed``, so the same call gives the same interval.
"""

import numpy as np
from scipy import stats

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError

__all__ = ["bootstrap_interval", "interquartile_mean", "performance_profile", "ratio_interval"]


def _check_scores(name, scores):
    """``scores`` as a 1-D float array of at least one number, none of them nan."""
    try:
        array = np.asarray(scores, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a 1-D sequence of numbers, got {scores!r}") from None
    if array.ndim != 1 or len(array) == 0:
        raise ArgumentError(
            f"{name} must be a 1-D sequence of one number or more (one per seed), "
            f"got shape {array.shape}"
        )
    if np.isnan(array).any():
        raise ArgumentError(f"{name} must hold numbers (inf allowed), not nan: {array}")
    return array


def _check_interval_args(confidence, resamples):
    check_range("confidence", confidence, 0, 1, low_open=True, high_open=True)
    check_positive_int("resamples", resamples, minimum=100)


def interquartile_mean(scores, axis=-1):
    """The interquartile mean (IQM): the mean of the middle half of the scores.

    Sort the scores, drop the lowest quarter and the highest quarter (``n // 4`` of each),
    and average the rest. Like the median it ignores a few extreme runs (a run that never
    solved, ``inf``, is dropped as long as fewer than a quarter of the runs are); unlike
    the median it averages half of the runs, not one or two, so it moves less from one set
    of seeds to the next.

    Args:
        scores: the scores, one per run (along ``axis`` when it has more dimensions).
        axis: the axis of the runs (:func:`bootstrap_interval` passes its resamples).

    Returns:
        float: the IQM (an array, one per row, for a 2-D ``scores``).
    """
    if np.ndim(scores) < 2:
        scores = _check_scores("scores", scores)
    scores = np.sort(scores, axis=axis)
    n = scores.shape[axis]
    middle = np.take(scores, np.arange(n // 4, n - n // 4), axis=axis)
    return np.mean(middle, axis=axis)


def bootstrap_interval(scores, statistic=np.median, confidence=0.95, resamples=10_000, seed=0):
    """A percentile bootstrap confidence interval of ``statistic(scores)``.

    We cannot rerun the experiment a thousand times, but we can resample the runs we have:
    draw ``len(scores)`` of them *with replacement*, compute the statistic of the draw, and
    repeat ``resamples`` times. The spread of these statistics stands in for the spread of
    the statistic over repeated experiments, and the interval is its middle ``confidence``
    (for 0.95, from the 2.5th to the 97.5th percentile).

    Args:
        scores: one score per seed.
        statistic: a function of the scores with an ``axis`` argument (``np.median``,
            ``np.mean``, :func:`interquartile_mean`).
        confidence: the share of the resampled statistics inside the interval, in (0, 1).
        resamples: how many resamples, at least 100.
        seed: the seed of the resampling.

    Returns:
        tuple: ``(low, high)``, floats (``inf`` if the statistic is infinite in enough
        resamples, as a median of runs that mostly never solved is).
    """
    scores = _check_scores("scores", scores)
    _check_interval_args(confidence, resamples)
    with np.errstate(invalid="ignore"):  # scipy's spread of infinite statistics
        result = stats.bootstrap(
            (scores,),
            statistic,
            confidence_level=confidence,
            n_resamples=resamples,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    low, high = result.confidence_interval
    return float(low), float(high)


def ratio_interval(
    before, after, statistic=interquartile_mean, confidence=0.95, resamples=10_000, seed=0
):
    """``statistic(before) / statistic(after)`` with its paired bootstrap interval.

    For results where lower is better (steps to solve), a ratio above 1 says ``after``
    needed fewer. The two experiments ran the same seeds, so the resampling draws seeds,
    and each drawn seed brings both of its runs (a *paired* bootstrap). The question is
    answered by where this one interval lies, not by whether the two experiments'
    intervals overlap: above 1, ``after`` is better; below 1, worse; holding 1, the runs
    cannot tell the two apart. (A resample in which both statistics are infinite, neither
    experiment ever solving, counts as a ratio of 1.)

    Args:
        before, after: one result per seed each, the same seeds in the same order.
        statistic, confidence, resamples, seed: as in :func:`bootstrap_interval`.

    Returns:
        tuple: ``(ratio, low, high)``, floats.
    """
    before, after = _check_scores("before", before), _check_scores("after", after)
    if len(before) != len(after):
        raise ArgumentError(
            "before and after must hold one result per seed of the same seeds, "
            f"got {len(before)} and {len(after)}"
        )
    _check_interval_args(confidence, resamples)

    def ratio(b, a, axis=-1):
        r = statistic(b, axis=axis) / statistic(a, axis=axis)
        return np.where(np.isnan(r), 1.0, r)  # inf / inf: neither ever solved, no difference

    with np.errstate(invalid="ignore", divide="ignore"):
        result = stats.bootstrap(
            (before, after),
            ratio,
            paired=True,
            confidence_level=confidence,
            n_resamples=resamples,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
        point = float(ratio(before, after))
    low, high = result.confidence_interval
    return point, float(low), float(high)


def performance_profile(scores, thresholds, lower_is_better=False):
    """For each threshold tau, the fraction of runs that score above tau.

    The whole distribution of the runs, not one summary of it: a curve that stays higher
    than another for every tau is better however the runs are summarised. For results where
    lower is better (steps to solve), ``lower_is_better=True`` gives the fraction of runs
    at or below tau instead (solved within tau steps), which is ``1 -`` the fraction above.

    Args:
        scores: one score per run.
        thresholds: the values of tau, a 1-D sequence.
        lower_is_better: count the runs at or below tau instead of above it.

    Returns:
        numpy.ndarray: one fraction (0 to 1) per threshold.
    """
    scores = _check_scores("scores", scores)
    thresholds = _check_scores("thresholds", thresholds)
    above = np.mean(scores[None, :] > thresholds[:, None], axis=1)
    return 1.0 - above if lower_is_better else above
