"""Control from experience (the chapter "Tabular methods: planning, Monte Carlo and TD").

Three one-step TD methods that learn a Q-table while acting, and differ only in the value
of the next state their target uses:

- SARSA (:func:`sarsa_target`): ``Q(s', a')`` of the action ``a'`` the agent will really
  take -- on-policy, it learns the values of the exploring policy it follows;
- Q-learning (:func:`tutorial_lib.bellman.bellman_target`): ``max_a Q(s', a)`` --
  off-policy, it learns the greedy policy's values whatever it does;
- Expected SARSA (:func:`expected_sarsa_target`): the average of ``Q(s', .)`` under the
  policy's probabilities.

:func:`sarsa_episode`, :func:`q_learning_episode` and :func:`expected_sarsa_episode` run one
episode of a Gymnasium environment with them, one step at a time. Exploration:
:func:`epsilon_greedy_probs`, :func:`glie_epsilon` (a schedule that is greedy in the limit
with infinite exploration) and :func:`softmax_probs` (Boltzmann). Many runs side by side
are :func:`tutorial_lib.control_runs.control_runs`.
"""

import numpy as np

from tutorial_lib._validate import check_range
from tutorial_lib.bellman import bellman_target, q_update
from tutorial_lib.errors import ArgumentError
from tutorial_lib.planning import check_table_env
from tutorial_lib.qtable import epsilon_greedy


def sarsa_target(reward, next_q_values, next_action, terminated, gamma):
    """SARSA's target ``reward + gamma * Q(s', a')``, just ``reward`` where ``terminated``.

    Args:
        reward: a scalar, or a batch of shape ``(B,)``.
        next_q_values: ``Q(s', .)``, shape ``(n_actions,)`` or ``(B, n_actions)``.
        next_action: the action ``a'`` the agent takes next, an int or ``(B,)`` ints.
        terminated: bool, or ``(B,)`` bools.
        gamma: discount factor in [0, 1].

    Returns:
        a float, or an array of shape ``(B,)``.
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    next_q = np.asarray(next_q_values, dtype=float)
    a = np.asarray(next_action)[..., None]
    next_value = np.take_along_axis(next_q, a, axis=-1)[..., 0]  # Q(s', a'), not the max
    target = np.where(terminated, reward, reward + gamma * next_value)
    return target if target.ndim else float(target)


def epsilon_greedy_probs(q_values, epsilon):
    """The epsilon-greedy policy's probabilities: ``epsilon / n`` each, plus ``1 - epsilon`` on
    the greedy action (shared among tied greedy actions).

    Args:
        q_values: shape ``(n_actions,)`` or ``(B, n_actions)``.
        epsilon: exploration probability in [0, 1], a scalar or ``(B,)``.

    Returns:
        an array of the shape of ``q_values``, each row summing to 1.
    """
    q = np.asarray(q_values, dtype=float)
    if np.ndim(epsilon) == 0:
        epsilon = check_range("epsilon", epsilon, 0.0, 1.0)
    elif not (np.min(epsilon) >= 0 and np.max(epsilon) <= 1):  # False for a NaN too
        raise ArgumentError(f"epsilon must be in [0, 1], got {epsilon}")
    epsilon = np.asarray(epsilon, dtype=float)
    best = q == q.max(axis=-1, keepdims=True)
    greedy_share = best / best.sum(axis=-1, keepdims=True)
    eps = epsilon[..., None]
    return eps / q.shape[-1] + (1.0 - eps) * greedy_share


def softmax_probs(q_values, temperature):
    """Boltzmann (softmax) selection: ``pi(a) ~ exp(Q(s, a) / temperature)``.

    A high temperature is nearly uniform; a low one nearly greedy. Unlike epsilon-greedy,
    a bad action (the cliff) is tried far less often than a near-best one.

    Args:
        q_values: shape ``(n_actions,)`` or ``(B, n_actions)``.
        temperature: ``> 0``, in the units of the Q-values.

    Returns:
        an array of the shape of ``q_values``, each row summing to 1.
    """
    temperature = check_range("temperature", temperature, 0.0, np.inf, low_open=True)
    q = np.asarray(q_values, dtype=float)
    z = np.exp((q - q.max(axis=-1, keepdims=True)) / temperature)  # minus the max: no overflow
    return z / z.sum(axis=-1, keepdims=True)


def glie_epsilon(episode, start=0.1, scale=10.0):
    """A GLIE schedule: ``epsilon_k = start * scale / (scale + k)`` for episode ``k``.

    It falls like ``1 / k``: slowly enough that every action is still tried infinitely often
    (the sum of the epsilons diverges), fast enough to be greedy in the limit. Both together
    make SARSA converge to the optimal policy.

    Args:
        episode: the episode number ``k``, from 0 (or an array of them).
        start: epsilon at episode 0, in [0, 1].
        scale: episodes until epsilon is halved, ``> 0``.

    Returns:
        a float (an array for an array of episodes).
    """
    start = check_range("start", start, 0.0, 1.0)
    scale = check_range("scale", scale, 0.0, np.inf, low_open=True)
    k = np.asarray(episode, dtype=float)
    if np.isnan(k).any() or (k < 0).any():
        raise ArgumentError(f"episode must be >= 0, got {episode!r}")
    epsilon = start * scale / (scale + k)
    return epsilon if epsilon.ndim else float(epsilon)


def expected_sarsa_target(reward, next_q_values, next_probs, terminated, gamma):
    """Expected SARSA's target ``reward + gamma * sum_a pi(a | s') Q(s', a)``.

    Args:
        reward: a scalar, or ``(B,)``.
        next_q_values: ``Q(s', .)``, shape ``(n_actions,)`` or ``(B, n_actions)``.
        next_probs: the policy's ``pi(. | s')``, the same shape.
        terminated: bool, or ``(B,)``.
        gamma: discount factor in [0, 1].

    Returns:
        a float, or an array of shape ``(B,)``.
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    expected = np.sum(np.asarray(next_probs) * np.asarray(next_q_values), axis=-1)
    target = np.where(terminated, reward, reward + gamma * expected)
    return target if target.ndim else float(target)


def _check_episode(env, q, alpha, gamma, epsilon):
    shape = check_table_env(env)
    if np.shape(q) != shape:
        raise ArgumentError(f"q must have shape (n_states, n_actions) = {shape}, got {np.shape(q)}")
    check_range("alpha", alpha, 0.0, 1.0, low_open=True)
    check_range("gamma", gamma, 0.0, 1.0)
    check_range("epsilon", epsilon, 0.0, 1.0)


def sarsa_episode(env, q, alpha, gamma, epsilon, rng, seed=None):
    """One episode of SARSA, updating the table ``q`` in place.

    Args:
        env: a Gymnasium environment with ``Discrete`` states and actions.
        q: the Q-table, shape ``(n_states, n_actions)``.
        alpha: step size in (0, 1].
        gamma: discount factor in [0, 1].
        epsilon: exploration probability in [0, 1].
        rng: a ``numpy.random.Generator`` for the actions.
        seed: the seed of ``env.reset`` (None: continue the env's own random stream).

    Returns:
        the episode's sum of rewards.
    """
    _check_episode(env, q, alpha, gamma, epsilon)
    state, _ = env.reset(seed=seed)
    action = epsilon_greedy(q[state], epsilon, rng)
    total = 0.0
    while True:
        next_state, reward, terminated, truncated, _ = env.step(action)
        total += reward
        next_action = epsilon_greedy(q[next_state], epsilon, rng)  # chosen before the update
        target = sarsa_target(reward, q[next_state], next_action, terminated, gamma)
        q[state, action] = q_update(q[state, action], target, alpha)
        if terminated or truncated:
            return total
        state, action = next_state, next_action


def q_learning_episode(env, q, alpha, gamma, epsilon, rng, seed=None):
    """One episode of Q-learning, updating ``q`` in place (arguments as :func:`sarsa_episode`).

    Returns:
        the episode's sum of rewards.
    """
    _check_episode(env, q, alpha, gamma, epsilon)
    state, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        action = epsilon_greedy(q[state], epsilon, rng)
        next_state, reward, terminated, truncated, _ = env.step(action)
        total += reward
        target = bellman_target(reward, q[next_state], terminated, gamma)  # the max
        q[state, action] = q_update(q[state, action], target, alpha)
        if terminated or truncated:
            return total
        state = next_state


def expected_sarsa_episode(env, q, alpha, gamma, epsilon, rng, seed=None):
    """One episode of Expected SARSA, updating ``q`` in place (arguments as :func:`sarsa_episode`).

    Returns:
        the episode's sum of rewards.
    """
    _check_episode(env, q, alpha, gamma, epsilon)
    state, _ = env.reset(seed=seed)
    total = 0.0
    while True:
        action = epsilon_greedy(q[state], epsilon, rng)
        next_state, reward, terminated, truncated, _ = env.step(action)
        total += reward
        probs = epsilon_greedy_probs(q[next_state], epsilon)
        target = expected_sarsa_target(reward, q[next_state], probs, terminated, gamma)
        q[state, action] = q_update(q[state, action], target, alpha)
        if terminated or truncated:
            return total
        state = next_state


def greedy_path(P, q, start, max_steps=100):
    """The states the greedy policy of ``q`` visits from ``start`` on a deterministic model.

    Args:
        P: the model ``P[s][a] = [(1.0, next_state, reward, terminated)]``.
        q: the Q-table.
        start: the first state.
        max_steps: the walk stops after this many steps (a greedy policy can loop).

    Returns:
        tuple ``(states, reached)``: the states visited, ``start`` first, and True if the
        last step terminated the episode.
    """
    states = [int(start)]
    for _ in range(max_steps):
        outcomes = P[states[-1]][int(np.argmax(q[states[-1]]))]
        if len(outcomes) != 1:
            raise ArgumentError("greedy_path needs a deterministic model (one outcome each)")
        _, next_state, _, terminated = outcomes[0]
        states.append(int(next_state))
        if terminated:
            return states, True
    return states, False
