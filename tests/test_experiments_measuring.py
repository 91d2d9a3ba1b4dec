"""Tests of tutorial_lib.experiments.measuring: the numbers of the appendix on measuring."""

import numpy as np
import pytest
from fakes import fake_run, glued_names

from tutorial_lib.dqn import TUNED_RUN
from tutorial_lib.errors import ArgumentError
from tutorial_lib.experiments import Item, dqn, measuring


def test_rerun_sample_on_the_tiny_study(tiny_study):
    """Re-running a seed on the machine that made the study gives its returns exactly."""
    sample = measuring.rerun_sample(tiny_study, seed=1, episodes=12, jobs=1)
    assert sample["seed"] == 1 and list(sample["runs"]) == list(tiny_study["runs"])
    for name, shipped in tiny_study["runs"].items():
        assert len(sample["shipped"][name].returns) == 12
        np.testing.assert_array_equal(sample["runs"][name].returns, shipped[1].returns[:12])
    numbers = measuring.rerun_numbers(sample)
    assert numbers["measuring_rerun_same"] == numbers["measuring_rerun_configs"] == 3
    assert numbers["measuring_rerun_max_gap"] == 0.0 and numbers["measuring_rerun_seed"] == 1
    fig = measuring.plot_rerun(sample)
    assert len(fig.axes) == 3 and all(len(ax.lines) == 2 for ax in fig.axes)
    with pytest.raises(ValueError, match="seed must be one of"):
        measuring.rerun_sample(tiny_study, seed=7)
    one = measuring.rerun_sample(
        tiny_study, seed=0, episodes=5, jobs=2, names=[dqn.GUIDE_STUDY_NAME]
    )
    assert list(one["runs"]) == [dqn.GUIDE_STUDY_NAME] and len(measuring.plot_rerun(one).axes) == 1
    np.testing.assert_array_equal(
        one["runs"][dqn.GUIDE_STUDY_NAME].returns,
        tiny_study["runs"][dqn.GUIDE_STUDY_NAME][0].returns[:5],
    )
    with pytest.raises(ValueError, match="names must be among"):
        measuring.rerun_sample(tiny_study, names=["relu / tanh"])


def test_detection_numbers():
    shipped = [
        fake_run([500.0], solved_step=9000, seed=0),
        fake_run([500.0], solved_step=5000, seed=1),
        fake_run([20.0], seed=2),
    ]
    every = [
        fake_run([300.0], solved_step=6500, seed=0),  # found 2 500 steps earlier
        fake_run([500.0], solved_step=5000, seed=1),  # at the same episode
        fake_run([20.0], seed=2),
    ]
    # seconds to solved, and of checks in them: training took 3.8, 2.7 | 2.6, 2.0 s
    for run, solved_s, checks_s in zip(
        shipped + every,
        [4.0, 3.0, None, 4.6, 3.0, None],
        [0.2, 0.3, 0.0, 2.0, 1.0, 4.0],
        strict=True,
    ):
        run.solved_wall_time_s, run.eval_time_s = solved_s, checks_s
    assert measuring.detection_numbers(shipped, every) == {
        "measuring_shipped_median_steps": 7000.0,
        "measuring_every_median_steps": 5750.0,
        "measuring_every_earlier": 1,
        "measuring_every_most_earlier": 2500,
        "measuring_every_check_s": pytest.approx(7.0),
        "measuring_shipped_check_s": pytest.approx(0.5),
        "measuring_every_saved_s": pytest.approx(1.9),  # 1.2 + 0.7
    }
    with pytest.raises(ValueError, match="same seeds"):
        measuring.detection_numbers(shipped, every[::-1])


def test_budgets_quick_and_full():
    assert measuring.budgets(quick=True) == {"study_episodes": 60, "tuned_budget": 1_500}
    assert measuring.budgets() == {"study_episodes": 2000, "tuned_budget": TUNED_RUN.max_steps}


def test_items_cover_every_glued_number(monkeypatch):
    """The appendix's items, in page order, give every number of this module it quotes."""
    tiny = {"study_episodes": 20, "tuned_budget": 600}
    monkeypatch.setattr(measuring, "budgets", lambda quick=False: tiny)
    items = list(measuring.items(quick=True))
    assert all(isinstance(item, Item) for item in items)
    assert [item.name for item in items] == [
        "detection",
        "study",
        "study_rerun",
        "ladder_cost",
        "swing_speed",
    ]
    numbers = {}
    for item in items:
        numbers.update(item.numbers)
    assert glued_names("measuring") <= set(numbers)
    assert numbers["measuring_steps_cpu"] > 1_000
    bad = {k: v for k, v in numbers.items() if type(v) not in (int, float, str)}
    assert not bad, f"not plain numbers (glue would show numpy's repr): {bad}"


def test_training_numbers_and_runs_that_never_reached_an_angle():
    runs = {"info": {"train_wall_s": [100, 300, 200], "time_to_20_s": [10, None, 30]}}
    runs["info"]["time_to_45_s"] = [None, None, None]
    numbers = measuring.swing_training_numbers(runs)
    assert numbers["measuring_train_s"] == 200.0
    assert numbers["measuring_reach"] == (
        "a training episode first reached 20 degrees after a median of 20 s of training, "
        "in 2 of 3 runs; no training episode reached 45 degrees in any run."
    )


def test_measure_env_speed_checks_its_argument():
    speed = measuring.measure_env_speed(steps=300)
    assert set(speed) == {"measuring_steps_wall", "measuring_steps_cpu"}
    assert speed["measuring_steps_cpu"] > 100
    with pytest.raises(ArgumentError, match=r"steps must be an integer >= 1, got 0"):
        measuring.measure_env_speed(steps=0)
