"""The DQN's hyperparameters and a run's protocol (the chapters "The Deep Q-Network" and "Making DQN reliable").

:class:`DQNConfig` holds the algorithm's hyperparameters; :class:`RunConfig` holds how long a
run trains and when it counts as solved (:data:`DEFAULT_RUN` when a run is given none). Both
are frozen dataclasses, checked when they are made: a bad value raises
:class:`~tutorial_lib.errors.ArgumentError` naming the field and its allowed range. The
recipes built from them (the guide's, the tuned one, one per environment) are in
:mod:`tutorial_lib.dqn_presets`.

No field's meaning depends on another field. Where a number needs a unit, the unit is part of
the value: ``train_every=Steps(4)`` (a gradient step every 4 environment steps) or
``Episodes(1)`` (after every episode, as the guide); ``target_update_every=Steps(100)``,
counted in environment steps as CleanRL and Stable-Baselines3 count it. The exploration
schedule is one object too: :class:`LinearEpsilon` (per environment step) or
:class:`GuideEpsilon` (the guide's, per episode).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from tutorial_lib._validate import check_choice, check_positive_int, check_range
from tutorial_lib.errors import ArgumentError
from tutorial_lib.schedules import linear_schedule, log10_schedule

__all__ = [
    "ACTIVATION_NAMES",
    "DEFAULT_RUN",
    "DQNConfig",
    "Episodes",
    "GuideEpsilon",
    "LinearEpsilon",
    "RunConfig",
    "Steps",
    "config_differences",
    "config_from_dict",
    "config_to_dict",
]

#: Activation names a :class:`DQNConfig` accepts (``"linear"`` means none).
ACTIVATION_NAMES = ("tanh", "relu", "sigmoid", "elu", "linear")

_LOSSES = ("mse", "huber")
_SOLVED_BY = ("train_mean", "greedy_eval")


# ---------------------------------------------------------------------------
# Periods and schedules: a number with its unit
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Steps:
    """Every ``n`` environment steps: due after steps ``n, 2n, 3n, ...`` of the run."""

    n: int

    def __post_init__(self):
        check_positive_int("Steps(n)", self.n)

    def due(self, step, episode=None, episode_ended=False):
        """Whether the period is over after environment step ``step`` (1-based) of the run."""
        return step % self.n == 0


@dataclass(frozen=True)
class Episodes:
    """Every ``n`` episodes: due at the end of episodes ``n, 2n, ...`` of the run."""

    n: int

    def __post_init__(self):
        check_positive_int("Episodes(n)", self.n)

    def due(self, step, episode=None, episode_ended=False):
        """Whether the period is over after a step of episode ``episode`` (0-based) that
        ``episode_ended`` or not."""
        if episode is None:
            raise ArgumentError("Episodes(n).due needs the episode (0-based) and episode_ended")
        return episode_ended and (episode + 1) % self.n == 0


@dataclass(frozen=True)
class LinearEpsilon:
    """Epsilon falling linearly from ``start`` to ``end`` over ``steps`` environment steps."""

    start: float = 1.0
    end: float = 0.05
    steps: int = 10_000

    def __post_init__(self):
        check_range("LinearEpsilon.start", self.start, 0.0, 1.0)
        check_range("LinearEpsilon.end", self.end, 0.0, self.start)
        check_positive_int("LinearEpsilon.steps", self.steps)

    def __call__(self, episode, step):
        """Epsilon at environment step ``step`` of the run (the episode does not matter)."""
        return linear_schedule(step, self.start, self.end, self.steps)


@dataclass(frozen=True)
class GuideEpsilon:
    """The guide's epsilon per episode: ``max(end, min(start, 1 - log10((e + 1) * decay)))``."""

    start: float = 1.0
    end: float = 0.01
    decay: float = 0.995

    def __post_init__(self):
        check_range("GuideEpsilon.start", self.start, 0.0, 1.0)
        check_range("GuideEpsilon.end", self.end, 0.0, self.start)
        check_range("GuideEpsilon.decay", self.decay, 0.0, math.inf, low_open=True)

    def __call__(self, episode, step):
        """Epsilon in episode ``episode`` (0-based) of the run (the step does not matter)."""
        return log10_schedule(episode, self.start, self.end, self.decay)


_PERIODS = {"Steps": Steps, "Episodes": Episodes}
_EPSILONS = {"LinearEpsilon": LinearEpsilon, "GuideEpsilon": GuideEpsilon}


def _check_kind(name, value, kinds, hint):
    if not isinstance(value, kinds):
        allowed = " or ".join(kind.__name__ for kind in kinds)
        raise ArgumentError(f"{name} must be {allowed} ({hint}), got {value!r}")
    return value


# ---------------------------------------------------------------------------
# The algorithm's hyperparameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class DQNConfig:
    """The hyperparameters of the DQN algorithm, checked when the config is made.

    Attributes:
        hidden: sizes of the hidden layers.
        activation: hidden activation, one of :data:`ACTIVATION_NAMES`.
        output_activation: activation of the output layer, ``None`` (or
            ``"linear"``) for a linear output.
        loss: ``"mse"`` or ``"huber"`` (smooth L1 with delta 1).
        lr: Adam learning rate.
        lr_decay: Keras-style inverse-time decay: the k-th optimiser step uses
            ``lr / (1 + lr_decay * k)``; 0 keeps ``lr`` fixed.
        gamma: discount factor in [0, 1].
        batch_size: transitions per gradient step (fewer while the memory holds
            fewer, as in the guide).
        buffer_capacity: replay memory size, in transitions.
        endings_per_batch: transitions of each batch drawn from the endings (the
            transitions where an episode really ended, also kept in a memory of their
            own; :func:`~tutorial_lib.replay.sample_with_endings`); 0: plain uniform replay.
        learning_starts: transitions in memory before the first gradient step.
        train_every: when a gradient step is due: ``Steps(n)``, every ``n``
            environment steps, or ``Episodes(n)``, after every ``n``-th episode
            (the guide: ``Episodes(1)``).
        target_update_every: ``Steps(n)``: copy the online network into the
            target network every ``n`` environment steps; ``None``: no target
            network (the online network gives the targets).
        double_dqn: pick the next action with the online network, value it with
            the target network.
        n_step: rewards summed into each stored transition before its target
            bootstraps, with ``gamma ** n_step`` (see
            :class:`~tutorial_lib.replay.NStepQueue`); 1 is the one-step target
            of the guide and of plain DQN.
        max_grad_norm: clip the gradient norm to this; ``None`` for no clipping.
        epsilon: the exploration schedule, :class:`LinearEpsilon` (per
            environment step) or :class:`GuideEpsilon` (the guide's, per episode).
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
    endings_per_batch: int = 0
    learning_starts: int = 1
    train_every: Steps | Episodes = Steps(1)
    target_update_every: Steps | None = None
    double_dqn: bool = False
    n_step: int = 1
    max_grad_norm: float | None = None
    epsilon: LinearEpsilon | GuideEpsilon = LinearEpsilon()
    truncation_is_terminal: bool = False

    def __post_init__(self):
        object.__setattr__(self, "hidden", tuple(self.hidden))
        check_architecture(self.hidden, self.activation, self.output_activation)
        check_choice("loss", self.loss, _LOSSES)
        check_range("lr", self.lr, 0.0, math.inf, low_open=True, high_open=True)
        check_range("lr_decay", self.lr_decay, 0.0, math.inf, high_open=True)
        check_range("gamma", self.gamma, 0.0, 1.0)
        check_positive_int("buffer_capacity", self.buffer_capacity)
        check_positive_int("batch_size", self.batch_size)
        _check_at_most("batch_size", self.batch_size, "buffer_capacity", self.buffer_capacity)
        check_positive_int("endings_per_batch", self.endings_per_batch, minimum=0)
        limit = self.batch_size - 1
        _check_at_most("endings_per_batch", self.endings_per_batch, "batch_size - 1", limit)
        check_positive_int("learning_starts", self.learning_starts)
        _check_at_most(
            "learning_starts", self.learning_starts, "buffer_capacity", self.buffer_capacity
        )
        hint = "Steps(4): every 4 environment steps; Episodes(1): after every episode"
        _check_kind("train_every", self.train_every, (Steps, Episodes), hint)
        if self.target_update_every is not None:
            hint = "Steps(n): every n environment steps, or None for no target network"
            _check_kind("target_update_every", self.target_update_every, (Steps,), hint)
        check_positive_int("n_step", self.n_step)
        if self.max_grad_norm is not None:
            check_range("max_grad_norm", self.max_grad_norm, 0.0, math.inf, low_open=True)
        hint = "LinearEpsilon(end=0.05, steps=10_000), or the guide's GuideEpsilon()"
        _check_kind("epsilon", self.epsilon, (LinearEpsilon, GuideEpsilon), hint)

    def replace(self, **changes) -> DQNConfig:
        """A copy with some fields changed (checked again)."""
        return _replace(self, changes)


# ---------------------------------------------------------------------------
# A run's protocol
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RunConfig:
    """How long a run trains and when it counts as solved: the protocol, not the algorithm.

    Attributes:
        env_id: Gymnasium id the run is for (``None`` for any env).
        max_episodes: budget in episodes (``None`` for no episode limit).
        max_steps: budget in environment steps (``None`` for no step limit).
        solved_threshold: return that counts as solving; ``None`` takes the
            environment's ``reward_threshold`` (if it has none, never solved).
        solved_by: ``"train_mean"`` (the book's rule,
            :func:`~tutorial_lib.gym_setup.solved_at`, on the training returns:
            the mean of the last ``solved_window`` reaches the threshold) or
            ``"greedy_eval"`` (the greedy mean of ``eval_episodes`` fresh
            episodes, tried after each training episode whose return reaches
            ``eval_trigger``).
        solved_window: episodes in the training mean.
        eval_episodes: episodes of the greedy evaluation.
        eval_trigger: the training return from which ``"greedy_eval"`` tries its
            evaluation (``None``: the solved threshold itself).
        stop_when_solved: end training at the first solve.
        greedy_every: every this many steps (at the end of the first episode past each
            multiple), also record the greedy mean of ``eval_episodes`` fresh episodes, whatever
            the solved rule: the run's greedy score along training
            (:attr:`~tutorial_lib.dqn_run.TrainResult.greedy_means`); ``None``: no record.
        give_up_after: end a run that has not solved within this many environment steps,
            at the end of the episode that passes them (``None``: a run trains its whole
            budget, solved or not).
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
    greedy_every: int | None = None
    give_up_after: int | None = None

    def __post_init__(self):
        if self.max_episodes is None and self.max_steps is None:
            raise ArgumentError("max_episodes and max_steps cannot both be None (no budget)")
        if self.max_episodes is not None:
            check_positive_int("max_episodes", self.max_episodes)
        if self.max_steps is not None:
            check_positive_int("max_steps", self.max_steps)
        if self.solved_threshold is not None:
            check_range("solved_threshold", self.solved_threshold, -math.inf, math.inf)
        check_choice("solved_by", self.solved_by, _SOLVED_BY)
        check_positive_int("solved_window", self.solved_window)
        check_positive_int("eval_episodes", self.eval_episodes)
        if self.eval_trigger is not None:
            check_range("eval_trigger", self.eval_trigger, -math.inf, math.inf)
        if self.greedy_every is not None:
            check_positive_int("greedy_every", self.greedy_every)
        if self.give_up_after is not None:
            check_positive_int("give_up_after", self.give_up_after)

    def threshold(self, spec):
        """The return that counts as solving on an env with this Gymnasium ``spec``:
        ``solved_threshold``, else the spec's ``reward_threshold``; ``None``: never solved."""
        if self.solved_threshold is not None:
            return float(self.solved_threshold)
        if spec is None or spec.reward_threshold is None:
            return None
        return float(spec.reward_threshold)

    def replace(self, **changes) -> RunConfig:
        """A copy with some fields changed (checked again)."""
        return _replace(self, changes)


def check_architecture(hidden, activation, output_activation):
    """Raise ``ArgumentError`` unless these describe a network: positive hidden sizes and
    activations of :data:`ACTIVATION_NAMES` (the output's may be ``None``)."""
    for size in hidden:
        check_positive_int("hidden", size)
    check_choice("activation", activation, ACTIVATION_NAMES)
    if output_activation is not None:
        check_choice("output_activation", output_activation, ACTIVATION_NAMES)


def check_configs(config, run):
    """The :class:`RunConfig` to use (:data:`DEFAULT_RUN` for ``None``), after checking that
    ``config`` is a :class:`DQNConfig` and ``run`` a :class:`RunConfig`."""
    if not isinstance(config, DQNConfig):
        raise ArgumentError(f"config must be a DQNConfig, got {type(config).__name__}")
    run = DEFAULT_RUN if run is None else run
    if not isinstance(run, RunConfig):
        raise ArgumentError(f"run must be a RunConfig or None, got {type(run).__name__}")
    return run


def _replace(config, changes):
    names = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(changes) - names)
    if unknown:
        other = RunConfig if isinstance(config, DQNConfig) else DQNConfig
        hint = [n for n in unknown if n in {f.name for f in dataclasses.fields(other)}]
        where = f" ({', '.join(hint)} belongs to {other.__name__})" if hint else ""
        raise ArgumentError(
            f"{type(config).__name__} has no field {', '.join(unknown)}{where}; "
            f"its fields are {sorted(names)}"
        )
    return dataclasses.replace(config, **changes)


def _check_at_most(name, value, limit_name, limit):
    if value > limit:
        raise ArgumentError(f"{name} must be <= {limit_name} ({limit}), got {value}")


# ---------------------------------------------------------------------------
# Plain dicts of a config, for checkpoints (numbers, strings and lists only)
# ---------------------------------------------------------------------------


def config_to_dict(config):
    """A :class:`DQNConfig` or :class:`RunConfig` as a dict of numbers, strings and lists."""
    data = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if isinstance(value, (Steps, Episodes, LinearEpsilon, GuideEpsilon)):
            value = {"kind": type(value).__name__, **dataclasses.asdict(value)}
        elif isinstance(value, tuple):
            value = list(value)
        data[f.name] = value
    return data


def config_differences(old, new):
    """The settings in which two configs of one kind (both :class:`DQNConfig` or both
    :class:`RunConfig`) differ, in field order: ``{name: (old's value, new's value)}``."""
    return {
        f.name: (getattr(old, f.name), getattr(new, f.name))
        for f in dataclasses.fields(old)
        if getattr(old, f.name) != getattr(new, f.name)
    }


def config_from_dict(kind, data):
    """The config of :func:`config_to_dict`'s dict; ``kind`` is DQNConfig or RunConfig."""
    data = dict(data)
    if kind is DQNConfig:
        data["hidden"] = tuple(data["hidden"])
        for name, kinds in (
            ("train_every", _PERIODS),
            ("target_update_every", _PERIODS),
            ("epsilon", _EPSILONS),
        ):
            value = data.get(name)
            if isinstance(value, dict):
                fields = {k: v for k, v in value.items() if k != "kind"}
                data[name] = kinds[value["kind"]](**fields)
    return kind(**data)


#: The protocol of a run given no ``run``, for any environment: a budget of 50 000 steps,
#: solved when the mean training return of 100 episodes reaches the environment's
#: ``reward_threshold`` (recorded, never solved if it has none), no early stop: the
#: network a run returns is the one at the end of its budget.
DEFAULT_RUN = RunConfig(
    env_id=None, max_episodes=None, max_steps=50_000, solved_by="train_mean",
    stop_when_solved=False,
)  # fmt: skip
