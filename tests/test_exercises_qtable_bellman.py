"""Tests of the Q-tables and Bellman labs' checks and widgets (tutorial_lib.exercises.qtable/bellman)."""

import numpy as np
import pytest

from tutorial_lib.bellman import bellman_target
from tutorial_lib.exercises import ExerciseFailed
from tutorial_lib.exercises.bellman import BellmanStepper, check_bellman_target
from tutorial_lib.exercises.qtable import (
    ScheduleExplorer,
    check_discretize_index,
    check_epsilon_greedy,
)
from tutorial_lib.qtable import Discretizer, epsilon_greedy

# --- Q-tables: discretize_index --------------------------------------------


def good_index(observation, low, high, bins):
    return Discretizer(low, high, bins).index(observation)


def test_index_check_passes_the_reference():
    assert "Correct" in check_discretize_index(good_index)


def test_index_check_catches_no_clipping():
    def no_clip(observation, low, high, bins):
        b = np.floor((observation - low) / (high - low) * bins).astype(int)
        return int(np.ravel_multi_index(b, bins, mode="wrap"))

    with pytest.raises(ExerciseFailed, match="outside .low, high.* clip it"):
        check_discretize_index(no_clip)


def test_index_check_catches_fortran_order():
    def f_order(observation, low, high, bins):
        b = Discretizer(low, high, bins).bin_indices(observation)
        return int(np.ravel_multi_index(b, bins, order="F"))

    with pytest.raises(
        ExerciseFailed, match="expected 8, got 10.*LAST dimension must change fastest"
    ):
        check_discretize_index(f_order)


def test_index_check_catches_rounding_and_wrong_type():
    def rounds(observation, low, high, bins):
        b = np.clip(np.round((observation - low) / (high - low) * bins), 0, bins - 1).astype(int)
        return int(np.ravel_multi_index(b, bins))

    with pytest.raises(ExerciseFailed, match="floor, not round"):
        check_discretize_index(rounds)
    with pytest.raises(ExerciseFailed, match="expected an int, got ndarray"):
        check_discretize_index(lambda o, lo, hi, b: np.zeros(2))


# --- Q-tables: epsilon_greedy -----------------------------------------------


def test_epsilon_greedy_check_passes_the_reference():
    assert "Correct" in check_epsilon_greedy(epsilon_greedy)


def test_epsilon_greedy_check_catches_argmax_ties():
    def argmax_ties(q, eps, rng):
        return int(rng.integers(len(q))) if rng.random() < eps else int(np.argmax(q))

    with pytest.raises(ExerciseFailed, match="ties are not broken at random"):
        check_epsilon_greedy(argmax_ties)


def test_epsilon_greedy_check_catches_wrong_rate_and_global_rng():
    def explores_twice_as_much(q, eps, rng):
        return epsilon_greedy(q, min(1.0, 2 * eps), rng)

    with pytest.raises(ExerciseFailed, match=r"with epsilon=0.2 .* 0.10 of the time"):
        check_epsilon_greedy(explores_twice_as_much)

    global_rng = np.random.default_rng(99)

    def ignores_rng(q, eps, rng):
        return epsilon_greedy(q, eps, global_rng)

    with pytest.raises(ExerciseFailed, match="same seed chose different actions"):
        check_epsilon_greedy(ignores_rng)


def test_epsilon_greedy_check_catches_argmin():
    with pytest.raises(ExerciseFailed, match="expected always action 1 .* got action 2"):
        check_epsilon_greedy(lambda q, eps, rng: int(np.argmin(q)))


# --- Bellman: bellman_target ------------------------------------------------


def test_bellman_check_passes_the_reference():
    assert "Correct" in check_bellman_target(bellman_target)


@pytest.mark.parametrize(
    ("wrong", "message"),
    [
        (lambda r, q, d, g: r + g * np.max(q, axis=-1), "not cut where terminated"),
        (lambda r, q, d, g: r + g * np.asarray(d, float) * np.max(q, axis=-1), "cut is inverted"),
        (
            lambda r, q, d, g: r + (1 - np.asarray(d, float)) * np.max(q, axis=-1),
            "gamma is missing",
        ),
        (lambda r, q, d, g: r + g * (1 - np.asarray(d, float)) * np.min(q, axis=-1), "the min"),
    ],
)
def test_bellman_check_names_the_mistake(wrong, message):
    with pytest.raises(ExerciseFailed, match=message):
        check_bellman_target(wrong)


def test_bellman_check_catches_wrong_axis():
    def axis0(r, q, d, g):
        return r + g * (1 - np.asarray(d, float)) * np.max(q, axis=0)

    with pytest.raises(ExerciseFailed, match="max over the LAST axis"):
        check_bellman_target(axis0)


# --- Widgets -----------------------------------------------------------------


def test_schedule_explorer_shows_the_guide_floor_at_episode_9():
    ex = ScheduleExplorer(episodes=100)
    assert ex.kind.value == "log10" and ex.log_decay.value == pytest.approx(0.995)
    assert ex.floor_episode == 9
    assert "Reaches its floor of 0.01 at episode 9." in ex.summary.value
    assert ex.values[0] == 1.0 and ex.values[1] == pytest.approx(1 - np.log10(2 * 0.995))


def test_schedule_explorer_redraws_on_every_control():
    ex = ScheduleExplorer(episodes=300)
    ex.log_decay.value = 0.04  # M. Chan's 1/25
    assert ex.floor_episode == 244  # 1 - log10(245 / 25) < 0.01
    ex.kind.value = "linear"
    ex.duration.value = 50
    ex.floor.value = 0.1
    assert ex.floor_episode == 50 and ex.values[25] == pytest.approx(0.55)
    assert ex.duration.disabled is False and ex.log_decay.disabled is True
    ex.kind.value = "exponential"
    ex.exp_decay.value = 0.9
    ex.start.value = 0.5
    assert ex.values[1] == pytest.approx(0.45)
    assert ex.floor_episode == int(np.ceil(np.log(0.1 / 0.5) / np.log(0.9)))
    ex.exp_decay.value = 0.999
    assert ex.floor_episode is None
    assert "Does not reach its floor of 0.10 within 300 episodes" in ex.summary.value


def test_bellman_stepper_button_applies_one_update_and_redraws():
    st = BellmanStepper(n_states=4, gamma=0.9, alpha=0.5, epsilon=0.3, seed=0)
    assert st.learner.updates == 0 and np.all(st.learner.q == 0)
    assert "No update yet" in st.explanation.value
    for _ in range(5):
        before = st.learner.q.copy()
        st.step_button.click()
        t = st.last
        assert np.argwhere(st.learner.q != before).tolist() in ([], [[t.state, t.action]])
        assert f"{t.new_q:.3f}" in st.explanation.value
        assert "background:#ffe08a" in st.table.value
    assert st.learner.updates == 5
    assert "updates: 5;" in st.table.value


def test_bellman_stepper_converges_and_resets():
    st = BellmanStepper(n_states=4, seed=1)
    for _ in range(30):
        st.run_button.click()
    assert st.learner.updates == 3000
    assert st.max_error < 1e-6
    assert f"|Q - Q*| = {st.max_error:.4f}" in st.table.value
    st.reset_button.click()
    assert st.learner.updates == 0 and st.max_error == pytest.approx(1.0)
