"""Tests of tutorial_lib.experiments.tabular (the figures and numbers of "Tabular methods")."""

import numpy as np
import pytest
from fakes import glued_names
from matplotlib.figure import Figure

from tutorial_lib.control_runs import ControlRuns
from tutorial_lib.experiments import tabular


@pytest.fixture(scope="module")
def items():
    return list(tabular.items(quick=True))


def test_items_in_page_order_with_figures(items):
    assert [item.name for item in items] == [
        "planning",
        "lake_q_learning",
        "random_walk",
        "cliff_returns",
        "cliff_paths",
        "exploration",
    ]
    figures = {item.name: item.figure for item in items if item.figure is not None}
    assert all(isinstance(f, Figure) for f in figures.values()) and len(figures) == 5
    assert len(figures["random_walk"].axes[1].get_lines()) == 7  # 3 TD and 4 MC step sizes
    assert len(figures["cliff_returns"].axes[0].get_lines()) == 3
    assert len(figures["exploration"].axes[0].get_lines()) == len(tabular.EXPLORATIONS)


def test_items_give_every_number_the_page_quotes(items):
    numbers = {}
    for item in items:
        numbers.update(item.numbers)
    assert set(numbers) == glued_names("tabular")
    # Planning is exact whatever the budget: policy and value iteration agree.
    assert numbers["tabular_pi_vi_same_actions"] == 16
    assert numbers["tabular_pi_vi_max_diff"] < 1e-8
    assert numbers["tabular_eval_vs_solve"] < 1e-8
    assert numbers["tabular_random_start"] < 0.1 < 0.5 < numbers["tabular_optimal_start"] < 0.6


def test_random_walk_numbers_pick_the_lowest_final_error():
    study = {("td", 0.1): np.array([0.2, 0.05]), ("td", 0.05): np.array([0.2, 0.04]),
             ("mc", 0.01): np.array([0.2, 0.09]), ("mc", 0.02): np.array([0.2, 0.08])}  # fmt: skip
    assert tabular.random_walk_numbers(study) == {
        "tabular_td_best_rms": 0.04,
        "tabular_td_best_alpha": 0.05,
        "tabular_mc_best_rms": 0.08,
        "tabular_mc_best_alpha": 0.02,
    }


def test_cliff_numbers_of_hand_made_tables():
    P = tabular.cliff()
    edge = np.zeros((48, 4))
    # Up from the start, right along the edge, down into the goal: the 13-step path.
    edge[36, 0] = edge[35, 2] = 1.0
    edge[24:35, 1] = 1.0
    loop = np.zeros((48, 4))  # up to the top-left corner, then up into the wall for ever
    loop[36, 0] = loop[24, 0] = loop[12, 0] = loop[0, 0] = 1.0
    returns = np.array([[-100.0, -13.0], [-20.0, -15.0]])
    runs = {"q_learning": ControlRuns(returns, returns * 0, np.stack([edge, edge])),
            "sarsa": ControlRuns(returns, returns * 0, np.stack([edge, loop]))}  # fmt: skip
    numbers = tabular.cliff_numbers(P, runs, last=1)
    assert numbers["tabular_cliff_q_learning_return"] == -14.0
    assert numbers["tabular_cliff_q_learning_edge_runs"] == 2
    assert numbers["tabular_cliff_q_learning_mean_q_path"] == 13
    assert numbers["tabular_cliff_sarsa_reached"] == 1
    assert numbers["tabular_cliff_sarsa_median_path"] == 13.0
    assert numbers["tabular_cliff_runs"] == 2
