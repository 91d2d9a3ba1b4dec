"""Tests of the fixes ladder's judgement (tutorial_lib.experiments.ladder): each stage's
interval, each fix's ratio and verdict, the few-seed studies, the numbers and the figures."""

import math

import numpy as np
import pytest

from tutorial_lib.dqn import TUNED
from tutorial_lib.experiments import ladder as experiments
from tutorial_lib.statistics import interquartile_mean

K = 1000


def synthetic_ladder():
    """Eight seeds, four stages whose fixes' effects are known.

    The second stage needs exactly twice the first's steps on every seed; the third
    (TUNED's) is unrelated to the second and once never solves; the fourth needs a quarter
    of the third's steps on every seed the third solved (and 20 000 on the other).
    """
    first = np.array([10, 20, 30, 40, 50, 60, 70, 80]) * K
    third = np.array([160, 20, 140, 40, 120, 60, 100, -1]) * K
    fourth = np.array([40, 5, 35, 10, 30, 15, 25, 20]) * K
    return {
        "stages": ["start", "+ target network", experiments.TUNED_STAGE, "TUNED + Double DQN"],
        "seeds": np.arange(8),
        "budget": 200_000,
        "solved_step": np.array([first, 2 * first, third, fourth]),
        "wall_s": np.full((4, 8), 15.0),
    }


def test_steps_and_intervals():
    ladder = synthetic_ladder()
    steps = experiments.ladder_steps(ladder)
    assert steps[2, 7] == math.inf and steps[1, 0] == 20 * K
    intervals = experiments.ladder_intervals(ladder)
    # the IQM of eight runs: the mean of the middle four
    assert [iqm for iqm, _, _ in intervals] == [45 * K, 90 * K, 105 * K, 22.5 * K]
    for iqm, low, high in intervals:
        assert low < iqm < high
    # the third stage's never-solved run enters the middle half of some resamples
    assert intervals[2][2] == math.inf
    # the median, if asked
    assert experiments.ladder_intervals(ladder, np.median)[0][0] == 45 * K


def test_ratios_and_verdicts():
    ratios = experiments.ladder_ratios(synthetic_ladder())
    # twice the steps on every seed: every resample says so
    assert ratios[0] == pytest.approx((0.5, 0.5, 0.5))
    ratio, low, high = ratios[1]
    assert ratio == pytest.approx(90 / 105) and low < 1 < high
    ratio, low, high = ratios[2]
    assert ratio == pytest.approx(105 / 22.5) and low > 1
    verdicts = [experiments.ladder_verdict(low, high) for _, low, high in ratios]
    assert verdicts == ["more steps", "no measurable change", "fewer steps"]
    assert experiments.ladder_verdict(1.01, math.inf) == "fewer steps"
    assert experiments.ladder_verdict(0.5, 1.0) == "no measurable change"  # 1 is held


def test_few_seed_studies():
    fractions = experiments.ladder_few_seeds(synthetic_ladder(), n_seeds=3, draws=2_000)
    # twice the steps on every seed: every 3-seed median says the fix costs steps; a quarter
    # of the steps on every seed: none does
    assert fractions[0] == 1.0 and fractions[2] == 0.0
    assert 0.0 < fractions[1] < 1.0
    assert fractions == experiments.ladder_few_seeds(synthetic_ladder(), n_seeds=3, draws=2_000)


def test_ladder_numbers():
    ladder = synthetic_ladder()
    numbers = experiments.ladder_numbers(ladder)
    assert numbers["reliable_ladder_seeds"] == 8
    assert numbers["reliable_ladder_budget"] == "200 000"
    assert numbers["reliable_ladder_cpu_min"] == 8.0  # 32 runs of 15 s
    assert numbers["reliable_explore_steps"] == TUNED.epsilon.steps == 3_000
    assert numbers["reliable_start_train_every"] == 2 * TUNED.train_every.n == 8
    assert numbers["reliable_tuned_train_every"] == TUNED.train_every.n == 4
    assert numbers["reliable_tuned_target_every"] == TUNED.target_update_every.n == 100
    assert numbers["reliable_ladder_target_updates"] == 12.5  # gradient steps between copies
    assert numbers["reliable_tuned_n_step"] == TUNED.n_step
    assert [numbers[f"reliable_ladder_{k}_median"] for k in range(4)] == [
        "45 000",
        "90 000",
        "110 000",
        "22 500",
    ]
    assert [numbers[f"reliable_ladder_{k}_solved"] for k in range(4)] == [8, 8, 7, 8]
    assert [numbers[f"reliable_ladder_{k}_worst"] for k in range(4)] == [
        "80 000",
        "160 000",
        "never",
        "40 000",
    ]
    assert numbers["reliable_ladder_2_seconds"] == 15.0
    assert numbers["reliable_ladder_target_ratio"] == 2.0
    assert numbers["reliable_ladder_1_ratio"] == pytest.approx(0.5)
    assert numbers["reliable_ladder_1_ratio_low"] == pytest.approx(0.5)
    assert numbers["reliable_ladder_3_ratio"] == pytest.approx(105 / 22.5)
    assert [numbers[f"reliable_ladder_{k}_verdict"] for k in (1, 2, 3)] == [
        "more steps",
        "no measurable change",
        "fewer steps",
    ]
    assert numbers["reliable_ladder_n_measurable"] == 2
    # TUNED's stage is the third: how often five of the eight seeds show its fix costing steps
    wrong = experiments.ladder_few_seeds(ladder, n_seeds=5)[1]
    assert numbers["reliable_ladder_five_seed_wrong"] == round(100 * wrong, 1)
    assert 0 < numbers["reliable_ladder_five_seed_wrong"] < 100
    bad = {k: v for k, v in numbers.items() if type(v) not in (int, float, str)}
    assert not bad, f"not plain numbers (glue would show numpy's repr): {bad}"


def test_lines_and_table():
    ladder = synthetic_ladder()
    lines = experiments.ladder_lines(ladder)
    assert lines[0].startswith(f"{'start':34s} solved 8/8; IQM of the steps to solve 45 000 (95%")
    assert lines[2].endswith("per seed: 160.0k 20.0k 140.0k 40.0k 120.0k 60.0k 100.0k -")
    assert "to never)" in lines[2]
    table = experiments.ladder_table(ladder)
    assert [row[0] for row in table.rows] == ladder["stages"]
    assert table.rows[0][3:] == ("", "", "")
    assert table.rows[1][3:] == ("0.50", "0.50 to 0.50", "more steps")
    assert table.rows[3][5] == "fewer steps"


def test_figures():
    ladder = synthetic_ladder()
    (ax,) = experiments.plot_ladder(ladder).axes
    # per stage a scatter of the solved seeds and one of the others, an IQM bar and a box
    assert len(ax.collections) == 4 * 2
    assert len(ax.patches) == 4
    assert len(ax.lines) == 4 + 1  # the bars and the budget's line
    box = ax.patches[0]
    _, low, high = experiments.ladder_intervals(ladder)[0]
    assert box.get_y() == low and box.get_height() == pytest.approx(high - low)
    # a box whose interval reaches never ends at the crosses
    assert ax.patches[2].get_y() + ax.patches[2].get_height() == pytest.approx(1.08 * 200_000)
    assert [t.get_text() for t in ax.get_xticklabels()] == ladder["stages"]
    (ax,) = experiments.plot_ladder_profiles(ladder).axes
    assert [line.get_label() for line in ax.lines] == ladder["stages"]
    # every stage's profile ends at its fraction of seeds solved within the budget
    assert [line.get_ydata()[-1] for line in ax.lines] == [1.0, 1.0, 7 / 8, 1.0]
    assert [line.get_ydata()[0] for line in ax.lines] == [0.0] * 4


def test_the_shipped_ladders_judgement():
    """The verdicts the page explains: if the shipped ladder changes, its prose must too."""
    ladder = experiments.load_ladder()
    numbers = experiments.ladder_numbers(ladder)
    verdicts = [numbers[f"reliable_ladder_{k}_verdict"] for k in range(1, 7)]
    assert verdicts == [
        "more steps",  # the target network
        "fewer steps",  # the Huber loss
        "no measurable change",  # more updates
        "fewer steps",  # clipping
        "fewer steps",  # 3-step returns
        "fewer steps",  # Double DQN
    ]
    assert numbers["reliable_ladder_n_measurable"] == 5
    # the target network's ratio and its 95% interval, computed once and written here
    assert numbers["reliable_ladder_1_ratio"] == pytest.approx(0.375, abs=1e-3)
    assert 0.28 < numbers["reliable_ladder_1_ratio_low"] < numbers["reliable_ladder_1_ratio_high"]
    assert numbers["reliable_ladder_1_ratio_high"] < 0.5
    # one 5-seed study in seven would have seen 3-step returns cost steps
    assert numbers["reliable_ladder_five_seed_wrong"] == pytest.approx(14.4, abs=1.0)
    steps = experiments.ladder_steps(ladder)
    assert interquartile_mean(steps[0]) < math.inf == steps[0].max()  # the start's one never
