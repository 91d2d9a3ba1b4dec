"""Tests of tutorial_lib.dqn_batched (Chapter 4): many seeds at once = one seed at a time."""

import numpy as np
import pytest
import torch

from tutorial_lib.dqn import GUIDE, TUNED, make_network, train_dqn
from tutorial_lib.dqn_batched import StackedQNetwork, train_dqn_batched

pytestmark = pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date")


def _assert_same_run(single, batched, atol, weights_atol=None):
    assert np.array_equal(single.returns, batched.returns)
    assert np.array_equal(single.lengths, batched.lengths)
    assert np.array_equal(single.epsilons, batched.epsilons)
    assert single.steps == batched.steps
    assert single.solved_episode == batched.solved_episode
    assert len(single.losses) == len(batched.losses)
    np.testing.assert_allclose(single.losses, batched.losses, rtol=1e-4, atol=atol)
    for a, b in zip(single.network.parameters(), batched.network.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=weights_atol or atol)


def test_batched_guide_recipe_matches_single_seed_runs():
    # two activation variants and two seeds in one batch, as in the chapter's study
    configs = [GUIDE.replace(max_episodes=30), GUIDE.replace(activation="relu", max_episodes=30)]
    seeds = [0, 7]
    batched = train_dqn_batched("CartPole-v0", configs, seeds)
    assert len(batched) == 2 and len(batched[0]) == 2
    for c, config in enumerate(configs):
        for s, seed in enumerate(seeds):
            single = train_dqn("CartPole-v0", config, seed=seed, progress=False)
            assert batched[c][s].seed == seed and batched[c][s].config == config
            _assert_same_run(single, batched[c][s], atol=1e-5)
    # and the runs really differ from each other
    assert not np.array_equal(batched[0][0].returns, batched[0][1].returns)
    assert not np.array_equal(batched[0][0].returns, batched[1][0].returns)


def test_batched_tuned_recipe_matches_single_seed_runs():
    # every-step updates, target network, Double DQN, clipping, step budget
    # (lr 2.5e-3: the rounding Adam amplifies grows with the learning rate; at TUNED's
    # 5e-3 one weight in 512 differs by 2.3e-3 after these 300 updates)
    config = TUNED.replace(
        max_steps=800, learning_starts=200, train_every=2, target_update_every=20,
        double_dqn=True, n_step=1, lr=2.5e-3,
    )  # fmt: skip
    batched = train_dqn_batched("CartPole-v1", config, [3, 4])[0]
    for s, seed in enumerate([3, 4]):
        single = train_dqn("CartPole-v1", config, seed=seed, progress=False)
        # Same episodes and losses; the weights agree to float rounding, which Adam
        # amplifies (it divides by the root of tiny squared gradients) up to ~1e-3 here.
        _assert_same_run(single, batched[s], atol=1e-4, weights_atol=2e-3)
        assert len(single.losses) == (800 - 200) // 2 + 1


def test_stacked_network_computes_each_agents_network():
    nets = [
        make_network(4, 2, GUIDE, seed=0),
        make_network(4, 2, GUIDE.replace(activation="relu", output_activation="relu"), seed=1),
        make_network(4, 2, GUIDE.replace(activation="relu"), seed=2),
    ]
    stacked = StackedQNetwork(nets)
    x = torch.randn(3, 5, 4, generator=torch.Generator().manual_seed(0))
    out = stacked(x)
    views = stacked.numpy_views()
    greedy = stacked.act_numpy(x[:, 0, :].numpy(), views)
    for i, net in enumerate(nets):
        with torch.no_grad():
            torch.testing.assert_close(out[i], net(x[i]), rtol=1e-6, atol=1e-6)
            assert greedy[i] == int(net(x[i, :1]).argmax())
        back = stacked.network(i)
        torch.testing.assert_close(back(x[i]), net(x[i]))


def test_batched_bad_input():
    with pytest.raises(ValueError, match="env_id"):
        train_dqn_batched("Acrobot-v1", GUIDE, [0])
    with pytest.raises(ValueError, match="differ only in activation"):
        train_dqn_batched("CartPole-v0", [GUIDE, GUIDE.replace(lr=0.1)], [0])
    with pytest.raises(ValueError, match="seeds"):
        train_dqn_batched("CartPole-v0", GUIDE, [])
    with pytest.raises(ValueError, match="n_step must be 1 .* got 3"):
        train_dqn_batched("CartPole-v1", GUIDE.replace(n_step=3), [0])
    with pytest.raises(ValueError, match="seeds"):
        train_dqn_batched("CartPole-v0", GUIDE, [-1])
