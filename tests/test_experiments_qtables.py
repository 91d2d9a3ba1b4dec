"""Tests of tutorial_lib.experiments.qtables (the figures, tables and numbers of "Q-tables").

The page's own training study takes about half a minute, so :func:`items` is
run here on a hand-made table instead (its ``training_study`` replaced); the
training itself is checked on a small budget.
"""

import math

import numpy as np
import pytest
from fakes import glued_names
from matplotlib.figure import Figure

from tutorial_lib.experiments import qtables
from tutorial_lib.gym_setup import (
    evaluate_policy,
    heuristic_policy,
    make_cartpole,
    random_policy,
    run_episode,
)
from tutorial_lib.qtable import CHAN_CONFIG, TUNED_CONFIG, QLearningResult, cartpole_discretizer


def fake_result(solved_episode=None, episodes=150, q_table=None, wall_time_s=2.0):
    """A QLearningResult without training: every episode lasts 10 steps."""
    disc = cartpole_discretizer(qtables.BINS)
    lengths = np.full(episodes, 10)
    return QLearningResult(
        q_table=np.zeros((disc.n_states, 2)) if q_table is None else q_table,
        discretizer=disc,
        returns=lengths.astype(float),
        lengths=lengths,
        epsilons=np.array([TUNED_CONFIG.epsilon(e) for e in range(episodes)]),
        alphas=np.array([TUNED_CONFIG.alpha(e) for e in range(episodes)]),
        solved_episode=solved_episode,
        reward_threshold=475.0,
        env_steps=int(lengths.sum()),
        wall_time_s=wall_time_s,
        config=TUNED_CONFIG,
    )


def lean_table():
    """A table whose greedy action is the lean heuristic's: push right iff the angle bin is >= 0."""
    disc = cartpole_discretizer(qtables.BINS)
    q = np.zeros((disc.n_states, 2))
    for s in range(disc.n_states):
        i_theta = disc.unravel(s)[2]
        q[s] = (0.0, 1.0) if i_theta >= 3 else (1.0, 0.0)
    return q


def test_training_numbers_of_hand_made_runs():
    study = qtables.TrainingStudy(
        seeds=[0, 1, 2],
        runs=[fake_result(150), fake_result(None), fake_result(130, wall_time_s=3.0)],
        chan_runs=[fake_result(300), fake_result(320), fake_result(None)],
    )
    numbers = qtables.training_numbers(study)
    assert numbers == {
        "qtables_n_seeds": 3,
        "qtables_n_solved": 2,
        "qtables_median_solved": 140.0,
        "qtables_min_solved": 130,
        "qtables_max_solved": 150,
        "qtables_chan_n_solved": 2,
        "qtables_chan_median": 310.0,
        # Wall time pro rata of the steps until the solve point: 2 * 150/150, 3 * 130/150.
        "qtables_median_time": pytest.approx((2.0 + 3.0 * 130 / 150) / 2),
        "qtables_failures": "1",
        "qtables_eps_floor_episode": 97,  # 1 - log10((e + 1) / 10) <= 0.01 from e = 97
    }


def test_training_numbers_when_nothing_solved():
    study = qtables.TrainingStudy([0], [fake_result(None)], [fake_result(None)])
    numbers = qtables.training_numbers(study)
    assert numbers["qtables_n_solved"] == 0 and numbers["qtables_failures"] == "0"
    assert math.isnan(numbers["qtables_median_solved"]) and math.isnan(
        numbers["qtables_median_time"]
    )
    assert numbers["qtables_min_solved"] == numbers["qtables_max_solved"] == 0


def test_training_study_small_budget():
    study = qtables.training_study(seeds=[3], episodes=40, chan_episodes=30)
    (run,), (chan,) = study.runs, study.chan_runs
    assert study.seeds == [3]
    assert run.config is TUNED_CONFIG and chan.config is CHAN_CONFIG
    assert len(run.returns) == 40 and len(chan.returns) == 30  # neither can solve in < 100
    fig = qtables.plot_training(study)
    lines = fig.axes[0].get_lines()
    np.testing.assert_array_equal(lines[0].get_ydata(), run.returns)  # the seed's curve


def test_random_visits_are_the_steps_of_the_random_policy():
    env = make_cartpole("v1")
    visited = qtables.random_visits(episodes=3, seed=0)
    steps = evaluate_policy(random_policy(env.action_space, seed=0), env, episodes=3, seed=0)
    assert visited.shape == (int(steps.sum()), 4)
    np.testing.assert_array_equal(visited[0], env.reset(seed=0)[0])
    fig = qtables.plot_bin_edges(visited, cartpole_discretizer(qtables.BINS))
    # 6 angle bins have 7 edges, 3 angular-velocity bins 4.
    assert [len(ax.get_lines()) for ax in fig.axes] == [7, 4]
    assert [ax.get_title() for ax in fig.axes] == ["6 bins", "3 bins"]


def test_plot_table_size():
    fig = qtables.plot_table_size()
    four_dims = fig.axes[0].get_lines()[0]
    assert four_dims.get_ydata()[9] == 20_000  # ten bins per dimension, as the page says


def test_learned_table_describes_the_bins():
    q = lean_table()
    table = qtables.learned_table(fake_result(q_table=q))
    assert len(table.rows) == 18
    assert table.rows[0] == (0, "-inf to -8 deg", "-inf to -17 deg/s", 1.0, 0.0, "left")
    assert table.rows[17] == (17, "8 to +inf deg", "17 to +inf deg/s", 0.0, 1.0, "right")
    assert table.rows[10][1:3] == ("0 to 4 deg", "-17 to 17 deg/s")


def test_plot_greedy_action_labels_every_cell():
    q = lean_table()
    q[0] = (0.5, 0.5)  # a tie
    fig = qtables.plot_greedy_action(fake_result(q_table=q))
    labels = [t.get_text() for t in fig.axes[0].texts]
    assert labels == ["?", "L", "L"] + ["L"] * 6 + ["R"] * 9


def test_greedy_episode_of_the_lean_table_is_the_heuristic_episode():
    result = fake_result(q_table=lean_table())
    episode = qtables.greedy_episode(result, seed=4)
    expected = run_episode(make_cartpole("v1"), heuristic_policy, seed=4)
    assert episode.length == expected.length == len(episode.cart_x)
    assert len(episode.frames) == episode.length + 1
    returns = qtables.greedy_returns(result, episodes=2, seed=4)
    assert returns[0] == expected.total_reward
    numbers = qtables.greedy_numbers(returns, episode)
    assert numbers == {
        "qtables_greedy_mean": float(returns.mean()),
        "qtables_cart_min": float(episode.cart_x.min()),
        "qtables_cart_max": float(episode.cart_x.max()),
    }
    assert numbers["qtables_cart_min"] < numbers["qtables_cart_max"]


def test_items_give_every_number_and_figure_of_the_page(monkeypatch):
    study = qtables.TrainingStudy(
        seeds=[0, 1],
        runs=[fake_result(120, q_table=lean_table()), fake_result(None)],
        chan_runs=[fake_result(None), fake_result(None)],
    )
    monkeypatch.setattr(qtables, "training_study", lambda **budgets: study)
    items = list(qtables.items(quick=True))
    assert [item.name for item in items] == [
        "table_size",
        "bin_edges",
        "training",
        "greedy_action",
        "greedy_episode",
        "finer_bins",
    ]
    numbers = {}
    for item in items:
        numbers.update(item.numbers)
        if item.name not in ("greedy_episode", "finer_bins"):
            assert isinstance(item.figure, Figure) and item.figure.axes
    assert set(numbers) == glued_names("qtables")
    assert numbers["qtables_failures"] == "1"
    frames = items[-2].frames
    assert 10 < len(frames) <= 250 and frames[0].dtype == np.uint8


def test_finer_bins_numbers_count_the_runs_that_solved():
    # no run can be solved before its 100th episode: the solved rule averages 100 of them
    assert qtables.finer_bins_numbers(seeds=[0, 1], episodes=60) == {
        "qtables_fine_solved": 0,
        "qtables_fine_seeds": 2,
        "qtables_fine_episodes": 60,
    }
    assert qtables.FINE_BINS[3] == 4 * qtables.BINS[3]
