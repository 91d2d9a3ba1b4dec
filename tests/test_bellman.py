"""Tests of tutorial_lib.bellman ("The Bellman update")."""

import numpy as np
import pytest
import torch

from tutorial_lib.bellman import (
    TabularQLearner,
    bellman_target,
    corridor,
    q_update,
    q_value_iteration,
    td_error,
)


def test_target_single_transition_by_hand():
    # 1 + 0.9 * max(2, 5) = 5.5; terminated: just the reward.
    assert bellman_target(1.0, np.array([2.0, 5.0]), False, 0.9) == pytest.approx(5.5)
    assert bellman_target(1.0, np.array([2.0, 5.0]), True, 0.9) == pytest.approx(1.0)


def test_target_batch_numpy_and_torch_agree():
    rng = np.random.default_rng(0)
    reward = rng.normal(size=8)
    next_q = rng.normal(size=(8, 3))
    terminated = rng.random(8) < 0.5
    expected = reward + 0.95 * (~terminated) * next_q.max(axis=1)
    got_np = bellman_target(reward, next_q, terminated, 0.95)
    got_torch = bellman_target(
        torch.tensor(reward), torch.tensor(next_q), torch.tensor(terminated), 0.95
    )
    np.testing.assert_allclose(got_np, expected)
    assert isinstance(got_torch, torch.Tensor)
    np.testing.assert_allclose(got_torch.numpy(), expected)


def test_target_rejects_bad_gamma_and_shapes():
    with pytest.raises(ValueError, match=r"gamma must be in \[0.0, 1.0\], got 1.5"):
        bellman_target(1.0, np.zeros(2), False, 1.5)
    with pytest.raises(ValueError, match="reward must have shape"):
        bellman_target(np.zeros(3), np.zeros((4, 2)), np.zeros(4, dtype=bool), 0.9)
    with pytest.raises(ValueError, match="terminated must have shape"):
        bellman_target(np.zeros(4), np.zeros((4, 2)), np.zeros(3, dtype=bool), 0.9)


def test_q_update_by_hand_and_equals_td_form():
    # (1 - 0.1) * 2 + 0.1 * 7 = 2.5 = 2 + 0.1 * (7 - 2)
    assert q_update(2.0, 7.0, 0.1) == pytest.approx(2.5)
    assert td_error(2.0, 7.0) == pytest.approx(5.0)
    rng = np.random.default_rng(1)
    q, target = rng.normal(size=100), rng.normal(size=100)
    for alpha in (0.01, 0.3, 1.0):
        np.testing.assert_allclose(q_update(q, target, alpha), q + alpha * td_error(q, target))
    # alpha = 1 throws the old value away.
    np.testing.assert_allclose(q_update(q, target, 1.0), target)


@pytest.mark.parametrize("alpha", [0.0, -0.1, 1.01])
def test_q_update_rejects_alpha_outside_range(alpha):
    with pytest.raises(ValueError, match=r"alpha must be in \(0.0, 1.0\]"):
        q_update(1.0, 2.0, alpha)


def test_q_update_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="target must have the shape of q_value"):
        q_update(np.zeros(3), np.zeros(4), 0.5)


def test_corridor_tables():
    mdp = corridor(4)
    np.testing.assert_array_equal(mdp.next_state, [[0, 1], [0, 2], [1, 3], [2, 3]])
    assert mdp.step(3, 1) == (3, 1.0, True)
    assert mdp.step(0, 0) == (0, 0.0, True)
    assert mdp.step(1, 1) == (2, 0.0, False)
    bounce = corridor(4, left_wall="bounce")
    assert bounce.step(0, 0) == (0, 0.0, False)
    with pytest.raises(ValueError, match="left_wall must be 'end' or 'bounce'"):
        corridor(4, left_wall="wrap")


def test_value_iteration_matches_closed_form():
    # Going right from cell s takes n - s steps to the goal: Q*(s, right) = gamma ** (n - 1 - s).
    n, gamma = 5, 0.9
    result = q_value_iteration(corridor(n), gamma)
    assert result.converged
    s = np.arange(n)
    np.testing.assert_allclose(result.q[:, 1], gamma ** (n - 1 - s))
    # Left from s > 0: one step to s - 1, then the best from there.
    np.testing.assert_allclose(result.q[1:, 0], gamma * gamma ** (n - 1 - (s[1:] - 1)))
    assert result.q[0, 0] == 0.0  # falling off the left end ends the episode with nothing


def test_value_iteration_gamma_one_needs_episodes_that_end():
    # Episodic: with gamma = 1 every right-going path is worth exactly the goal reward.
    episodic = q_value_iteration(corridor(5), 1.0)
    assert episodic.converged
    np.testing.assert_allclose(episodic.q[:, 1], 1.0)
    # +1 per step and a wall that never ends the episode: values grow by 1 per sweep.
    endless = q_value_iteration(
        corridor(5, step_reward=1.0, left_wall="bounce"), 1.0, max_iterations=40
    )
    assert not endless.converged
    assert endless.q.max() == pytest.approx(40.0)
    # The same task with gamma < 1 has a finite answer, 1 / (1 - gamma).
    discounted = q_value_iteration(corridor(5, step_reward=1.0, left_wall="bounce"), 0.9)
    assert discounted.converged
    assert discounted.q.max() == pytest.approx(10.0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_q_learning_converges_to_q_star(seed):
    # Tolerance 1e-6 after 3 000 updates; measured errors for seeds 0-4 are below 1e-9.
    mdp = corridor(5)
    q_star = q_value_iteration(mdp, 0.9).q
    learner = TabularQLearner(mdp, gamma=0.9, alpha=0.5, epsilon=0.3, seed=seed)
    history = learner.run(3000)
    errors = np.abs(history - q_star).max(axis=(1, 2))
    assert errors[0] == pytest.approx(1.0)  # the table starts at 0, Q*(4, right) = 1
    assert errors[-1] < 1e-6
    assert errors[300] > errors[-1]


def test_learner_step_applies_one_update():
    mdp = corridor(3)
    learner = TabularQLearner(mdp, gamma=0.5, alpha=0.5, epsilon=1.0, seed=3)
    for _ in range(50):
        before = learner.q.copy()
        t = learner.step()
        changed = np.argwhere(learner.q != before)
        assert len(changed) <= 1
        expected_target = t.reward + (0.0 if t.terminated else 0.5 * before[t.next_state].max())
        assert t.target == pytest.approx(expected_target)
        assert t.new_q == pytest.approx(0.5 * t.old_q + 0.5 * t.target)
        assert learner.q[t.state, t.action] == pytest.approx(t.new_q)
    assert learner.updates == 50


def test_learner_rejects_bad_hyperparameters():
    with pytest.raises(ValueError, match=r"alpha must be in \(0.0, 1.0\]"):
        TabularQLearner(corridor(3), alpha=0.0)
    with pytest.raises(ValueError, match=r"gamma must be in \[0.0, 1.0\]"):
        TabularQLearner(corridor(3), gamma=-0.1)
    with pytest.raises(ValueError, match=r"epsilon must be in \[0.0, 1.0\]"):
        TabularQLearner(corridor(3), epsilon=2)
