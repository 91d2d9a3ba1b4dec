"""Tests of tutorial_lib.experiments.gym_setup (the figures and numbers of "Gymnasium setup")."""

import numpy as np
import pytest
from fakes import glued_names
from matplotlib.figure import Figure

from tutorial_lib.experiments import gym_setup
from tutorial_lib.gym_setup import evaluate_policy, make_cartpole


@pytest.fixture(scope="module")
def items():
    return list(gym_setup.items(quick=True))


def test_items_in_page_order(items):
    assert [item.name for item in items] == [
        "observation_bounds",
        "termination_limits",
        "random_episode",
        "random_returns",
        "two_policies",
        "heuristic_episode",
        "lookahead",
    ]


def test_items_give_every_number_the_page_quotes(items):
    numbers = {}
    for item in items:
        assert not set(item.numbers) & set(numbers), f"{item.name} repeats a number"
        numbers.update(item.numbers)
    assert set(numbers) == glued_names("gym_setup")
    # The environment's own constants.
    assert numbers["gym_setup_angle_deg"] == pytest.approx(12.0)
    assert numbers["gym_setup_angle_bound_deg"] == pytest.approx(24.0)
    assert numbers["gym_setup_x_limit"] == pytest.approx(2.4)
    assert numbers["gym_setup_x_bound"] == pytest.approx(4.8)
    assert (numbers["gym_setup_v0_steps"], numbers["gym_setup_v1_steps"]) == (200, 500)
    assert (numbers["gym_setup_v0_threshold"], numbers["gym_setup_v1_threshold"]) == (195.0, 475.0)
    # Measured on seeds 0-99 (as tests/test_gym_setup.py does for the random policy).
    assert numbers["gym_setup_random_mean"] == pytest.approx(23.68)
    assert numbers["gym_setup_random_max"] == 63.0
    assert numbers["gym_setup_heuristic_mean"] == pytest.approx(41.04)
    assert numbers["gym_setup_heuristic_ratio"] == pytest.approx(41.04 / 23.68)
    assert numbers["gym_setup_lookahead_mean"] == 500.0


def test_items_figures_and_animations(items):
    by_name = {item.name: item for item in items}
    for name in ("random_returns", "two_policies"):
        fig = by_name[name].figure
        assert isinstance(fig, Figure)
        (ax,) = fig.axes
        assert len(ax.patches) > 0  # the histogram bars
    assert by_name["random_returns"].figure.axes[0].get_title() == (
        "Random policy, 100 episodes of CartPole-v1"
    )
    for name in ("random_episode", "heuristic_episode"):
        frames = by_name[name].frames
        assert len(frames) > 10
        assert all(f.shape == (400, 600, 3) and f.dtype == np.uint8 for f in frames)
    # The random episode of seed 1 lasts 29 steps: 30 frames, the first state included.
    assert len(by_name["random_episode"].frames) == 30


def test_cap_frames_keeps_first_and_last_evenly():
    frames = list(range(10))
    assert gym_setup.cap_frames(frames, 4) == [0, 3, 6, 9]
    assert gym_setup.cap_frames(frames, 10) is frames
    with pytest.raises(ValueError, match="max_frames must be an integer >= 2, got 1"):
        gym_setup.cap_frames(frames, 1)


def test_lookahead_policy_uses_the_angular_velocity():
    # Leaning right (0.1 rad) but falling left fast: push left.
    assert gym_setup.lookahead_policy(np.array([0.0, 0.0, 0.1, -0.3])) == 0
    assert gym_setup.lookahead_policy(np.array([0.0, 0.0, 0.1, 0.0])) == 1
    assert gym_setup.lookahead_policy(np.array([0.0, 0.0, -0.1, 0.3])) == 1


def test_policy_returns_by_name_and_function():
    env = make_cartpole("v1")
    got = gym_setup.policy_returns(gym_setup.lookahead_policy, episodes=3, seed=5)
    np.testing.assert_array_equal(got, evaluate_policy(gym_setup.lookahead_policy, env, 3, seed=5))
    np.testing.assert_array_equal(gym_setup.policy_returns("lookahead", episodes=3, seed=5), got)
    with pytest.raises(ValueError, match=r"policy must be one of \('random', 'heuristic'"):
        gym_setup.policy_returns("greedy")


def test_number_functions_on_small_inputs():
    assert gym_setup.random_numbers(np.array([10.0, 20.0, 36.0])) == {
        "gym_setup_random_mean": 22.0,
        "gym_setup_random_max": 36.0,
    }
    numbers = gym_setup.heuristic_numbers(np.array([40.0, 50.0]), np.array([15.0, 15.0]))
    assert numbers == {"gym_setup_heuristic_mean": 45.0, "gym_setup_heuristic_ratio": 3.0}
    assert gym_setup.lookahead_numbers([500.0, 498.0]) == {"gym_setup_lookahead_mean": 499.0}


def test_versions_table():
    table = gym_setup.versions_table(gym_setup.version_limits())
    assert table.rows == [("CartPole-v0", 200, 195.0), ("CartPole-v1", 500, 475.0)]
