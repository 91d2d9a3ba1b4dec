"""Tests of the reliable lab's checks (tutorial_lib.exercises.reliable): each passes the
reference answer and names the usual mistake of a wrong one; and the interval explorer."""

import math

import numpy as np
import pytest

from tutorial_lib import statistics
from tutorial_lib.exercises import ExerciseFailed, NotAnswered
from tutorial_lib.exercises.reliable import (
    IntervalExplorer,
    check_interquartile_mean,
    check_ladder_steps,
    check_paired_ratio_interval,
    check_percentile_interval,
    check_performance_profile,
    check_solved_within,
)

# --- the lab's reference answers, with the usual mistakes on request -------------------------


def iqm(scores, sort=True, cut=lambda n: n // 4, top_only=False):
    ordered = np.sort(scores) if sort else np.asarray(scores)
    k = cut(len(ordered))
    return np.mean(ordered[: len(ordered) - k] if top_only else ordered[k : len(ordered) - k])


def percentile_interval(scores, statistic, confidence, resamples, rng, replace=True, tail=None):
    n = len(scores)
    if replace:
        draws = [scores[rng.integers(0, n, size=n)] for _ in range(resamples)]
    else:
        draws = [rng.permutation(scores) for _ in range(resamples)]
    values = [statistic(draw) for draw in draws]
    tail = 100 * (1 - confidence) / 2 if tail is None else tail(confidence)
    low, high = np.percentile(values, [tail, 100 - tail])
    return low, high


def profile(scores, thresholds, op=np.greater, count=False):
    fractions = np.array([np.mean(op(scores, tau)) for tau in thresholds])
    return fractions * len(scores) if count else fractions


def paired_ratio_interval(before, after, statistic, confidence, resamples, rng, paired=True):
    n = len(before)
    ratios = []
    for _ in range(resamples):
        seeds = rng.integers(0, n, size=n)
        other = seeds if paired else rng.integers(0, n, size=n)
        ratios.append(statistic(before[seeds]) / statistic(after[other]))
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(ratios, [tail, 100 - tail])
    return low, high


def test_the_interquartile_mean_check():
    assert "Correct" in check_interquartile_mean(iqm)
    assert "Correct" in check_interquartile_mean(statistics.interquartile_mean)


@pytest.mark.parametrize(
    "answer, message",
    [
        (np.mean, "the mean of all the scores"),
        (np.median, "the median: the IQM averages the whole middle half"),
        (lambda s: iqm(s, sort=False), "sort them first"),
        (lambda s: iqm(s, cut=lambda n: math.ceil(n / 4)), r"n // 4 scores at each end"),
        (lambda s: iqm(s, top_only=True), "drop the lowest quarter too"),
        (lambda s: [1.0, 2.0], "expected one number"),
        (lambda s: s[99], "raised IndexError"),
    ],
)
def test_the_interquartile_mean_check_names_the_mistake(answer, message):
    with pytest.raises(ExerciseFailed, match=message):
        check_interquartile_mean(answer)


def test_a_stub_is_not_answered_yet():
    def stub(*args):
        raise NotImplementedError()

    for check in (check_interquartile_mean, check_percentile_interval, check_performance_profile):
        with pytest.raises(NotAnswered, match="not answered yet"):
            check(stub)
    with pytest.raises(NotAnswered):
        check_ladder_steps(None, [[1]], 10)
    with pytest.raises(NotAnswered):
        check_solved_within(None, [[1.0]], [1.0])


def test_the_percentile_interval_check():
    assert "Correct" in check_percentile_interval(percentile_interval)


@pytest.mark.parametrize(
    "answer, message",
    [
        (
            lambda *a: percentile_interval(*a, tail=lambda c: 100 * (1 - c)),
            r"each tail holds \(1 - confidence\) / 2",
        ),
        (lambda *a: percentile_interval(*a, replace=False), "drawn without replacement"),
        (
            lambda s, f, c, r, g: tuple(np.percentile(s, [50 * (1 - c), 50 * (1 + c)])),
            "the spread of the scores themselves",
        ),
        (lambda *a: percentile_interval(*a)[::-1], r"return \(low, high\), low first"),
        (lambda *a: 5.0, "expected two numbers"),
        (  # a fixed generator of its own, not the one passed
            lambda s, f, c, r, g: percentile_interval(s, f, c, r, np.random.default_rng()),
            "draw every resample from the rng argument",
        ),
    ],
)
def test_the_percentile_interval_check_names_the_mistake(answer, message):
    with pytest.raises(ExerciseFailed, match=message):
        check_percentile_interval(answer)


def test_the_performance_profile_check():
    assert "Correct" in check_performance_profile(profile)
    assert "Correct" in check_performance_profile(statistics.performance_profile)


@pytest.mark.parametrize(
    "answer, message",
    [
        (lambda s, t: profile(s, t, op=np.greater_equal), r"strictly above tau \(>\)"),
        (lambda s, t: profile(s, t, count=True), "divide by the number of runs"),
        (lambda s, t: profile(s, t, op=np.less_equal), "the fraction at or below tau"),
        (lambda s, t: profile(s, t)[:-1], "one fraction per threshold"),
    ],
)
def test_the_performance_profile_check_names_the_mistake(answer, message):
    with pytest.raises(ExerciseFailed, match=message):
        check_performance_profile(answer)


SOLVED = np.array([[9000, -1, 12000], [4000, 5000, 6000]])


def test_the_ladder_steps_check():
    right = np.where(SOLVED < 0, np.inf, SOLVED).astype(float)
    assert "Correct" in check_ladder_steps(right, SOLVED, 60_000)
    with pytest.raises(ExerciseFailed, match="still -1"):
        check_ladder_steps(SOLVED, SOLVED, 60_000)
    with pytest.raises(ExerciseFailed, match="solved at the budget"):
        check_ladder_steps(np.where(SOLVED < 0, 60_000, SOLVED), SOLVED, 60_000)
    with pytest.raises(ExerciseFailed, match="1 entries are wrong"):
        check_ladder_steps(np.where(SOLVED < 0, np.nan, SOLVED), SOLVED, 60_000)
    with pytest.raises(ExerciseFailed, match=r"shape \(2, 3\), got shape \(3, 2\)"):
        check_ladder_steps(right.T, SOLVED, 60_000)


def test_the_paired_ratio_interval_check():
    assert "Correct" in check_paired_ratio_interval(paired_ratio_interval)
    with pytest.raises(ExerciseFailed, match="resampled separately"):
        check_paired_ratio_interval(lambda *a: paired_ratio_interval(*a, paired=False))
    with pytest.raises(ExerciseFailed, match="low first"):
        check_paired_ratio_interval(lambda *a: paired_ratio_interval(*a)[::-1])
    with pytest.raises(ExerciseFailed, match="upside down"):
        check_paired_ratio_interval(lambda b, a, *rest: paired_ratio_interval(a, b, *rest))


def test_the_solved_within_check():
    steps = np.where(SOLVED < 0, np.inf, SOLVED).astype(float)
    taus = np.array([0.0, 5_000, 10_000, 1e9])
    right = np.array([1 - statistics.performance_profile(row, taus) for row in steps])
    np.testing.assert_allclose(right, [[0, 0, 1 / 3, 2 / 3], [0, 2 / 3, 1, 1]])
    assert "Correct" in check_solved_within(right, steps, taus)
    with pytest.raises(ExerciseFailed, match="take 1 - performance_profile"):
        check_solved_within(1 - right, steps, taus)
    with pytest.raises(ExerciseFailed, match="one row per stage"):
        check_solved_within(right[0], steps, taus)


def test_the_interval_explorer():
    rng = np.random.default_rng(0)
    steps = rng.lognormal(9.5, 0.4, size=(2, 20)).round()
    steps[0, 3] = np.inf
    explorer = IntervalExplorer(steps, ["a", "b"])
    assert explorer.stage.value == "b" and explorer.seeds.value == 20
    full = explorer.interval
    assert full == statistics.bootstrap_interval(
        steps[1], statistics.interquartile_mean, resamples=5_000
    )
    explorer.seeds.value = 5  # fewer seeds: a wider interval, from the first five
    low, high = explorer.interval
    assert (low, high) == statistics.bootstrap_interval(
        steps[1, :5], statistics.interquartile_mean, resamples=5_000
    )
    assert high - low > full[1] - full[0]
    assert "IQM of 5 seeds" in explorer.summary.value
    explorer.stage.value, explorer.statistic.value = "a", "mean"
    assert "never" in explorer.summary.value  # the mean of runs with a never-solved one
    with pytest.raises(ValueError, match="one row per stage"):
        IntervalExplorer(steps, ["a"])
