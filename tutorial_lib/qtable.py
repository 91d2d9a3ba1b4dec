"""Q-tables (the chapter "Q-tables").

A Q-table stores one number per (state, action) pair. CartPole's state is four
real numbers, so the table needs a :class:`~tutorial_lib.discretize.Discretizer`
that cuts each observation into bins first (in :mod:`tutorial_lib.discretize`,
re-exported here). With a good choice of bins (mostly the pole's
angle and angular velocity), exploration and learning-rate schedules, plain
tabular Q-learning solves CartPole-v1 in under two hundred episodes on most
seeds: :func:`train_q_learning` (``benchmarks/bench_tabular.py`` measures it).

The schedules are in :mod:`tutorial_lib.schedules` (re-exported here). Why the
update moves towards ``r + gamma * max Q(s', .)`` is the subject of the next chapter, "The Bellman update"
(:func:`tutorial_lib.bellman.bellman_target`); a test checks that the training
loop's update agrees with it. A trained table is saved and read back with
:func:`save_checkpoint` and :func:`load_checkpoint`.
"""

import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from tutorial_lib._progress import progress_bar
from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.discretize import Discretizer, cartpole_discretizer  # re-exported
from tutorial_lib.errors import ArgumentError, CheckpointError
from tutorial_lib.gym_setup import SOLVED_WINDOW, env_name, evaluate_policy, solved_at
from tutorial_lib.schedules import (  # re-exported: the schedules of this chapter
    SCHEDULES,
    exponential_schedule,
    linear_schedule,
    log10_schedule,
)

__all__ = [
    "CHAN_CONFIG",
    "CHECKPOINT_FORMAT",
    "SCHEDULES",
    "TUNED_CONFIG",
    "Discretizer",
    "GreedyTablePolicy",
    "QLearningResult",
    "TabularConfig",
    "cartpole_discretizer",
    "check_fits",
    "epsilon_greedy",
    "evaluate_greedy",
    "exponential_schedule",
    "greedy_policy",
    "linear_schedule",
    "load_checkpoint",
    "log10_schedule",
    "save_checkpoint",
    "solved_at",
    "train_q_learning",
]

# --------------------------------------------------------------------------
# Exploration
# --------------------------------------------------------------------------


def epsilon_greedy(q_values, epsilon, rng):
    """Pick an action: random with probability ``epsilon``, else the best one.

    Ties between best actions are broken at random with ``rng``, so an
    untrained all-zero row does not always pick action 0.

    Args:
        q_values: 1-D array of the Q-values of one state, one per action.
        epsilon: exploration probability in [0, 1].
        rng: a ``numpy.random.Generator`` (the only source of randomness).

    Returns:
        int, the chosen action.

    Raises:
        ValueError: if ``epsilon`` is outside [0, 1] or ``q_values`` is not a
            non-empty 1-D array.
        TypeError: if ``rng`` is not a ``numpy.random.Generator``.
    """
    epsilon = check_range("epsilon", epsilon, 0.0, 1.0)
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    q = np.asarray(q_values, dtype=float)
    if q.ndim != 1 or q.size == 0:
        raise ArgumentError(f"q_values must be a non-empty 1-D array, got shape {q.shape}")
    if rng.random() < epsilon:
        return int(rng.integers(q.size))
    best = np.flatnonzero(q == q.max())
    if best.size == 1:
        return int(best[0])
    return int(best[rng.integers(best.size)])


# --------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class TabularConfig:
    """Hyperparameters of tabular Q-learning on CartPole.

    Both exploration ``epsilon`` and learning rate ``alpha`` follow
    :func:`log10_schedule` with their own start, floor and decay.

    Attributes:
        bins: bins for (x, x_dot, theta, theta_dot), see :func:`cartpole_discretizer`.
        gamma: discount factor in [0, 1].
        epsilon_start: exploration cap.
        epsilon_floor: smallest exploration.
        epsilon_decay: ``decay`` of the epsilon schedule.
        alpha_start: learning-rate cap.
        alpha_floor: smallest learning rate.
        alpha_decay: ``decay`` of the learning-rate schedule.
    """

    bins: tuple = (1, 1, 6, 3)
    gamma: float = 0.99
    epsilon_start: float = 1.0
    epsilon_floor: float = 0.01
    epsilon_decay: float = 1 / 10
    alpha_start: float = 0.5
    alpha_floor: float = 0.1
    alpha_decay: float = 1 / 10

    def epsilon(self, episode):
        """Exploration probability for an episode (0-based)."""
        return log10_schedule(episode, self.epsilon_start, self.epsilon_floor, self.epsilon_decay)

    def alpha(self, episode):
        """Learning rate for an episode (0-based)."""
        return log10_schedule(episode, self.alpha_start, self.alpha_floor, self.alpha_decay)


#: M. Chan's widely copied recipe (see the book's references): buckets
#: (1, 1, 6, 3), epsilon and alpha on ``1 - log10((e + 1) / 25)`` with floors
#: 0.01 and 0.1 and alpha capped at 0.5.
CHAN_CONFIG = TabularConfig(
    bins=(1, 1, 6, 3),
    gamma=0.99,
    epsilon_start=1.0,
    epsilon_floor=0.01,
    epsilon_decay=1 / 25,
    alpha_start=0.5,
    alpha_floor=0.1,
    alpha_decay=1 / 25,
)

#: The tuned recipe this book uses by default.
TUNED_CONFIG = TabularConfig()


@dataclass
class QLearningResult:
    """What :func:`train_q_learning` returns.

    Attributes:
        q_table: array of shape ``(n_states, n_actions)``.
        discretizer: the :class:`Discretizer` that maps observations to rows.
        returns: total reward of every training episode.
        lengths: steps of every training episode.
        epsilons: exploration probability used in every episode.
        alphas: learning rate used in every episode.
        solved_episode: number of episodes after which the mean return of the
            last 100 first reached the environment's reward threshold, or
            ``None`` if it never did.
        reward_threshold: the threshold used (``env.spec.reward_threshold``).
        env_steps: total environment steps taken.
        wall_time_s: training time in seconds.
        config: the :class:`TabularConfig` trained with.
    """

    q_table: np.ndarray
    discretizer: Discretizer
    returns: np.ndarray
    lengths: np.ndarray
    epsilons: np.ndarray
    alphas: np.ndarray
    solved_episode: int | None
    reward_threshold: float | None
    env_steps: int
    wall_time_s: float
    config: TabularConfig = field(default=None)

    @property
    def solved(self):
        """True if the agent reached the threshold."""
        return self.solved_episode is not None


def train_q_learning(
    env,
    discretizer=None,
    *,
    config=TUNED_CONFIG,
    episodes=600,
    seed=0,
    stop_when_solved=True,
    progress=True,
):
    """Tabular Q-learning on a discrete-action Gymnasium environment.

    Each step picks an action with :func:`epsilon_greedy` (ties broken at
    random), observes the transition and moves the visited Q-value toward the
    Bellman target ("The Bellman update"): ``Q[s, a] += alpha * (r + gamma * max Q[s'] -
    Q[s, a])``, with the bootstrap cut only when the episode *terminated* (a
    time-limit truncation keeps it). Epsilon and alpha are fixed within an
    episode and follow ``config``'s schedules across episodes.

    Args:
        env: a Gymnasium environment with a ``Discrete`` action space and a
            flat ``Box`` observation, e.g. ``gymnasium.make("CartPole-v1")``.
        discretizer: a :class:`Discretizer`; ``None`` uses
            :func:`cartpole_discretizer` with ``config.bins``.
        config: a :class:`TabularConfig` (``TUNED_CONFIG`` or ``CHAN_CONFIG``).
        episodes: maximum number of training episodes, ``>= 1``.
        seed: seeds the environment's first reset and the exploration generator.
        stop_when_solved: stop as soon as the run is solved by the book's rule
            (:func:`~tutorial_lib.gym_setup.solved_at`: the mean of the last 100
            returns reaches ``env.spec.reward_threshold``).
        progress: show a tqdm progress bar.

    Returns:
        a :class:`QLearningResult`.

    Raises:
        ValueError: if the action space is not discrete or the observation
            does not match the discretiser.
    """
    discretizer = _check_training_args(env, discretizer, config, episodes)
    threshold = env.spec.reward_threshold if env.spec is not None else None
    q_table = np.zeros((discretizer.n_states, int(env.action_space.n)))
    rng = np.random.default_rng(seed)
    log = _TrainingLog(threshold)

    with progress_bar(episodes, "Q-learning", progress, stopped_early=log.why_stopped) as bar:
        obs, _ = env.reset(seed=seed)
        for episode in range(episodes):
            if episode > 0:
                obs, _ = env.reset()
            epsilon, alpha = config.epsilon(episode), config.alpha(episode)
            state = discretizer.index(obs)
            total, steps, done = 0.0, 0, False
            while not done:
                # ALGO: an epsilon-greedy action, one environment step
                action = epsilon_greedy(q_table[state], epsilon, rng)
                obs, reward, terminated, truncated, _ = env.step(action)
                next_state = discretizer.index(obs)
                # ALGO: the Bellman target (next chapter), no bootstrap past a real termination
                target = reward if terminated else reward + config.gamma * q_table[next_state].max()
                # ALGO: move Q(s, a) a fraction alpha of the way towards it
                q_table[state, action] += alpha * (target - q_table[state, action])
                state = next_state
                total += reward
                steps += 1
                done = terminated or truncated
            bar.update(1)
            if log.end_episode(total, steps, epsilon, alpha) and stop_when_solved:
                break
    return log.result(q_table, discretizer, config)


def _check_training_args(env, discretizer, config, episodes):
    """The discretiser to train with, after checking everything :func:`train_q_learning` takes."""
    check_positive_int("episodes", episodes)
    if not isinstance(env.action_space, gym.spaces.Discrete):
        raise ArgumentError(
            f"env.action_space must be gymnasium.spaces.Discrete, got {env.action_space}"
        )
    if discretizer is None:
        discretizer = cartpole_discretizer(config.bins)
    obs_shape = env.observation_space.shape
    if obs_shape != (discretizer.n_dims,):
        raise ArgumentError(
            f"env observations have shape {obs_shape}, the discretizer expects "
            f"({discretizer.n_dims},)"
        )
    check_range("gamma", config.gamma, 0.0, 1.0)
    # The learning rate must stay in (0, 1]: a zero floor would stop learning for good.
    check_range("config.alpha_floor", config.alpha_floor, 0.0, 1.0, low_open=True)
    check_range("config.alpha_start", config.alpha_start, config.alpha_floor, 1.0)
    check_range("config.epsilon_start", config.epsilon_start, 0.0, 1.0)
    check_range("config.epsilon_floor", config.epsilon_floor, 0.0, config.epsilon_start)
    return discretizer


class _TrainingLog:
    """What :func:`train_q_learning` records of each episode, and when the run was solved."""

    def __init__(self, threshold):
        self.threshold = threshold
        self.returns, self.lengths, self.epsilons, self.alphas = [], [], [], []
        self.solved_episode = None
        self.start = time.perf_counter()

    def end_episode(self, total, steps, epsilon, alpha):
        """Record a finished episode; True if the run is solved now (for the first time)."""
        self.returns.append(total)
        self.lengths.append(steps)
        self.epsilons.append(epsilon)
        self.alphas.append(alpha)
        if self.solved_episode is not None or self.threshold is None:
            return False
        if solved_at(self.returns[-SOLVED_WINDOW:], self.threshold) is None:
            return False
        self.solved_episode = len(self.returns)
        return True

    def why_stopped(self):
        """What the progress bar says of a run that ended before its last episode."""
        if self.solved_episode is not None:
            return f"solved at episode {self.solved_episode}"
        return None

    def result(self, q_table, discretizer, config):
        return QLearningResult(
            q_table=q_table,
            discretizer=discretizer,
            returns=np.asarray(self.returns),
            lengths=np.asarray(self.lengths, dtype=int),
            epsilons=np.asarray(self.epsilons),
            alphas=np.asarray(self.alphas),
            solved_episode=self.solved_episode,
            reward_threshold=self.threshold,
            env_steps=int(sum(self.lengths)),
            wall_time_s=time.perf_counter() - self.start,
            config=config,
        )


class GreedyTablePolicy:
    """The greedy policy of a Q-table: ``observation -> argmax_a Q[index(obs), a]``.

    Ties go to the lowest action, so the policy is deterministic. ``check_fits(env)`` says,
    before the first step, whether the table fits ``env`` (:func:`check_fits`).
    """

    def __init__(self, q_table, discretizer):
        self.q_table, self.discretizer = np.asarray(q_table), discretizer

    def __call__(self, observation):
        return int(np.argmax(self.q_table[self.discretizer.index(observation)]))

    def check_fits(self, env):
        """Raise ``ArgumentError`` unless the table fits ``env``."""
        check_fits(env, self.q_table, self.discretizer)


def greedy_policy(q_table, discretizer):
    """The greedy policy of a Q-table (a :class:`GreedyTablePolicy`).

    Args:
        q_table: array of shape ``(n_states, n_actions)``.
        discretizer: the :class:`Discretizer` the table was trained with.

    Returns:
        a function of one observation returning an int action.
    """
    q = np.asarray(q_table)
    if q.ndim != 2 or q.shape[0] != discretizer.n_states:
        raise ArgumentError(
            f"q_table must have shape ({discretizer.n_states}, n_actions), got {q.shape}"
        )
    return GreedyTablePolicy(q, discretizer)


def evaluate_greedy(env, q_table, discretizer, episodes=20, seed=0):
    """Returns of the greedy policy (no exploration, no learning).

    The episodes follow the book's one seeding rule
    (:func:`~tutorial_lib.gym_setup.evaluate_policy`): episode ``i`` starts from
    ``env.reset(seed=seed + i)``.

    Args:
        env: the environment, e.g. ``gymnasium.make("CartPole-v1")``.
        q_table: array of shape ``(n_states, n_actions)``.
        discretizer: the :class:`Discretizer` the table was trained with.
        episodes: number of evaluation episodes, ``>= 1``.
        seed: seed of the first episode.

    Returns:
        numpy array of ``episodes`` total rewards.

    Raises:
        ValueError: if the table does not fit the discretiser, or the discretiser and the
            table do not fit ``env`` (its observation size and number of actions).
    """
    # the greedy policy's check_fits is asked before the first step (evaluate_policy)
    return evaluate_policy(greedy_policy(q_table, discretizer), env, episodes, seed)


def check_fits(env, q_table, discretizer):
    """Raise ``ArgumentError`` unless ``q_table`` and ``discretizer`` fit ``env``: the
    discretiser takes its observations and the table has a column per action."""
    q_table = np.asarray(q_table)
    n_actions = getattr(env.action_space, "n", None)
    obs_shape = env.observation_space.shape
    if obs_shape != (discretizer.n_dims,) or q_table.ndim != 2 or q_table.shape[1] != n_actions:
        raise ArgumentError(
            f"the Q-table takes observations of shape ({discretizer.n_dims},) and has "
            f"{q_table.shape[-1]} actions, but {env_name(env)} has observations of shape {obs_shape} "
            f"and action space {env.action_space}"
        )


# --------------------------------------------------------------------------
# Checkpoints: a trained table in one .npz file
# --------------------------------------------------------------------------

#: The format tag of a Q-table checkpoint.
CHECKPOINT_FORMAT = "tutorial_lib.qtable/1"
_CHECKPOINT_KEYS = ("format", "env_id", "q_table", "low", "high", "bins")


def save_checkpoint(path, q_table, discretizer, env_id):
    """Save a Q-table, its discretiser and the id of its environment in one ``.npz`` file.

    Args:
        path: the file to write (``numpy.savez`` adds ``.npz`` if it is missing).
        q_table: array of shape ``(n_states, n_actions)``.
        discretizer: the :class:`Discretizer` the table was trained with.
        env_id: the Gymnasium id it was trained on.
    """
    q_table = np.asarray(q_table, dtype=float)
    if q_table.ndim != 2 or q_table.shape[0] != discretizer.n_states:
        raise ArgumentError(
            f"q_table must have shape ({discretizer.n_states}, n_actions), got {q_table.shape}"
        )
    np.savez(
        path,
        format=CHECKPOINT_FORMAT,
        env_id=str(env_id),
        q_table=q_table,
        low=discretizer.low,
        high=discretizer.high,
        bins=np.asarray(discretizer.bins),
    )


def load_checkpoint(path):
    """Read a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: the file.

    Returns:
        tuple: ``(q_table, discretizer, env_id)``.

    Raises:
        FileNotFoundError: there is no such file.
        CheckpointError: the file is not a readable Q-table checkpoint of this format, lacks
            a part, or its table does not fit its discretiser.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            found = {key: data[key] for key in data.files}
    except FileNotFoundError:
        raise
    except Exception as error:
        raise CheckpointError(f"{path} is not a readable Q-table checkpoint: {error}") from None
    if str(found.get("format")) != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path} is not a Q-table checkpoint of format {CHECKPOINT_FORMAT!r} "
            f"(found {None if found.get('format') is None else str(found['format'])!r})"
        )
    missing = [key for key in _CHECKPOINT_KEYS if key not in found]
    if missing:
        raise CheckpointError(f"{path} is a Q-table checkpoint without {', '.join(missing)}")
    try:
        discretizer = Discretizer(found["low"], found["high"], found["bins"].tolist())
    except ValueError as error:
        raise CheckpointError(f"{path} holds a bad discretiser: {error}") from None
    q_table = found["q_table"]
    if q_table.ndim != 2 or q_table.shape[0] != discretizer.n_states:
        raise CheckpointError(
            f"{path}: its Q-table has shape {q_table.shape}, but its discretizer has "
            f"{discretizer.n_states} states"
        )
    return q_table, discretizer, str(found["env_id"])
