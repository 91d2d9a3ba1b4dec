"""Tests of tutorial_lib.experiments.bellman (the figures and numbers of "The Bellman update")."""

import numpy as np
import pytest
from fakes import glued_names
from matplotlib.figure import Figure

from tutorial_lib.bellman import corridor
from tutorial_lib.experiments import bellman


@pytest.fixture(scope="module")
def items():
    return list(bellman.items(quick=True))


def test_items_in_page_order_with_figures(items):
    assert [item.name for item in items] == [
        "worked_example",
        "corridor",
        "bellman_stepper",
        "corridor_errors",
        "alpha",
        "gamma",
        "schedules",
        "schedule_explorer",
    ]
    figures = [item for item in items[1:] if item.frames is None]
    assert all(isinstance(item.figure, Figure) for item in figures)
    players = {item.name: item for item in items if item.frames is not None}
    assert len(players["bellman_stepper"].frames) == 61  # the table before and after 60 updates
    assert len(players["schedule_explorer"].frames) == len(bellman.EXPLORER_DECAYS)
    assert [len(ax.get_lines()) for ax in items[5].figure.axes] == [4, 3]  # 4 gammas, 3 gammas
    assert len(items[4].figure.axes[0].get_lines()) == 4  # one median curve per alpha
    assert len(items[1].figure.axes[0].patches) == 7  # 5 cells, the goal and the fall


def test_items_give_every_number_the_page_quotes(items):
    numbers = {}
    for item in items:
        numbers.update(item.numbers)
    assert set(numbers) == glued_names("bellman")
    assert numbers["bellman_gamma1_sweeps"] == 7
    assert numbers["bellman_endless_099"] == pytest.approx(100.0)
    assert numbers["bellman_final_err_max"] < 1e-12
    assert 100 < numbers["bellman_updates_1e3_median"] < 3000
    # A bigger alpha converges faster on this deterministic corridor.
    assert (
        numbers["bellman_alpha_one"]
        < numbers["bellman_updates_1e3_median"]
        < numbers["bellman_alpha_02"]
    )
    assert 1e-3 < numbers["bellman_alpha_small_final"] < 0.1


def test_worked_example_by_hand():
    # 1 + 0.9 * max(3, 5) = 5.5; TD error 5.5 - 2 = 3.5; 2 + 0.1 * 3.5 = 2.35.
    assert bellman.worked_example_numbers() == {
        "bellman_target": pytest.approx(5.5),
        "bellman_new_q": pytest.approx(2.35),
        "bellman_td": pytest.approx(3.5),
    }
    assert bellman.worked_example_numbers(alpha=1.0)["bellman_new_q"] == pytest.approx(5.5)


def test_first_below_and_convergence_numbers():
    assert bellman.first_below([1.0, 0.5, 1e-4, 1e-5]) == 2
    assert bellman.first_below([1.0, 0.5]) is None
    curves = np.array([[1.0, 1e-4, 0.0], [1.0, 0.5, 1e-5], [1.0, 0.5, 2e-6]])
    assert bellman.convergence_numbers(curves) == {
        "bellman_updates_1e3_median": 2.0,
        "bellman_final_err_max": 1e-5,
    }
    never = np.array([[1.0, 0.5], [1.0, 1e-4]])
    assert bellman.convergence_numbers(never)["bellman_updates_1e3_median"] is None


def test_error_curve_starts_at_the_largest_q_star():
    curve = bellman.error_curve(corridor(5), gamma=0.9, alpha=0.5, seed=0, n_updates=50)
    assert curve.shape == (51,)
    assert curve[0] == pytest.approx(1.0)  # Q starts at 0; the largest Q* is 1, next to the goal
    assert np.all(curve <= 1.0 + 1e-12)


def test_alpha_numbers_of_hand_made_curves():
    reached = np.array([[1.0, 1e-4], [1.0, 1e-4]])
    study = {
        0.1: np.array([[1.0, 0.2], [1.0, 0.4]]),
        0.2: np.array([[1.0, 0.5], [1.0, 1e-4]]),
        1.0: reached,
    }
    assert bellman.alpha_numbers(study) == {
        "bellman_alpha_small_final": pytest.approx(0.3),
        "bellman_alpha_02": None,  # one seed never got within 0.001
        "bellman_alpha_one": 1.0,
    }


def test_schedules_and_their_floors():
    schedules = bellman.exploration_schedules(episodes=500)
    assert len(schedules) == 5 and all(len(v) == 500 for v in schedules.values())
    numbers = bellman.schedule_numbers(schedules)
    assert numbers == {
        "bellman_guide_floor": 9,
        "bellman_guide_eps8": pytest.approx(1 - np.log10(9 * 0.995)),
        "bellman_chan_floor": 244,
        "bellman_book_floor": 97,
    }
    floors = bellman.floor_episodes(schedules)
    assert floors["linear over 300 episodes"] == 300
    assert floors["exponential, x0.99 per episode"] == 459  # 0.99 ** 459 < 0.01 < 0.99 ** 458
    assert bellman.floor_episodes(bellman.exploration_schedules(episodes=300))[bellman.CHAN] == 244
    assert bellman.floor_episodes({"never": [1.0, 0.5]}) == {"never": None}


def test_gamma_numbers_of_a_longer_corridor():
    numbers = bellman.gamma_numbers(corridor(8))
    assert numbers["bellman_gamma1_sweeps"] == 10  # 8 cells to fill, then two unchanged sweeps
    assert numbers["bellman_endless_099"] == pytest.approx(100.0)


def test_schedule_explorer_frames_one_per_decay_with_the_right_floors():
    frames, floors = bellman.schedule_explorer_frames(decays=(0.995, 0.5, 1 / 25), episodes=300)
    assert len(frames) == 3
    assert all(f.shape == frames[0].shape and f.dtype == np.uint8 for f in frames)
    # 1 - log10((e + 1) d) <= 0.01 first at e + 1 >= 10**0.99 / d
    assert floors == [9, 19, 244]
    assert not np.array_equal(frames[0], frames[1])  # each decay draws its own curve
    _, never = bellman.schedule_explorer_frames(decays=(1 / 100,), episodes=300)
    assert never == [None]


def test_bellman_stepper_frames_follow_the_learner_update_by_update():
    frames, transitions = bellman.bellman_stepper_frames(n_updates=12, seed=0)
    assert len(frames) == 13 and len(transitions) == 12
    assert all(f.shape == frames[0].shape for f in frames)
    for t in transitions:  # each frame's arithmetic is one Q-learning update
        assert t.new_q == pytest.approx(t.old_q + 0.5 * (t.target - t.old_q))
    # the same seed gives the same steps as the learner itself
    from tutorial_lib.bellman import TabularQLearner

    learner = TabularQLearner(corridor(5), gamma=0.9, alpha=0.5, epsilon=0.3, seed=0)
    assert [learner.step() for _ in range(12)] == transitions
    changed = [not np.array_equal(a, b) for a, b in zip(frames[:-1], frames[1:], strict=True)]
    assert all(changed)  # every update redraws the text, even when no Q-value moves
