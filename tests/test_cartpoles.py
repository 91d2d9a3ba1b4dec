import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

from tutorial_lib._cartpoles import CartPoles


def test_cartpoles_start_and_step_like_gymnasiums_vector_env():
    real = CartPoleVectorEnv(num_envs=6, max_episode_steps=25)
    fast = CartPoles(6, 25)
    obs_real, _ = real.reset(seed=3)
    assert np.array_equal(fast.reset(3), obs_real)
    rng = np.random.default_rng(0)
    running = np.ones(6, dtype=bool)
    fell = np.zeros(6, dtype=bool)
    for _ in range(25):
        actions = rng.integers(0, 2, size=6)
        o1, r1, te1, tr1, _ = real.step(actions)
        o2, r2, te2, tr2 = fast.step(actions)
        # a cart that has ended restarts in the real env and is parked here:
        # every cart still in its first episode is the same, bit for bit
        assert np.array_equal(o1[running], o2[running])
        assert np.array_equal(te1[running], te2[running])
        assert np.array_equal(tr1[running], tr2[running]) and np.array_equal(r2, np.ones(6))
        fell |= running & te1
        running &= ~(te1 | tr1)
    # random pushes topple some carts within 25 steps; the others hit the time limit
    assert 0 < fell.sum() < 6 and not running.any()
    assert np.array_equal(fast.state, np.zeros((4, 6)))  # every ended cart is parked
    real.close()
    fast.close()
