"""Q-tables (Chapter 2 of the book).

A Q-table stores one number per (state, action) pair. CartPole's state is four
real numbers, so the table needs a :class:`Discretizer` that cuts each
observation into bins first. With a good choice of bins (mostly the pole's
angle and angular velocity), exploration and learning-rate schedules, plain
tabular Q-learning solves CartPole-v1 in under two hundred episodes on most
seeds: :func:`train_q_learning` (``benchmarks/bench_tabular.py`` measures it).

The update rule itself, :func:`tutorial_lib.bellman.bellman_target` and
:func:`tutorial_lib.bellman.q_update`, is the subject of Chapter 3. The
training loop writes the same arithmetic out on Python floats, because it runs
once per environment step; a test checks that it agrees with those functions.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tutorial_lib._progress import progress_bar
from tutorial_lib._validate import check_positive_int, check_range

# --------------------------------------------------------------------------
# Discretisation
# --------------------------------------------------------------------------


class Discretizer:
    """Cut a continuous observation into equal-width bins and number the cells.

    Each dimension ``i`` is split into ``bins[i]`` equal bins between
    ``low[i]`` and ``high[i]``. Values outside the range fall into the first or
    last bin (they are clipped), so every observation has a cell. The cells
    are numbered in C order (the last dimension changes fastest), giving one
    row of the Q-table per cell.

    Args:
        low: lower edge of the binned range, one value per dimension.
        high: upper edge, one value per dimension, each ``> low``.
        bins: number of bins per dimension, each an integer ``>= 1``. One bin
            means the dimension is ignored.

    Raises:
        ValueError: if the lengths differ, a bin count is below 1 or a ``low``
            is not below its ``high``.

    Example:
        >>> d = Discretizer(low=[-1.0], high=[1.0], bins=[4])
        >>> d.index([0.1]), d.index([5.0])
        (2, 3)
    """

    def __init__(self, low, high, bins):
        low = np.asarray(low, dtype=float).reshape(-1)
        high = np.asarray(high, dtype=float).reshape(-1)
        bins_list = list(np.atleast_1d(bins))
        if not (len(low) == len(high) == len(bins_list)):
            raise ValueError(
                f"low, high and bins must have the same length, got "
                f"{len(low)}, {len(high)} and {len(bins_list)}"
            )
        self.bins = tuple(
            check_positive_int(f"bins[{i}]", int(b) if float(b) == int(b) else b)
            for i, b in enumerate(bins_list)
        )
        for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"low[{i}] must be finite and < high[{i}], got {lo} and {hi}")
        self.low = low
        self.high = high
        self._scale = np.asarray(self.bins, dtype=float) / (high - low)
        self._last = np.asarray(self.bins, dtype=np.int64) - 1
        # Strides turn per-dimension bin numbers into one flat row number.
        self._strides = np.array(
            [int(np.prod(self.bins[i + 1 :])) for i in range(len(self.bins))], dtype=np.int64
        )
        # One tuple per dimension with more than one bin (a 1-bin dimension adds 0).
        self._plan = [
            (i, float(low[i]), float(self._scale[i]), int(self._last[i]), int(self._strides[i]))
            for i in range(len(self.bins))
            if self.bins[i] > 1
        ]

    @property
    def n_dims(self):
        """Number of observation dimensions."""
        return len(self.bins)

    @property
    def n_states(self):
        """Number of cells, i.e. rows of the Q-table (the product of the bins)."""
        return int(np.prod(self.bins))

    @property
    def edges(self):
        """List of the bin edges of every dimension (``bins[i] + 1`` values each)."""
        return [
            np.linspace(lo, hi, b + 1)
            for lo, hi, b in zip(self.low, self.high, self.bins, strict=True)
        ]

    def bin_indices(self, observation):
        """Bin number of each dimension of one observation.

        Args:
            observation: array of shape ``(n_dims,)``.

        Returns:
            numpy int array of shape ``(n_dims,)``, entry ``i`` in ``[0, bins[i])``.

        Raises:
            ValueError: if the observation's shape is not ``(n_dims,)``.
        """
        obs = np.asarray(observation, dtype=float)
        if obs.shape != (self.n_dims,):
            raise ValueError(f"observation must have shape ({self.n_dims},), got shape {obs.shape}")
        # Bin k covers [low + k*width, low + (k+1)*width); floor, then clip to the edge bins.
        idx = np.floor((obs - self.low) * self._scale).astype(np.int64)
        return np.clip(idx, 0, self._last)

    def index(self, observation):
        """Row of the Q-table for one observation.

        Args:
            observation: array of shape ``(n_dims,)``.

        Returns:
            int in ``[0, n_states)``.

        Raises:
            ValueError: if the observation's shape is not ``(n_dims,)``.
        """
        obs = np.asarray(observation, dtype=float)
        if obs.shape != (self.n_dims,):
            raise ValueError(f"observation must have shape ({self.n_dims},), got shape {obs.shape}")
        return self._index_of_list(obs.tolist())

    def _index_of_list(self, values):
        # The same arithmetic as bin_indices, in plain Python floats: the
        # training loop calls this once per step, where numpy's per-call
        # overhead on a 4-vector would cost more than the physics.
        row = 0
        for i, low, scale, last, stride in self._plan:
            b = int((values[i] - low) * scale)  # int() truncates; the clip below fixes negatives
            if b < 0:
                b = 0
            elif b > last:
                b = last
            row += b * stride
        return row

    def unravel(self, index):
        """Per-dimension bin numbers of a table row (inverse of :meth:`index`).

        Args:
            index: int in ``[0, n_states)``.

        Returns:
            tuple of ints, one bin number per dimension.
        """
        index = int(index)
        if not 0 <= index < self.n_states:
            raise ValueError(f"index must be in [0, {self.n_states - 1}], got {index}")
        return tuple(int(i) for i in np.unravel_index(index, self.bins))

    def centres(self, index):
        """Centre of the cell of a table row, in observation units.

        Args:
            index: int in ``[0, n_states)``.

        Returns:
            numpy array of shape ``(n_dims,)``: the middle of each dimension's bin.
        """
        bins = np.asarray(self.unravel(index), dtype=float)
        return self.low + (bins + 0.5) / self._scale

    def __repr__(self):
        return (
            f"Discretizer(low={self.low.tolist()}, high={self.high.tolist()}, "
            f"bins={list(self.bins)})"
        )


#: Degrees to radians, for the CartPole ranges below.
_DEG = math.pi / 180.0


def cartpole_discretizer(bins=(1, 1, 6, 12)):
    """A discretiser on CartPole's observation ranges that matter.

    The ranges are those the pole really visits before an episode ends:
    cart position +-2.4 (the termination bound), cart velocity +-0.5,
    pole angle +-12 degrees (the termination bound) and pole angular velocity
    +-50 degrees/s. Values outside fall into the edge bins.

    Args:
        bins: bins for (x, x_dot, theta, theta_dot). The default (1, 1, 6, 12)
            ignores the cart and cuts the angle 6 ways and the angular
            velocity 12 ways: 72 states.

    Returns:
        a :class:`Discretizer`.
    """
    low = [-2.4, -0.5, -12 * _DEG, -50 * _DEG]
    high = [2.4, 0.5, 12 * _DEG, 50 * _DEG]
    return Discretizer(low, high, bins)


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
        raise ValueError(f"q_values must be a non-empty 1-D array, got shape {q.shape}")
    if rng.random() < epsilon:
        return int(rng.integers(q.size))
    best = np.flatnonzero(q == q.max())
    if best.size == 1:
        return int(best[0])
    return int(best[rng.integers(best.size)])


# --------------------------------------------------------------------------
# Schedules: pure functions of the episode number (0-based)
# --------------------------------------------------------------------------


def log10_schedule(episode, start=1.0, floor=0.01, decay=0.995):
    """The guide's schedule ``max(floor, min(start, 1 - log10((episode + 1) * decay)))``.

    With the guide's values (start 1, floor 0.01, decay 0.995) it falls to the
    floor at episode 9. M. Chan's tabular recipe is the same formula with
    ``decay = 1/25``: it stays at ``start`` for 25 episodes and reaches the
    floor at episode 244.

    Args:
        episode: episode number, 0-based, ``>= 0``.
        start: cap of the value, in [0, 1].
        floor: smallest value, in [0, start].
        decay: multiplies ``episode + 1`` inside the logarithm, ``> 0``.

    Returns:
        float, the value for that episode.
    """
    episode = check_positive_int("episode", episode, minimum=0)
    start = check_range("start", start, 0.0, 1.0)
    floor = check_range("floor", floor, 0.0, start)
    decay = check_range("decay", decay, 0.0, math.inf, low_open=True)
    return max(floor, min(start, 1.0 - math.log10((episode + 1) * decay)))


def exponential_schedule(episode, start=1.0, floor=0.01, decay=0.97):
    """Exponential decay ``max(floor, start * decay ** episode)``.

    Args:
        episode: episode number, 0-based, ``>= 0``.
        start: value at episode 0, in [0, 1].
        floor: smallest value, in [0, start].
        decay: factor per episode, in (0, 1].

    Returns:
        float, the value for that episode.
    """
    episode = check_positive_int("episode", episode, minimum=0)
    start = check_range("start", start, 0.0, 1.0)
    floor = check_range("floor", floor, 0.0, start)
    decay = check_range("decay", decay, 0.0, 1.0, low_open=True)
    return max(floor, start * decay**episode)


def linear_schedule(episode, start=1.0, floor=0.01, duration=100):
    """Straight line from ``start`` at episode 0 to ``floor`` at ``duration``, then flat.

    Args:
        episode: episode number, 0-based, ``>= 0``.
        start: value at episode 0, in [0, 1].
        floor: value from episode ``duration`` on, in [0, start].
        duration: episodes the decay takes, an integer ``>= 1``.

    Returns:
        float, the value for that episode.
    """
    episode = check_positive_int("episode", episode, minimum=0)
    start = check_range("start", start, 0.0, 1.0)
    floor = check_range("floor", floor, 0.0, start)
    duration = check_positive_int("duration", duration)
    if episode >= duration:
        return floor  # exactly, not start + (floor - start) with its rounding error
    return start + (floor - start) * episode / duration


SCHEDULES = {
    "log10": log10_schedule,
    "exponential": exponential_schedule,
    "linear": linear_schedule,
}
"""The schedules by name, for widgets and configs."""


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


def solved_at(returns, threshold, window=100):
    """Episodes needed until the mean of ``window`` consecutive returns reaches ``threshold``.

    Args:
        returns: 1-D sequence of episode returns, in order.
        threshold: the reward threshold (CartPole-v1: 475, v0: 195).
        window: number of consecutive episodes averaged, ``>= 1``.

    Returns:
        the 1-based episode count ``n`` such that episodes ``n - window + 1 .. n``
        are the first window to average at least ``threshold``; ``None`` if none does.
    """
    window = check_positive_int("window", window)
    r = np.asarray(returns, dtype=float)
    if r.size < window:
        return None
    means = np.convolve(r, np.ones(window) / window, mode="valid")
    hits = np.flatnonzero(means >= threshold - 1e-9)
    return int(hits[0]) + window if hits.size else None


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

    Each step picks an action epsilon-greedily (as :func:`epsilon_greedy`,
    ties broken at random), observes the transition and moves the visited
    Q-value toward the Bellman target (Chapter 3):
    ``Q[s, a] += alpha * (r + gamma * max Q[s'] - Q[s, a])``, with the
    bootstrap cut only when the episode *terminated* (a time-limit truncation
    keeps it). Epsilon and alpha are fixed within an episode and follow
    ``config``'s schedules across episodes.

    Args:
        env: a Gymnasium environment with a ``Discrete`` action space and a
            flat ``Box`` observation, e.g. ``gymnasium.make("CartPole-v1")``.
        discretizer: a :class:`Discretizer`; ``None`` uses
            :func:`cartpole_discretizer` with ``config.bins``.
        config: a :class:`TabularConfig` (``TUNED_CONFIG`` or ``CHAN_CONFIG``).
        episodes: maximum number of training episodes, ``>= 1``.
        seed: seeds the environment's first reset and the exploration generator.
        stop_when_solved: stop as soon as the 100-episode mean return reaches
            ``env.spec.reward_threshold``.
        progress: show a tqdm progress bar.

    Returns:
        a :class:`QLearningResult`.

    Raises:
        ValueError: if the action space is not discrete or the observation
            does not match the discretiser.
    """
    import gymnasium as gym

    episodes = check_positive_int("episodes", episodes)
    if not isinstance(env.action_space, gym.spaces.Discrete):
        raise ValueError(
            f"env.action_space must be gymnasium.spaces.Discrete, got {env.action_space}"
        )
    if discretizer is None:
        discretizer = cartpole_discretizer(config.bins)
    obs_shape = env.observation_space.shape
    if obs_shape != (discretizer.n_dims,):
        raise ValueError(
            f"env observations have shape {obs_shape}, the discretizer expects "
            f"({discretizer.n_dims},)"
        )
    gamma = check_range("gamma", config.gamma, 0.0, 1.0)
    # The learning rate must stay in (0, 1]: a zero floor would stop learning for good.
    check_range("config.alpha_floor", config.alpha_floor, 0.0, 1.0, low_open=True)
    check_range("config.alpha_start", config.alpha_start, config.alpha_floor, 1.0)
    check_range("config.epsilon_start", config.epsilon_start, 0.0, 1.0)
    check_range("config.epsilon_floor", config.epsilon_floor, 0.0, config.epsilon_start)
    spec = getattr(env, "spec", None)
    threshold = getattr(spec, "reward_threshold", None)

    n_actions = int(env.action_space.n)
    actions = list(range(n_actions))
    # The table as a list of rows of Python floats: per-step reads and writes
    # of single entries are several times faster than on a numpy array.
    q = [[0.0] * n_actions for _ in range(discretizer.n_states)]
    to_row = discretizer._index_of_list
    rng = np.random.default_rng(seed)
    returns, lengths, epsilons, alphas = [], [], [], []
    solved_episode = None
    env_steps = 0
    start_time = time.perf_counter()

    with progress_bar(episodes, "Q-learning", enabled=progress) as bar:
        obs, _ = env.reset(seed=seed)
        for episode in range(episodes):
            if episode > 0:
                obs, _ = env.reset()
            epsilon = config.epsilon(episode)
            alpha = config.alpha(episode)
            state = to_row(obs.tolist())
            total, steps, done = 0.0, 0, False
            while not done:
                # ALGO: epsilon-greedy action (random ties), one env step, one Bellman update.
                row = q[state]
                if rng.random() < epsilon:
                    action = int(rng.integers(n_actions))
                else:
                    best = max(row)
                    action = row.index(best)
                    if row.count(best) > 1:  # a tie: pick among the best at random
                        ties = [a for a in actions if row[a] == best]
                        action = ties[int(rng.integers(len(ties)))]
                obs, reward, terminated, truncated, _ = env.step(action)
                next_state = to_row(obs.tolist())
                # Bellman target (Chapter 3): no bootstrap past a real termination.
                target = reward if terminated else reward + gamma * max(q[next_state])
                row[action] += alpha * (target - row[action])
                state = next_state
                total += reward
                steps += 1
                done = terminated or truncated
            returns.append(total)
            lengths.append(steps)
            epsilons.append(epsilon)
            alphas.append(alpha)
            env_steps += steps
            bar.update(1)
            if threshold is not None and len(returns) >= 100 and solved_episode is None:
                if sum(returns[-100:]) / 100 >= threshold:
                    solved_episode = len(returns)
                    if stop_when_solved:
                        break

    return QLearningResult(
        q_table=np.array(q),
        discretizer=discretizer,
        returns=np.asarray(returns),
        lengths=np.asarray(lengths, dtype=int),
        epsilons=np.asarray(epsilons),
        alphas=np.asarray(alphas),
        solved_episode=solved_episode,
        reward_threshold=threshold,
        env_steps=env_steps,
        wall_time_s=time.perf_counter() - start_time,
        config=config,
    )


def greedy_policy(q_table, discretizer):
    """The greedy policy of a Q-table: ``observation -> argmax_a Q[index(obs), a]``.

    Ties go to the lowest action, so the policy is deterministic.

    Args:
        q_table: array of shape ``(n_states, n_actions)``.
        discretizer: the :class:`Discretizer` the table was trained with.

    Returns:
        a function of one observation returning an int action.
    """
    q = np.asarray(q_table)
    if q.ndim != 2 or q.shape[0] != discretizer.n_states:
        raise ValueError(
            f"q_table must have shape ({discretizer.n_states}, n_actions), got {q.shape}"
        )

    def policy(observation):
        return int(np.argmax(q[discretizer.index(observation)]))

    return policy


def evaluate_greedy(env, q_table, discretizer, episodes=20, seed=0):
    """Returns of the greedy policy (no exploration, no learning).

    Args:
        env: the environment, e.g. ``gymnasium.make("CartPole-v1")``.
        q_table: array of shape ``(n_states, n_actions)``.
        discretizer: the :class:`Discretizer` the table was trained with.
        episodes: number of evaluation episodes, ``>= 1``.
        seed: seed of the first reset; later resets continue its stream.

    Returns:
        numpy array of ``episodes`` total rewards.
    """
    episodes = check_positive_int("episodes", episodes)
    policy = greedy_policy(q_table, discretizer)
    totals = np.zeros(episodes)
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            totals[i] += reward
            done = terminated or truncated
    return totals
