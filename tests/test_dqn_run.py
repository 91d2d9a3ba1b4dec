"""Tests of tutorial_lib.dqn_run: the greedy evaluation and the training loop's random streams.

The loop's other bookkeeping (budget, solved check, Ctrl-C, the TrainResult) is tested
through ``train_dqn`` in tests/test_dqn.py; that an id and an instance of CartPole play the
same episodes is in tests/test_cartpoles.py.
"""

import gymnasium as gym
import numpy as np
import pytest
import torch

from tutorial_lib.dqn import GUIDE, QNetwork, evaluate, greedy_action, make_network
from tutorial_lib.dqn_run import random_streams
from tutorial_lib.errors import ArgumentError

# The guide's CartPole-v0 is deprecated in Gymnasium; the warning is expected here.
pytestmark = [
    pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date"),
    pytest.mark.usefixtures("one_torch_thread"),  # conftest: tiny networks, one thread
]


def test_evaluate_plays_episode_i_from_reset_with_seed_plus_i():
    net = make_network(4, 2, GUIDE, seed=0)
    env = gym.make("CartPole-v1")
    a = evaluate(net, env, episodes=3, seed=7)
    b = evaluate(net, env, episodes=3, seed=7)
    assert a.shape == (3,) and a.dtype == float and np.array_equal(a, b)
    assert (a >= 1).all() and (a <= 500).all()
    # by hand: episode i from env.reset(seed=7 + i), greedy actions to the end
    for i in range(3):
        obs, _ = env.reset(seed=7 + i)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(greedy_action(net, obs))
            total, done = total + r, term or trunc
        assert a[i] == total, i
    # the episodes of seed 8 are those of seed 7 shifted by one
    assert np.array_equal(evaluate(net, env, episodes=2, seed=8), a[1:])
    # a numpy integer is a seed like any other
    assert np.array_equal(evaluate(net, env, 3, np.int64(7)), a)
    fast = evaluate(net, "CartPole-v1", episodes=20, seed=0)  # the side-by-side path
    assert fast.shape == (20,) and (fast >= 1).all() and (fast <= 500).all()


def test_evaluate_stops_a_check_that_cannot_pass():
    net = make_network(4, 2, GUIDE, seed=0)  # untrained: short episodes
    full = evaluate(net, "CartPole-v1", episodes=50, seed=3)
    cut = evaluate(net, "CartPole-v1", episodes=50, seed=3, stop_below=475.0)
    # the same episodes, stopped once the mean could no longer reach 475
    assert full.mean() < 475 and cut.mean() < 475
    assert (cut <= full).all() and cut.sum() < full.sum()
    assert ((cut == full) | (cut < 500)).all()
    # a bar it can pass: nothing is cut
    assert np.array_equal(evaluate(net, "CartPole-v1", 50, seed=3, stop_below=5.0), full)
    # the bound is exact: with the mean itself as the bar, it never stops early
    assert np.array_equal(evaluate(net, "CartPole-v1", 50, seed=3, stop_below=full.mean()), full)
    # an env instance plays every episode to its end
    env = gym.make("CartPole-v1")
    assert np.array_equal(
        evaluate(net, env, 5, seed=3, stop_below=475.0), evaluate(net, env, 5, seed=3)
    )


def _sign_network(w):
    """A linear network whose greedy action is 1 exactly where ``w . obs > 0``.

    ``w`` has two non-zero entries, powers of two: the products are exact and their sum is
    rounded once, so the sign, and the action, is the same on every CPU and every path.
    """
    net = QNetwork(4, 2, hidden=())
    w = torch.tensor(w, dtype=torch.float32)
    with torch.no_grad():
        net.layers[0].weight.copy_(torch.stack([-w, w]))
        net.layers[0].bias.zero_()
    return net


def _by_hand_returns(w, env_id, episodes, seed):
    """The sign policy's returns, one Gymnasium episode after another."""
    env = gym.make(env_id)
    returns = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, done = 0.0, False
        while not done:
            action = int(np.dot(w, obs.astype(np.float64)) > 0)
            obs, reward, terminated, truncated, _ = env.step(action)
            total, done = total + reward, terminated or truncated
        returns.append(total)
    return np.array(returns)


@pytest.mark.parametrize(
    "w, env_id, limit",
    [
        ((0.0, 0.0625, 0.0, 1.0), "CartPole-v1", 500),  # about half reach the time limit
        ((0.0, 0.0, 0.0, 1.0), "CartPole-v0", 200),  # some fall before it, some reach it
    ],
)
def test_evaluate_on_a_cartpole_id_plays_each_episode_to_its_end_or_the_time_limit(
    w, env_id, limit
):
    """Side by side, each episode ends where Gymnasium's ends it: a fall, or the time limit."""
    expected = _by_hand_returns(w, env_id, 30, seed=5)
    assert 0 < (expected == limit).sum() < 30 and expected.max() == limit
    assert np.array_equal(evaluate(_sign_network(w), env_id, 30, seed=5), expected)


def test_evaluate_takes_any_module_from_observations_to_q_values():
    net = _sign_network((0.0, 0.0625, 0.0, 1.0))
    expected = evaluate(net, "CartPole-v1", 10, seed=5)
    assert np.array_equal(evaluate(net.layers, "CartPole-v1", 10, seed=5), expected)


@pytest.mark.parametrize("make_env", [lambda: "Acrobot-v1", lambda: gym.make("Acrobot-v1")])
def test_evaluate_refuses_a_network_that_does_not_fit_the_env(make_env):
    """A CartPole network on Acrobot: the message names both sizes and the env."""
    net = make_network(4, 2, GUIDE, seed=0)
    message = (
        r"the network takes observations of size 4 and chooses among 2 actions, but env "
        r"\(Acrobot-v1\) has observations of size 6 and 3 actions"
    )
    with pytest.raises(ArgumentError, match=message):
        evaluate(net, make_env(), 2, seed=0)


def test_evaluate_names_an_env_without_an_id_and_refuses_what_a_dqn_cannot_play():
    class Corridor(gym.Env):
        observation_space = gym.spaces.Box(0.0, 1.0, shape=(3,), dtype=np.float32)
        action_space = gym.spaces.Discrete(2)

    net = make_network(4, 2, GUIDE, seed=0)
    with pytest.raises(ArgumentError, match=r"but env \(Corridor\) has observations of size 3"):
        evaluate(net, Corridor(), 1, seed=0)
    with pytest.raises(ArgumentError, match="env: a DQN needs a Discrete action space"):
        evaluate(net, "Pendulum-v1", 1, seed=0)
    with pytest.raises(ArgumentError, match="env must be a Gymnasium id or gymnasium.Env, got 42"):
        evaluate(net, 42, 1, seed=0)


@pytest.mark.parametrize(
    "episodes, seed, message",
    [
        (3, -1, r"seed must be an integer >= 0, got -1"),
        (3, 1.5, r"seed must be an integer >= 0, got 1.5"),
        (3, "0", r"seed must be an integer >= 0, got '0'"),
        (3, None, r"seed must be an integer >= 0, got None"),
        (0, 0, r"episodes must be an integer >= 1, got 0"),
        (2.0, 0, r"episodes must be an integer >= 1, got 2.0"),
    ],
)
def test_evaluate_refuses_a_bad_count_or_seed(episodes, seed, message):
    net = make_network(4, 2, GUIDE, seed=0)
    with pytest.raises(ArgumentError, match=message):
        evaluate(net, "CartPole-v1", episodes, seed)
    with pytest.raises(ArgumentError, match=message):
        evaluate(net, gym.make("CartPole-v1"), episodes, seed)


def test_random_streams_are_seeded_and_independent():
    explore, replay = random_streams(7)
    explore_again, replay_again = random_streams(7)
    draws = explore.random(5)
    assert np.array_equal(draws, explore_again.random(5))
    assert np.array_equal(replay.random(5), replay_again.random(5))
    assert not np.array_equal(draws, random_streams(7)[1].random(5))  # two streams
    assert not np.array_equal(draws, random_streams(8)[0].random(5))  # a seed of their own
