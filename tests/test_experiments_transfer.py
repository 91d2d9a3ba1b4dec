"""Tests of tutorial_lib.experiments.transfer: the shipped transfer runs and the build's run."""

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from tutorial_lib.dqn import GENERAL
from tutorial_lib.experiments import transfer

ENVS = {"Acrobot-v1": (-100.0, 100_000), "LunarLander-v3": (200.0, 100_000)}


@pytest.fixture(scope="module")
def shipped():
    return transfer.load_transfer()


def test_the_shipped_runs_are_ten_held_out_seeds_of_both_agents(shipped):
    assert list(shipped["seeds"]) == list(range(500, 510))  # no preset was chosen on them
    assert set(shipped) == {"seeds", *ENVS}
    for env_id, (_, budget) in ENVS.items():
        assert set(shipped[env_id]) == {"ours", "sb3"}
        for entry in shipped[env_id].values():
            solved, steps = entry["solved"], entry["steps"]
            assert solved.dtype == bool and solved.shape == (10,)
            # a solved run has its step count, within the budget; an unsolved one has -1
            assert np.all((steps > 0) == solved) and np.all(steps[~solved] == -1)
            assert steps.max() <= budget
            assert np.all(entry["seconds"] > 0)
            assert np.all(np.isfinite(entry["rescored"]) == solved)


def test_our_curves_end_where_the_run_stopped(shipped):
    for env_id in ENVS:
        ours = shipped[env_id]["ours"]
        assert set(ours["returns"]) == set(ours["lengths"]) == set(range(10))
        for i in range(10):
            returns, lengths = ours["returns"][i], ours["lengths"][i]
            assert returns.shape == lengths.shape and len(returns) > 0
            if ours["solved"][i]:
                # the check that passed ran after the episode that ended at that step
                assert lengths.sum() == ours["steps"][i]
                threshold = ENVS[env_id][0]
                assert returns[-1] >= threshold  # a check is tried only after such an episode


def test_lines_and_numbers_count_what_the_file_holds(shipped):
    numbers = transfer.transfer_numbers(shipped)
    assert numbers["reliable_transfer_seeds"] == 10
    for env_id in ENVS:
        short = env_id.split("-")[0].lower()
        for agent, entry in shipped[env_id].items():
            solved = entry["solved"]
            assert numbers[f"reliable_transfer_{short}_{agent}_solved"] == solved.sum()
            median = np.median(entry["steps"][solved]) if solved.any() else math.nan
            assert numbers[f"reliable_transfer_{short}_{agent}_steps"] == pytest.approx(
                median, nan_ok=True
            )
    assert all(type(v) in (int, float) for v in numbers.values())
    lines = transfer.transfer_lines(shipped)
    assert len(lines) == 4 and all("/10" in line for line in lines)


def test_what_the_page_says_of_the_shipped_runs(shipped):
    # "Moving DQN to a new environment" reads these off the file in words
    numbers = transfer.transfer_numbers(shipped)
    assert numbers["reliable_transfer_lunarlander_ours_solved"] >= numbers[
        "reliable_transfer_lunarlander_sb3_solved"
    ]  # "solved as many seeds as Stable-Baselines3"
    assert (  # "many times faster"
        numbers["reliable_transfer_lunarlander_ours_seconds"] * 5
        < numbers["reliable_transfer_lunarlander_sb3_seconds"]
    )
    # "two seeds never passed the check within the budget, where Stable-Baselines3 solved all ten"
    assert numbers["reliable_transfer_acrobot_ours_solved"] == 8
    assert numbers["reliable_transfer_acrobot_sb3_solved"] == 10


def test_the_curves_figure_has_a_curve_per_seed_and_the_threshold(shipped):
    fig = transfer.plot_transfer_curves(shipped)
    assert isinstance(fig, Figure)
    (ax,) = fig.axes
    assert len(ax.lines) == 10 + 1
    assert ax.lines[-1].get_ydata()[0] == -100.0


def test_a_missing_file_names_the_script_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="bench_transfer.py --save"):
        transfer.load_transfer(tmp_path / "none.npz")


def test_acrobots_facts_as_the_checklist_reads_them():
    facts = transfer.env_facts("Acrobot-v1", episodes=3)
    np.testing.assert_allclose(facts["obs_high"][4:], [4 * math.pi, 9 * math.pi], rtol=1e-6)
    assert (facts["n_actions"], facts["max_episode_steps"], facts["threshold"]) == (3, 500, -100)
    assert -500 <= facts["random_mean"] < -300  # a random policy rarely gets the tip up
    numbers = transfer.facts_numbers(facts)
    assert numbers["reliable_acrobot_max_speed_2"] == pytest.approx(28.27, abs=0.01)


def test_the_sample_run_is_general_on_the_default_protocol():
    result, returns = transfer.sample_run(budget=600)
    assert result.config == GENERAL and result.seed == transfer.SAMPLE_SEED
    assert (result.steps, result.stopped_by, result.run.max_steps) == (600, "budget", 600)
    assert returns.shape == (100,) and np.all((returns >= -500) & (returns <= 0))
    numbers = transfer.sample_numbers(result, returns)
    assert numbers["reliable_sample_mean"] == pytest.approx(returns.mean())
    assert numbers["reliable_sample_steps"] == 600
