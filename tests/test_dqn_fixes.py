"""Tests of tutorial_lib.dqn_fixes: the fixes' maths agrees with torch and with the book."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from tutorial_lib import dqn_fixes
from tutorial_lib.dqn import TUNED, make_network
from tutorial_lib.errors import ArgumentError


def test_huber_loss_and_gradient_match_torch():
    errors = np.array([-3.0, -1.0, -0.5, 0.0, 0.25, 1.0, 2.0, 10.0])
    assert dqn_fixes.huber_loss(errors).tolist() == [2.5, 0.5, 0.125, 0.0, 0.03125, 0.5, 1.5, 9.5]
    assert dqn_fixes.huber_gradient(errors).tolist() == [-1, -1, -0.5, 0, 0.25, 1, 1, 1]
    q = torch.zeros(len(errors), requires_grad=True)
    targets = torch.tensor(errors, dtype=torch.float32)
    loss = torch.nn.functional.smooth_l1_loss(q, targets, reduction="sum")
    loss.backward()
    assert loss.item() == pytest.approx(dqn_fixes.huber_loss(errors).sum())
    # the loss is of (target - q), so its gradient in q is minus the error's slope
    np.testing.assert_allclose(-q.grad.numpy(), dqn_fixes.huber_gradient(errors))
    assert dqn_fixes.huber_loss(3.0, delta=2.0) == 4.0  # 2 * (3 - 1)
    with pytest.raises(ArgumentError, match="delta must be in"):
        dqn_fixes.huber_loss(1.0, delta=0)


def test_clip_by_global_norm_matches_torch():
    rng = np.random.default_rng(0)
    net = make_network(obs_dim=4, n_actions=2, config=TUNED.replace(hidden=(8,)), seed=0)
    for p in net.parameters():
        p.grad = torch.tensor(rng.normal(0, 3, p.shape), dtype=torch.float32)
    grads = [p.grad.numpy().copy() for p in net.parameters()]
    norm_before = np.sqrt(sum((g**2).sum() for g in grads))
    assert norm_before > 10
    clipped = dqn_fixes.clip_by_global_norm(grads, 10.0)
    assert np.sqrt(sum((g**2).sum() for g in clipped)) == pytest.approx(10.0)
    torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
    for ours, p in zip(clipped, net.parameters(), strict=True):
        np.testing.assert_allclose(ours, p.grad.numpy(), rtol=1e-5)
        # the direction is kept: every entry is scaled by the same factor
    np.testing.assert_allclose(clipped[0] / grads[0], 10.0 / norm_before)
    short = [np.array([3.0, 4.0])]  # norm 5: left alone
    assert dqn_fixes.clip_by_global_norm(short, 10.0)[0].tolist() == [3.0, 4.0]
    assert dqn_fixes.clip_by_global_norm(short, 1.0)[0].tolist() == pytest.approx([0.6, 0.8])
    assert dqn_fixes.clip_by_global_norm([np.zeros(2)], 1.0)[0].tolist() == [0.0, 0.0]
    with pytest.raises(ArgumentError, match="max_norm must be in"):
        dqn_fixes.clip_by_global_norm(short, -1.0)


def test_polyak_update_moves_a_fraction_tau_and_tau_one_copies():
    config = TUNED.replace(hidden=(8,))
    net = make_network(obs_dim=4, n_actions=2, config=config, seed=0)
    target = make_network(obs_dim=4, n_actions=2, config=config, seed=1)
    before = [p.detach().clone() for p in target.parameters()]
    dqn_fixes.polyak_update(target, net, tau=0.25)
    for old, new, online in zip(before, target.parameters(), net.parameters(), strict=True):
        torch.testing.assert_close(new, 0.25 * online + 0.75 * old)
    dqn_fixes.polyak_update(target, net, tau=1.0)
    for new, online in zip(target.parameters(), net.parameters(), strict=True):
        assert torch.equal(new, online)
    for tau in (0.0, 1.5):
        with pytest.raises(ArgumentError, match=r"tau must be in \(0.0, 1.0\]"):
            dqn_fixes.polyak_update(target, net, tau=tau)


def test_baird_diverges_without_a_target_network_and_not_with_one():
    x = dqn_fixes.BAIRD_FEATURES
    assert x.shape == (7, 8) and np.linalg.matrix_rank(x) == 7  # every value function fits
    assert x[0].tolist() == [2, 0, 0, 0, 0, 0, 0, 1] and x[6].tolist() == [0] * 6 + [1, 2]
    start = np.abs(x @ [1, 1, 1, 1, 1, 1, 10, 1]).max()  # 12, at state 6
    free = dqn_fixes.baird_td(3000)  # 1e20 times the start by then
    assert free.shape == (3000,) and free[-1] > 1e20 * start
    hard = dqn_fixes.baird_td(10_000, target_every=100)
    soft = dqn_fixes.baird_td(10_000, tau=0.01)
    assert hard.max() < 2 * start and soft.max() < 2 * start
    assert hard[-1] < 0.5 * start and soft[-1] < 0.5 * start  # on the way to the true 0
    with pytest.raises(ArgumentError, match="not both"):
        dqn_fixes.baird_td(10, target_every=5, tau=0.1)
    with pytest.raises(ArgumentError, match="target_every must be an integer"):
        dqn_fixes.baird_td(10, target_every=0)


class _Constant(torch.nn.Module):
    """A network whose Q-values are (0, q) everywhere: always pushes right."""

    def __init__(self, q):
        super().__init__()
        self.q = q
        self.net = torch.nn.Linear(4, 2)  # for check_fits: 4 inputs, 2 actions

    def forward(self, obs):
        return torch.tensor([[0.0, self.q]]).expand(len(obs), 2)


def test_start_state_values_of_a_policy_that_always_pushes_right():
    env = gym.make("CartPole-v1")
    predicted, obtained = dqn_fixes.start_state_values(
        _Constant(50.0), env, episodes=3, seed=0, gamma=0.9
    )
    assert predicted.tolist() == [50.0] * 3
    lengths = []
    for i in range(3):  # the same episodes, counted by hand
        env.reset(seed=i)
        n, done = 0, False
        while not done:
            _, _, terminated, truncated, _ = env.step(1)
            n, done = n + 1, terminated or truncated
        lengths.append(n)
    assert 8 <= min(lengths) and max(lengths) < 20  # pushing one way fails fast
    np.testing.assert_allclose(obtained, [(1 - 0.9**n) / (1 - 0.9) for n in lengths])
    with pytest.raises(ArgumentError, match="episodes must be an integer"):
        dqn_fixes.start_state_values(_Constant(1.0), env, episodes=0, seed=0, gamma=0.9)
    env.close()
