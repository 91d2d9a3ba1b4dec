"""The side-by-side CartPoles behind dqn.evaluate play the plain evaluator's episodes."""

import gymnasium as gym
import numpy as np
import torch

from tutorial_lib._cartpoles import CartPoles, plain_cartpole
from tutorial_lib.dqn import TUNED, evaluate, make_network


def test_cart_i_starts_where_reset_with_seed_plus_i_starts():
    env = gym.make("CartPole-v1")
    carts = CartPoles(env, 6)
    obs = carts.reset(seed=40)
    expected = np.array([gym.make("CartPole-v1").reset(seed=40 + i)[0] for i in range(6)])
    assert obs.dtype == np.float32 and np.array_equal(obs, expected)


def test_cartpoles_step_like_gymnasiums_own_cartpole():
    """Every cart, pushed by the same random actions as a real CartPole, is the same bit for bit."""
    carts = CartPoles(gym.make("CartPole-v1"), 5)
    carts.reset(seed=7)
    reals = [gym.make("CartPole-v1") for _ in range(5)]
    for i, real in enumerate(reals):
        real.reset(seed=7 + i)
    rng = np.random.default_rng(0)
    running = np.ones(5, dtype=bool)
    fell = np.zeros(5, dtype=bool)
    for _ in range(500):
        actions = rng.integers(0, 2, size=5)
        obs, reward, terminated, truncated = carts.step(actions)
        for i, real in enumerate(reals):
            if running[i]:
                o, r, te, tr, _ = real.step(int(actions[i]))
                assert np.array_equal(o, obs[i]) and r == reward[i]
                assert (te, tr) == (terminated[i], truncated[i])
                fell[i] |= te
        assert np.all(carts.state[:, terminated | truncated] == 0)  # an ended cart is parked
        running &= ~(terminated | truncated)
        if not running.any():
            break
    assert fell.all()  # random pushes topple every cart


def test_only_a_plain_cartpole_takes_the_side_by_side_path():
    assert plain_cartpole(gym.make("CartPole-v1"))
    assert not plain_cartpole(gym.make("Acrobot-v1"))
    assert not plain_cartpole(gym.make("CartPole-v1", sutton_barto_reward=True))
    env = gym.make("CartPole-v1")
    scaled = gym.wrappers.TransformObservation(env, lambda obs: 2 * obs, env.observation_space)
    assert not plain_cartpole(scaled)


def test_an_id_and_an_instance_play_the_same_episodes():
    """The same returns from a CartPole id (side by side) and an instance (one at a time).

    The network's weights are zero, so its Q-values are its biases exactly on any CPU and its
    greedy action is the same on both paths: what differs could only be the episodes.
    """
    network = make_network(4, 2, TUNED, seed=0)
    with torch.no_grad():
        for parameter in network.parameters():
            parameter.zero_()
        network.layers[-2].bias[1] = 1.0  # always push right
    by_id = evaluate(network, "CartPole-v1", 30, seed=123)
    by_instance = evaluate(network, gym.make("CartPole-v1"), 30, seed=123)
    assert np.array_equal(by_id, by_instance)
    assert len(set(by_id)) > 3  # the starts differ, and so do the episodes
