"""The Deep Q-Network (Chapter 4 of the book).

One file, read top to bottom: the hyperparameters (:class:`DQNConfig` and its
two presets :data:`GUIDE` and :data:`TUNED`), the network (:class:`QNetwork`),
the memory (:class:`ReplayBuffer`, fed through :class:`NStepQueue`), the maths of one replay
(:func:`dqn_targets`, :func:`replay_step`), and the training loop
(:func:`train_dqn`). Comments marked ``ALGO`` are the algorithm; the rest is
plumbing (progress bar, timing, Ctrl-C).

The many-seed trainer that draws the book's figures lives apart, in
:mod:`tutorial_lib.dqn_batched`; it reproduces :func:`train_dqn` exactly for a
given seed but is harder to read, so the reader's code stays here.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import time
import weakref
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from tutorial_lib._cartpoles import CartPoles
from tutorial_lib._progress import progress_bar
from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.bellman import bellman_target

__all__ = [
    "ACTIVATIONS",
    "GUIDE",
    "TUNED",
    "Batch",
    "DQNConfig",
    "ExplorationNoise",
    "LeanAdam",
    "NStepQueue",
    "QNetwork",
    "ReplayBuffer",
    "TrainResult",
    "clip_gradient_norm",
    "dqn_targets",
    "epsilon_at",
    "evaluate",
    "guide_epsilon",
    "guide_replay_targets",
    "linear_epsilon",
    "load_checkpoint",
    "make_network",
    "replay_step",
    "save_checkpoint",
    "seed_streams",
    "train_dqn",
]

#: Activation names accepted by :class:`QNetwork` (``"linear"`` means none).
ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "sigmoid": nn.Sigmoid, "elu": nn.ELU}

# The functions the activation modules apply (for QNetwork.forward's fast path).
_FUNCTIONS = {"tanh": torch.tanh, "relu": torch.relu, "sigmoid": torch.sigmoid,
              "elu": nn.functional.elu}  # fmt: skip


# The same functions in numpy (for QNetwork.act, one observation at a time). Named
# functions, not lambdas, so that a QNetwork can be pickled (e.g. sent between processes).
def _numpy_relu(x):
    return np.maximum(x, 0.0)


def _numpy_sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def _numpy_elu(x):
    return np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))


NUMPY_ACTIVATIONS = {"tanh": np.tanh, "relu": _numpy_relu, "sigmoid": _numpy_sigmoid,
                     "elu": _numpy_elu}  # fmt: skip

_LOSSES = ("mse", "huber")
_EPSILON_SCHEDULES = ("guide", "linear")
_TRAIN_UNITS = ("episode", "step")
_SOLVED_BY = ("train_mean", "greedy_eval")


# ---------------------------------------------------------------------------
# Hyperparameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DQNConfig:
    """Every hyperparameter of a DQN run, checked when the config is made.

    Attributes:
        env_id: Gymnasium id the config was written for (``None`` for any env).
        hidden: sizes of the hidden layers.
        activation: hidden activation, a key of :data:`ACTIVATIONS`.
        output_activation: activation of the output layer, ``None`` (or
            ``"linear"``) for a linear output.
        loss: ``"mse"`` or ``"huber"`` (smooth L1 with delta 1).
        lr: Adam learning rate.
        lr_decay: Keras-style inverse-time decay: the k-th optimiser step uses
            ``lr / (1 + lr_decay * k)``; 0 keeps ``lr`` fixed.
        adam_eps: Adam's epsilon (Keras used 1e-7, torch 1e-8).
        gamma: discount factor in [0, 1].
        batch_size: transitions per gradient step (fewer while the memory holds
            fewer, as in the guide).
        buffer_capacity: replay memory size in transitions.
        learning_starts: transitions in memory before the first gradient step.
        train_unit: ``"episode"`` (replay after each episode, as the guide) or
            ``"step"`` (replay every ``train_every`` environment steps).
        train_every: episodes or steps between replays.
        gradient_steps: gradient steps per replay.
        target_update_every: gradient steps between target-network updates;
            0 means no target network (the online network gives the targets).
        tau: target update weight, 1.0 for a hard copy, smaller for a soft
            (Polyak) update.
        double_dqn: pick the next action with the online network, value it with
            the target network.
        n_step: rewards summed into each stored transition before its target
            bootstraps, with ``gamma ** n_step`` (see :class:`NStepQueue`);
            1 is the one-step target of the guide and of plain DQN.
        max_grad_norm: clip the gradient norm to this; ``None`` for no clipping.
        epsilon_schedule: ``"guide"`` (the guide's per-episode log decay) or
            ``"linear"`` (per environment step).
        epsilon_start: epsilon at the start.
        epsilon_end: epsilon floor.
        epsilon_decay: the guide schedule's decay factor.
        exploration_steps: environment steps of the linear decay.
        truncation_is_terminal: treat a time-limit truncation as the end of the
            future (what the guide's code did); the correct choice is False.
        max_episodes: budget in episodes (``None`` for no episode limit).
        max_steps: budget in environment steps (``None`` for no step limit).
        solved_threshold: return that counts as solving; ``None`` takes the
            environment's ``reward_threshold`` (if it has none, never solved).
        solved_by: ``"train_mean"`` (mean of the last ``solved_window`` training
            returns) or ``"greedy_eval"`` (greedy mean of ``eval_episodes``
            episodes, tried after each training episode whose return reaches
            ``eval_trigger``).
        solved_window: episodes in the training mean.
        eval_episodes: episodes of the greedy evaluation.
        eval_trigger: the training return from which ``"greedy_eval"`` tries
            its evaluation (``None``: the solved threshold itself). A training
            episode explores and its network changes as it learns, so the
            greedy policy can pass while the training episode falls short: a
            lower trigger finds it sooner, at the price of evaluations that fail.
        stop_when_solved: end training at the first solve.
    """

    env_id: str | None = "CartPole-v1"
    hidden: tuple[int, ...] = (24, 48)
    activation: str = "tanh"
    output_activation: str | None = None
    loss: str = "mse"
    lr: float = 0.01
    lr_decay: float = 0.0
    adam_eps: float = 1e-8
    gamma: float = 0.99
    batch_size: int = 64
    buffer_capacity: int = 100_000
    learning_starts: int = 1
    train_unit: str = "step"
    train_every: int = 1
    gradient_steps: int = 1
    target_update_every: int = 0
    tau: float = 1.0
    double_dqn: bool = False
    n_step: int = 1
    max_grad_norm: float | None = None
    epsilon_schedule: str = "linear"
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay: float = 0.995
    exploration_steps: int = 10_000
    truncation_is_terminal: bool = False
    max_episodes: int | None = 500
    max_steps: int | None = None
    solved_threshold: float | None = None
    solved_by: str = "train_mean"
    solved_window: int = 100
    eval_episodes: int = 100
    eval_trigger: float | None = None
    stop_when_solved: bool = False

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))
        for size in self.hidden:
            check_positive_int("hidden", size)
        _check_choice("activation", self.activation, tuple(ACTIVATIONS) + ("linear",))
        if self.output_activation is not None:
            _check_choice(
                "output_activation", self.output_activation, tuple(ACTIVATIONS) + ("linear",)
            )
        _check_choice("loss", self.loss, _LOSSES)
        check_range("lr", self.lr, 0.0, math.inf, low_open=True, high_open=True)
        check_range("lr_decay", self.lr_decay, 0.0, math.inf, high_open=True)
        check_range("adam_eps", self.adam_eps, 0.0, 1.0, low_open=True)
        check_range("gamma", self.gamma, 0.0, 1.0)
        check_positive_int("buffer_capacity", self.buffer_capacity)
        check_positive_int("batch_size", self.batch_size)
        if self.batch_size > self.buffer_capacity:
            raise ValueError(
                f"batch_size must be <= buffer_capacity ({self.buffer_capacity}), "
                f"got {self.batch_size}"
            )
        check_positive_int("learning_starts", self.learning_starts)
        if self.learning_starts > self.buffer_capacity:
            raise ValueError(
                f"learning_starts must be <= buffer_capacity ({self.buffer_capacity}), "
                f"got {self.learning_starts}"
            )
        _check_choice("train_unit", self.train_unit, _TRAIN_UNITS)
        check_positive_int("train_every", self.train_every)
        check_positive_int("gradient_steps", self.gradient_steps)
        check_positive_int("target_update_every", self.target_update_every, minimum=0)
        check_range("tau", self.tau, 0.0, 1.0, low_open=True)
        check_positive_int("n_step", self.n_step)
        if self.max_grad_norm is not None:
            check_range("max_grad_norm", self.max_grad_norm, 0.0, math.inf, low_open=True)
        _check_choice("epsilon_schedule", self.epsilon_schedule, _EPSILON_SCHEDULES)
        check_range("epsilon_start", self.epsilon_start, 0.0, 1.0)
        check_range("epsilon_end", self.epsilon_end, 0.0, self.epsilon_start)
        check_range("epsilon_decay", self.epsilon_decay, 0.0, 1.0, low_open=True)
        check_positive_int("exploration_steps", self.exploration_steps)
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

    def replace(self, **changes) -> DQNConfig:
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)


def _check_choice(name, value, choices):
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


#: The guide's recipe as its code ran it (Table 2, with the learning rate 0.01
#: that the code used, not the 1.0 that the table prints).
GUIDE = DQNConfig(
    env_id="CartPole-v0",
    hidden=(24, 48),
    activation="tanh",
    output_activation=None,
    loss="mse",
    lr=0.01,
    lr_decay=0.01,
    adam_eps=1e-7,
    gamma=1.0,
    batch_size=64,
    buffer_capacity=100_000,
    learning_starts=1,
    train_unit="episode",
    train_every=1,
    gradient_steps=1,
    target_update_every=0,
    epsilon_schedule="guide",
    epsilon_start=1.0,
    epsilon_end=0.01,
    epsilon_decay=0.995,
    truncation_is_terminal=True,
    max_episodes=2000,
    solved_by="train_mean",
    solved_window=100,
)

#: A tuned recipe for CartPole-v1: target network, Huber loss, an update every
#: 4 steps of experience, clipped gradients, 3-step returns, linear epsilon.
#: Double DQN is left out: over 20 seeds it solved in about as many steps
#: (Chapter 4's ladder) and costs a forward pass per update. Chosen by comparing
#: variants over seeds 0-19 (median steps and time to solved, no failures
#: allowed); ``benchmarks/bench_dqn.py`` measures it on seeds 100-119.
TUNED = DQNConfig(
    env_id="CartPole-v1",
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
    gradient_steps=1,
    target_update_every=25,
    tau=1.0,
    double_dqn=False,
    n_step=3,
    max_grad_norm=10.0,
    epsilon_schedule="linear",
    epsilon_start=1.0,
    epsilon_end=0.02,
    exploration_steps=3_000,
    truncation_is_terminal=False,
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
    units and a linear output of 2 Q-values.

    Args:
        obs_dim: length of the (flat) observation.
        n_actions: number of discrete actions (outputs).
        hidden: sizes of the hidden layers.
        activation: hidden activation, a key of :data:`ACTIVATIONS`.
        output_activation: activation on the Q-values, ``None`` or ``"linear"``
            for none (the right choice: Q-values can be any real number).
    """

    def __init__(
        self, obs_dim, n_actions, hidden=(24, 48), activation="tanh", output_activation=None
    ):
        super().__init__()
        check_positive_int("obs_dim", obs_dim)
        check_positive_int("n_actions", n_actions)
        _check_choice("activation", activation, tuple(ACTIVATIONS) + ("linear",))
        if output_activation is not None:
            _check_choice("output_activation", output_activation, tuple(ACTIVATIONS) + ("linear",))
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.hidden = tuple(check_positive_int("hidden", h) for h in hidden)
        self.activation, self.output_activation = activation, output_activation
        layers, width = [], self.obs_dim
        for size in self.hidden:
            layers += [nn.Linear(width, size), _activation(activation)]
            width = size
        layers += [nn.Linear(width, self.n_actions), _activation(output_activation)]
        self.layers = nn.Sequential(*layers)
        linears = [m for m in self.layers if isinstance(m, nn.Linear)]
        names = [activation] * len(self.hidden) + [output_activation]
        self._plan = [(lin, _FUNCTIONS.get(name)) for lin, name in zip(linears, names, strict=True)]
        self._numpy_plan = [
            (lin, NUMPY_ACTIVATIONS.get(name)) for lin, name in zip(linears, names, strict=True)
        ]

    def forward(self, obs):
        """Q-values, shape ``(batch, n_actions)`` for obs of shape ``(batch, obs_dim)``."""
        # The same arithmetic as ``self.layers(obs)``, with the same torch
        # functions on the same parameters, but without nn.Module's call
        # machinery, which for layers this small costs about as much as the
        # maths (one greedy action took ~1.3x as long through ``self.layers``).
        for linear, activation in self._plan:
            obs = nn.functional.linear(obs, linear.weight, linear.bias)
            if activation is not None:
                obs = activation(obs)
        return obs

    def act(self, obs):
        """The greedy action for one observation: the index of its largest Q-value.

        The same maths as :meth:`forward`, done in numpy on the network's own
        weights (``weight.detach().numpy()`` shares their memory, so it always
        sees the latest training step). For a single observation, torch's
        per-call overhead costs several times the arithmetic itself: this is
        about 3x faster than ``int(network(obs[None]).argmax())`` under
        ``torch.no_grad()``.

        Args:
            obs: one observation, an array of shape ``(obs_dim,)``.

        Returns:
            int: the greedy action (the first one if several tie).
        """
        x = np.asarray(obs, dtype=np.float32)
        if x.shape != (self.obs_dim,):
            raise ValueError(f"obs must have shape ({self.obs_dim},), got {x.shape}")
        for weight, bias, activation in _numpy_weights(self):
            x = weight @ x + bias
            if activation is not None:
                x = activation(x)
        return int(x.argmax())

    def architecture(self):
        """The constructor arguments, enough to rebuild this network."""
        return {
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "hidden": list(self.hidden),
            "activation": self.activation,
            "output_activation": self.output_activation,
        }


# numpy views of each network's weights, for QNetwork.act (see _numpy_weights)
_NUMPY_VIEWS = weakref.WeakKeyDictionary()


def _numpy_weights(network):
    """numpy views of ``network``'s weights, with its numpy activations, layer by layer.

    Making the views costs more than the maths of one greedy action, so they
    are kept, keyed by the weights' memory addresses: an in-place update (the
    optimiser, ``load_state_dict``) keeps them valid, while new tensors
    (``.to()``, ``.double()``, a replaced parameter, a copy) have new
    addresses and rebuild them. (A kept view holds on to its tensor, so an
    address cannot be reused by another tensor while it is a key.)
    """
    plan = network._numpy_plan
    key = tuple(lin._parameters[name].data_ptr() for lin, _ in plan for name in ("weight", "bias"))
    cached = _NUMPY_VIEWS.get(network)
    if cached is None or cached[0] != key:
        views = [
            (lin.weight.detach().numpy(), lin.bias.detach().numpy(), activation)
            for lin, activation in plan
        ]
        cached = _NUMPY_VIEWS[network] = (key, views)
    return cached[1]


def _activation(name):
    if name is None or name == "linear":
        return nn.Identity()
    return ACTIVATIONS[name]()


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
        return guide_epsilon(
            episode, config.epsilon_start, config.epsilon_end, config.epsilon_decay
        )
    return linear_epsilon(step, config.epsilon_start, config.epsilon_end, config.exploration_steps)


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
        # (the optimiser's list of parameters: quicker to read than network.parameters())
        clip_gradient_norm(
            [p for group in optimizer.param_groups for p in group["params"]], config.max_grad_norm
        )
    optimizer.step()
    return loss.item()


def clip_gradient_norm(parameters, max_norm):
    """Scale the gradients down, if needed, so that their total norm is at most ``max_norm``.

    The same rule as ``torch.nn.utils.clip_grad_norm_`` (the norm of all the
    gradients together, a factor ``max_norm / (norm + 1e-6)`` when it is too
    large), written out because for a network this small torch's general
    version takes about three times as long.

    Args:
        parameters: the network's parameters (after ``backward()``).
        max_norm: the largest total gradient norm allowed.

    Returns:
        float: the total norm before clipping.
    """
    grads = [p.grad for p in parameters if p.grad is not None]
    # (_foreach_norm: every gradient's norm in one call, as clip_grad_norm_ does)
    norm = float(torch.linalg.vector_norm(torch.stack(torch._foreach_norm(grads))))
    scale = max_norm / (norm + 1e-6)
    if scale < 1.0:
        torch._foreach_mul_(grads, scale)  # every g.mul_(scale) in one call
    return norm


class LeanAdam:
    """``torch.optim.Adam(params, lr, eps=eps, fused=True)``, without its bookkeeping.

    The same update, computed by the same fused kernel (``torch._fused_adam_``)
    with the same arguments, so the weights come out bit for bit the same. What
    it leaves out is what ``torch.optim.Optimizer`` does around the kernel
    on every step (profiler records, hooks, per-parameter state look-ups): for a
    network this small that costs about four times the update itself.

    Only what :func:`train_dqn` and :func:`replay_step` use is here:
    ``param_groups[0]["lr"]`` (which may be changed between steps),
    :meth:`zero_grad` and :meth:`step`. Any other optimiser works with
    :func:`replay_step` too.

    Args:
        params: the parameters to train (e.g. ``network.parameters()``).
        lr: learning rate.
        eps: Adam's epsilon.
        betas: Adam's two decay rates.
    """

    def __init__(self, params, lr, eps=1e-8, betas=(0.9, 0.999)):
        self.params = list(params)
        if not self.params:
            raise ValueError("params must hold at least one parameter, got none")
        lr = check_range("lr", lr, 0.0, math.inf, low_open=True, high_open=True)
        self.param_groups = [{"params": self.params, "lr": lr}]
        self.eps = check_range("eps", eps, 0.0, math.inf, high_open=True)
        self.betas = tuple(check_range("betas", b, 0.0, 1.0, high_open=True) for b in betas)
        self.exp_avgs = [torch.zeros_like(p) for p in self.params]
        self.exp_avg_sqs = [torch.zeros_like(p) for p in self.params]
        # Every parameter takes the same steps, so one counter serves them all
        # (the kernel only reads it): one increment per step instead of one each.
        self.step_count = torch.tensor(0.0)
        self.state_steps = [self.step_count] * len(self.params)

    def zero_grad(self):
        """Forget the gradients (``set_to_none``, as torch's default)."""
        for p in self.params:
            p.grad = None

    def step(self):
        """One Adam update of every parameter from its ``.grad``."""
        grads = [p.grad for p in self.params]
        if any(g is None for g in grads):
            raise RuntimeError("LeanAdam.step: a parameter has no gradient; call backward() first")
        self.step_count += 1
        torch._fused_adam_(
            self.params,
            grads,
            self.exp_avgs,
            self.exp_avg_sqs,
            [],  # no AMSGrad
            self.state_steps,
            amsgrad=False,
            lr=self.param_groups[0]["lr"],
            beta1=self.betas[0],
            beta2=self.betas[1],
            weight_decay=0.0,
            eps=self.eps,
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )


def _update_target(target_network, network, tau):
    with torch.no_grad():
        for target, online in zip(target_network.parameters(), network.parameters(), strict=True):
            target.lerp_(online, tau)  # tau = 1 is a hard copy


# ---------------------------------------------------------------------------
# Environments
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


def _max_episode_steps(env):
    spec = getattr(env, "spec", None)
    return spec.max_episode_steps if spec is not None else None


def _solved_levels(config, spec):
    """``config``'s solved threshold on an env of ``spec`` (None: never solved), and the
    training return from which ``greedy_eval`` tries its check (``eval_trigger``)."""
    threshold = config.solved_threshold
    if threshold is None and spec is not None:
        threshold = spec.reward_threshold
    threshold = None if threshold is None else float(threshold)
    return threshold, threshold if config.eval_trigger is None else config.eval_trigger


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
        return _evaluate_cartpole_vector(network, env, episodes, seed, stop_below)
    env, owned = _make_env(env)
    _check_env(env, "env")
    returns = np.zeros(episodes)
    try:
        for i in range(episodes):
            obs, _ = env.reset(seed=seed + i)
            done = False
            while not done:
                with torch.no_grad():
                    q = network(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))
                obs, reward, terminated, truncated, _ = env.step(int(q.argmax()))
                returns[i] += reward
                done = terminated or truncated
    finally:
        if owned:
            env.close()
    return returns


def _evaluate_cartpole_vector(network, env_id, episodes, seed, stop_below=None):
    limit = gym.spec(env_id).max_episode_steps
    carts = CartPoles(episodes, limit)
    obs = carts.reset(seed)  # the start states of CartPoleVectorEnv.reset(seed=seed)
    returns = np.zeros(episodes)
    running = np.ones(episodes, dtype=bool)
    while running.any():
        with torch.no_grad():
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
        epsilons: epsilon at the start of each episode.
        losses: loss of each gradient step.
        solved_episode: episode (0-based) at which it was solved, or ``None``.
        solved_step: environment steps taken when it was solved, or ``None``.
        wall_time_s: seconds of training.
        solved_wall_time_s: seconds of training when solved, or ``None``.
        steps: environment steps taken in all.
        network: the trained :class:`QNetwork`.
        config: the :class:`DQNConfig` used.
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
        returns = np.asarray(self.returns, dtype=float)
        sums = np.cumsum(returns)
        counts = np.minimum(np.arange(1, len(returns) + 1), window)
        sums[window:] = sums[window:] - sums[:-window]
        return sums / counts


class ExplorationNoise:
    """The random numbers of epsilon-greedy, drawn a block at a time.

    Two streams: a coin in [0, 1) (explore if below epsilon) and a random action,
    one of each per step whether used or not. A new block is drawn at the start
    of every episode (and when a long episode uses one up), so the numbers of a
    run depend only on its seed and episode lengths: this is what lets the
    many-seed trainer in :mod:`tutorial_lib.dqn_batched` replay a run exactly.

    Args:
        seed_sequence: a ``numpy.random.SeedSequence`` for the two streams.
        n_actions: number of actions.
        block: numbers per block (the environment's step limit is natural).
    """

    def __init__(self, seed_sequence, n_actions, block):
        coin_seed, action_seed = seed_sequence.spawn(2)
        self.coin_rng = np.random.default_rng(coin_seed)
        self.action_rng = np.random.default_rng(action_seed)
        self.n_actions, self.block = n_actions, block
        self.t = block  # empty: the first next() draws a block

    def new_episode(self):
        """Draw a fresh block."""
        self.coins = self.coin_rng.random(self.block)
        self.random_actions = self.action_rng.integers(0, self.n_actions, size=self.block)
        self.t = 0

    def next(self):
        """The (coin, random action) pair of this step."""
        if self.t == self.block:
            self.new_episode()
        coin, action = self.coins[self.t], int(self.random_actions[self.t])
        self.t += 1
        return coin, action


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
    waiting ones come out, each with fewer than ``n`` rewards and its future
    cut (no bootstrap, so ``gamma ** n`` never applies to them). At a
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

    def push(self, obs, action, reward, next_obs, end_of_future, truncated=False):
        """Add one step; return the complete transitions, oldest first.

        Args:
            obs: the observation the step started from.
            action: the action taken.
            reward: the reward received.
            next_obs: the observation after the step.
            end_of_future: the episode really ended here (no bootstrap).
            truncated: the episode was cut by a time limit here.

        Returns:
            list: tuples ``(obs, action, n_step_return, next_obs, end_of_future)``
            for :meth:`ReplayBuffer.add`.
        """
        self.waiting.append((obs, action, float(reward)))
        ready = []
        if end_of_future:
            while self.waiting:
                ready.append(self._oldest(next_obs, True))
        elif len(self.waiting) == self.n:
            ready.append(self._oldest(next_obs, False))
        if truncated:
            self.waiting.clear()
        return ready

    def _oldest(self, next_obs, end_of_future):
        obs, action, _ = self.waiting[0]
        n_step_return = 0.0
        for k, (_, _, reward) in enumerate(self.waiting):
            n_step_return += self.gamma**k * reward
        self.waiting.popleft()
        return obs, action, n_step_return, next_obs, end_of_future


def seed_streams(seed):
    """The independent random streams of a run: exploration, replay sampling.

    Returns:
        tuple: (SeedSequence for :class:`ExplorationNoise`, replay Generator).
    """
    explore_seq, replay_seq = np.random.SeedSequence(seed).spawn(2)
    return explore_seq, np.random.default_rng(replay_seq)


def _greedy_check(network, env, config, episode, threshold):
    """The solved check after ``episode``: the greedy returns, and the seconds they took.

    ``config.eval_episodes`` fresh episodes from seed ``10_000 + episode``; a
    check that can no longer reach ``threshold`` stops early.
    """
    start = time.perf_counter()
    returns = evaluate(
        network, env, config.eval_episodes, seed=10_000 + episode, stop_below=threshold
    )
    return returns, time.perf_counter() - start


def train_dqn(env_id_or_env, config, seed, progress=True, callback=None):
    """Train a DQN on an environment and return its learning curve and network.

    Runs with one torch thread (faster for networks this small); the previous
    thread count is restored on return. Ctrl-C stops training cleanly: the
    result holds everything learnt so far, with ``interrupted=True``.

    Args:
        env_id_or_env: a Gymnasium id (made and closed here) or an env instance
            with a ``Discrete`` action space and a flat ``Box`` observation.
        config: a :class:`DQNConfig`, e.g. :data:`GUIDE` or :data:`TUNED`.
        seed: integer seed of everything random in the run.
        progress: show a tqdm progress bar.
        callback: called as ``callback(episode, returns)`` after each episode
            (``returns``: list of returns so far); returning True stops training.

    Returns:
        TrainResult: returns, lengths, epsilons, losses, when it was solved,
        wall time and the trained network.
    """
    if not isinstance(config, DQNConfig):
        raise ValueError(f"config must be a DQNConfig, got {type(config).__name__}")
    seed = check_positive_int("seed", seed, minimum=0)
    env, owned = _make_env(env_id_or_env)
    obs_dim, n_actions = _check_env(env)
    threshold, trigger = _solved_levels(config, getattr(env, "spec", None))
    eval_env = env_id_or_env if isinstance(env_id_or_env, str) else env
    max_episodes = config.max_episodes or math.inf
    max_steps = config.max_steps or math.inf

    # ALGO: the pieces of a DQN -- network, target network, optimiser, memory.
    network = make_network(obs_dim, n_actions, config, seed)
    use_target = config.target_update_every > 0
    target_network = make_network(obs_dim, n_actions, config, seed) if use_target else network
    if use_target:
        target_network.load_state_dict(network.state_dict())
    # (torch.optim.Adam's update, without its per-step overhead: see LeanAdam)
    optimizer = LeanAdam(network.parameters(), lr=config.lr, eps=config.adam_eps)
    buffer = ReplayBuffer(config.buffer_capacity, obs_dim)
    n_step_queue = NStepQueue(config.n_step, config.gamma)
    explore_seq, replay_rng = seed_streams(seed)
    noise = ExplorationNoise(explore_seq, n_actions, _max_episode_steps(env) or 1000)

    returns, lengths, epsilons, losses = [], [], [], []
    solved_episode = solved_step = solved_time = last_eval = None
    eval_time = 0.0
    step = gradient_steps = 0
    interrupted = False
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    start = time.perf_counter()

    def replay():
        nonlocal gradient_steps
        for _ in range(config.gradient_steps):
            # Keras-style inverse-time decay of the learning rate (0 = constant)
            lr = config.lr / (1.0 + config.lr_decay * gradient_steps)
            for group in optimizer.param_groups:
                group["lr"] = lr
            batch = buffer.sample(min(len(buffer), config.batch_size), replay_rng)
            losses.append(replay_step(network, target_network, optimizer, batch, config))
            gradient_steps += 1
            if use_target and gradient_steps % config.target_update_every == 0:
                _update_target(target_network, network, config.tau)

    total = config.max_episodes if config.max_episodes else config.max_steps
    unit = "episode" if config.max_episodes else "step"
    try:
        with progress_bar(total, desc="DQN", enabled=progress, unit=unit) as bar:
            obs, _ = env.reset(seed=seed)
            while len(returns) < max_episodes and step < max_steps:
                episode = len(returns)
                epsilon = epsilon_at(config, episode, step)
                epsilons.append(epsilon)
                noise.new_episode()
                episode_return, episode_length, done = 0.0, 0, False
                while not done and step < max_steps:
                    # ALGO: epsilon-greedy action
                    epsilon = epsilon_at(config, episode, step)
                    coin, random_action = noise.next()
                    if coin < epsilon:
                        action = random_action
                    else:
                        action = network.act(obs)
                    next_obs, reward, terminated, truncated, _ = env.step(action)
                    # ALGO: only a real ending cuts the future; a time limit does not
                    end_of_future = terminated or (truncated and config.truncation_is_terminal)
                    # ALGO: into memory as n-step transitions (n = 1: this step as it is)
                    for transition in n_step_queue.push(
                        obs, action, reward, next_obs, end_of_future, truncated
                    ):
                        buffer.add(*transition)
                    obs = next_obs
                    step += 1
                    episode_return += float(reward)
                    episode_length += 1
                    done = terminated or truncated
                    if (
                        config.train_unit == "step"
                        and step % config.train_every == 0
                        and len(buffer) >= config.learning_starts
                    ):
                        replay()
                    if unit == "step":
                        bar.update(1)
                if not done:
                    break  # the step budget ended mid-episode: not a finished episode
                returns.append(episode_return)
                lengths.append(episode_length)
                if (
                    config.train_unit == "episode"
                    and (episode + 1) % config.train_every == 0
                    and len(buffer) >= config.learning_starts
                ):
                    replay()
                if unit == "episode":
                    bar.update(1)
                # Solved?
                if solved_episode is None and threshold is not None:
                    if config.solved_by == "train_mean":
                        window = returns[-config.solved_window :]
                        is_solved = (
                            len(window) == config.solved_window and np.mean(window) >= threshold
                        )
                    else:
                        is_solved = False
                        if episode_return >= trigger:
                            last_eval, seconds = _greedy_check(
                                network, eval_env, config, episode, threshold
                            )
                            eval_time += seconds
                            is_solved = last_eval.mean() >= threshold
                    if is_solved:
                        solved_episode, solved_step = episode, step
                        solved_time = time.perf_counter() - start
                if callback is not None and callback(episode, returns):
                    break
                if solved_episode is not None and config.stop_when_solved:
                    break
                obs, _ = env.reset()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        wall = time.perf_counter() - start
        torch.set_num_threads(threads)
        if owned:
            env.close()

    return TrainResult(
        returns=np.asarray(returns, dtype=float),
        lengths=np.asarray(lengths, dtype=int),
        epsilons=np.asarray(epsilons, dtype=float),
        losses=np.asarray(losses, dtype=float),
        solved_episode=solved_episode,
        solved_step=solved_step,
        wall_time_s=wall,
        solved_wall_time_s=solved_time,
        steps=step,
        network=network,
        config=config,
        seed=seed,
        interrupted=interrupted,
        eval_returns=last_eval,
        eval_time_s=eval_time,
    )


# ---------------------------------------------------------------------------
# Checkpoints
# ---------------------------------------------------------------------------

_CHECKPOINT_FORMAT = "tutorial_lib.dqn/1"


def save_checkpoint(path, network, config):
    """Save a network's weights and the config that trained it in one file.

    Only tensors, strings and numbers are stored, so :func:`load_checkpoint`
    can read it with ``torch.load(..., weights_only=True)``.

    Args:
        path: file to write.
        network: a :class:`QNetwork`.
        config: the :class:`DQNConfig`.
    """
    if not isinstance(network, QNetwork):
        raise ValueError(f"network must be a QNetwork, got {type(network).__name__}")
    config_dict = dataclasses.asdict(config)
    config_dict["hidden"] = list(config.hidden)
    torch.save(
        {
            "format": _CHECKPOINT_FORMAT,
            "architecture": network.architecture(),
            "config": config_dict,
            "state_dict": network.state_dict(),
        },
        path,
    )


def load_checkpoint(path):
    """Load a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: the file.

    Returns:
        tuple: ``(network, config)``, the :class:`QNetwork` with its weights and
        the :class:`DQNConfig`.

    Raises:
        ValueError: the file is not a readable checkpoint, or its weights do not
            fit the architecture it records.
    """
    try:
        data = torch.load(path, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(f"{path} is not a readable DQN checkpoint: {error}") from error
    if not isinstance(data, dict) or data.get("format") != _CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not a tutorial_lib DQN checkpoint")
    config_dict = dict(data["config"])
    config_dict["hidden"] = tuple(config_dict["hidden"])
    config = DQNConfig(**config_dict)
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
    return network, config
