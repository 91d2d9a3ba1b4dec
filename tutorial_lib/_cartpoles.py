"""Many CartPoles at once, without the per-step overhead of Gymnasium's vector env.

Used where speed matters and Gymnasium's automatic resets are not wanted: the
solved check of :func:`tutorial_lib.dqn.evaluate` (100 greedy episodes of a
CartPole id). Gymnasium's ``CartPoleVectorEnv`` gives the same states (a test
checks it bit for bit) but spends most of a step on its action check and
autoresets, which the check does not want.
"""

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv


class CartPoles:
    """The physics of Gymnasium's ``CartPoleVectorEnv``, without its per-step overhead.

    Why this exists: ``CartPoleVectorEnv.step`` spends most of its time on an
    action-space check and on automatic resets, which neither user wants (the
    trainer restarts each agent's episode itself, from that agent's own random
    stream; a check simply ignores the episodes that have ended). In the
    guide's study the vector env's ``step`` was about 40 % of the run time.
    ``step`` below is ``CartPoleVectorEnv.step``'s arithmetic operation for
    operation (the constants are read from a real ``CartPoleVectorEnv``), so
    the states are the same; ``tests/test_cartpoles.py`` checks it against
    the real env.

    Args:
        n: number of carts.
        max_episode_steps: the time limit (``truncated`` from that step on).
    """

    def __init__(self, n, max_episode_steps):
        self.env = CartPoleVectorEnv(num_envs=n, max_episode_steps=max_episode_steps)
        self.state = np.zeros((4, n))  # rows: x, x_dot, theta, theta_dot
        self.steps = np.zeros(n, dtype=np.int32)
        self.reward = np.ones(n, dtype=np.float32)  # CartPole pays 1 per step
        self.forces = np.array([-self.env.force_mag, self.env.force_mag])

    def reset(self, seed):
        """Start every cart where ``CartPoleVectorEnv.reset(seed=seed)`` does; the observations."""
        obs, _ = self.env.reset(seed=seed)
        self.state = self.env.state.copy()
        self.steps[:] = 0
        return obs

    def step(self, action):
        e = self.env
        x, x_dot, theta, theta_dot = self.state
        force = self.forces[action]  # = np.sign(action - 0.5) * e.force_mag, exactly
        costheta = np.cos(theta)
        sintheta = np.sin(theta)
        temp = (force + e.polemass_length * np.square(theta_dot) * sintheta) / e.total_mass
        thetaacc = (e.gravity * sintheta - costheta * temp) / (
            e.length * (4.0 / 3.0 - e.masspole * np.square(costheta) / e.total_mass)
        )
        xacc = temp - e.polemass_length * thetaacc * costheta / e.total_mass
        # Euler integration, CartPoleVectorEnv's default: x + tau * x_dot and so
        # on, as one (4, n) operation (elementwise, so the same roundings)
        self.state = self.state + e.tau * np.stack((x_dot, xacc, theta_dot, thetaacc))
        obs = self.state.T.astype(np.float32)
        # |x| > limit is exactly (x < -limit) | (x > limit)
        terminated = np.abs(self.state[0]) > e.x_threshold
        terminated |= np.abs(self.state[2]) > e.theta_threshold_radians
        self.steps += 1
        truncated = self.steps >= e.max_episode_steps
        ended = terminated | truncated
        if ended.any():
            # park a finished cart upright until its agent restarts it (an idle
            # agent's cart would otherwise fall for ever, towards overflow)
            self.state[:, ended] = 0.0
        return obs, self.reward, terminated, truncated

    def close(self):
        self.env.close()
