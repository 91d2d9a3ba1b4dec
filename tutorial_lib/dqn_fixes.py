"""The fixes of DQN, one small function each (the chapter "Making DQN reliable").

:func:`~tutorial_lib.dqn.replay_step` calls torch for the Huber loss
(``smooth_l1_loss``) and for clipping (``clip_grad_norm_``); the functions here spell
out the same maths in a few lines, and the tests check that they agree with torch:

- :func:`huber_loss` and :func:`huber_gradient` -- the loss of a TD error and its slope;
- :func:`clip_by_global_norm` -- gradient clipping, ``g <- g * min(1, c / ||g||)``;
- :func:`polyak_update` -- a soft target update, ``theta' <- tau theta + (1 - tau) theta'``;
- :func:`baird_td` -- the deadly triad in eight weights: semi-gradient TD on Baird's
  counterexample, with and without a target network;
- :func:`start_state_values` -- overestimation measured: the predicted value of start
  states against the discounted return the greedy policy then obtains.
"""

from __future__ import annotations

import numpy as np
import torch

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.dqn_network import check_fits
from tutorial_lib.errors import ArgumentError

__all__ = [
    "BAIRD_FEATURES",
    "baird_td",
    "clip_by_global_norm",
    "huber_gradient",
    "huber_loss",
    "polyak_update",
    "start_state_values",
]


# ---------------------------------------------------------------------------
# The loss and the gradient
# ---------------------------------------------------------------------------


def huber_loss(error, delta=1.0):
    """The Huber loss of TD errors: squared near 0, linear beyond ``delta``.

    ``0.5 * x**2`` where ``|x| <= delta``, else ``delta * (|x| - delta / 2)``; with
    ``delta = 1`` it is torch's ``smooth_l1_loss`` of each error.
    """
    delta = check_range("delta", delta, 0.0, np.inf, low_open=True, high_open=True)
    x = np.abs(np.asarray(error, dtype=float))
    return np.where(x <= delta, 0.5 * x**2, delta * (x - 0.5 * delta))


def huber_gradient(error, delta=1.0):
    """The slope of :func:`huber_loss`: the error itself, clipped to ``[-delta, delta]``."""
    delta = check_range("delta", delta, 0.0, np.inf, low_open=True, high_open=True)
    return np.clip(np.asarray(error, dtype=float), -delta, delta)


def clip_by_global_norm(gradients, max_norm):
    """Scale a list of gradient arrays so that their joint norm is at most ``max_norm``.

    ``g <- g * min(1, max_norm / ||g||)``, with ``||g||`` the norm of all entries of all
    arrays together: the direction is kept, only a long step is shortened. It is what
    ``torch.nn.utils.clip_grad_norm_`` does to a network's gradients.
    """
    max_norm = check_range("max_norm", max_norm, 0.0, np.inf, low_open=True, high_open=True)
    gradients = [np.asarray(g, dtype=float) for g in gradients]
    norm = np.sqrt(sum(float((g**2).sum()) for g in gradients))
    scale = min(1.0, max_norm / norm) if norm > 0 else 1.0
    return [g * scale for g in gradients]


# ---------------------------------------------------------------------------
# The target network
# ---------------------------------------------------------------------------


def polyak_update(target_network, network, tau):
    """Move every parameter of ``target_network`` a fraction ``tau`` toward ``network``'s.

    ``theta' <- tau * theta + (1 - tau) * theta'`` (Polyak averaging), in place. ``tau = 1``
    is the hard copy :func:`~tutorial_lib.dqn.train_dqn` makes every
    ``target_update_every`` steps; a small ``tau`` after every step lets the targets drift
    slowly instead of jumping.
    """
    tau = check_range("tau", tau, 0.0, 1.0, low_open=True)
    with torch.no_grad():
        for target_param, param in zip(
            target_network.parameters(), network.parameters(), strict=True
        ):
            target_param.copy_(tau * param + (1.0 - tau) * target_param)


#: Baird's counterexample (Sutton and Barto, section 11.2): the value of state ``s`` is
#: ``BAIRD_FEATURES[s] @ w``. States 0-5 are worth ``2 w_s + w_7``, state 6 ``w_6 + 2 w_7``.
BAIRD_FEATURES = np.array(
    [[2.0 if j == s else 0.0 for j in range(7)] + [1.0] for s in range(6)]
    + [[0.0] * 6 + [1.0, 2.0]]
)


def baird_td(updates, alpha=0.1, gamma=0.99, target_every=None, tau=None):
    """Semi-gradient TD on Baird's counterexample: all three parts of the deadly triad.

    Every reward is 0, so every true value is 0. The policy being learned always moves
    to state 6; the updates are spread evenly over the seven states (off-policy). Each
    update is the expected semi-gradient TD step over the states, with the target
    ``gamma * v(6)`` computed from the weights ``w`` themselves (no target network), or
    from a copy refreshed every ``target_every`` updates, or from a Polyak average with
    rate ``tau``.

    Returns:
        numpy.ndarray: ``(updates,)``, the largest ``|v(s)|`` over the states after each
        update.
    """
    updates = check_positive_int("updates", updates)
    alpha = check_range("alpha", alpha, 0.0, np.inf, low_open=True, high_open=True)
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    if target_every is not None and tau is not None:
        raise ArgumentError("give target_every or tau, not both")
    if target_every is not None:
        target_every = check_positive_int("target_every", target_every)
    if tau is not None:
        tau = check_range("tau", tau, 0.0, 1.0, low_open=True)
    x = BAIRD_FEATURES
    w = np.array([1.0, 1, 1, 1, 1, 1, 10, 1])  # Sutton and Barto's start
    w_target = w.copy()
    largest = np.empty(updates)
    for k in range(updates):
        bootstrap_from = w if target_every is None and tau is None else w_target
        td_error = gamma * x[6] @ bootstrap_from - x @ w  # reward 0, next state 6
        w = w + alpha * x.T @ td_error / len(x)  # the gradient only through v(s)
        if target_every is not None and (k + 1) % target_every == 0:
            w_target = w.copy()
        if tau is not None:
            w_target = tau * w + (1 - tau) * w_target
        largest[k] = np.abs(x @ w).max()
    return largest


# ---------------------------------------------------------------------------
# Overestimation
# ---------------------------------------------------------------------------


def start_state_values(network, env, episodes, seed, gamma):
    """What ``network`` predicts at start states, and what its greedy policy then obtains.

    For each of ``episodes`` episodes (reset seeds ``seed``, ``seed + 1``, ...): the
    prediction ``max_a Q(s0, a)`` at the start state ``s0``, and the discounted return
    ``sum_t gamma**t r_t`` of the greedy episode from it. A prediction above its return is
    an overestimate. (An episode cut by a time limit after ``T`` steps misses the tail a
    policy that goes on would earn; for CartPole-v1 that is ``gamma**500 / (1 - gamma)``, under
    0.7 at ``gamma = 0.99``.)

    Returns:
        tuple: ``(predicted, obtained)``, two arrays of shape ``(episodes,)``.
    """
    episodes = check_positive_int("episodes", episodes)
    seed = check_positive_int("seed", seed, minimum=0)
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    check_fits(network, env)
    predicted, obtained = np.empty(episodes), np.empty(episodes)
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        predicted[i] = float(_q_values(network, obs).max())
        discounted, discount, done = 0.0, 1.0, False
        while not done:
            action = int(_q_values(network, obs).argmax())
            obs, reward, terminated, truncated, _ = env.step(action)
            discounted += discount * float(reward)
            discount *= gamma
            done = terminated or truncated
        obtained[i] = discounted
    return predicted, obtained


def _q_values(network, obs):
    with torch.no_grad():
        return network(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0]
