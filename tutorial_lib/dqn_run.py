"""Running a DQN (the DQN chapters): the greedy evaluation and a run's bookkeeping.

:func:`evaluate` scores a network's greedy policy by the book's one seeding rule
(:func:`tutorial_lib.gym_setup.evaluate_policy`: episode ``i`` from ``reset(seed=seed +
i)``). The rest is what :func:`tutorial_lib.dqn.train_dqn` keeps around its loop so that
the loop itself shows only the algorithm: the environment it trains on, the budget, the
solved check, the progress bar, Ctrl-C, and the :class:`TrainResult` it returns.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import torch

from tutorial_lib._cartpoles import CartPoles, plain_cartpole
from tutorial_lib._progress import progress_bar
from tutorial_lib._stats import running_mean
from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn_config import DQNConfig, RunConfig
from tutorial_lib.dqn_network import QNetwork, check_fits, env_sizes, greedy_policy
from tutorial_lib.errors import ArgumentError
from tutorial_lib.gym_setup import evaluate_policy, solved_at

__all__ = ["TrainResult", "evaluate", "open_env"]


# ---------------------------------------------------------------------------
# Environments and the greedy evaluation
# ---------------------------------------------------------------------------


def open_env(env_id_or_env, name="env_id_or_env"):
    """``(env, owned)``: the env made from a Gymnasium id (``owned``: close it), or the env itself.

    Raises:
        ArgumentError: ``env_id_or_env`` is neither an id nor a ``gymnasium.Env``.
    """
    if isinstance(env_id_or_env, str):
        return gym.make(env_id_or_env), True
    if not isinstance(env_id_or_env, gym.Env):
        raise ArgumentError(
            f"{name} must be a Gymnasium id or gymnasium.Env, got {env_id_or_env!r}"
        )
    return env_id_or_env, False


def evaluate(network, env, episodes, seed, stop_below=None):
    """The greedy (epsilon = 0) return of each of ``episodes`` episodes.

    Episode ``i`` starts from ``env.reset(seed=seed + i)``, the book's one
    seeding rule, whatever form ``env`` is given in. Given the id of a
    CartPole, the episodes run side by side (the same episodes, one forward
    pass per step for all of them; see :mod:`tutorial_lib._cartpoles`).

    Args:
        network: a :class:`~tutorial_lib.dqn_network.QNetwork` that fits ``env``.
        env: a ``gymnasium.Env`` or a Gymnasium id.
        episodes: number of episodes.
        seed: integer seed of the first episode, ``>= 0``.
        stop_below: for a CartPole id, stop as soon as the mean return can no
            longer reach this (CartPole pays 1 per step, so an episode still
            running can at best last to the time limit). The episodes still
            running then keep the return they had, so the mean comes out
            below ``stop_below``, as it would have without stopping. Used by
            :func:`~tutorial_lib.dqn.train_dqn`'s solved check; ignored for other
            environments.

    Returns:
        numpy.ndarray: float array of shape ``(episodes,)``.

    Raises:
        ArgumentError: a bad count or seed, or a network that does not fit ``env``
            (observation size, number of actions).
    """
    episodes = check_positive_int("episodes", episodes)
    seed = check_positive_int("seed", seed, minimum=0)
    env, owned = open_env(env, "env")
    try:
        check_fits(network, env)
        if owned and plain_cartpole(env):
            return _evaluate_cartpoles(network, env, episodes, seed, stop_below)
        return evaluate_policy(greedy_policy(network), env, episodes, seed)
    finally:
        if owned:
            env.close()


def _evaluate_cartpoles(network, env, episodes, seed, stop_below=None):
    """:func:`evaluate`'s episodes of a CartPole id, played side by side."""
    limit = env.spec.max_episode_steps
    carts = CartPoles(env, episodes)
    obs = carts.reset(seed)  # cart i starts where env.reset(seed=seed + i) starts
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
    return returns


# ---------------------------------------------------------------------------
# What train_dqn returns
# ---------------------------------------------------------------------------


@dataclass
class TrainResult:
    """What :func:`~tutorial_lib.dqn.train_dqn` returns.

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
        network: the :class:`~tutorial_lib.dqn_network.QNetwork` as training stopped:
            the solved one if ``stopped_by == "solved"``, else the last one.
        config: the :class:`~tutorial_lib.dqn_config.DQNConfig` used.
        run: the :class:`~tutorial_lib.dqn_config.RunConfig` used.
        seed: the seed.
        interrupted: training was stopped by Ctrl-C.
        stopped_by: why training stopped: ``"budget"`` (its steps or episodes ran out, or
            it had not solved within the run's ``give_up_after`` steps),
            ``"solved"`` (the run's solved rule, with ``stop_when_solved``),
            ``"callback"`` (the callback returned True) or ``"interrupted"`` (Ctrl-C).
        eval_returns: returns of the last greedy evaluation (``solved_by=
            "greedy_eval"``), or ``None`` if none ran. An evaluation that could
            no longer pass stops early (``stop_below`` of :func:`evaluate`).
        eval_time_s: seconds of those greedy evaluations and of the record of
            ``run.greedy_every``, part of ``wall_time_s`` (and of ``solved_wall_time_s``, up to
            the solve).
        greedy_means: with ``run.greedy_every``, one row ``(step, mean)`` per record: the
            greedy mean of ``run.eval_episodes`` fresh episodes after that many steps; shape
            ``(records, 2)`` (no rows without ``greedy_every``).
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
    stopped_by: str = "budget"
    eval_returns: np.ndarray | None = field(default=None, repr=False)
    eval_time_s: float = 0.0
    greedy_means: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)

    @property
    def solved(self):
        """True if the run reached its solved criterion."""
        return self.solved_episode is not None

    def running_mean(self, window=100):
        """Mean of the last ``window`` returns after each episode (fewer at the start)."""
        return running_mean(self.returns, window)


# ---------------------------------------------------------------------------
# The training loop's bookkeeping
# ---------------------------------------------------------------------------


def open_training_env(env_id_or_env, run):
    """The env to train on (made here if given an id), whether we own it, and its sizes."""
    env, owned = open_env(env_id_or_env)
    try:
        obs_dim, n_actions = env_sizes(env, "env_id_or_env")
        spec_id = env.spec.id if env.spec is not None else None
        if run.env_id is not None and spec_id is not None and spec_id != run.env_id:
            raise ArgumentError(
                f"run.env_id is {run.env_id!r} but the environment is {spec_id!r}: "
                f"train on {run.env_id!r}, or pass run.replace(env_id={spec_id!r})"
            )
    except Exception:
        if owned:
            env.close()
        raise
    return env, owned, obs_dim, n_actions


def random_streams(seed):
    """Two independent generators of the run: exploration, and replay sampling."""
    explore, replay = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(explore), np.random.default_rng(replay)


@contextlib.contextmanager
def training(log, progress, owned_env):
    """The plumbing around the loop: one torch thread, a progress bar, Ctrl-C, the clock.

    Networks this small train fastest on one thread; the previous thread count
    is restored afterwards, and ``owned_env`` (if any) is closed.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    log.start = time.perf_counter()
    try:
        with progress_bar(log.bar_total, "DQN", progress, log.bar_unit, log.why_stopped) as bar:
            yield bar
    except KeyboardInterrupt:
        log.interrupted = True
    finally:
        log.wall = time.perf_counter() - log.start
        torch.set_num_threads(threads)
        if owned_env is not None:
            owned_env.close()


class SolvedCheck:
    """The run's solved rule (``run.solved_by``), applied after each training episode."""

    def __init__(self, run, spec, eval_env):
        self.run, self.eval_env = run, eval_env
        self.threshold = run.threshold(spec)
        self.trigger = self.threshold if run.eval_trigger is None else run.eval_trigger
        self.eval_returns, self.eval_time = None, 0.0

    def __call__(self, network, returns, episode):
        """Whether the run is solved after ``returns`` (``episode``: 0-based index)."""
        if self.threshold is None:
            return False
        if self.run.solved_by == "train_mean":
            window = self.run.solved_window
            return solved_at(returns[-window:], self.threshold, window) is not None
        if returns[-1] < self.trigger:
            return False
        # fresh episodes, never the training ones: from seed 10 000 + episode
        self.eval_returns = self._evaluate(network, 10_000 + episode, self.threshold)
        # the book's rule again: the mean of these episodes reaches the threshold
        episodes = len(self.eval_returns)
        return solved_at(self.eval_returns, self.threshold, window=episodes) is not None

    def greedy_mean(self, network, step):
        """The greedy mean of ``run.eval_episodes`` fresh episodes (from seed 1 000 000 + step)."""
        return float(self._evaluate(network, 1_000_000 + step).mean())

    def _evaluate(self, network, seed, stop_below=None):
        """:func:`evaluate` on the run's evaluation env, its time added to ``eval_time``."""
        start = time.perf_counter()
        returns = evaluate(network, self.eval_env, self.run.eval_episodes, seed, stop_below)
        self.eval_time += time.perf_counter() - start
        return returns


class TrainLog:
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
        self.greedy_means, self.next_greedy = [], run.greedy_every

    def has_budget(self, step):
        if self.solved_episode is None and step >= (self.run.give_up_after or math.inf):
            return False  # not solved in time: the run gives up
        return len(self.returns) < self.max_episodes and step < self.max_steps

    def end_episode(self, episode_return, length, epsilon, step, network):
        self.returns.append(episode_return)
        self.lengths.append(length)
        self.epsilons.append(epsilon)
        episode = len(self.returns) - 1
        if self.solved_episode is None and self.solved_check(network, self.returns, episode):
            self.solved_episode, self.solved_step = episode + 1, step
            self.solved_time = time.perf_counter() - self.start
        if self.next_greedy is not None and step >= self.next_greedy:
            self.greedy_means.append((step, self.solved_check.greedy_mean(network, step)))
            every = self.run.greedy_every
            self.next_greedy = (step // every + 1) * every

    def stop(self):
        return self.solved_episode is not None and self.run.stop_when_solved

    def stopped_by(self, steps):
        """Why the loop ended after ``steps`` steps (:attr:`TrainResult.stopped_by`)."""
        if self.interrupted:
            return "interrupted"
        if self.stop():
            return "solved"
        return "callback" if self.has_budget(steps) else "budget"

    def why_stopped(self):
        """What the progress bar says of a run that ended before its budget."""
        if self.stop():
            return f"solved at episode {self.solved_episode}"
        return None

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
            stopped_by=self.stopped_by(steps),
            eval_returns=self.solved_check.eval_returns,
            eval_time_s=self.solved_check.eval_time,
            greedy_means=np.asarray(self.greedy_means, dtype=float).reshape(-1, 2),
        )
