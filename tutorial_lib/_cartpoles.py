"""Many CartPoles at once: the seam behind :func:`tutorial_lib.dqn_run.evaluate`'s speed.

An evaluation of a CartPole id plays its episodes side by side, so that the network
scores all of them in one forward pass per step instead of one pass per episode. The
episodes are the plain evaluator's, start to end: episode ``i`` starts where
``env.reset(seed=seed + i)`` starts it, and :meth:`CartPoles.step` is
``CartPoleEnv.step``'s arithmetic, operation for operation, on arrays
(``tests/test_cartpoles.py`` checks both against Gymnasium's own environment).
"""

import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv


def plain_cartpole(env):
    """Whether ``env`` is Gymnasium's CartPole with its default physics (no other wrapper
    than those ``gymnasium.make`` adds), so that :class:`CartPoles` can play its episodes."""
    cartpole = env.unwrapped
    return (
        type(cartpole) is CartPoleEnv
        and cartpole.kinematics_integrator == "euler"
        and not getattr(cartpole, "_sutton_barto_reward", False)
        and env.spec is not None
        and env.spec.max_episode_steps is not None
        and not env.spec.additional_wrappers  # a wrapper of one's own changes the episodes
    )


class CartPoles:
    """``n`` CartPoles stepped together, with the constants of ``env``'s CartPole.

    Args:
        env: a CartPole made by ``gymnasium.make`` (see :func:`plain_cartpole`).
        n: number of carts.
    """

    def __init__(self, env, n):
        self.env = env
        self.cartpole = env.unwrapped
        self.max_episode_steps = env.spec.max_episode_steps
        self.state = np.zeros((4, n))  # rows: x, x_dot, theta, theta_dot
        self.steps = np.zeros(n, dtype=np.int32)
        self.reward = np.ones(n, dtype=np.float32)  # CartPole pays 1 per step
        self.forces = np.array([-self.cartpole.force_mag, self.cartpole.force_mag])

    def reset(self, seed):
        """Start cart ``i`` where ``env.reset(seed=seed + i)`` starts; the observations."""
        for i in range(self.state.shape[1]):
            self.env.reset(seed=seed + i)
            self.state[:, i] = self.cartpole.state
        self.steps[:] = 0
        return self.state.T.astype(np.float32)

    def step(self, action):
        """One step of every cart; ``(observations, rewards, terminated, truncated)``."""
        c = self.cartpole
        x, x_dot, theta, theta_dot = self.state
        force = self.forces[action]  # = force_mag if action == 1 else -force_mag
        costheta = np.cos(theta)
        sintheta = np.sin(theta)
        temp = (force + c.polemass_length * np.square(theta_dot) * sintheta) / c.total_mass
        thetaacc = (c.gravity * sintheta - costheta * temp) / (
            c.length * (4.0 / 3.0 - c.masspole * np.square(costheta) / c.total_mass)
        )
        xacc = temp - c.polemass_length * thetaacc * costheta / c.total_mass
        # Euler integration, CartPoleEnv's default: x + tau * x_dot and so on,
        # as one (4, n) operation (elementwise, so the same roundings)
        self.state = self.state + c.tau * np.stack((x_dot, xacc, theta_dot, thetaacc))
        obs = self.state.T.astype(np.float32)
        # |x| > limit is exactly (x < -limit) | (x > limit)
        terminated = np.abs(self.state[0]) > c.x_threshold
        terminated |= np.abs(self.state[2]) > c.theta_threshold_radians
        self.steps += 1
        truncated = self.steps >= self.max_episode_steps
        ended = terminated | truncated
        if ended.any():
            # park a finished cart upright (it would otherwise fall for ever, towards overflow)
            self.state[:, ended] = 0.0
        return obs, self.reward, terminated, truncated
