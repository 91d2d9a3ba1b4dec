"""Tests of tutorial_lib.experiments.stability: the shipped stability runs and the claims the
section "Staying solved" makes of them, and the endings counted along a run.

The stability runs are not re-run here (each trains up to 110 000 steps): the tests check the
file against the protocol that made it and the page's words against the file.
"""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from tutorial_lib.dqn import STABLE, TUNED, TUNED_RUN
from tutorial_lib.experiments import stability


@pytest.fixture(scope="module")
def data():
    return stability.load_stability()


def test_the_file_holds_both_presets_on_the_held_out_seeds(data):
    assert (data["budget"], data["after"], data["every"], data["threshold"]) == (
        50_000, 50_000, 2_500, 475.0,
    )  # fmt: skip
    for preset in stability.PRESETS:
        runs = data[preset]
        # seeds 420-439, which no choice used (STABLE was chosen on seeds 0-19; 100-119 and
        # 400-419 measured earlier recipes)
        assert runs["seeds"].tolist() == list(range(420, 440))
        assert runs["fixed"].shape == runs["after"].shape == runs["first"].shape == (20,)
        assert ((0 < runs["fixed"]) & (runs["fixed"] <= 500)).all()
        # a first solve within TUNED_RUN's budget, and a score after it exactly when solved
        solved = ~np.isnan(runs["first"])
        assert (runs["first"][solved] <= TUNED_RUN.max_steps).all()
        assert np.isnan(runs["after"][~solved]).all() and not np.isnan(runs["after"][solved]).any()


def test_the_records_fall_where_greedy_every_puts_them(data):
    every = data["every"]
    for preset in stability.PRESETS:
        runs = data[preset]
        for first, curve in zip(runs["first"], runs["curves"], strict=True):
            if np.isnan(first):
                continue
            steps, means = curve[~np.isnan(curve[:, 0])].T
            # one record at the first episode end past each multiple of `every`, at most 500
            # steps (one CartPole episode) later, up to the end of the run
            multiples = (np.arange(len(steps)) + 1) * every
            assert ((steps >= multiples) & (steps < multiples + 500)).all()
            assert steps[-1] > first + data["after"] - every - 500
            assert ((0 < means) & (means <= 500)).all()


def test_the_pages_claims_are_the_files(data):
    tuned = stability.summary(data["TUNED"], data["threshold"])
    stable = stability.summary(data["STABLE"], data["threshold"])
    # STABLE meets the targets: 18 of 20 at both instants, every seed solved
    assert stable["fixed"] >= 18 and stable["after"] >= 18 and stable["solved"] == 20
    # and keeps more seeds solved than TUNED, at both instants and along the runs
    assert tuned["fixed"] < stable["fixed"] and tuned["after"] < stable["after"]
    assert tuned["share"] < stable["share"]
    # "its first solve even comes a little sooner": fewer steps than TUNED's, at the median
    assert stable["median_first"] < tuned["median_first"]
    # TUNED's greedy score falls after the first solve, sometimes below half, and climbs back
    fell_far = climbed_back = False
    runs = data["TUNED"]
    for first, curve in zip(runs["first"], runs["curves"], strict=True):
        if np.isnan(first):
            continue
        means = curve[~np.isnan(curve[:, 0]) & (curve[:, 0] >= first), 1]
        low = np.flatnonzero(means < 475)
        fell_far |= bool((means < 250).any())
        climbed_back |= bool(low.size and (means[low[0] :] >= 475).any())
    assert fell_far and climbed_back
    numbers = stability.stability_numbers(data)
    assert numbers["reliable_stability_tuned_fixed"] == tuned["fixed"]
    assert numbers["reliable_stability_stable_after"] == stable["after"]
    assert numbers["reliable_stability_first_seed"] == 420
    assert numbers["reliable_stability_last_seed"] == 439
    lines = stability.stability_lines(data)
    assert len(lines) == 2 and lines[1].startswith("STABLE ")
    assert f"{stable['after']}/20" in lines[1]
    fig = stability.plot_stability(data)
    assert len(fig.axes) == 2 and "TUNED" in fig.axes[0].get_title()
    plt.close(fig)


def test_the_page_describes_the_presets_as_they_are():
    # "TUNED with 4 endings in each batch of 64 ... a memory of 200 000 ... ending at 0.1 ...
    # a gradient step at every environment step ... 2e-3 ... halved after 15 000 updates"
    assert STABLE.endings_per_batch == 4 and STABLE.batch_size == TUNED.batch_size == 64
    assert STABLE.buffer_capacity == 200_000 and STABLE.epsilon.end == 0.1
    assert STABLE.train_every.n == 1 and TUNED.train_every.n == 4
    assert STABLE.lr == 2e-3 and STABLE.lr / (1 + STABLE.lr_decay * 15_000) == 1e-3
    assert TUNED.epsilon.end == 0.02 and TUNED.endings_per_batch == 0
    # "its memory of 50 000 transitions still holds every one" of the 30 000 steps
    assert TUNED.buffer_capacity >= stability.endings_budget()


def test_endings_are_counted_from_the_episodes_that_fell():
    result = stability.endings_run(budget=stability.endings_budget(quick=True))
    numbers = stability.endings_numbers(result)
    fell = int(np.sum(result.lengths < 500))
    assert numbers["reliable_endings_total"] == fell > 0
    steps = int(np.sum(result.lengths))
    assert numbers["reliable_endings_steps"] == f"{steps:,}".replace(",", " ")
    assert numbers["reliable_endings_per_batch"] == pytest.approx(64 * fell / steps)
    assert numbers["reliable_endings_none"] == pytest.approx(100 * (1 - fell / steps) ** 64)
    assert numbers["reliable_endings_half"] <= fell
    fig = stability.plot_endings(result)
    assert len(fig.axes) == 2
    plt.close(fig)


def test_a_missing_file_names_the_script_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"bench_dqn.py --stability --save"):
        stability.load_stability(tmp_path / "none.npz")
