"""The Deep Q-Network (Chapters 4 and 5 of the book).

One file, read top to bottom, in the spirit of CleanRL's ``dqn.py``: the
hyperparameters (:class:`DQNConfig`, with the presets :data:`GUIDE` and
:data:`TUNED`), the network (:class:`QNetwork`), the memory
(:class:`ReplayBuffer`, fed through :class:`NStepQueue`), the maths of one
replay (:func:`dqn_targets`, :func:`replay_step`) and the training loop
(:func:`train_dqn`). How long a run trains and when it counts as solved is
not part of the algorithm: that is a :class:`RunConfig` (presets
:data:`GUIDE_RUN` and :data:`TUNED_RUN`).

Comments marked ``ALGO`` are the algorithm; the rest is bookkeeping
(progress bar, budgets, the solved check, the result), kept in small helpers
at the end of the file.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import dataclasses
import math
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from tutorial_lib._cartpoles import CartPoles
from tutorial_lib._progress import progress_bar
from tutorial_lib._stats import running_mean
from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.bellman import bellman_target

__all__ = [
    "ACTIVATIONS",
    "GUIDE",
    "GUIDE_RUN",
    "TUNED",
    "TUNED_RUN",
    "Batch",
    "DQNConfig",
    "NStepQueue",
    "QNetwork",
    "ReplayBuffer",
    "RunConfig",
    "TrainResult",
    "dqn_targets",
    "epsilon_at",
    "evaluate",
    "greedy_action",
    "greedy_policy",
    "guide_epsilon",
    "guide_replay_targets",
    "linear_epsilon",
    "load_checkpoint",
    "make_network",
    "replay_step",
    "save_checkpoint",
    "train_dqn",
]

#: Activation names accepted by :class:`QNetwork` (``"linear"`` means none).
ACTIVATIONS = {
    "tanh": nn.Tanh,
    "relu": nn.ReLU,
    "sigmoid": nn.Sigmoid,
    "elu": nn.ELU,
    "linear": nn.Identity,
}

_LOSSES = ("mse", "huber")
_EPSILON_SCHEDULES = ("guide", "linear")
_TRAIN_UNITS = ("episode", "step")
_SOLVED_BY = ("train_mean", "greedy_eval")


# ---------------------------------------------------------------------------
# Hyperparameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DQNConfig:
    """The hyperparameters of the DQN algorithm, checked when the config is made.

    Attributes:
        hidden: sizes of the hidden layers.
        activation: hidden activation, a key of :data:`ACTIVATIONS`.
        output_activation: activation of the output layer, ``None`` (or
            ``"linear"``) for a linear output.
        loss: ``"mse"`` or ``"huber"`` (smooth L1 with delta 1).
        lr: Adam learning rate.
        lr_decay: Keras-style inverse-time decay: the k-th optimiser step uses
            ``lr / (1 + lr_decay * k)``; 0 keeps ``lr`` fixed.
        gamma: discount factor in [0, 1].
        batch_size: transitions per gradient step (fewer while the memory holds
            fewer, as in the guide).
        buffer_capacity: replay memory size in transitions.
        learning_starts: transitions in memory before the first gradient step.
        train_unit: ``"episode"`` (one gradient step after each episode, as the
            guide) or ``"step"`` (one every ``train_every`` environment steps).
        train_every: episodes or steps between gradient steps.
        target_update_every: gradient steps between copies of the online
            network into the target network; 0 means no target network (the
            online network gives the targets).
        double_dqn: pick the next action with the online network, value it with
            the target network.
        n_step: rewards summed into each stored transition before its target
            bootstraps, with ``gamma ** n_step`` (see :class:`NStepQueue`);
            1 is the one-step target of the guide and of plain DQN.
        max_grad_norm: clip the gradient norm to this; ``None`` for no clipping.
        epsilon_schedule: ``"guide"`` (the guide's per-episode log decay,
            :func:`guide_epsilon`) or ``"linear"`` (per environment step,
            :func:`linear_epsilon`); both start at 1.
        epsilon_end: epsilon floor.
        epsilon_decay: the guide schedule's decay factor.
        exploration_steps: environment steps of the linear decay.
        truncation_is_terminal: treat a time-limit truncation as the end of the
            future (what the guide's code did); the correct choice is False.
    """

    hidden: tuple[int, ...] = (24, 48)
    activation: str = "tanh"
    output_activation: str | None = None
    loss: str = "mse"
    lr: float = 0.01
    lr_decay: float = 0.0
    gamma: float = 0.99
    batch_size: int = 64
    buffer_capacity: int = 100_000
    learning_starts: int = 1
    train_unit: str = "step"
    train_every: int = 1
    target_update_every: int = 0
    double_dqn: bool = False
    n_step: int = 1
    max_grad_norm: float | None = None
    epsilon_schedule: str = "linear"
    epsilon_end: float = 0.05
    epsilon_decay: float = 0.995
    exploration_steps: int = 10_000
    truncation_is_terminal: bool = False

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))
        for size in self.hidden:
            check_positive_int("hidden", size)
        _check_choice("activation", self.activation, tuple(ACTIVATIONS))
        if self.output_activation is not None:
            _check_choice("output_activation", self.output_activation, tuple(ACTIVATIONS))
        _check_choice("loss", self.loss, _LOSSES)
        check_range("lr", self.lr, 0.0, math.inf, low_open=True, high_open=True)
        check_range("lr_decay", self.lr_decay, 0.0, math.inf, high_open=True)
        check_range("gamma", self.gamma, 0.0, 1.0)
        check_positive_int("buffer_capacity", self.buffer_capacity)
        check_positive_int("batch_size", self.batch_size)
        _check_at_most("batch_size", self.batch_size, "buffer_capacity", self.buffer_capacity)
        check_positive_int("learning_starts", self.learning_starts)
        _check_at_most(
            "learning_starts", self.learning_starts, "buffer_capacity", self.buffer_capacity
        )
        _check_choice("train_unit", self.train_unit, _TRAIN_UNITS)
        check_positive_int("train_every", self.train_every)
        check_positive_int("target_update_every", self.target_update_every, minimum=0)
        check_positive_int("n_step", self.n_step)
        if self.max_grad_norm is not None:
            check_range("max_grad_norm", self.max_grad_norm, 0.0, math.inf, low_open=True)
        _check_choice("epsilon_schedule", self.epsilon_schedule, _EPSILON_SCHEDULES)
        check_range("epsilon_end", self.epsilon_end, 0.0, 1.0)
        check_range("epsilon_decay", self.epsilon_decay, 0.0, 1.0, low_open=True)
        check_positive_int("exploration_steps", self.exploration_steps)

    def replace(self, **changes) -> DQNConfig:
        """A copy with some fields changed (checked again)."""
        return _replace(self, changes)


@dataclass(frozen=True)
class RunConfig:
    """How long a run trains and when it counts as solved: the protocol, not the algorithm.

    Attributes:
        env_id: Gymnasium id the run is for (``None`` for any env).
        max_episodes: budget in episodes (``None`` for no episode limit).
        max_steps: budget in environment steps (``None`` for no step limit).
        solved_threshold: return that counts as solving; ``None`` takes the
            environment's ``reward_threshold`` (if it has none, never solved).
        solved_by: ``"train_mean"`` (mean of the last ``solved_window`` training
            returns) or ``"greedy_eval"`` (greedy mean of ``eval_episodes``
            fresh episodes, tried after each training episode whose return
            reaches ``eval_trigger``).
        solved_window: episodes in the training mean.
        eval_episodes: episodes of the greedy evaluation.
        eval_trigger: the training return from which ``"greedy_eval"`` tries its
            evaluation (``None``: the solved threshold itself).
        stop_when_solved: end training at the first solve.
    """

    env_id: str | None = "CartPole-v1"
    max_episodes: int | None = 500
    max_steps: int | None = None
    solved_threshold: float | None = None
    solved_by: str = "train_mean"
    solved_window: int = 100
    eval_episodes: int = 100
    eval_trigger: float | None = None
    stop_when_solved: bool = False

    def __post_init__(self):
        if self.max_episodes is None and self.max_steps is None:
            raise ValueError("max_episodes and max_steps cannot both be None (no budget)")
        if self.max_episodes is not None:
            check_positive_int("max_episodes", self.max_episodes)
        if self.max_steps is not None:
            check_positive_int("max_steps", self.max_steps)
        if self.solved_threshold is not None:
            check_range("solved_threshold", self.solved_threshold, -math.inf, math.inf)
        _check_choice("solved_by", self.solved_by, _SOLVED_BY)
        check_positive_int("solved_window", self.solved_window)
        check_positive_int("eval_episodes", self.eval_episodes)
        if self.eval_trigger is not None:
            check_range("eval_trigger", self.eval_trigger, -math.inf, math.inf)

    def replace(self, **changes) -> RunConfig:
        """A copy with some fields changed (checked again)."""
        return _replace(self, changes)


def _replace(config, changes):
    names = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(changes) - names)
    if unknown:
        other = RunConfig if isinstance(config, DQNConfig) else DQNConfig
        hint = [n for n in unknown if n in {f.name for f in dataclasses.fields(other)}]
        where = f" ({', '.join(hint)} belongs to {other.__name__})" if hint else ""
        raise ValueError(
            f"{type(config).__name__} has no field {', '.join(unknown)}{where}; "
            f"its fields are {sorted(names)}"
        )
    return dataclasses.replace(config, **changes)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def _check_at_most(name, value, limit_name, limit):
    if value > limit:
        raise ValueError(f"{name} must be <= {limit_name} ({limit}), got {value}")


#: The guide's recipe as its code ran it (Table 2, with the learning rate 0.01
#: that the code used, not the 1.0 that the table prints). Keras's Adam had an
#: epsilon of 1e-7 where torch's has 1e-8: a difference too small to matter here.
GUIDE = DQNConfig(
    hidden=(24, 48),
    activation="tanh",
    output_activation=None,
    loss="mse",
    lr=0.01,
    lr_decay=0.01,
    gamma=1.0,
    batch_size=64,
    buffer_capacity=100_000,
    learning_starts=1,
    train_unit="episode",
    train_every=1,
    target_update_every=0,
    epsilon_schedule="guide",
    epsilon_end=0.01,
    epsilon_decay=0.995,
    truncation_is_terminal=True,
)

#: The guide's protocol: 2 000 episodes of CartPole-v0, "solved" read off the
#: mean of the last 100 training returns.
GUIDE_RUN = RunConfig(
    env_id="CartPole-v0", max_episodes=2000, solved_by="train_mean", solved_window=100
)

#: A tuned recipe for CartPole-v1: target network, Huber loss, an update every
#: 4 steps of experience, clipped gradients, 3-step returns, linear epsilon.
#: Double DQN is left out: over 20 seeds it solved in about as many steps
#: (Chapter 5's ladder) and costs a forward pass per update. Chosen by comparing
#: variants over seeds 0-19; ``benchmarks/bench_dqn.py`` measures it on seeds
#: 100-119, which no choice used.
TUNED = DQNConfig(
    hidden=(128, 128),
    activation="relu",
    output_activation=None,
    loss="huber",
    lr=5e-3,
    lr_decay=0.0,
    gamma=0.99,
    batch_size=64,
    buffer_capacity=50_000,
    learning_starts=500,
    train_unit="step",
    train_every=4,
    target_update_every=25,
    double_dqn=False,
    n_step=3,
    max_grad_norm=10.0,
    epsilon_schedule="linear",
    epsilon_end=0.02,
    exploration_steps=3_000,
    truncation_is_terminal=False,
)

#: The tuned protocol: at most 60 000 steps of CartPole-v1, solved when the
#: greedy policy's mean over 100 fresh episodes reaches 475 (tried after each
#: training episode that reaches 475), stopping there.
TUNED_RUN = RunConfig(
    env_id="CartPole-v1",
    max_episodes=None,
    max_steps=60_000,
    solved_by="greedy_eval",
    eval_episodes=100,
    stop_when_solved=True,
)


# ---------------------------------------------------------------------------
# The network (the guide's Figure 5)
# ---------------------------------------------------------------------------


class QNetwork(nn.Module):
    """A multilayer perceptron from an observation to one Q-value per action.

    The default is the guide's network: 4 inputs, tanh layers of 24 and 48
    units and a linear output (``output_activation=None``) of 2 Q-values.
    Activations are keys of :data:`ACTIVATIONS`.
    """

    def __init__(
        self, obs_dim, n_actions, hidden=(24, 48), activation="tanh", output_activation=None
    ):
        super().__init__()
        _check_network_args(obs_dim, n_actions, hidden, activation, output_activation)
        self.obs_dim, self.n_actions, self.hidden = obs_dim, n_actions, tuple(hidden)
        self.activation, self.output_activation = activation, output_activation
        layers, width = [], obs_dim
        for size in self.hidden:
            layers += [nn.Linear(width, size), ACTIVATIONS[activation]()]
            width = size
        layers += [nn.Linear(width, n_actions), ACTIVATIONS[output_activation or "linear"]()]
        self.layers = nn.Sequential(*layers)

    def forward(self, obs):
        """Q-values, shape ``(batch, n_actions)`` for obs of shape ``(batch, obs_dim)``."""
        return self.layers(obs)

    def architecture(self):
        """The constructor arguments, enough to rebuild this network."""
        keys = ("obs_dim", "n_actions", "hidden", "activation", "output_activation")
        return {key: getattr(self, key) for key in keys} | {"hidden": list(self.hidden)}


def _check_network_args(obs_dim, n_actions, hidden, activation, output_activation):
    check_positive_int("obs_dim", obs_dim)
    check_positive_int("n_actions", n_actions)
    for size in hidden:
        check_positive_int("hidden", size)
    _check_choice("activation", activation, tuple(ACTIVATIONS))
    if output_activation is not None:
        _check_choice("output_activation", output_activation, tuple(ACTIVATIONS))


def make_network(obs_dim, n_actions, config, seed):
    """Build the :class:`QNetwork` of ``config`` with weights drawn from ``seed``.

    torch's global random state is saved and restored around the draw, so
    making a network never changes anyone else's random numbers.

    Args:
        obs_dim: length of the observation.
        n_actions: number of actions.
        config: a :class:`DQNConfig` (for its hidden sizes and activations).
        seed: integer seed of the initial weights.

    Returns:
        QNetwork: the freshly initialised network.
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return QNetwork(
            obs_dim, n_actions, config.hidden, config.activation, config.output_activation
        )


def greedy_action(network, obs):
    """The action of largest Q-value for one observation (the first one if several tie)."""
    with torch.inference_mode():
        q_values = network(torch.as_tensor(obs, dtype=torch.float32))
    return int(q_values.argmax())


def greedy_policy(network):
    """The greedy policy of ``network``: a function from one observation to an ``int`` action."""

    def policy(obs):
        return greedy_action(network, obs)

    return policy


# ---------------------------------------------------------------------------
# Experience replay memory
# ---------------------------------------------------------------------------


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
            raise ValueError(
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
            raise ValueError("cannot sample from an empty ReplayBuffer: add transitions first")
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


class NStepQueue:
    """Turns the one-step transitions of an episode into ``n``-step ones.

    The ``n``-step transition of step ``t`` keeps ``obs_t`` and ``action_t``
    but carries ``n`` rewards, ``r_t + gamma r_(t+1) + ... + gamma^(n-1)
    r_(t+n-1)``, and the observation ``n`` steps later, so its target
    bootstraps with ``gamma ** n`` (:func:`replay_step`). A reward then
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


# ---------------------------------------------------------------------------
# Exploration and learning-rate schedules
# ---------------------------------------------------------------------------


def guide_epsilon(episode, start=1.0, end=0.01, decay=0.995):
    """The guide's epsilon for episode ``episode`` (0-based).

    ``max(end, min(start, 1 - log10((episode + 1) * decay)))``: 1.0, 0.70,
    0.53, ... and the floor from episode 9 on.
    """
    return max(end, min(start, 1.0 - math.log10((episode + 1) * decay)))


def linear_epsilon(step, start=1.0, end=0.05, duration=10_000):
    """Epsilon falling linearly from ``start`` to ``end`` over ``duration`` steps, then flat."""
    fraction = min(1.0, step / duration)
    return start + fraction * (end - start)


def epsilon_at(config, episode, step):
    """Epsilon of ``config``'s schedule at ``episode`` (0-based) and global ``step``."""
    if config.epsilon_schedule == "guide":
        return guide_epsilon(episode, 1.0, config.epsilon_end, config.epsilon_decay)
    return linear_epsilon(step, 1.0, config.epsilon_end, config.exploration_steps)


# ---------------------------------------------------------------------------
# One replay: the targets and the gradient step (the guide's Figure 6)
# ---------------------------------------------------------------------------


def guide_replay_targets(network, batch, gamma):
    """The guide's replay targets, one transition at a time (slow, for comparison).

    Two forward passes per transition, as the guide's Figure 6 does: this is
    the reference that :func:`dqn_targets` must reproduce.
    """
    targets = []
    with torch.no_grad():
        for i in range(len(batch.rewards)):
            reward = float(batch.rewards[i])
            if batch.terminated[i]:
                targets.append(reward)
            else:
                next_q = network(batch.next_obs[i : i + 1])[0]
                targets.append(reward + gamma * float(next_q.max()))
    return torch.tensor(targets, dtype=torch.float32)


def dqn_targets(batch, target_network, gamma, online_network=None):
    """The Bellman targets of a whole batch in one forward pass.

    Args:
        batch: a :class:`Batch`.
        target_network: network giving the next-state values (the online
            network itself when there is no target network).
        gamma: discount of the bootstrap: the discount factor, or its
            ``n``-th power for ``n``-step transitions.
        online_network: if given, Double DQN: this network picks the next
            action and ``target_network`` values it.

    Returns:
        torch.Tensor: targets of shape ``(batch,)``, no gradient.
    """
    with torch.no_grad():
        next_q = target_network(batch.next_obs)
        if online_network is not None:
            best = online_network(batch.next_obs).argmax(dim=1, keepdim=True)
            # one column left: bellman_target's max over it is that value
            next_q = next_q.gather(1, best)
        return bellman_target(batch.rewards, next_q, batch.terminated, gamma)


def replay_step(network, target_network, optimizer, batch, config):
    """One gradient step of ``network`` towards the Bellman targets of ``batch``.

    Args:
        network: the online :class:`QNetwork` (updated in place).
        target_network: network for the targets (``network`` itself if none).
        optimizer: the torch optimiser over ``network``'s parameters.
        batch: a :class:`Batch`.
        config: the :class:`DQNConfig` (gamma, n_step, loss, Double DQN, clipping).

    Returns:
        float: the loss before the step.
    """
    online = network if config.double_dqn else None
    # ALGO: an n-step transition already holds n discounted rewards: bootstrap with gamma**n
    targets = dqn_targets(batch, target_network, config.gamma**config.n_step, online)
    q_taken = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
    if config.loss == "huber":
        loss = nn.functional.smooth_l1_loss(q_taken, targets)
    else:
        loss = nn.functional.mse_loss(q_taken, targets)
    optimizer.zero_grad()
    loss.backward()
    if config.max_grad_norm is not None:
        nn.utils.clip_grad_norm_(network.parameters(), config.max_grad_norm)
    optimizer.step()
    return loss.item()


# ---------------------------------------------------------------------------
# Environments and the greedy evaluation
# ---------------------------------------------------------------------------


def _check_env(env, name="env_id_or_env"):
    if not isinstance(env.action_space, gym.spaces.Discrete):
        raise ValueError(f"{name}: a DQN needs a Discrete action space, got {env.action_space!r}")
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
        raise ValueError(
            f"{name}: a DQN needs a flat Box observation space of shape (n,), got {space!r}"
        )
    return space.shape[0], int(env.action_space.n)


def _make_env(env_id_or_env):
    if isinstance(env_id_or_env, str):
        return gym.make(env_id_or_env), True
    if not isinstance(env_id_or_env, gym.Env):
        raise ValueError(
            f"env_id_or_env must be a Gymnasium id or gymnasium.Env, got {env_id_or_env!r}"
        )
    return env_id_or_env, False


def evaluate(network, env, episodes, seed, stop_below=None):
    """The greedy (epsilon = 0) return of each of ``episodes`` episodes.

    Episode ``i`` starts from ``env.reset(seed=seed + i)``. For a CartPole id
    all episodes run at once, from the start states of Gymnasium's
    ``CartPoleVectorEnv.reset(seed=seed)`` and with its physics (one shared
    random stream draws the start states, so the episodes differ from the
    one-at-a-time ones).

    Args:
        network: a :class:`QNetwork` (or any module from observations to Q-values).
        env: a ``gymnasium.Env`` or a Gymnasium id.
        episodes: number of episodes.
        seed: integer seed of the first episode.
        stop_below: for a CartPole id, stop as soon as the mean return can no
            longer reach this (CartPole pays 1 per step, so an episode still
            running can at best last to the time limit). The episodes still
            running then keep the return they had, so the mean comes out
            below ``stop_below``, as it would have without stopping. Used by
            :func:`train_dqn`'s solved check; ignored for other environments.

    Returns:
        numpy.ndarray: float array of shape ``(episodes,)``.
    """
    episodes = check_positive_int("episodes", episodes)
    if isinstance(env, str) and env.startswith("CartPole-v"):
        return _evaluate_cartpoles(network, env, episodes, seed, stop_below)
    env, owned = _make_env(env)
    _check_env(env, "env")
    returns = np.zeros(episodes)
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            done = False
            while not done:
                obs, reward, terminated, truncated, _ = env.step(greedy_action(network, obs))
                returns[i] += reward
                done = terminated or truncated
    finally:
        if owned:
            env.close()
    return returns


def _evaluate_cartpoles(network, env_id, episodes, seed, stop_below=None):
    """:func:`evaluate` on many CartPoles at once (see :class:`~tutorial_lib._cartpoles.CartPoles`)."""
    limit = gym.spec(env_id).max_episode_steps
    carts = CartPoles(episodes, limit)
    obs = carts.reset(seed)  # the start states of CartPoleVectorEnv.reset(seed=seed)
    returns = np.zeros(episodes)
    running = np.ones(episodes, dtype=bool)
    while running.any():
        with torch.inference_mode():
            actions = network(torch.from_numpy(obs)).argmax(dim=1).numpy()
        obs, reward, terminated, truncated = carts.step(actions)
        returns += reward * running  # a finished cart is parked: ignore it
        running &= ~(terminated | truncated)
        if stop_below is not None:
            # the best mean still possible: every running episode lasts to the limit
            best = (returns[~running].sum() + limit * running.sum()) / episodes
            if best < stop_below:
                break
    carts.close()
    return returns


# ---------------------------------------------------------------------------
# Training
# ---------------------------------------------------------------------------


@dataclass
class TrainResult:
    """What :func:`train_dqn` returns.

    Attributes:
        returns: return of each finished episode.
        lengths: steps of each finished episode.
        epsilons: epsilon at the start of each finished episode.
        losses: loss of each gradient step.
        solved_episode: number of episodes after which the run was solved
            (1 = after the first), or ``None``.
        solved_step: environment steps taken when it was solved, or ``None``.
        wall_time_s: seconds of training.
        solved_wall_time_s: seconds of training when solved, or ``None``.
        steps: environment steps taken in all.
        network: the trained :class:`QNetwork`.
        config: the :class:`DQNConfig` used.
        run: the :class:`RunConfig` used.
        seed: the seed.
        interrupted: training was stopped by Ctrl-C.
        eval_returns: returns of the last greedy evaluation (``solved_by=
            "greedy_eval"``), or ``None`` if none ran. An evaluation that could
            no longer pass stops early (``stop_below`` of :func:`evaluate`).
        eval_time_s: seconds of those greedy evaluations, part of ``wall_time_s``
            (and of ``solved_wall_time_s``, up to the solve).
    """

    returns: np.ndarray
    lengths: np.ndarray
    epsilons: np.ndarray
    losses: np.ndarray
    solved_episode: int | None
    solved_step: int | None
    wall_time_s: float
    solved_wall_time_s: float | None
    steps: int
    network: QNetwork
    config: DQNConfig
    run: RunConfig
    seed: int
    interrupted: bool = False
    eval_returns: np.ndarray | None = field(default=None, repr=False)
    eval_time_s: float = 0.0

    @property
    def solved(self):
        """True if the run reached its solved criterion."""
        return self.solved_episode is not None

    def running_mean(self, window=100):
        """Mean of the last ``window`` returns after each episode (fewer at the start)."""
        return running_mean(self.returns, window)


def train_dqn(env_id_or_env, config, seed, run=None, progress=True, callback=None):
    """Train a DQN on an environment and return its learning curve and network.

    Ctrl-C stops training cleanly: the result holds everything learnt so far,
    with ``interrupted=True``.

    Args:
        env_id_or_env: a Gymnasium id (made and closed here) or an env instance
            with a ``Discrete`` action space and a flat ``Box`` observation. A
            greedy solved check plays its episodes on a fresh env made from the
            id, or on the instance itself (which then also changes the
            training episodes that follow).
        config: a :class:`DQNConfig`, e.g. :data:`GUIDE` or :data:`TUNED`.
        seed: integer seed of everything random in the run.
        run: a :class:`RunConfig` (budget and solved rule), e.g. :data:`TUNED_RUN`;
            ``None`` for ``RunConfig()``, 500 episodes.
        progress: show a tqdm progress bar.
        callback: called as ``callback(episode, returns)`` after each episode
            (``returns``: list of returns so far); returning True stops training.

    Returns:
        TrainResult: returns, lengths, epsilons, losses, when it was solved,
        wall time and the trained network.
    """
    run = _check_train_args(config, run)
    seed = check_positive_int("seed", seed, minimum=0)
    env, owned, obs_dim, n_actions = _open_env(env_id_or_env, run)
    eval_env = env_id_or_env if isinstance(env_id_or_env, str) else env
    log = _TrainLog(run, _SolvedCheck(run, env.spec, eval_env))

    # ALGO: the pieces of a DQN: network, target network, optimiser, memory
    network = make_network(obs_dim, n_actions, config, seed)
    target_network = copy.deepcopy(network) if config.target_update_every else network
    optimizer = torch.optim.Adam(network.parameters(), lr=config.lr, fused=True)
    # (the guide's Keras-style decay; lr_decay = 0 keeps the rate constant)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda k: 1.0 / (1.0 + config.lr_decay * k)
    )
    buffer = ReplayBuffer(config.buffer_capacity, obs_dim)
    n_step_queue = NStepQueue(config.n_step, config.gamma)
    explore_rng, replay_rng = _random_streams(seed)

    step = updates = 0
    with _training(log, progress, env if owned else None) as bar:
        obs, _ = env.reset(seed=seed)
        while log.has_budget(step):
            episode = len(log.returns)
            episode_return, episode_length, done = 0.0, 0, False
            start_epsilon = epsilon_at(config, episode, step)
            while not done and step < log.max_steps:
                # ALGO: epsilon-greedy action
                if explore_rng.random() < epsilon_at(config, episode, step):
                    action = int(explore_rng.integers(n_actions))
                else:
                    action = greedy_action(network, obs)
                next_obs, reward, terminated, truncated, _ = env.step(action)
                step += 1
                episode_return += float(reward)
                episode_length += 1
                done = terminated or truncated
                # ALGO: the target stops bootstrapping only where the episode really ended;
                # a time limit is not an ending
                terminal = terminated or (truncated and config.truncation_is_terminal)
                # ALGO: into memory as n-step transitions (n = 1: this step as it is)
                for transition in n_step_queue.push(
                    obs, action, reward, next_obs, terminal, truncated
                ):
                    buffer.add(*transition)
                obs = next_obs

                # ALGO: learn every train_every steps (the guide: after every episode)
                if _time_to_learn(config, step, episode, done, len(buffer)):
                    # ALGO: sample a batch of remembered transitions
                    batch = buffer.sample(min(len(buffer), config.batch_size), replay_rng)
                    # ALGO: one gradient step on the loss towards the Bellman targets
                    loss = replay_step(network, target_network, optimizer, batch, config)
                    scheduler.step()
                    log.losses.append(loss)
                    updates += 1
                    # ALGO: now and then, copy the online network into the target network
                    if config.target_update_every and updates % config.target_update_every == 0:
                        target_network.load_state_dict(network.state_dict())
                bar.update(log.bar_unit == "step")
            if not done:
                break  # the step budget ended mid-episode: not a finished episode
            log.end_episode(episode_return, episode_length, start_epsilon, step, network)
            bar.update(log.bar_unit == "episode")
            if (callback is not None and callback(episode, log.returns)) or log.stop():
                break
            obs, _ = env.reset()
    return log.result(network, config, seed, step)


# ---------------------------------------------------------------------------
# The training loop's bookkeeping
# ---------------------------------------------------------------------------


def _check_train_args(config, run):
    if not isinstance(config, DQNConfig):
        raise ValueError(f"config must be a DQNConfig, got {type(config).__name__}")
    run = RunConfig() if run is None else run
    if not isinstance(run, RunConfig):
        raise ValueError(f"run must be a RunConfig or None, got {type(run).__name__}")
    return run


def _open_env(env_id_or_env, run):
    """The env to train on (made here if given an id), whether we own it, and its sizes."""
    env, owned = _make_env(env_id_or_env)
    try:
        obs_dim, n_actions = _check_env(env)
        spec_id = env.spec.id if env.spec is not None else None
        if run.env_id is not None and spec_id is not None and spec_id != run.env_id:
            raise ValueError(
                f"run.env_id is {run.env_id!r} but the environment is {spec_id!r}: "
                f"train on {run.env_id!r}, or pass run.replace(env_id={spec_id!r})"
            )
    except Exception:
        if owned:
            env.close()
        raise
    return env, owned, obs_dim, n_actions


def _random_streams(seed):
    """Two independent generators of the run: exploration, and replay sampling."""
    explore, replay = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(explore), np.random.default_rng(replay)


def _time_to_learn(config, step, episode, episode_done, memory_size):
    """Whether a gradient step is due now, after environment step ``step``."""
    if memory_size < config.learning_starts:
        return False
    if config.train_unit == "step":
        return step % config.train_every == 0
    return episode_done and (episode + 1) % config.train_every == 0


@contextlib.contextmanager
def _training(log, progress, owned_env):
    """The plumbing around the loop: one torch thread, a progress bar, Ctrl-C, the clock.

    Networks this small train fastest on one thread; the previous thread count
    is restored afterwards, and ``owned_env`` (if any) is closed.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    log.start = time.perf_counter()
    try:
        with progress_bar(log.bar_total, desc="DQN", enabled=progress, unit=log.bar_unit) as bar:
            yield bar
    except KeyboardInterrupt:
        log.interrupted = True
    finally:
        log.wall = time.perf_counter() - log.start
        torch.set_num_threads(threads)
        if owned_env is not None:
            owned_env.close()


class _SolvedCheck:
    """The run's solved rule (``run.solved_by``), applied after each training episode."""

    def __init__(self, run, spec, eval_env):
        self.run, self.eval_env = run, eval_env
        threshold = run.solved_threshold
        if threshold is None and spec is not None:
            threshold = spec.reward_threshold
        self.threshold = None if threshold is None else float(threshold)
        self.trigger = self.threshold if run.eval_trigger is None else run.eval_trigger
        self.eval_returns, self.eval_time = None, 0.0

    def __call__(self, network, returns, episode):
        """Whether the run is solved after ``returns`` (``episode``: 0-based index)."""
        if self.threshold is None:
            return False
        if self.run.solved_by == "train_mean":
            window = returns[-self.run.solved_window :]
            return len(window) == self.run.solved_window and np.mean(window) >= self.threshold
        if returns[-1] < self.trigger:
            return False
        start = time.perf_counter()
        # fresh episodes, never the training ones: from seed 10 000 + episode
        self.eval_returns = evaluate(
            network, self.eval_env, self.run.eval_episodes, 10_000 + episode, self.threshold
        )
        self.eval_time += time.perf_counter() - start
        return self.eval_returns.mean() >= self.threshold


class _TrainLog:
    """What the loop records, the budget it must stay in, and the :class:`TrainResult`."""

    def __init__(self, run, solved_check):
        self.run, self.solved_check = run, solved_check
        self.returns, self.lengths, self.epsilons, self.losses = [], [], [], []
        self.max_episodes = run.max_episodes or math.inf
        self.max_steps = run.max_steps or math.inf
        self.bar_unit = "episode" if run.max_episodes else "step"
        self.bar_total = run.max_episodes or run.max_steps
        self.solved_episode = self.solved_step = self.solved_time = None
        self.interrupted, self.start, self.wall = False, time.perf_counter(), 0.0

    def has_budget(self, step):
        return len(self.returns) < self.max_episodes and step < self.max_steps

    def end_episode(self, episode_return, length, epsilon, step, network):
        self.returns.append(episode_return)
        self.lengths.append(length)
        self.epsilons.append(epsilon)
        episode = len(self.returns) - 1
        if self.solved_episode is None and self.solved_check(network, self.returns, episode):
            self.solved_episode, self.solved_step = episode + 1, step
            self.solved_time = time.perf_counter() - self.start

    def stop(self):
        return self.solved_episode is not None and self.run.stop_when_solved

    def result(self, network, config, seed, steps):
        return TrainResult(
            returns=np.asarray(self.returns, dtype=float),
            lengths=np.asarray(self.lengths, dtype=int),
            epsilons=np.asarray(self.epsilons, dtype=float),
            losses=np.asarray(self.losses, dtype=float),
            solved_episode=self.solved_episode,
            solved_step=self.solved_step,
            wall_time_s=self.wall,
            solved_wall_time_s=self.solved_time,
            steps=steps,
            network=network,
            config=config,
            run=self.run,
            seed=seed,
            interrupted=self.interrupted,
            eval_returns=self.solved_check.eval_returns,
            eval_time_s=self.solved_check.eval_time,
        )


# ---------------------------------------------------------------------------
# Checkpoints
# ---------------------------------------------------------------------------

_CHECKPOINT_FORMAT = "tutorial_lib.dqn/2"


def save_checkpoint(path, network, config, run=None):
    """Save a network's weights, and the configs that trained it, in one file.

    Only tensors, strings and numbers are stored, so :func:`load_checkpoint`
    can read it with ``torch.load(..., weights_only=True)``.

    Args:
        path: file to write.
        network: a :class:`QNetwork`.
        config: the :class:`DQNConfig`.
        run: the :class:`RunConfig` (``None`` for ``RunConfig()``).
    """
    if not isinstance(network, QNetwork):
        raise ValueError(f"network must be a QNetwork, got {type(network).__name__}")
    run = _check_train_args(config, run)
    config_dict = dataclasses.asdict(config)
    config_dict["hidden"] = list(config.hidden)
    torch.save(
        {
            "format": _CHECKPOINT_FORMAT,
            "architecture": network.architecture(),
            "config": config_dict,
            "run": dataclasses.asdict(run),
            "state_dict": network.state_dict(),
        },
        path,
    )


def load_checkpoint(path):
    """Load a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: the file.

    Returns:
        tuple: ``(network, config, run)``: the :class:`QNetwork` with its
        weights, the :class:`DQNConfig` and the :class:`RunConfig`.

    Raises:
        ValueError: the file is not a readable checkpoint of this format, or
            its weights do not fit the architecture it records.
    """
    try:
        data = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(f"{path} is not a readable DQN checkpoint: {error}") from error
    if not isinstance(data, dict) or data.get("format") != _CHECKPOINT_FORMAT:
        found = data.get("format") if isinstance(data, dict) else None
        raise ValueError(
            f"{path} is not a tutorial_lib DQN checkpoint of format {_CHECKPOINT_FORMAT!r} "
            f"(found {found!r}); train it again with this version of tutorial_lib"
        )
    config_dict = dict(data["config"])
    config_dict["hidden"] = tuple(config_dict["hidden"])
    config, run = DQNConfig(**config_dict), RunConfig(**data["run"])
    arch = data["architecture"]
    network = QNetwork(
        arch["obs_dim"], arch["n_actions"], tuple(arch["hidden"]), arch["activation"],
        arch["output_activation"],
    )  # fmt: skip
    try:
        network.load_state_dict(data["state_dict"])
    except RuntimeError as error:
        raise ValueError(
            f"{path}: the weights do not fit the recorded architecture {arch}: {error}"
        ) from error
    return network, config, run
