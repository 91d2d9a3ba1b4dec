"""Prediction from experience (the chapter "Tabular methods: planning, Monte Carlo and TD").

Without a model, the value of a policy is learned from its episodes. Two ways, on the
random walk of Sutton & Barto's Example 6.2:

- :func:`mc_update` -- constant-alpha Monte Carlo: after the episode, move each visited
  state's value toward the return that followed it (:func:`discounted_returns`);
- :func:`td0_update` -- TD(0): after every step, move the value toward
  ``reward + gamma * v(next_state)``, without waiting for the end.

:func:`random_walk` builds the walk as a model in Gymnasium's toy-text format (so
:func:`tutorial_lib.planning.policy_evaluation` gives its true values, 1/6 to 5/6), and
:func:`random_walk_episode` samples one episode of it.
"""

import numpy as np

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError

#: The walk's start state (C, the middle of A..E) for :func:`random_walk` with five states.
START = 3


def random_walk(n_states=5):
    """The random walk of Sutton & Barto's Example 6.2 as a model ``P[s][a]``.

    States ``0 .. n_states + 1``: ``0`` and ``n_states + 1`` are the two ends (terminal),
    ``1 .. n_states`` the cells (A to E for five). Action 0 steps left, action 1 right;
    the walk's policy takes each with probability 1/2. Stepping onto the right end gives
    reward +1, every other step 0.

    Args:
        n_states: number of cells, an integer ``>= 1``.

    Returns:
        dict ``P[s][a] = [(1.0, next_state, reward, terminated)]``.
    """
    n_states = check_positive_int("n_states", n_states)
    right_end = n_states + 1
    P = {}
    for s in range(right_end + 1):
        if s in (0, right_end):  # an end: absorbing, as Gymnasium's models write terminal states
            P[s] = {a: [(1.0, s, 0.0, True)] for a in (0, 1)}
            continue
        P[s] = {}
        for a, next_state in ((0, s - 1), (1, s + 1)):
            ends = next_state in (0, right_end)
            P[s][a] = [(1.0, next_state, float(next_state == right_end), ends)]
    return P


def true_values(n_states=5):
    """The walk's true values of the cells, ``k / (n_states + 1)`` for cell ``k``."""
    n_states = check_positive_int("n_states", n_states)
    return np.arange(1, n_states + 1) / (n_states + 1)


def random_walk_episode(rng, n_states=5, start=None):
    """One episode of the random walk.

    Args:
        rng: a ``numpy.random.Generator``.
        n_states: number of cells.
        start: the first cell (default the middle one).

    Returns:
        tuple ``(states, rewards)``: the states ``S_0 .. S_T`` (the last one an end) and
        the rewards ``R_1 .. R_T``, so ``rewards[t]`` follows ``states[t]``.
    """
    n_states = check_positive_int("n_states", n_states)
    state = (n_states + 1) // 2 if start is None else start
    if not 1 <= state <= n_states:
        raise ArgumentError(f"start must be a cell, 1 to {n_states}, got {state!r}")
    states, rewards = [state], []
    while 0 < state < n_states + 1:
        state += 1 if rng.random() < 0.5 else -1
        states.append(state)
        rewards.append(1.0 if state == n_states + 1 else 0.0)
    return states, rewards


def discounted_returns(rewards, gamma):
    """The return ``G_t = R_{t+1} + gamma G_{t+1}`` after every step, computed backwards.

    Args:
        rewards: the rewards ``R_1 .. R_T`` of an episode.
        gamma: discount factor in [0, 1].

    Returns:
        array of ``T`` returns, ``G_0 .. G_{T-1}`` (``G_T = 0``: nothing after the end).
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    returns = np.zeros(len(rewards))
    g = 0.0
    for t in reversed(range(len(rewards))):
        g = rewards[t] + gamma * g
        returns[t] = g
    return returns


def mc_update(v, states, rewards, alpha, gamma=1.0):
    """Constant-alpha Monte Carlo: ``V(S_t) <- V(S_t) + alpha (G_t - V(S_t))`` after the episode.

    Every visit counts (on the random walk a cell can be visited several times).

    Args:
        v: the value table, updated in place, shape ``(n_states,)``.
        states: the episode's states ``S_0 .. S_T`` (:func:`random_walk_episode`).
        rewards: its rewards ``R_1 .. R_T``.
        alpha: step size in (0, 1].
        gamma: discount factor in [0, 1].

    Returns:
        ``v``.
    """
    alpha = check_range("alpha", alpha, 0.0, 1.0, low_open=True)
    returns = discounted_returns(rewards, gamma)
    for t, g in enumerate(returns):
        v[states[t]] += alpha * (g - v[states[t]])
    return v


def td0_update(v, state, reward, next_state, terminated, alpha, gamma=1.0):
    """TD(0): ``V(S) <- V(S) + alpha (R + gamma V(S') - V(S))``, with no ``V(S')`` at the end.

    Args:
        v: the value table, updated in place.
        state: the state the step left.
        reward: the reward of the step.
        next_state: the state it reached.
        terminated: True if the episode ended there.
        alpha: step size in (0, 1].
        gamma: discount factor in [0, 1].

    Returns:
        the TD error ``target - V(S)`` before the update.
    """
    alpha = check_range("alpha", alpha, 0.0, 1.0, low_open=True)
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    target = reward if terminated else reward + gamma * v[next_state]
    error = target - v[state]
    v[state] += alpha * error
    return float(error)


def rms_errors(method, alpha, episodes, n_states=5, initial_value=0.5):
    """RMS error of the cells' values after each episode, for one run.

    Args:
        method: ``"td"`` or ``"mc"``.
        alpha: step size in (0, 1].
        episodes: a list of ``(states, rewards)`` episodes (:func:`random_walk_episode`).
        n_states: number of cells.
        initial_value: every cell's value before the first episode (the book's 0.5).

    Returns:
        array of ``len(episodes) + 1`` errors, the first before any episode.
    """
    if method not in ("td", "mc"):
        raise ArgumentError(f"method must be 'td' or 'mc', got {method!r}")
    truth = true_values(n_states)
    v = np.zeros(n_states + 2)
    v[1:-1] = initial_value
    errors = [np.sqrt(np.mean((v[1:-1] - truth) ** 2))]
    for states, rewards in episodes:
        if method == "mc":
            mc_update(v, states, rewards, alpha)
        else:
            for t, reward in enumerate(rewards):
                ends = t == len(rewards) - 1
                td0_update(v, states[t], reward, states[t + 1], ends, alpha)
        errors.append(np.sqrt(np.mean((v[1:-1] - truth) ** 2)))
    return np.array(errors)
