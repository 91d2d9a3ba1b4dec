"""The Deep Q-Network, the page: its experiments, figures and glued numbers.

In page order (``book/05_dqn.md``): the size of the guide's network
(:func:`network_numbers`), the looped and batched replay targets side by side
(:func:`replay_targets_demo`), the maximisation bias (:func:`maximisation_bias`), the
two epsilon schedules (:func:`plot_epsilon_schedules`), and the guide's activation study
over ten seeds (:func:`guide_study`, shipped and read back by :func:`load_study`, drawn
by :func:`plot_guide_study`), then the exercises' answers (:func:`exercise_numbers`).
"Making DQN reliable" and the measurement appendix read the same study.

Each ``*_numbers`` function returns the numbers the page glues, keyed by their glue names
(prefix ``dqn_``). :func:`items` yields all of it, as ``tutorial-lib figures`` wants.
"""

from __future__ import annotations

import dataclasses
import time
import timeit
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch

from tutorial_lib._stats import running_mean
from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import (
    GUIDE,
    GUIDE_RUN,
    TUNED,
    ReplayBuffer,
    dqn_targets,
    evaluate,
    guide_replay_targets,
    make_network,
    train_dqn,
)
from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.runs import load_shipped, map_in_processes
from tutorial_lib.gym_setup import make_cartpole, solved_at

#: The three configurations of the guide's study, by the activations of their hidden and
#: output layers and the guide's figure that shows them.
RELU_RELU = "relu / relu (Figure 8)"
RELU_LINEAR = "relu / linear (Figure 9)"
TANH_LINEAR = "tanh / linear (Figure 10)"

#: The configuration of the study that is the guide's own recipe (its Figure 10).
GUIDE_STUDY_NAME = TANH_LINEAR

#: Short glue key of each configuration of the guide's study, in page order.
STUDY_KEYS = {RELU_RELU: "rr", RELU_LINEAR: "rl", TANH_LINEAR: "tl"}


def solved_v0():
    """The return at which CartPole-v0 counts as solved (its spec's ``reward_threshold``)."""
    return gym.spec("CartPole-v0").reward_threshold


@contextmanager
def _quiet_v0():
    """Silence Gymnasium's "CartPole-v0 is out of date" warning (we use v0 on purpose)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date")
        yield


# The network and one replay ------------------------------------------------------------


def network_numbers(network):
    """``dqn_n_params``: the number of weights and biases of ``network``."""
    return {"dqn_n_params": sum(p.numel() for p in network.parameters())}


def replay_targets_demo(repeat=20):
    """The guide's looped replay targets against the batched ones, on a real batch.

    The network is the guide's recipe after 20 episodes of CartPole-v0 (seed
    0); the batch is 64 transitions drawn from 300 random steps. Both ways of
    computing the targets run ``repeat`` times on one thread and the best time
    of each is kept.

    Returns:
        dict: ``network``, ``batch``, ``looped`` and ``batched`` (the two
        target tensors), ``max_diff`` (their largest difference), ``loop_s``
        and ``batch_s`` (best times in seconds).
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # timings are for one core
    try:
        with _quiet_v0():
            run = GUIDE_RUN.replace(max_episodes=20)
            short = train_dqn("CartPole-v0", GUIDE, seed=0, run=run, progress=False)
            env = make_cartpole("v0", seed=0)
        network = short.network
        memory = ReplayBuffer(1000, 4)
        obs, _ = env.reset(seed=0)
        rng = np.random.default_rng(0)
        for _ in range(300):
            action = int(rng.integers(2))
            next_obs, reward, terminated, truncated, _ = env.step(action)
            memory.add(obs, action, reward, next_obs, terminated)
            obs = env.reset()[0] if terminated or truncated else next_obs
        env.close()
        batch = memory.sample(64, np.random.default_rng(1))
        looped = guide_replay_targets(network, batch, gamma=1.0)
        batched = dqn_targets(batch, network, gamma=1.0)
        timing = {"number": 1, "repeat": repeat}  # the best of `repeat` single calls
        loop_s = min(timeit.repeat(lambda: guide_replay_targets(network, batch, 1.0), **timing))
        batch_s = min(timeit.repeat(lambda: dqn_targets(batch, network, 1.0), **timing))
    finally:
        torch.set_num_threads(threads)
    return {
        "network": network,
        "batch": batch,
        "looped": looped,
        "batched": batched,
        "max_diff": float((looped - batched).abs().max()),
        "loop_s": loop_s,
        "batch_s": batch_s,
    }


def target_numbers(demo):
    """The glued numbers of :func:`replay_targets_demo`.

    Returns:
        dict: ``dqn_target_diff`` (largest difference), ``dqn_target_speedup``
        (looped time / batched time) and ``dqn_n_terminal`` (transitions of
        the batch that end an episode).
    """
    return {
        "dqn_target_diff": demo["max_diff"],
        "dqn_target_speedup": demo["loop_s"] / demo["batch_s"],
        "dqn_n_terminal": int(demo["batch"].terminated.sum()),
    }


# Exploration, and the maximisation bias ------------------------------------------------


def epsilon_floor_episode(episodes=30, schedule=None):
    """The first episode (0-based) at which the guide's epsilon is at its floor.

    Args:
        episodes: how many episodes to look through.
        schedule: a :class:`~tutorial_lib.dqn.GuideEpsilon` (None: the guide's own).

    Returns:
        int: the episode, or None if the floor is not reached in ``episodes``.
    """
    schedule = GUIDE.epsilon if schedule is None else schedule
    for episode in range(episodes):
        if schedule(episode, 0) <= schedule.end:
            return episode
    return None


def epsilon_numbers():
    """``dqn_eps_floor_episode``: see :func:`epsilon_floor_episode`."""
    return {"dqn_eps_floor_episode": epsilon_floor_episode()}


def plot_epsilon_schedules():
    """The guide's per-episode schedule beside the tuned preset's per-step one."""
    episodes = np.arange(30)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    axes[0].step(episodes, [GUIDE.epsilon(e, 0) for e in episodes], where="post")
    axes[0].set(xlabel="episode", ylabel="epsilon", title="the guide: per episode, log decay")
    steps = np.arange(0, 20_000, 100)
    eps = [TUNED.epsilon(0, int(s)) for s in steps]
    axes[1].plot(steps, eps)
    axes[1].set(xlabel="environment step", title="tuned: per step, linear")
    fig.tight_layout()
    return fig


def maximisation_bias(n_actions=(1, 2, 5, 10), noise_sd=1.0, samples=100_000, seed=0):
    """The upward bias of a max over noisy estimates, and what Double DQN's trick does to it.

    Every action is worth exactly 0, and each estimate is that value plus Gaussian noise
    of standard deviation ``noise_sd``. The single estimator takes the max of one set of
    estimates; the double estimator picks the action with one set and reads its value from
    a second, independent set (as Double DQN picks with the online network and evaluates
    with the target network).

    Args:
        n_actions: the numbers of actions to try.
        noise_sd: the noise of each estimate.
        samples: how many draws to average over.
        seed: the seed of the ``numpy.random.Generator``.

    Returns:
        dict: ``n_actions -> (mean of max, mean of double estimate)``; the true max is 0.
    """
    rng = np.random.default_rng(seed)
    result = {}
    for n in n_actions:
        first = rng.normal(0.0, noise_sd, size=(samples, n))
        second = rng.normal(0.0, noise_sd, size=(samples, n))
        chosen = first.argmax(axis=1)
        double = second[np.arange(samples), chosen]
        result[n] = (float(first.max(axis=1).mean()), float(double.mean()))
    return result


def bias_numbers(bias):
    """``dqn_bias_2`` and ``dqn_bias_10`` (mean max for 2 and 10 actions), ``dqn_double_10``."""
    return {
        "dqn_bias_2": bias[2][0],
        "dqn_bias_10": bias[10][0],
        "dqn_double_10": bias[10][1],
    }


# The guide's study (its Figures 8 to 10) -----------------------------------------------


def study_configs():
    """The three activation choices of the guide's study (the guide's recipe otherwise).

    Returns:
        dict: name -> :class:`~tutorial_lib.dqn.DQNConfig`, in the order of
        :data:`STUDY_KEYS`.
    """
    return {
        RELU_RELU: GUIDE.replace(activation="relu", output_activation="relu"),
        RELU_LINEAR: GUIDE.replace(activation="relu"),
        TANH_LINEAR: GUIDE,
    }


#: The shipped runs of the guide's study (written by ``benchmarks/bench_study.py --save``),
#: ``tutorial_lib/checkpoints/dqn_guide_study.npz``.
#:
#: :meta hide-value:
STUDY_FILE = CHECKPOINT_DIR / "dqn_guide_study.npz"


@dataclass
class StudyRun:
    """One run of the guide's study, reduced to what the page shows of it.

    Attributes:
        returns, lengths, losses: the run's per-episode returns and lengths,
            and the loss of each replay (one per episode).
        q_start: the trained network's largest Q-value, averaged over the
            start states of ``reset(seed=s)`` for ``s`` in 0-99.
        greedy_return: its mean greedy return over 20 episodes.
        dead_output: some action's Q-value is exactly 0 on every start state.
        wall_s: seconds of training.
    """

    returns: np.ndarray
    lengths: np.ndarray
    losses: np.ndarray
    q_start: float
    greedy_return: float
    dead_output: bool
    wall_s: float

    @property
    def steps(self):
        """Environment steps of the run."""
        return int(self.lengths.sum())

    def running_mean(self, window=100):
        """Mean of the last ``window`` returns after each episode (fewer at the start)."""
        return running_mean(self.returns, window)


def study_run(name, seed, episodes=2000):
    """One run of the study: ``train_dqn`` on CartPole-v0, then its network measured.

    Args:
        name: a key of :func:`study_configs`.
        seed: the seed.
        episodes: episodes of the run (2000 in the guide).

    Returns:
        StudyRun: the run.
    """
    configs = study_configs()
    if name not in configs:
        raise ValueError(f"name must be one of {list(configs)}, got {name!r}")
    run = GUIDE_RUN.replace(max_episodes=check_positive_int("episodes", episodes))
    with _quiet_v0():
        r = train_dqn("CartPole-v0", configs[name], seed=seed, run=run, progress=False)
        env = make_cartpole("v0")
        start_obs = torch.tensor(np.array([env.reset(seed=s)[0] for s in range(100)]))
        env.close()
        greedy_return = float(evaluate(r.network, "CartPole-v0", 20, seed=0).mean())
    with torch.no_grad():
        q = r.network(start_obs)
    return StudyRun(
        returns=r.returns,
        lengths=r.lengths,
        losses=r.losses,
        q_start=float(q.max(dim=1).values.mean()),
        greedy_return=greedy_return,
        dead_output=bool((q == 0).all(dim=0).any()),
        wall_s=r.wall_time_s,
    )


def _study_job(job):
    return study_run(*job)


def guide_study(episodes=2000, seeds=range(10), jobs=2, names=None):
    """Rerun the guide's study: every config of :func:`study_configs` on every seed.

    Each run is the reader's :func:`~tutorial_lib.dqn.train_dqn` (:func:`study_run`),
    ``jobs`` runs at a time in separate processes.

    Args:
        episodes: episodes of each run (2000 in the guide).
        seeds: the seeds.
        jobs: processes to train in (1: in this process).
        names: the configurations to run (None: all of :func:`study_configs`).

    Returns:
        dict: ``runs`` (config name -> list of :class:`StudyRun`, one per seed),
        ``seconds`` (wall time of the whole study), ``episodes`` and ``seeds``.
    """
    names = list(study_configs()) if names is None else list(names)
    seeds = [check_positive_int("seeds", s, minimum=0) for s in seeds]
    work = [(name, seed, episodes) for name in names for seed in seeds]
    t0 = time.perf_counter()
    done = list(map_in_processes(_study_job, work, jobs))
    runs = {name: done[i * len(seeds) : (i + 1) * len(seeds)] for i, name in enumerate(names)}
    return {
        "runs": runs,
        "seconds": time.perf_counter() - t0,
        "episodes": episodes,
        "seeds": seeds,
    }


def save_study(study, path=STUDY_FILE):
    """Write :func:`guide_study`'s result to ``path`` (an ``.npz`` file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {  # one array per configuration and field of StudyRun, a row per seed
        f"{key}_{f.name}": np.array([getattr(r, f.name) for r in runs])
        for key, runs in enumerate(study["runs"].values())
        for f in dataclasses.fields(StudyRun)
    }
    np.savez_compressed(
        path,
        names=np.array(list(study["runs"])),
        seeds=np.array(study["seeds"]),
        episodes=study["episodes"],
        seconds=study["seconds"],
        **arrays,
    )
    return path


def load_study(path=STUDY_FILE):
    """Read the study written by :func:`save_study`, in the form :func:`guide_study` returns.

    Raises:
        FileNotFoundError: if the file is missing, saying how to make it.
    """
    with load_shipped(path, "bench_study.py") as data:
        runs = {
            str(name): [
                StudyRun(
                    returns=data[f"{key}_returns"][row].astype(float),
                    lengths=data[f"{key}_lengths"][row],
                    losses=data[f"{key}_losses"][row],
                    q_start=float(data[f"{key}_q_start"][row]),
                    greedy_return=float(data[f"{key}_greedy_return"][row]),
                    dead_output=bool(data[f"{key}_dead_output"][row]),
                    wall_s=float(data[f"{key}_wall_s"][row]),
                )
                for row in range(len(data["seeds"]))
            ]
            for key, name in enumerate(data["names"])
        }
        return {
            "runs": runs,
            "seconds": float(data["seconds"]),
            "episodes": int(data["episodes"]),
            "seeds": [int(s) for s in data["seeds"]],
        }


def _curves(runs):
    return np.array([r.running_mean(100) for r in runs])


def study_summary(runs, threshold=None):
    """What the page's table reports of the runs of one configuration.

    Args:
        runs: list of :class:`StudyRun` (anything with ``returns`` and
            ``running_mean(100)``), all of the same length.
        threshold: the return that counts as solved (None: CartPole-v0's, 195).

    Returns:
        dict: ``reached`` (runs solved by the book's rule,
        :func:`~tutorial_lib.gym_setup.solved_at`: a 100-episode mean reaches
        ``threshold``), ``first`` (the fewest episodes after which a run was
        solved, or None), ``final_median`` (median of the final 100-episode
        means), ``best_max`` (highest 100-episode mean of any run) and
        ``below_75`` (runs whose final mean is below 75).
    """
    threshold = solved_v0() if threshold is None else threshold
    curves = _curves(runs)
    solved = [solved_at(r.returns, threshold) for r in runs]
    solved = [n for n in solved if n is not None]
    return {
        "reached": len(solved),
        "first": min(solved, default=None),
        "final_median": float(np.median(curves[:, -1])),
        "best_max": float(curves.max()),
        "below_75": int((curves[:, -1] < 75).sum()),
    }


def study_numbers(study):
    """The glued numbers of the guide's study.

    ``dqn_study_time``, and for each configuration key ``k`` of
    :data:`STUDY_KEYS`: ``dqn_k_reached``, ``dqn_k_final_median``,
    ``dqn_k_best``, ``dqn_k_below75`` and ``dqn_k_first`` (``"never"`` if no
    run reached 195), from :func:`study_summary`.
    """
    numbers = {"dqn_study_time": study["seconds"]}
    for name, runs in study["runs"].items():
        key = STUDY_KEYS[name]
        s = study_summary(runs)
        numbers[f"dqn_{key}_reached"] = s["reached"]
        numbers[f"dqn_{key}_final_median"] = s["final_median"]
        numbers[f"dqn_{key}_best"] = s["best_max"]
        numbers[f"dqn_{key}_below75"] = s["below_75"]
        numbers[f"dqn_{key}_first"] = s["first"] if s["first"] is not None else "never"
    return numbers


def plot_guide_study(study):
    """One panel per configuration: the 100-episode mean of every seed and their median."""
    runs = study["runs"]
    fig, axes = plt.subplots(1, len(runs), figsize=(12, 3.6), sharey=True)
    for ax, (name, config_runs) in zip(axes, runs.items(), strict=True):
        curves = _curves(config_runs)
        for curve in curves:
            ax.plot(curve, lw=0.7, alpha=0.6)
        label = f"median of {len(curves)} seeds"
        ax.plot(np.median(curves, axis=0), color="k", lw=2, label=label)
        threshold = solved_v0()
        ax.axhline(threshold, color="C3", ls="--", lw=1, label=f"{threshold:g}: solved")
        ax.set(title=name, xlabel="episode")
    axes[0].set_ylabel("mean return of the last 100 episodes")
    axes[0].legend(loc="upper left")
    fig.tight_layout()
    return fig


# Everything, in page order -------------------------------------------------------------


def exercise_numbers(batch_size=64, stored=300, decay=0.5):
    """The exercises' numbers: ``dqn_ex_distinct`` and ``dqn_ex_duplicates``, the expected
    distinct and repeated transitions of a batch of ``batch_size`` drawn with replacement from
    ``stored``; ``dqn_ex_floor_episode``, the episode at which the guide's epsilon with
    ``decay`` instead of 0.995 is at its floor."""
    distinct = stored * (1 - (1 - 1 / stored) ** batch_size)
    schedule = dataclasses.replace(GUIDE.epsilon, decay=decay)
    return {
        "dqn_ex_distinct": distinct,
        "dqn_ex_duplicates": batch_size - distinct,
        "dqn_ex_floor_episode": epsilon_floor_episode(schedule=schedule),
    }


def items(quick=False):
    """Yield the chapter's figures and numbers, in page order, as Item objects.

    The page trains nothing long (the study is shipped), so ``quick`` changes nothing.
    """
    net = make_network(obs_dim=4, n_actions=2, config=GUIDE, seed=0)
    yield Item("network", numbers=network_numbers(net))
    yield Item("replay_targets", numbers=target_numbers(replay_targets_demo()))
    yield Item("max_bias", numbers=bias_numbers(maximisation_bias()))
    yield Item("epsilon_schedules", figure=plot_epsilon_schedules(), numbers=epsilon_numbers())
    study = load_study()  # shipped: see benchmarks/bench_study.py
    yield Item("guide_study", figure=plot_guide_study(study), numbers=study_numbers(study))
    yield Item("exercises", numbers=exercise_numbers())
