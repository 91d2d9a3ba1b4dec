"""Experience replay for the DQN (the chapter "The Deep Q-Network").

:class:`ReplayBuffer` is the memory: a ring buffer of transitions in
preallocated numpy arrays, sampled uniformly into a :class:`Batch` of torch
tensors. :class:`NStepQueue` sits in front of it and turns an episode's
one-step transitions into ``n``-step ones (the multi-step returns of "Making DQN reliable").
:func:`sample_with_endings` draws a batch with some of its transitions from a second memory
that keeps only the transitions that ended an episode.
"""

import collections
import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError

__all__ = ["Batch", "NStepQueue", "ReplayBuffer", "sample_with_endings"]


@dataclass
class Batch:
    """A sample of transitions as torch tensors (first axis = transition)."""

    obs: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor


class ReplayBuffer:
    """A ring buffer of transitions in preallocated numpy arrays.

    Once full, each new transition overwrites the oldest one.

    Args:
        capacity: number of transitions kept.
        obs_dim: length of an observation.
        obs_dtype: numpy dtype of the stored observations.
    """

    def __init__(self, capacity, obs_dim, obs_dtype=np.float32):
        self.capacity = check_positive_int("capacity", capacity)
        self.obs_dim = check_positive_int("obs_dim", obs_dim)
        self.obs = np.zeros((self.capacity, self.obs_dim), dtype=obs_dtype)
        self.next_obs = np.zeros((self.capacity, self.obs_dim), dtype=obs_dtype)
        self.actions = np.zeros(self.capacity, dtype=np.int64)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.terminated = np.zeros(self.capacity, dtype=bool)
        self._next = 0  # where the next transition goes
        self._size = 0

    def __len__(self):
        return self._size

    def add(self, obs, action, reward, next_obs, terminated):
        """Store one transition (``terminated``: the episode really ended there)."""
        obs, next_obs = np.asarray(obs), np.asarray(next_obs)
        if obs.shape != (self.obs_dim,) or next_obs.shape != (self.obs_dim,):
            raise ArgumentError(
                f"obs and next_obs must have shape ({self.obs_dim},), "
                f"got {obs.shape} and {next_obs.shape}"
            )
        i = self._next
        self.obs[i], self.actions[i], self.rewards[i] = obs, action, reward
        self.next_obs[i], self.terminated[i] = next_obs, terminated
        self._next = (i + 1) % self.capacity
        self._size = min(self._size + 1, self.capacity)

    def sample(self, batch_size, rng):
        """Draw ``batch_size`` stored transitions uniformly, with replacement.

        Args:
            batch_size: number of transitions (may exceed ``len(self)``).
            rng: a ``numpy.random.Generator`` (the only source of randomness).

        Returns:
            Batch: the transitions as tensors.
        """
        check_positive_int("batch_size", batch_size)
        if self._size == 0:
            raise ArgumentError("cannot sample from an empty ReplayBuffer: add transitions first")
        return self.get(rng.integers(0, self._size, size=batch_size))

    def get(self, indices):
        """The transitions at ``indices`` (0 = oldest slot in storage order) as a Batch."""
        return Batch(
            obs=torch.from_numpy(self.obs[indices]),
            actions=torch.from_numpy(self.actions[indices]),
            rewards=torch.from_numpy(self.rewards[indices]),
            next_obs=torch.from_numpy(self.next_obs[indices]),
            terminated=torch.from_numpy(self.terminated[indices]),
        )


def sample_with_endings(memory, endings, batch_size, n_endings, rng):
    """A batch of ``min(batch_size, len(memory))`` transitions, ``n_endings`` of them endings.

    ``endings`` is a second :class:`ReplayBuffer` that holds only the transitions where an
    episode really ended. Once an agent is good they are rare in ``memory`` (a batch drawn
    uniformly may hold none), and a network trained without them forgets where failure lies.
    While ``endings`` is empty, or with ``n_endings = 0``, the whole batch comes from
    ``memory``: exactly ``memory.sample(min(batch_size, len(memory)), rng)``.

    Args:
        memory: the replay memory of all transitions.
        endings: the memory of endings.
        batch_size: transitions in the batch.
        n_endings: how many of them to draw from ``endings``, ``0 <= n_endings < batch_size``.
        rng: a ``numpy.random.Generator``.

    Returns:
        Batch: the transitions from ``memory`` first, then the endings.
    """
    check_positive_int("batch_size", batch_size)
    check_positive_int("n_endings", n_endings, minimum=0)
    if n_endings >= batch_size:
        raise ArgumentError(f"n_endings must be < batch_size ({batch_size}), got {n_endings}")
    size = min(batch_size, len(memory))
    # at least one transition of the batch comes from the memory of everything
    n_endings = min(n_endings, size - 1) if len(endings) else 0
    batch = memory.sample(size - n_endings, rng)
    if n_endings == 0:
        return batch
    extra = endings.sample(n_endings, rng)
    names = [f.name for f in dataclasses.fields(Batch)]
    return Batch(**{n: torch.cat([getattr(batch, n), getattr(extra, n)]) for n in names})


class NStepQueue:
    """Turns the one-step transitions of an episode into ``n``-step ones.

    The ``n``-step transition of step ``t`` keeps :math:`S_t` and :math:`A_t`
    but carries ``n`` rewards, :math:`R_{t+1} + \\gamma R_{t+2} + \\dots + \\gamma^{n-1} R_{t+n}`
    (the reward of the step from :math:`S_t` is :math:`R_{t+1}`), and the observation
    :math:`S_{t+n}`, so its target
    bootstraps with ``gamma ** n`` (:func:`tutorial_lib.dqn.replay_step`). A reward then
    reaches the value of a state ``n`` steps back in one update instead of
    ``n``. With ``n = 1`` the transitions come out unchanged.

    :meth:`push` returns the transitions that are complete: none in the first
    ``n - 1`` steps of an episode, then one per step. At a real ending all the
    waiting ones come out, each with fewer than ``n`` rewards and ``terminated``
    set (no bootstrap, so ``gamma ** n`` never applies to them). At a
    time-limit truncation the waiting ones are dropped: they would need a
    bootstrap of ``gamma ** k`` for some ``k < n``, which one stored discount
    cannot give. That loses ``n - 1`` transitions per truncated episode.

    Args:
        n: rewards per transition, a positive integer.
        gamma: discount factor in [0, 1].
    """

    def __init__(self, n, gamma):
        self.n = check_positive_int("n", n)
        self.gamma = check_range("gamma", gamma, 0.0, 1.0)
        self.waiting = collections.deque()  # (obs, action, reward) not yet complete

    def push(self, obs, action, reward, next_obs, terminated, truncated=False):
        """Add one step; return the complete transitions, oldest first.

        Args:
            obs: the observation the step started from.
            action: the action taken.
            reward: the reward received.
            next_obs: the observation after the step.
            terminated: the episode really ended here (no bootstrap).
            truncated: the episode was cut by a time limit here.

        Returns:
            list: tuples ``(obs, action, n_step_return, next_obs, terminated)``
            for :meth:`ReplayBuffer.add`.
        """
        self.waiting.append((obs, action, float(reward)))
        ready = []
        if terminated:
            while self.waiting:
                ready.append(self._oldest(next_obs, True))
        elif len(self.waiting) == self.n:
            ready.append(self._oldest(next_obs, False))
        if truncated:
            self.waiting.clear()
        return ready

    def _oldest(self, next_obs, terminated):
        obs, action, _ = self.waiting[0]
        n_step_return = 0.0
        for k, (_, _, reward) in enumerate(self.waiting):
            n_step_return += self.gamma**k * reward
        self.waiting.popleft()
        return obs, action, n_step_return, next_obs, terminated
