"""Many runs of SARSA, Q-learning or Expected SARSA side by side (the chapter "Tabular methods:
planning, Monte Carlo and TD").

The plumbing behind the chapter's averages over 100 runs: :func:`control_runs` keeps one
Q-table per run in an array and steps every run at once with numpy, calling the same
targets as the one-run loops of :mod:`tutorial_lib.control`
(:func:`~tutorial_lib.control.sarsa_target`, :func:`~tutorial_lib.bellman.bellman_target`,
:func:`~tutorial_lib.control.expected_sarsa_target`) and the same update
(:func:`~tutorial_lib.bellman.q_update`) on the whole batch. It steps the model
``P[s][a]`` directly instead of a Gymnasium environment, which is what makes it fast; the
tests check that it learns what the one-run loops learn.
"""

from dataclasses import dataclass

import numpy as np

from tutorial_lib._validate import check_choice, check_positive_int, check_range
from tutorial_lib.bellman import bellman_target, q_update
from tutorial_lib.control import (
    epsilon_greedy_probs,
    expected_sarsa_target,
    glie_epsilon,
    sarsa_target,
    softmax_probs,
)
from tutorial_lib.errors import ArgumentError
from tutorial_lib.planning import check_model

METHODS = ("sarsa", "q_learning", "expected_sarsa")
EXPLORATIONS = ("epsilon", "glie", "softmax")


@dataclass
class ControlRuns:
    """What :func:`control_runs` returns.

    Attributes:
        returns: the sum of rewards of every episode, shape ``(n_runs, episodes)``.
        lengths: the steps of every episode, the same shape.
        q: every run's final Q-table, shape ``(n_runs, n_states, n_actions)``.
    """

    returns: np.ndarray
    lengths: np.ndarray
    q: np.ndarray


def model_arrays(P):
    """The model ``P[s][a]`` as arrays ``(prob, next_state, reward, terminated)``.

    Each has shape ``(n_states, n_actions, k)``, ``k`` the most outcomes of any pair;
    missing outcomes have probability 0.
    """
    check_model(P)
    n_states, n_actions = len(P), len(P[0])
    k = max(len(outcomes) for actions in P.values() for outcomes in actions.values())
    prob = np.zeros((n_states, n_actions, k))
    next_state = np.zeros((n_states, n_actions, k), dtype=int)
    reward = np.zeros((n_states, n_actions, k))
    terminated = np.zeros((n_states, n_actions, k), dtype=bool)
    for s, actions in P.items():
        for a, outcomes in actions.items():
            for i, (p, s2, r, done) in enumerate(outcomes):
                prob[s, a, i], next_state[s, a, i] = p, s2
                reward[s, a, i], terminated[s, a, i] = r, done
    return prob, next_state, reward, terminated


def _sample(probs, rng):
    """One index per row of ``probs`` (shape ``(B, n)``), drawn with those probabilities."""
    cumulative = probs.cumsum(axis=-1)
    u = rng.random(len(probs)) * cumulative[:, -1]
    return (u[:, None] < cumulative).argmax(axis=-1)


def control_runs(
    P,
    method,
    start,
    n_runs=100,
    episodes=500,
    alpha=0.5,
    gamma=1.0,
    exploration="epsilon",
    epsilon=0.1,
    temperature=1.0,
    glie_scale=10.0,
    initial_q=0.0,
    max_episode_steps=10_000,
    seed=0,
):
    """``n_runs`` independent runs of ``method`` on the model ``P``, stepped side by side.

    Args:
        P: the model, ``P[s][a] = [(prob, next_state, reward, terminated), ...]``.
        method: ``"sarsa"``, ``"q_learning"`` or ``"expected_sarsa"``.
        start: the state every episode starts in (CliffWalking's is 36).
        n_runs: number of runs, an integer ``>= 1``.
        episodes: episodes per run, an integer ``>= 1``.
        alpha: step size in (0, 1].
        gamma: discount factor in [0, 1].
        exploration: ``"epsilon"`` (epsilon-greedy, constant ``epsilon``), ``"glie"``
            (epsilon-greedy, :func:`~tutorial_lib.control.glie_epsilon` from ``epsilon`` with
            ``glie_scale``) or ``"softmax"`` (Boltzmann with ``temperature``).
        epsilon: exploration probability in [0, 1] (at episode 0 for ``"glie"``).
        temperature: softmax temperature, ``> 0``.
        glie_scale: episodes until the GLIE epsilon is halved, ``> 0``.
        initial_q: every entry of the Q-tables at the start (above the true values: optimistic).
        max_episode_steps: an episode longer than this is cut (a time limit, not an end).
        seed: seed of the runs' ``numpy.random.Generator``.

    Returns:
        a :class:`ControlRuns`.
    """
    method = check_choice("method", method, METHODS)
    exploration = check_choice("exploration", exploration, EXPLORATIONS)
    n_runs = check_positive_int("n_runs", n_runs)
    episodes = check_positive_int("episodes", episodes)
    max_episode_steps = check_positive_int("max_episode_steps", max_episode_steps)
    alpha = check_range("alpha", alpha, 0.0, 1.0, low_open=True)
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    epsilon = check_range("epsilon", epsilon, 0.0, 1.0)
    temperature = check_range("temperature", temperature, 0.0, np.inf, low_open=True)
    initial_q = check_range("initial_q", initial_q, -np.inf, np.inf)
    prob, next_states, rewards, ends = model_arrays(P)
    if not 0 <= start < len(P):
        raise ArgumentError(f"start must be a state, 0 to {len(P) - 1}, got {start!r}")

    def epsilon_of(episode):
        return glie_epsilon(episode, epsilon, glie_scale) if exploration == "glie" else epsilon

    def behaviour(q_rows, episode):
        """The behaviour policy's probabilities in each run's state."""
        if exploration == "softmax":
            return softmax_probs(q_rows, temperature)
        return epsilon_greedy_probs(q_rows, epsilon_of(episode))

    def act(q_rows, episode):
        """One action per run, drawn from :func:`behaviour` (epsilon-greedy without it: faster)."""
        if exploration == "softmax":
            return _sample(behaviour(q_rows, episode), rng)
        explore = rng.random(n_runs) < epsilon_of(episode)
        # The greedy action, ties broken at random: the largest of random keys on the ties.
        keys = np.where(q_rows == q_rows.max(axis=1, keepdims=True), rng.random(q_rows.shape), -1)
        return np.where(explore, rng.integers(q_rows.shape[1], size=n_runs), keys.argmax(axis=1))

    deterministic = prob.shape[-1] == 1  # one outcome each (the cliff): nothing to sample
    rng = np.random.default_rng(seed)
    runs = np.arange(n_runs)
    q = np.full((n_runs, len(P), len(P[0])), initial_q)
    returns = np.zeros((n_runs, episodes))
    lengths = np.zeros((n_runs, episodes), dtype=int)
    state = np.full(n_runs, start)
    episode = np.zeros(n_runs, dtype=int)
    total = np.zeros(n_runs)
    steps = np.zeros(n_runs, dtype=int)
    action = act(q[runs, state], episode)
    active = np.ones(n_runs, dtype=bool)
    while active.any():
        outcome = 0 if deterministic else _sample(prob[state, action], rng)
        next_state = next_states[state, action, outcome]
        reward = rewards[state, action, outcome]
        terminated = ends[state, action, outcome]
        next_q = q[runs, next_state]
        if method == "sarsa":
            next_action = act(next_q, episode)
            target = sarsa_target(reward, next_q, next_action, terminated, gamma)
        elif method == "q_learning":
            target = bellman_target(reward, next_q, terminated, gamma)
        else:
            next_probs = behaviour(next_q, episode)
            target = expected_sarsa_target(reward, next_q, next_probs, terminated, gamma)
        old = q[runs, state, action]
        q[runs, state, action] = np.where(active, q_update(old, target, alpha), old)
        total += reward
        steps += 1
        done = active & (terminated | (steps >= max_episode_steps))
        returns[runs[done], episode[done]] = total[done]
        lengths[runs[done], episode[done]] = steps[done]
        episode += done
        total[done], steps[done] = 0.0, 0
        state = np.where(done, start, next_state)
        active = episode < episodes
        if method != "sarsa":
            action = act(q[runs, state], np.minimum(episode, episodes - 1))
        elif done.any():  # SARSA chose a' before the update; a new episode picks afresh
            fresh = act(q[runs, state], np.minimum(episode, episodes - 1))
            action = np.where(done, fresh, next_action)
        else:
            action = next_action
    return ControlRuns(returns, lengths, q)
