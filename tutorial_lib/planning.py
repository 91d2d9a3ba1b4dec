"""Planning with a model (the chapter "Tabular methods: planning, Monte Carlo and TD").

When the model p(s', r | s, a) is known, the Bellman equations can be solved by sweeps over
the states, without taking a single step in the environment:

- :func:`policy_evaluation` -- the value ``v_pi`` of a fixed policy, by repeated sweeps of
  the Bellman *expectation* equation;
- :func:`policy_iteration` -- evaluate, make the policy greedy, repeat until it is stable;
- :func:`value_iteration` -- sweeps of the Bellman *optimality* equation.

The model is Gymnasium's toy-text format, ``P[s][a] = [(prob, next_state, reward,
terminated), ...]``, as ``gymnasium.make("FrozenLake-v1").unwrapped.P`` holds it:
:func:`model_of` reads it from an environment and checks that it has one.
"""

from dataclasses import dataclass

import gymnasium
import numpy as np

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError


def check_table_env(env):
    """Raise ``ArgumentError`` unless ``env`` has ``Discrete`` states and actions (a table's).

    Returns:
        ``(n_states, n_actions)``.
    """
    for name in ("observation_space", "action_space"):
        space = getattr(env, name, None)
        if not isinstance(space, gymnasium.spaces.Discrete):
            raise ArgumentError(
                f"env.{name} must be gymnasium.spaces.Discrete for a table, got {space}"
            )
    return int(env.observation_space.n), int(env.action_space.n)


def model_of(env):
    """The model ``P[s][a] = [(prob, next_state, reward, terminated), ...]`` of a toy-text env.

    Args:
        env: a Gymnasium environment with discrete states and actions that exposes its
            model as ``env.unwrapped.P`` (FrozenLake, CliffWalking, Taxi).

    Returns:
        the dict ``env.unwrapped.P``.

    Raises:
        ArgumentError: if the spaces are not ``Discrete`` or there is no model.
    """
    check_table_env(env)
    P = getattr(getattr(env, "unwrapped", env), "P", None)
    if not isinstance(P, dict):
        raise ArgumentError(
            "env must expose its model as env.unwrapped.P (P[s][a] = [(prob, next_state, "
            "reward, terminated), ...]), as Gymnasium's FrozenLake-v1 does"
        )
    return P


def check_model(P):
    """Raise ``ArgumentError`` unless ``P`` is a model whose probabilities sum to 1."""
    if not isinstance(P, dict) or not P:
        raise ArgumentError(f"P must be a non-empty dict P[s][a] = [...], got {type(P).__name__}")
    for s, actions in P.items():
        for a, outcomes in actions.items():
            total = sum(prob for prob, *_ in outcomes)
            if not np.isclose(total, 1.0):
                raise ArgumentError(f"P[{s}][{a}]'s probabilities sum to {total}, not 1")
    return P


def _check_policy(policy, P):
    policy = np.asarray(policy, dtype=float)
    n_actions = len(P[0])
    if policy.shape != (len(P), n_actions):
        raise ArgumentError(
            f"policy must have shape (n_states, n_actions) = {(len(P), n_actions)}, "
            f"got {policy.shape}"
        )
    if (policy < 0).any() or not np.allclose(policy.sum(axis=1), 1.0):
        raise ArgumentError("policy must hold probabilities: each row >= 0 and summing to 1")
    return policy


@dataclass
class PlanningResult:
    """What the planning functions return.

    Attributes:
        v: the state values, shape ``(n_states,)``.
        policy: the greedy policy of ``v`` as one action per state (``None`` for
            :func:`policy_evaluation`).
        sweeps: number of sweeps over the states done in all.
        deltas: the largest change of a value in each sweep.
        iterations: policy-improvement steps (:func:`policy_iteration` only).
    """

    v: np.ndarray
    policy: np.ndarray | None
    sweeps: int
    deltas: np.ndarray
    iterations: int = 0


def policy_evaluation(P, policy, gamma, theta=1e-10, max_sweeps=10_000):
    """``v_pi`` by sweeps of the Bellman expectation equation.

    One sweep replaces every value by
    ``sum_a pi(a|s) sum_{s', r} p(s', r | s, a) [r + gamma v(s')]``, with no
    ``v(s')`` after a terminating transition, until no value changes by more than ``theta``.

    Args:
        P: the model, ``P[s][a] = [(prob, next_state, reward, terminated), ...]``.
        policy: array ``(n_states, n_actions)`` of the probabilities ``pi(a | s)``.
        gamma: discount factor in [0, 1].
        theta: stopping tolerance on the largest change, ``> 0``.
        max_sweeps: sweep budget, an integer ``>= 1``.

    Returns:
        a :class:`PlanningResult` (``policy`` is None).
    """
    gamma, theta, max_sweeps = _check_planning(P, gamma, theta, max_sweeps)
    policy = _check_policy(policy, P)
    v = np.zeros(len(P))
    deltas = []
    for _ in range(max_sweeps):
        new_v = np.zeros(len(P))
        for s in P:
            for a, pi_a in enumerate(policy[s]):
                for prob, next_state, reward, terminated in P[s][a]:
                    future = 0.0 if terminated else gamma * v[next_state]
                    new_v[s] += pi_a * prob * (reward + future)
        deltas.append(float(np.abs(new_v - v).max()))
        v = new_v
        if deltas[-1] < theta:
            break
    return PlanningResult(v, None, len(deltas), np.array(deltas))


def q_from_v(P, v, gamma):
    """The one-step look-ahead ``q(s, a) = sum_{s', r} p(s', r | s, a) [r + gamma v(s')]``.

    Args:
        P: the model.
        v: state values, shape ``(n_states,)``.
        gamma: discount factor in [0, 1].

    Returns:
        array ``(n_states, n_actions)``.
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    q = np.zeros((len(P), len(P[0])))
    for s in P:
        for a in P[s]:
            for prob, next_state, reward, terminated in P[s][a]:
                q[s, a] += prob * (reward + (0.0 if terminated else gamma * v[next_state]))
    return q


def greedy(q, tol=1e-9):
    """The greedy action of each row of ``q``; among near-ties (within ``tol``), the first."""
    q = np.asarray(q, dtype=float)
    return np.argmax(q >= q.max(axis=1, keepdims=True) - tol, axis=1)


def policy_iteration(P, gamma, theta=1e-10, max_iterations=100):
    """Policy iteration: evaluate the policy, make it greedy, until it no longer changes.

    Starts from the uniformly random policy.

    Args:
        P: the model.
        gamma: discount factor in [0, 1] (below 1 unless every policy ends its episodes).
        theta: tolerance of each evaluation.
        max_iterations: budget of improvement steps, an integer ``>= 1``.

    Returns:
        a :class:`PlanningResult`: ``v`` of the last policy, that policy, the sweeps of all
        the evaluations and their deltas, and the number of improvement steps.
    """
    gamma, theta, max_iterations = _check_planning(
        P, gamma, theta, max_iterations, "max_iterations"
    )
    n_states, n_actions = len(P), len(P[0])
    policy = np.full((n_states, n_actions), 1.0 / n_actions)
    deltas, iterations = [], 0
    while True:
        evaluation = policy_evaluation(P, policy, gamma, theta)
        deltas.extend(evaluation.deltas)
        iterations += 1
        actions = greedy(q_from_v(P, evaluation.v, gamma))
        new_policy = np.eye(n_actions)[actions]
        if np.array_equal(new_policy, policy) or iterations == max_iterations:
            break
        policy = new_policy
    return PlanningResult(evaluation.v, actions, len(deltas), np.array(deltas), iterations)


def value_iteration(P, gamma, theta=1e-10, max_sweeps=10_000):
    """Value iteration: sweeps of ``v(s) <- max_a sum_{s', r} p(s', r | s, a) [r + gamma v(s')]``.

    Args:
        P: the model.
        gamma: discount factor in [0, 1].
        theta: stopping tolerance on the largest change, ``> 0``.
        max_sweeps: sweep budget, an integer ``>= 1``.

    Returns:
        a :class:`PlanningResult` with ``v`` close to ``v*`` and its greedy policy.
    """
    gamma, theta, max_sweeps = _check_planning(P, gamma, theta, max_sweeps)
    v = np.zeros(len(P))
    deltas = []
    for _ in range(max_sweeps):
        new_v = q_from_v(P, v, gamma).max(axis=1)
        deltas.append(float(np.abs(new_v - v).max()))
        v = new_v
        if deltas[-1] < theta:
            break
    return PlanningResult(v, greedy(q_from_v(P, v, gamma)), len(deltas), np.array(deltas))


def _check_planning(P, gamma, theta, budget, budget_name="max_sweeps"):
    check_model(P)
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    theta = check_range("theta", theta, 0.0, np.inf, low_open=True)
    return gamma, theta, check_positive_int(budget_name, budget)


def linear_solve_v(P, policy, gamma):
    """``v_pi`` exactly, solving the linear Bellman expectation equation ``(I - gamma P_pi) v = r_pi``.

    The check of :func:`policy_evaluation`; needs ``gamma < 1`` or episodes that end.

    Args:
        P: the model.
        policy: array ``(n_states, n_actions)`` of probabilities.
        gamma: discount factor in [0, 1].

    Returns:
        array ``(n_states,)``.
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    policy = _check_policy(policy, check_model(P))
    n = len(P)
    p_pi, r_pi = np.zeros((n, n)), np.zeros(n)
    for s in P:
        for a, pi_a in enumerate(policy[s]):
            for prob, next_state, reward, terminated in P[s][a]:
                r_pi[s] += pi_a * prob * reward
                if not terminated:
                    p_pi[s, next_state] += pi_a * prob
    return np.linalg.solve(np.eye(n) - gamma * p_pi, r_pi)


def uniform_policy(P):
    """The uniformly random policy of the model ``P``, shape ``(n_states, n_actions)``."""
    return np.full((len(P), len(P[0])), 1.0 / len(P[0]))
