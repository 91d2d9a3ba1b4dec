"""Tests of the chapter "Tabular methods" library: tutorial_lib.planning, prediction, control
and control_runs. They check the page's claims on real runs, small enough to take seconds.

Tabular numpy is deterministic on every machine for the same seed (no reductions whose order
depends on the CPU), so the short runs' results are compared exactly or against wide margins.
"""

import gymnasium
import numpy as np
import pytest

from tutorial_lib.control import (
    epsilon_greedy_probs,
    expected_sarsa_episode,
    expected_sarsa_target,
    glie_epsilon,
    greedy_path,
    q_learning_episode,
    sarsa_episode,
    sarsa_target,
    softmax_probs,
)
from tutorial_lib.control_runs import control_runs, model_arrays
from tutorial_lib.errors import ArgumentError
from tutorial_lib.planning import (
    greedy,
    linear_solve_v,
    model_of,
    policy_evaluation,
    policy_iteration,
    q_from_v,
    uniform_policy,
    value_iteration,
)
from tutorial_lib.prediction import (
    discounted_returns,
    mc_update,
    random_walk,
    random_walk_episode,
    rms_errors,
    td0_update,
    true_values,
)

CLIFF_START = 36


@pytest.fixture(scope="module")
def lake():
    return model_of(gymnasium.make("FrozenLake-v1"))


@pytest.fixture(scope="module")
def cliff():
    return model_of(gymnasium.make("CliffWalking-v1"))


# --------------------------------------------------------------------------- planning


@pytest.mark.parametrize("gamma", [0.5, 0.9, 0.99])
def test_policy_evaluation_matches_the_linear_solve(lake, gamma):
    policy = uniform_policy(lake)
    result = policy_evaluation(lake, policy, gamma)
    assert np.allclose(result.v, linear_solve_v(lake, policy, gamma), atol=1e-8)
    assert result.deltas[-1] < 1e-10 and result.sweeps == len(result.deltas)


def test_policy_evaluation_of_a_deterministic_policy_matches_the_linear_solve(lake):
    policy = np.eye(4)[np.arange(16) % 4]
    v = policy_evaluation(lake, policy, 0.9).v
    assert np.allclose(v, linear_solve_v(lake, policy, 0.9), atol=1e-8)


def test_the_random_walk_values_are_one_sixth_to_five_sixths():
    P = random_walk()
    v = policy_evaluation(P, uniform_policy(P), gamma=1.0).v
    assert np.allclose(v[1:-1], np.arange(1, 6) / 6, atol=1e-8)
    assert v[0] == v[-1] == 0.0  # the ends: nothing after them
    assert np.allclose(true_values(), [1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6])
    assert np.allclose(linear_solve_v(P, uniform_policy(P), 1.0)[1:-1], true_values())


def test_policy_iteration_and_value_iteration_agree_on_frozen_lake(lake):
    pi = policy_iteration(lake, 0.99)
    vi = value_iteration(lake, 0.99)
    assert np.array_equal(pi.policy, vi.policy)
    assert np.abs(pi.v - vi.v).max() < 1e-8
    assert pi.iterations <= 5 < vi.sweeps
    # The optimal policy's value from the start: about 0.54 with gamma 0.99.
    assert 0.5 < vi.v[0] < 0.6
    # v* satisfies the optimality equation.
    assert np.allclose(q_from_v(lake, vi.v, 0.99).max(axis=1), vi.v, atol=1e-8)


def test_value_iteration_on_a_deterministic_corridor_by_hand():
    # Two cells and a goal to the right: v*(1) = 1, v*(0) = gamma.
    P = {
        0: {0: [(1.0, 0, 0.0, False)], 1: [(1.0, 1, 0.0, False)]},
        1: {0: [(1.0, 0, 0.0, False)], 1: [(1.0, 1, 1.0, True)]},
    }
    result = value_iteration(P, 0.9)
    assert np.allclose(result.v, [0.9, 1.0])
    assert list(result.policy) == [1, 1]


def test_greedy_breaks_near_ties_to_the_first():
    assert list(greedy(np.array([[1.0, 1.0 + 1e-12, 0.0], [0.0, 2.0, 1.0]]))) == [0, 1]


def test_planning_rejects_bad_arguments(lake):
    with pytest.raises(ArgumentError, match=r"gamma must be in \[0.0, 1.0\]"):
        value_iteration(lake, 1.5)
    with pytest.raises(ArgumentError, match="theta must be in"):
        policy_evaluation(lake, uniform_policy(lake), 0.9, theta=0)
    with pytest.raises(ArgumentError, match=r"policy must have shape \(n_states, n_actions\)"):
        policy_evaluation(lake, np.ones((3, 4)) / 4, 0.9)
    with pytest.raises(ArgumentError, match="each row >= 0 and summing to 1"):
        policy_evaluation(lake, np.ones((16, 4)), 0.9)
    with pytest.raises(ArgumentError, match=r"P\[0\]\[0\]'s probabilities sum to 0.5"):
        value_iteration({0: {0: [(0.5, 0, 0.0, True)]}}, 0.9)
    with pytest.raises(ArgumentError, match="observation_space must be gymnasium.spaces.Discrete"):
        model_of(gymnasium.make("CartPole-v1"))


# --------------------------------------------------------------------------- prediction


def test_returns_are_accumulated_backwards():
    assert np.allclose(discounted_returns([0.0, 0.0, 1.0], 0.9), [0.81, 0.9, 1.0])
    assert np.allclose(discounted_returns([1.0, 2.0, 3.0], 0.5), [1 + 0.5 * (2 + 0.5 * 3), 3.5, 3])
    assert discounted_returns([], 0.9).shape == (0,)


def test_mc_update_moves_every_visit_toward_its_return():
    v = np.array([0.0, 0.5, 0.5, 0.5, 0.0])
    mc_update(v, states=[2, 3, 2, 1, 0], rewards=[0.0, 0.0, 0.0, 0.0], alpha=0.5)
    # Every return is 0; cell 2, visited twice, is halved twice.
    assert np.allclose(v, [0.0, 0.25, 0.125, 0.25, 0.0])


def test_td0_bootstraps_from_zero_at_the_end():
    v = np.array([0.0, 0.5, 0.5, 0.5, 0.5, 0.5, 7.0])  # a nonsense value at the end
    error = td0_update(v, 5, 1.0, 6, terminated=True, alpha=0.1)
    assert error == pytest.approx(0.5) and v[5] == pytest.approx(0.55)
    error = td0_update(v, 4, 0.0, 5, terminated=False, alpha=0.1)
    assert error == pytest.approx(0.05) and v[4] == pytest.approx(0.505)


def test_random_walk_episodes_end_at_an_end_with_the_right_reward():
    rng = np.random.default_rng(1)
    for _ in range(50):
        states, rewards = random_walk_episode(rng)
        assert states[0] == 3 and states[-1] in (0, 6) and len(rewards) == len(states) - 1
        assert rewards == [0.0] * (len(rewards) - 1) + [float(states[-1] == 6)]
        assert all(abs(a - b) == 1 for a, b in zip(states, states[1:], strict=False))


def test_td_best_rms_error_is_below_monte_carlo_best():
    """Sutton & Barto's Example 6.2, on 50 runs: TD's best step size beats MC's best."""
    rng = np.random.default_rng(0)
    runs = [[random_walk_episode(rng) for _ in range(100)] for _ in range(50)]

    def final(method, alpha):
        return np.mean([rms_errors(method, alpha, episodes)[-1] for episodes in runs])

    td_best = min(final("td", a) for a in (0.05, 0.1, 0.15))
    mc_best = min(final("mc", a) for a in (0.01, 0.02, 0.03, 0.04))
    assert td_best < 0.05 < 0.06 < mc_best < 0.1
    start = rms_errors("td", 0.1, [])
    assert start[0] == pytest.approx(np.sqrt(np.mean((0.5 - true_values()) ** 2)))


def test_prediction_rejects_bad_arguments():
    with pytest.raises(ArgumentError, match=r"alpha must be in \(0.0, 1.0\]"):
        td0_update(np.zeros(7), 3, 0.0, 4, False, alpha=0.0)
    with pytest.raises(ArgumentError, match=r"gamma must be in \[0.0, 1.0\]"):
        discounted_returns([1.0], -0.1)
    with pytest.raises(ArgumentError, match="method must be 'td' or 'mc'"):
        rms_errors("sarsa", 0.1, [])
    with pytest.raises(ArgumentError, match="start must be a cell, 1 to 5"):
        random_walk_episode(np.random.default_rng(0), start=0)


# --------------------------------------------------------------------------- control


def test_targets_by_hand():
    next_q = np.array([0.0, -2.0, -3.0, -4.0])
    assert sarsa_target(-1.0, next_q, 2, False, 1.0) == -4.0  # Q(s', a'), not the max
    assert sarsa_target(-1.0, next_q, 2, True, 1.0) == -1.0
    probs = np.array([0.5, 0.5, 0.0, 0.0])
    assert expected_sarsa_target(-1.0, next_q, probs, False, 0.5) == -1.5
    batch = sarsa_target(np.array([1.0, 1.0]), np.array([[1.0, 2.0], [3.0, 4.0]]),
                         np.array([1, 0]), np.array([False, True]), 0.5)  # fmt: skip
    assert np.allclose(batch, [2.0, 1.0])


def test_exploration_probabilities():
    assert np.allclose(epsilon_greedy_probs([1.0, 3.0, 3.0], 0.3), [0.1, 0.45, 0.45])
    assert np.allclose(epsilon_greedy_probs([[0.0, 1.0], [1.0, 0.0]], [0.0, 1.0]),
                       [[0.0, 1.0], [0.5, 0.5]])  # fmt: skip
    p = softmax_probs([0.0, np.log(3.0)], 1.0)
    assert np.allclose(p, [0.25, 0.75])
    assert np.allclose(softmax_probs([-1000.0, 0.0], 1.0), [0.0, 1.0])  # no overflow
    assert glie_epsilon(0) == 0.1 and glie_epsilon(10) == pytest.approx(0.05)
    assert np.allclose(glie_epsilon(np.array([0, 90]), 1.0, 10.0), [1.0, 0.1])


def test_control_rejects_bad_arguments(cliff):
    env = gymnasium.make("CliffWalking-v1")
    rng = np.random.default_rng(0)
    q = np.zeros((48, 4))
    with pytest.raises(ArgumentError, match=r"alpha must be in \(0.0, 1.0\]"):
        sarsa_episode(env, q, 1.5, 1.0, 0.1, rng)
    with pytest.raises(ArgumentError, match=r"gamma must be in \[0.0, 1.0\]"):
        q_learning_episode(env, q, 0.5, 2.0, 0.1, rng)
    with pytest.raises(ArgumentError, match=r"q must have shape \(n_states, n_actions\)"):
        sarsa_episode(env, np.zeros((16, 4)), 0.5, 1.0, 0.1, rng)
    with pytest.raises(
        ArgumentError,
        match=r"env.observation_space must be gymnasium.spaces.Discrete for a table, got Box",
    ):
        sarsa_episode(gymnasium.make("MountainCarContinuous-v0"), q, 0.5, 1.0, 0.1, rng)
    with pytest.raises(ArgumentError, match="epsilon must be in"):
        epsilon_greedy_probs([0.0, 1.0], [0.5, 1.5])
    with pytest.raises(ArgumentError, match="temperature must be in"):
        softmax_probs([0.0, 1.0], 0.0)
    with pytest.raises(ArgumentError, match="method must be one of"):
        control_runs(cliff, "monte_carlo", CLIFF_START)
    with pytest.raises(ArgumentError, match="exploration must be one of"):
        control_runs(cliff, "sarsa", CLIFF_START, exploration="ucb")
    with pytest.raises(ArgumentError, match="n_runs must be an integer >= 1"):
        control_runs(cliff, "sarsa", CLIFF_START, n_runs=0)
    with pytest.raises(ArgumentError, match="start must be a state, 0 to 47"):
        control_runs(cliff, "sarsa", 48)
    with pytest.raises(ArgumentError, match="max_iterations must be an integer >= 1"):
        policy_iteration(cliff, 0.9, max_iterations=0)


@pytest.fixture(scope="module")
def cliff_runs(cliff):
    return {m: control_runs(cliff, m, CLIFF_START, n_runs=30, episodes=300, seed=1)
            for m in ("sarsa", "q_learning", "expected_sarsa")}  # fmt: skip


def test_sarsa_online_return_is_above_q_learning(cliff_runs):
    """Example 6.6: about -25 against -50 over the late episodes."""
    online = {m: runs.returns[:, -100:].mean() for m, runs in cliff_runs.items()}
    assert -60 < online["q_learning"] < -40
    assert -35 < online["sarsa"] < -20
    assert online["q_learning"] < online["sarsa"] < online["expected_sarsa"] < -13


def test_q_learning_walks_the_edge_and_sarsa_a_safer_longer_path(cliff, cliff_runs):
    q_paths = [greedy_path(cliff, q, CLIFF_START) for q in cliff_runs["q_learning"].q]
    assert sum(reached and len(s) - 1 == 13 for s, reached in q_paths) >= 27  # of 30
    edge, _ = greedy_path(cliff, cliff_runs["q_learning"].q.mean(axis=0), CLIFF_START)
    assert edge == [36, 24, *range(25, 36), 47]  # up, along the edge, down
    for method in ("sarsa", "expected_sarsa"):
        safe, reached = greedy_path(cliff, cliff_runs[method].q.mean(axis=0), CLIFF_START)
        assert reached and len(safe) - 1 > 13
        assert not set(safe) & set(range(25, 35))  # never the row along the cliff


def test_the_side_by_side_runs_learn_what_the_one_run_loops_learn(cliff_runs):
    """The same methods, one Gymnasium env at a time: the same returns, within noise.

    The median, not the mean: a rare episode of SARSA wanders for a thousand steps (in both
    ways of running it), so the mean of five runs is too noisy to compare.
    """
    for method, episode in (("sarsa", sarsa_episode), ("q_learning", q_learning_episode)):
        late = []
        for seed in range(5):
            env, rng = gymnasium.make("CliffWalking-v1"), np.random.default_rng(seed)
            q = np.zeros((48, 4))
            returns = [episode(env, q, 0.5, 1.0, 0.1, rng, seed=seed if k == 0 else None)
                       for k in range(300)]  # fmt: skip
            late.extend(returns[-100:])
        batched = cliff_runs[method].returns[:, -100:]
        assert abs(np.median(late) - np.median(batched)) <= 2, method
        falls = np.mean(np.array(late) <= -100), np.mean(batched <= -100)
        assert abs(falls[0] - falls[1]) < 0.05, (method, falls)


def test_expected_sarsa_one_episode_updates_the_table():
    env, rng, q = gymnasium.make("CliffWalking-v1"), np.random.default_rng(0), np.zeros((48, 4))
    total = expected_sarsa_episode(env, q, 0.5, 1.0, 0.1, rng, seed=0)
    assert total <= -13 and (q < 0).any() and (q >= -200).all()


def test_model_arrays_of_a_stochastic_model(lake):
    prob, next_state, reward, terminated = model_arrays(lake)
    assert prob.shape == (16, 4, 3) and np.allclose(prob.sum(axis=-1), 1.0)
    assert reward[14, 1].tolist() == [0.0, 0.0, 1.0] and terminated[14, 1, 2]
    runs = control_runs(lake, "q_learning", 0, n_runs=4, episodes=20, gamma=0.99, seed=0)
    assert runs.returns.shape == (4, 20) and set(np.unique(runs.returns)) <= {0.0, 1.0}


def test_optimistic_greedy_finds_the_shortest_path(cliff):
    """All true values are negative, so Q = 0 is optimistic: greedy alone explores."""
    runs = control_runs(cliff, "sarsa", CLIFF_START, n_runs=5, episodes=100, epsilon=0.0, seed=0)
    assert np.all(runs.returns[:, -10:] == -13)
