"""The Bellman update (the chapter "The Bellman update").

Pure functions for the maths of Q-learning, shared by the tabular agent of
"Q-tables" and the Deep Q-Network:

- :func:`bellman_target` -- ``r + gamma * max_a Q(s', a)``, cut at termination;
- :func:`q_update` -- the guide's Figure 7 form ``(1 - alpha) Q + alpha * target``;
- :func:`td_error` -- ``target - Q``, the step the update takes a fraction of.

And a problem small enough to check by hand: :func:`corridor` builds a
few-state episodic MDP, :func:`q_value_iteration` computes its exact Q*, and
:class:`TabularQLearner` runs Q-learning on it one update at a time.
"""

from dataclasses import dataclass

import numpy as np

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError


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

    Returns:
        the target: a float for a single transition, else an array (numpy) or
        a tensor (torch) of the batch shape.

    Raises:
        ValueError: if ``gamma`` is outside [0, 1] or the shapes do not match.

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
        best_next = next_q.amax(dim=-1)
        return torch.where(terminated.bool(), reward, reward + gamma * best_next)
    next_q = np.asarray(next_q_values, dtype=float)
    reward = np.asarray(reward, dtype=float)
    terminated = np.asarray(terminated)
    _check_batch_shapes(reward.shape, next_q.shape, terminated.shape)
    best_next = next_q.max(axis=-1)
    # where the episode ended, the reward alone; elsewhere reward + gamma * best next value
    target = np.where(terminated.astype(bool), reward, reward + gamma * best_next)
    return target if target.ndim else float(target)


def _is_torch(x):
    return type(x).__module__.startswith("torch")


def _check_batch_shapes(reward_shape, next_q_shape, terminated_shape):
    if len(next_q_shape) == 0 or next_q_shape[-1] < 1:
        raise ArgumentError(
            f"next_q_values must have a last axis of actions (shape (n_actions,) or "
            f"(batch, n_actions)), got shape {next_q_shape}"
        )
    batch_shape = next_q_shape[:-1]
    if reward_shape != batch_shape:
        raise ArgumentError(
            f"reward must have shape {batch_shape} to match next_q_values {next_q_shape}, "
            f"got {reward_shape}"
        )
    if terminated_shape != batch_shape:
        raise ArgumentError(
            f"terminated must have shape {batch_shape} to match next_q_values "
            f"{next_q_shape}, got {terminated_shape}"
        )


def q_update(q_value, target, alpha):
    """The guide's Figure 7 update ``(1 - alpha) * q_value + alpha * target``.

    It is the same number as ``q_value + alpha * (target - q_value)``: the old
    value moved a fraction ``alpha`` of the way toward the target. The
    difference ``target - q_value`` is the temporal-difference (TD) error.

    Args:
        q_value: the current estimate ``Q(s, a)``, a scalar or an array.
        target: the Bellman target, e.g. from :func:`bellman_target`, of the
            same shape as ``q_value``.
        alpha: learning rate in (0, 1]; ``alpha = 1`` replaces the old value.

    Returns:
        the new estimate, a float for scalar inputs, else an array.

    Raises:
        ValueError: if ``alpha`` is outside (0, 1] or the shapes differ.
    """
    alpha = check_range("alpha", alpha, 0.0, 1.0, low_open=True)
    q = np.asarray(q_value, dtype=float)
    t = np.asarray(target, dtype=float)
    if q.shape != t.shape:
        raise ArgumentError(f"target must have the shape of q_value {q.shape}, got {t.shape}")
    new = (1.0 - alpha) * q + alpha * t
    return new if new.ndim else float(new)


def td_error(q_value, target):
    """The temporal-difference error ``target - q_value``.

    Args:
        q_value: the current estimate ``Q(s, a)``.
        target: the Bellman target of the same shape.

    Returns:
        ``target - q_value``, a float for scalar inputs, else an array.
    """
    q = np.asarray(q_value, dtype=float)
    t = np.asarray(target, dtype=float)
    if q.shape != t.shape:
        raise ArgumentError(f"target must have the shape of q_value {q.shape}, got {t.shape}")
    err = t - q
    return err if err.ndim else float(err)


# --------------------------------------------------------------------------
# A problem small enough to solve exactly
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class DeterministicMDP:
    """A small episodic MDP with deterministic transitions, given as tables.

    Taking action ``a`` in state ``s`` always leads to ``next_state[s, a]``
    with reward ``reward[s, a]``; ``terminal[s, a]`` says the episode ends
    there (no future after it).

    Attributes:
        next_state: int array of shape ``(n_states, n_actions)``.
        reward: float array of shape ``(n_states, n_actions)``.
        terminal: bool array of shape ``(n_states, n_actions)``.
        action_names: a label per action, for tables and plots.
    """

    next_state: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray
    action_names: tuple = ("left", "right")

    @property
    def n_states(self):
        """Number of states."""
        return self.next_state.shape[0]

    @property
    def n_actions(self):
        """Number of actions."""
        return self.next_state.shape[1]

    def step(self, state, action):
        """One transition.

        Args:
            state: int state.
            action: int action.

        Returns:
            ``(next_state, reward, terminated)``.
        """
        return (
            int(self.next_state[state, action]),
            float(self.reward[state, action]),
            bool(self.terminal[state, action]),
        )


def corridor(n_states=5, goal_reward=1.0, step_reward=0.0, left_wall="end"):
    """A corridor of ``n_states`` cells; action 0 steps left, action 1 right.

    Stepping right out of the last cell reaches the goal: reward
    ``goal_reward`` and the episode ends. Every other step gives
    ``step_reward``. Stepping left out of cell 0 either ends the episode
    (``left_wall="end"``, a fall, reward ``step_reward``) or bumps into a wall
    and stays in cell 0 (``left_wall="bounce"``), so with ``"bounce"`` and a
    positive ``step_reward`` an agent can collect reward forever.

    Args:
        n_states: number of cells, an integer ``>= 1``.
        goal_reward: reward for reaching the goal.
        step_reward: reward of every other step (1 mimics CartPole's +1 per step).
        left_wall: ``"end"`` or ``"bounce"``.

    Returns:
        a :class:`DeterministicMDP`.
    """
    n_states = check_positive_int("n_states", n_states)
    if left_wall not in ("end", "bounce"):
        raise ArgumentError(f"left_wall must be 'end' or 'bounce', got {left_wall!r}")
    s = np.arange(n_states)
    next_state = np.stack([np.maximum(s - 1, 0), np.minimum(s + 1, n_states - 1)], axis=1)
    reward = np.full((n_states, 2), float(step_reward))
    terminal = np.zeros((n_states, 2), dtype=bool)
    reward[-1, 1] = float(goal_reward)
    terminal[-1, 1] = True
    terminal[0, 0] = left_wall == "end"
    return DeterministicMDP(next_state, reward, terminal)


@dataclass
class ValueIterationResult:
    """What :func:`q_value_iteration` returns.

    Attributes:
        q: the Q-table after the last sweep, shape ``(n_states, n_actions)``.
        iterations: number of sweeps done.
        converged: True if the last sweep changed no entry by more than ``tol``.
        max_changes: largest change of an entry in each sweep.
    """

    q: np.ndarray
    iterations: int
    converged: bool
    max_changes: np.ndarray


def q_value_iteration(mdp, gamma, tol=1e-12, max_iterations=10_000):
    """Exact Q* by repeated Bellman optimality sweeps.

    Every sweep replaces every entry by its Bellman target,
    ``Q(s, a) <- r(s, a) + gamma * max_a' Q(s', a')`` (no bootstrap where the
    transition is terminal), until no entry changes by more than ``tol``.
    For ``gamma < 1`` this always converges. For ``gamma = 1`` it converges
    only if every policy's total reward stays bounded (in the corridor the
    only reward, the goal's, is collected at most once, even by a policy that
    loops forever); otherwise the values grow without bound and ``converged``
    is False.

    Args:
        mdp: a :class:`DeterministicMDP`.
        gamma: discount factor in [0, 1].
        tol: stopping tolerance on the largest change, ``> 0``.
        max_iterations: sweep budget, an integer ``>= 1``.

    Returns:
        a :class:`ValueIterationResult`.
    """
    gamma = check_range("gamma", gamma, 0.0, 1.0)
    tol = check_range("tol", tol, 0.0, np.inf, low_open=True)
    max_iterations = check_positive_int("max_iterations", max_iterations)
    q = np.zeros((mdp.n_states, mdp.n_actions))
    changes = []
    for _ in range(max_iterations):
        new_q = bellman_target(mdp.reward, q[mdp.next_state], mdp.terminal, gamma)
        change = float(np.abs(new_q - q).max())
        changes.append(change)
        q = new_q
        if change <= tol:
            break
    return ValueIterationResult(q, len(changes), changes[-1] <= tol, np.asarray(changes))


@dataclass(frozen=True)
class Transition:
    """One Q-learning step on a :class:`DeterministicMDP`.

    Attributes:
        state: the state the step started in.
        action: the action taken.
        reward: the reward received.
        next_state: the state reached.
        terminated: True if the episode ended.
        target: the Bellman target used.
        old_q: ``Q(state, action)`` before the update.
        new_q: ``Q(state, action)`` after it.
    """

    state: int
    action: int
    reward: float
    next_state: int
    terminated: bool
    target: float
    old_q: float
    new_q: float


class TabularQLearner:
    """Q-learning on a small MDP, one update at a time.

    Episodes start in a random state (so every state is visited); actions are
    epsilon-greedy with random tie-breaking. Each :meth:`step` applies one
    update with :func:`bellman_target` and :func:`q_update`.

    Args:
        mdp: a :class:`DeterministicMDP`.
        gamma: discount factor in [0, 1].
        alpha: learning rate in (0, 1].
        epsilon: exploration probability in [0, 1].
        seed: seed of the learner's ``numpy.random.Generator``.
        max_episode_steps: an episode longer than this is cut (a time limit),
            an integer ``>= 1``; needed when some policies never end.

    Attributes:
        q: the current Q-table, shape ``(n_states, n_actions)``, starting at 0.
        state: the current state.
        updates: number of updates applied so far.
    """

    def __init__(self, mdp, gamma=0.9, alpha=0.5, epsilon=0.3, seed=0, max_episode_steps=100):
        self.mdp = mdp
        self.gamma = check_range("gamma", gamma, 0.0, 1.0)
        self.alpha = check_range("alpha", alpha, 0.0, 1.0, low_open=True)
        self.epsilon = check_range("epsilon", epsilon, 0.0, 1.0)
        self.max_episode_steps = check_positive_int("max_episode_steps", max_episode_steps)
        self.rng = np.random.default_rng(seed)
        self.q = np.zeros((mdp.n_states, mdp.n_actions))
        self.updates = 0
        self._new_episode()

    def _new_episode(self):
        self.state = int(self.rng.integers(self.mdp.n_states))
        self._episode_steps = 0

    def _action(self):
        if self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.mdp.n_actions))
        row = self.q[self.state]
        best = np.flatnonzero(row == row.max())
        return int(best[self.rng.integers(best.size)])

    def step(self):
        """Take one action and apply one Q-learning update.

        Returns:
            the :class:`Transition` that was learned from.
        """
        s, a = self.state, self._action()
        s_next, r, terminated = self.mdp.step(s, a)
        target = bellman_target(r, self.q[s_next], terminated, self.gamma)
        old = float(self.q[s, a])
        self.q[s, a] = q_update(old, target, self.alpha)
        self.updates += 1
        self._episode_steps += 1
        if terminated or self._episode_steps >= self.max_episode_steps:
            self._new_episode()
        else:
            self.state = s_next
        return Transition(s, a, r, s_next, terminated, target, old, float(self.q[s, a]))

    def run(self, n_updates):
        """Apply ``n_updates`` updates and keep the table after each.

        Args:
            n_updates: number of updates, an integer ``>= 1``.

        Returns:
            array of shape ``(n_updates + 1, n_states, n_actions)``: the table
            before the first update and after every update.
        """
        n_updates = check_positive_int("n_updates", n_updates)
        history = np.empty((n_updates + 1, *self.q.shape))
        history[0] = self.q
        for i in range(n_updates):
            self.step()
            history[i + 1] = self.q
        return history
