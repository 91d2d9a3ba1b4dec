"""The Bellman update (Chapter 3 of the book).

Pure functions for the maths of Q-learning, shared by the tabular agent of
Chapter 2 and the Deep Q-Network of Chapter 4.
"""

import numpy as np

from tutorial_lib._validate import check_range


def bellman_target(reward, next_q_values, terminated, gamma):
    """The one-step Q-learning target ``reward + gamma * max_a Q(s', a)``.

    The bootstrap term is cut (the target is just ``reward``) where
    ``terminated`` is true: the episode really ended, so there is no future.
    A time-limit *truncation* is not termination and keeps the bootstrap.

    Args:
        reward: reward of the transition, a scalar or a batch of shape ``(B,)``.
        next_q_values: Q-values of the next state, shape ``(n_actions,)`` or
            ``(B, n_actions)``; the last axis is the actions.
        terminated: bool (or 0/1) of the same batch shape as ``reward``.
        gamma: discount factor in [0, 1].

    Works on numpy arrays and on torch tensors (the result has the type of
    ``next_q_values``), so the DQN computes a whole batch's targets in one call.
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    if _is_torch(next_q_values):
        import torch

        next_q = next_q_values
        reward = torch.as_tensor(reward, dtype=next_q.dtype, device=next_q.device)
        terminated = torch.as_tensor(terminated, device=next_q.device)
        _check_batch_shapes(tuple(reward.shape), tuple(next_q.shape), tuple(terminated.shape))
        best_next = next_q.max(dim=-1).values
        return reward + gamma * (1.0 - terminated.to(next_q.dtype)) * best_next
    next_q = np.asarray(next_q_values, dtype=float)
    reward = np.asarray(reward, dtype=float)
    terminated = np.asarray(terminated)
    _check_batch_shapes(reward.shape, next_q.shape, terminated.shape)
    best_next = next_q.max(axis=-1)
    target = reward + gamma * (1.0 - terminated.astype(float)) * best_next
    return target if target.ndim else float(target)


def _is_torch(x):
    return type(x).__module__.startswith("torch")


def _check_batch_shapes(reward_shape, next_q_shape, terminated_shape):
    if len(next_q_shape) == 0 or next_q_shape[-1] < 1:
        raise ValueError(
            f"next_q_values must have a last axis of actions (shape (n_actions,) or "
            f"(batch, n_actions)), got shape {next_q_shape}"
        )
    batch_shape = next_q_shape[:-1]
    if reward_shape != batch_shape:
        raise ValueError(
            f"reward must have shape {batch_shape} to match next_q_values {next_q_shape}, "
            f"got {reward_shape}"
        )
    if terminated_shape != batch_shape:
        raise ValueError(
            f"terminated must have shape {batch_shape} to match next_q_values "
            f"{next_q_shape}, got {terminated_shape}"
        )
