"""Chapters 4 and 5 (the Deep Q-Network, and making it reliable): experiments, figures, numbers.

In page order: the size of the guide's network, the looped and batched replay
targets side by side (:func:`replay_targets_demo`), the two epsilon schedules
(:func:`plot_epsilon_schedules`), the guide's activation study over ten seeds
(:func:`guide_study`, shipped and read back by :func:`load_study`, a seed of it
re-run by :func:`rerun_sample`, and :func:`plot_guide_study`), why its recipe is unreliable
(:func:`diagnose_study`, :func:`plot_diagnosis`), the fixes added one at a time
(:func:`run_ladder`, read back from its shipped file by :func:`load_ladder`,
and :func:`plot_ladder`), the tuned preset over ten seeds
(:func:`tuned_runs`) and one episode of the tuned agent (:func:`greedy_episode`).

Each ``*_numbers`` function returns the numbers the page glues, keyed by their
glue names. :func:`items` yields all of it, as ``tutorial-lib figures`` wants.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import (
    GUIDE,
    GUIDE_RUN,
    TUNED,
    TUNED_RUN,
    ReplayBuffer,
    dqn_targets,
    evaluate,
    greedy_policy,
    guide_epsilon,
    guide_replay_targets,
    linear_epsilon,
    make_network,
    train_dqn,
)
from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.common import running_mean
from tutorial_lib.gym_setup import (
    even_frames,
    make_cartpole,
    run_episode,
    use_headless_rendering,
)

__all__ = [
    "ANIMATION_FPS",
    "ANIMATION_FRAMES",
    "GUIDE_STUDY_NAME",
    "HELD_OUT_EVAL_SEED",
    "LADDER_FILE",
    "STUDY_FILE",
    "STUDY_KEYS",
    "StudyRun",
    "TUNED_SEEDS",
    "TUNED_STAGE",
    "bias_numbers",
    "budgets",
    "count_collapses",
    "detection_numbers",
    "diagnose_study",
    "diagnosis_numbers",
    "epsilon_floor_episode",
    "epsilon_numbers",
    "greedy_episode",
    "guide_study",
    "guide_to_start_changes",
    "held_out_means",
    "items",
    "ladder_configs",
    "ladder_lines",
    "ladder_median_steps",
    "ladder_numbers",
    "ladder_run",
    "load_ladder",
    "load_study",
    "maximisation_bias",
    "network_numbers",
    "plot_diagnosis",
    "plot_epsilon_schedules",
    "plot_guide_study",
    "plot_ladder",
    "plot_rerun",
    "replay_targets_demo",
    "rerun_numbers",
    "rerun_sample",
    "run_ladder",
    "save_ladder",
    "save_study",
    "study_configs",
    "study_numbers",
    "study_run",
    "study_summary",
    "target_numbers",
    "tuned_lines",
    "tuned_numbers",
    "tuned_runs",
]

#: Frames per second, and most frames kept, of the tuned agent's animation.
ANIMATION_FPS, ANIMATION_FRAMES = 50, 250

#: Short glue key of each configuration of the guide's study, in page order.
STUDY_KEYS = {
    "relu / relu (Figure 8)": "rr",
    "relu / linear (Figure 9)": "rl",
    "tanh / linear (Figure 10)": "tl",
}

SOLVED_V0 = 195  # CartPole-v0 is solved at a 100-episode mean of 195
SOLVED_V1 = 475  # CartPole-v1 at 475


@contextmanager
def _quiet_v0():
    """Silence Gymnasium's "CartPole-v0 is out of date" warning (we use v0 on purpose)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*CartPole-v0 is out of date")
        yield


def budgets(quick=False):
    """The page's training budgets (``quick=True``: the ``TUTORIAL_QUICK_BUILD`` ones).

    Returns:
        dict: ``study_episodes`` (episodes of each run of the guide's study),
        and ``tuned_budget`` (step budget of the tuned runs: the preset's own
        ``max_steps`` in a full build).
    """
    return {
        "study_episodes": 60 if quick else 2000,
        "tuned_budget": 1_500 if quick else TUNED_RUN.max_steps,
    }


# ---------------------------------------------------------------------------
# The network and one replay
# ---------------------------------------------------------------------------


def network_numbers(network):
    """``ch4_n_params``: the number of weights and biases of ``network``."""
    return {"ch4_n_params": sum(p.numel() for p in network.parameters())}


def _best_time(f, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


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
        loop_s = _best_time(lambda: guide_replay_targets(network, batch, gamma=1.0), repeat)
        batch_s = _best_time(lambda: dqn_targets(batch, network, gamma=1.0), repeat)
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
        dict: ``ch4_target_diff`` (largest difference), ``ch4_target_speedup``
        (looped time / batched time) and ``ch4_n_terminal`` (transitions of
        the batch that end an episode).
    """
    return {
        "ch4_target_diff": demo["max_diff"],
        "ch4_target_speedup": demo["loop_s"] / demo["batch_s"],
        "ch4_n_terminal": int(demo["batch"].terminated.sum()),
    }


# ---------------------------------------------------------------------------
# Exploration
# ---------------------------------------------------------------------------


def epsilon_floor_episode(episodes=30):
    """The first episode (0-based) at which the guide's epsilon is at its floor.

    Args:
        episodes: how many episodes to look through.

    Returns:
        int: the episode, or None if the floor is not reached in ``episodes``.
    """
    for episode in range(episodes):
        if guide_epsilon(episode) <= GUIDE.epsilon_end:
            return episode
    return None


def epsilon_numbers():
    """``ch4_eps_floor_episode``: see :func:`epsilon_floor_episode`."""
    return {"ch4_eps_floor_episode": epsilon_floor_episode()}


def plot_epsilon_schedules():
    """The guide's per-episode schedule beside the tuned preset's per-step one."""
    episodes = np.arange(30)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    axes[0].step(episodes, [guide_epsilon(e) for e in episodes], where="post")
    axes[0].set(xlabel="episode", ylabel="epsilon", title="the guide: per episode, log decay")
    steps = np.arange(0, 20_000, 100)
    eps = [linear_epsilon(s, 1.0, TUNED.epsilon_end, TUNED.exploration_steps) for s in steps]
    axes[1].plot(steps, eps)
    axes[1].set(xlabel="environment step", title="tuned: per step, linear")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# The guide's study (its Figures 8 to 10)
# ---------------------------------------------------------------------------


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
    """``ch4_bias_2`` and ``ch4_bias_10`` (mean max for 2 and 10 actions), ``ch4_double_10``."""
    return {
        "ch4_bias_2": bias[2][0],
        "ch4_bias_10": bias[10][0],
        "ch4_double_10": bias[10][1],
    }


def study_configs():
    """The three activation choices of the guide's study (the guide's recipe otherwise).

    Returns:
        dict: name -> :class:`~tutorial_lib.dqn.DQNConfig`, in the order of
        :data:`STUDY_KEYS`.
    """
    return {
        "relu / relu (Figure 8)": GUIDE.replace(activation="relu", output_activation="relu"),
        "relu / linear (Figure 9)": GUIDE.replace(activation="relu"),
        "tanh / linear (Figure 10)": GUIDE,
    }


#: The configuration of the study that is the guide's own recipe (its Figure 10).
GUIDE_STUDY_NAME = "tanh / linear (Figure 10)"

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
    done = list(_map_in_processes(_study_job, work, check_positive_int("jobs", jobs)))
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
    with _load_shipped(path, "bench_study.py") as data:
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


def _load_shipped(path, script):
    """``np.load(path)``, or a FileNotFoundError that names the script writing the file."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"{path} is missing: it is written by `python benchmarks/{script} --save`"
        )
    return np.load(path)


def rerun_sample(study, seed=None, episodes=None, jobs=2, names=None):
    """Train one seed of some configurations again, to set beside the shipped runs.

    Args:
        study: the shipped study (:func:`load_study`).
        seed: the seed to re-run (None: the study's first).
        episodes: re-run only the first ``episodes`` episodes (None: all of
            them); the shipped runs are cut to the same length. Nothing in a
            run depends on its budget, so its first episodes are the same.
        jobs: processes to train in.
        names: the configurations to re-run (None: all of the study's).

    Returns:
        dict: ``runs`` (config name -> the re-run :class:`StudyRun`), ``shipped``
        (config name -> the shipped run of that seed, cut to ``episodes``),
        ``seed`` and ``seconds``.
    """
    seed = study["seeds"][0] if seed is None else seed
    if seed not in study["seeds"]:
        raise ValueError(f"seed must be one of the study's seeds {study['seeds']}, got {seed}")
    episodes = study["episodes"] if episodes is None else min(episodes, study["episodes"])
    names = list(study["runs"]) if names is None else list(names)
    unknown = [name for name in names if name not in study["runs"]]
    if unknown:
        raise ValueError(f"names must be among {list(study['runs'])}, got {unknown}")
    again = guide_study(episodes, seeds=[seed], jobs=min(jobs, len(names)), names=names)
    row = study["seeds"].index(seed)

    def cut(run):  # the guide replays once after each episode: a loss per episode too
        return dataclasses.replace(
            run,
            returns=run.returns[:episodes],
            lengths=run.lengths[:episodes],
            losses=run.losses[:episodes],
        )

    return {
        "runs": {name: runs[0] for name, runs in again["runs"].items()},
        "shipped": {name: cut(study["runs"][name][row]) for name in names},
        "seed": seed,
        "seconds": again["seconds"],
    }


def rerun_numbers(sample):
    """The glued numbers of :func:`rerun_sample`.

    ``ch4_rerun_seed``, ``ch4_rerun_time`` (seconds), ``ch4_rerun_same`` (how many
    of the re-runs gave the shipped returns exactly), ``ch4_rerun_configs`` (how
    many were re-run) and ``ch4_rerun_max_gap`` (the largest gap between a
    re-run's final 100-episode mean and the shipped one).
    """
    pairs = [(sample["runs"][n], sample["shipped"][n]) for n in sample["runs"]]
    gaps = [abs(a.running_mean()[-1] - b.running_mean()[-1]) for a, b in pairs]
    return {
        "ch4_rerun_seed": sample["seed"],
        "ch4_rerun_time": sample["seconds"],
        "ch4_rerun_same": sum(np.array_equal(a.returns, b.returns) for a, b in pairs),
        "ch4_rerun_configs": len(pairs),
        "ch4_rerun_max_gap": float(max(gaps)),
    }


def plot_rerun(sample):
    """One panel per configuration: the shipped run of the seed and its re-run."""
    n = len(sample["runs"])
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 3.0), sharey=True, squeeze=False)
    for ax, name in zip(axes[0], sample["runs"], strict=True):
        ax.plot(sample["shipped"][name].running_mean(), lw=2.5, color="0.7", label="shipped")
        ax.plot(sample["runs"][name].running_mean(), lw=1, color="C0", label="re-run now")
        ax.set(title=name, xlabel="episode")
    axes[0, 0].set_ylabel("mean return of the last 100 episodes")
    axes[0, 0].legend(loc="upper left")
    fig.tight_layout()
    return fig


def _curves(runs):
    return np.array([r.running_mean(100) for r in runs])


def study_summary(runs, threshold=SOLVED_V0):
    """What the page's table reports of the runs of one configuration.

    Args:
        runs: list of :class:`~tutorial_lib.dqn.TrainResult` (anything with
            ``running_mean(100)``), all of the same length.
        threshold: the return that counts as solved.

    Returns:
        dict: ``reached`` (runs whose 100-episode mean ever reaches
        ``threshold``, counted from episode 99, when the window is full),
        ``first`` (earliest such episode, or None), ``final_median`` (median of
        the final 100-episode means), ``best_max`` (highest 100-episode mean of
        any run) and ``below_75`` (runs whose final mean is below 75).
    """
    curves = _curves(runs)
    full = curves[:, 99:]  # from episode 99 on, the mean is over a full window
    reached = [int(np.argmax(c >= threshold)) for c in full if (c >= threshold).any()]
    return {
        "reached": len(reached),
        "first": min(reached) + 99 if reached else None,
        "final_median": float(np.median(curves[:, -1])),
        "best_max": float(curves.max()),
        "below_75": int((curves[:, -1] < 75).sum()),
    }


def study_numbers(study):
    """The glued numbers of the guide's study.

    ``ch4_study_time``, and for each configuration key ``k`` of
    :data:`STUDY_KEYS`: ``ch4_k_reached``, ``ch4_k_final_median``,
    ``ch4_k_best``, ``ch4_k_below75`` and ``ch4_k_first`` (``"never"`` if no
    run reached 195), from :func:`study_summary`.
    """
    numbers = {"ch4_study_time": study["seconds"]}
    for name, runs in study["runs"].items():
        key = STUDY_KEYS[name]
        s = study_summary(runs)
        numbers[f"ch4_{key}_reached"] = s["reached"]
        numbers[f"ch4_{key}_final_median"] = s["final_median"]
        numbers[f"ch4_{key}_best"] = s["best_max"]
        numbers[f"ch4_{key}_below75"] = s["below_75"]
        numbers[f"ch4_{key}_first"] = s["first"] if s["first"] is not None else "never"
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
        ax.axhline(SOLVED_V0, color="C3", ls="--", lw=1, label="195: solved")
        ax.set(title=name, xlabel="episode")
    axes[0].set_ylabel("mean return of the last 100 episodes")
    axes[0].legend(loc="upper left")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# Why the guide's recipe is unreliable
# ---------------------------------------------------------------------------


def count_collapses(runs, peak=150, floor=100):
    """How many runs got good and how many of those later fell back.

    Args:
        runs: list of :class:`~tutorial_lib.dqn.TrainResult`.
        peak: a run "got good" when its 100-episode mean reaches this.
        floor: it "collapsed" when its mean later falls below this.

    Returns:
        tuple: ``(peaked, collapsed)``, two counts.
    """
    peaked = collapsed = 0
    for r in runs:
        mean = r.running_mean()
        if mean.max() >= peak:
            peaked += 1
            first_good = int(np.argmax(mean >= peak))
            collapsed += bool((mean[first_good:] < floor).any())
    return peaked, collapsed


def diagnose_study(study, floor_episode=None):
    """The diagnostics of the page's "why unreliable" section, from a :func:`guide_study`.

    Args:
        study: what :func:`guide_study` returned.
        floor_episode: episode at which epsilon reaches its floor (None:
            :func:`epsilon_floor_episode`).

    Returns:
        dict: ``losses`` (the loss of each replay of each tanh/linear run),
        ``q_start`` and ``greedy_return`` (per tanh/linear run: mean over 100
        start states of the largest predicted Q-value, and mean greedy return
        of 20 episodes), ``steps_per_update`` (median over the tanh/linear runs
        of environment steps per gradient step), ``random_steps`` (their median
        number of steps before epsilon reaches its floor), ``n_peaked`` and
        ``n_collapsed`` (:func:`count_collapses` over all runs), ``dead_relu``
        (relu/relu runs where some action's Q-value is exactly 0 on every
        start state).
    """
    if floor_episode is None:
        floor_episode = epsilon_floor_episode()
    tl = study["runs"]["tanh / linear (Figure 10)"]
    rr = study["runs"]["relu / relu (Figure 8)"]
    steps_per_run = np.array([r.steps for r in tl])
    updates_per_run = np.array([len(r.losses) for r in tl])
    all_runs = [r for runs in study["runs"].values() for r in runs]
    peaked, collapsed = count_collapses(all_runs)
    return {
        "losses": [np.asarray(r.losses) for r in tl],
        "q_start": np.array([r.q_start for r in tl]),
        "greedy_return": np.array([r.greedy_return for r in tl]),
        "steps_per_update": float(np.median(steps_per_run / updates_per_run)),
        "random_steps": float(np.median([r.lengths[:floor_episode].sum() for r in tl])),
        "n_peaked": peaked,
        "n_collapsed": collapsed,
        "dead_relu": int(sum(r.dead_output for r in rr)),
    }


def diagnosis_numbers(diagnosis):
    """The glued numbers of :func:`diagnose_study`.

    ``ch4_steps_per_update``, ``ch4_random_steps``, ``ch4_n_peaked``,
    ``ch4_n_collapsed``, ``ch4_q_ratio_median`` (median over the tanh/linear
    runs of predicted start Q / greedy return) and ``ch4_dead_relu``.
    """
    ratio = diagnosis["q_start"] / diagnosis["greedy_return"]
    return {
        "ch4_steps_per_update": diagnosis["steps_per_update"],
        "ch4_random_steps": diagnosis["random_steps"],
        "ch4_n_peaked": diagnosis["n_peaked"],
        "ch4_n_collapsed": diagnosis["n_collapsed"],
        "ch4_q_ratio_median": float(np.median(ratio)),
        "ch4_dead_relu": diagnosis["dead_relu"],
    }


def plot_diagnosis(diagnosis):
    """Left: the loss of each tanh/linear run; right: predicted start Q against greedy return."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    for losses in diagnosis["losses"]:
        axes[0].semilogy(np.convolve(losses, np.ones(20) / 20, mode="valid"), lw=0.7)
    axes[0].set(
        xlabel="replay (one per episode)",
        ylabel="loss (20-replay mean)",
        title="tanh / linear: loss of each replay",
    )
    greedy_return, q_start = diagnosis["greedy_return"], diagnosis["q_start"]
    axes[1].scatter(greedy_return, q_start)
    lim = max(greedy_return.max(), q_start.max()) * 1.1
    axes[1].plot([0, lim], [0, lim], "k--", lw=0.8)
    axes[1].set(
        xlabel="greedy return actually obtained",
        ylabel="max Q at the start state",
        title="what the network predicts vs gets",
    )
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# The fixes, one at a time
# ---------------------------------------------------------------------------


#: The shipped results of the fixes ladder (written by ``benchmarks/bench_ladder.py --save``),
#: ``tutorial_lib/checkpoints/dqn_ladder_runs.npz``.
#:
#: :meta hide-value:
LADDER_FILE = CHECKPOINT_DIR / "dqn_ladder_runs.npz"


#: The name of the ladder's stage that is :data:`~tutorial_lib.dqn.TUNED` itself.
TUNED_STAGE = "+ 3-step returns (= TUNED)"


def ladder_configs():
    """The stages of the fixes ladder (:func:`ladder_run` trains each with ``TUNED_RUN``).

    The start is :data:`~tutorial_lib.dqn.TUNED` without its target network,
    Huber loss, clipping and multi-step returns, updating half as often. Each
    stage adds one fix, up to :data:`TUNED_STAGE`, TUNED itself. The last
    stage adds Double DQN to TUNED: a fix that was measured and left out.
    Every stage stops when solved, as TUNED does, so what a stage is measured
    by is how many environment steps it needs to solve.

    Returns:
        dict: stage name -> :class:`~tutorial_lib.dqn.DQNConfig`.
    """
    start = TUNED.replace(
        target_update_every=0,
        loss="mse",
        max_grad_norm=None,
        n_step=1,
        train_every=2 * TUNED.train_every,
    )
    ladder = {
        "start": start,
        "+ target network": start.replace(target_update_every=TUNED.target_update_every),
    }
    ladder["+ Huber loss"] = ladder["+ target network"].replace(loss="huber")
    ladder["+ more updates"] = ladder["+ Huber loss"].replace(train_every=TUNED.train_every)
    ladder["+ clipping"] = ladder["+ more updates"].replace(max_grad_norm=TUNED.max_grad_norm)
    ladder[TUNED_STAGE] = TUNED
    ladder["TUNED + Double DQN"] = TUNED.replace(double_dqn=True)
    return ladder


def guide_to_start_changes():
    """Everything the ladder's start changes from the guide's recipe, one row per setting.

    The start (``ladder_configs()["start"]``, trained with ``TUNED_RUN``) is not the guide
    plus one fix: it differs from :data:`~tutorial_lib.dqn.GUIDE` and
    :data:`~tutorial_lib.dqn.GUIDE_RUN` in every setting listed here.

    Returns:
        A :class:`tutorial_lib.gym_setup.Table` of (setting, the guide, the start), for the
        fields of ``DQNConfig`` and ``RunConfig`` whose values differ.
    """
    from tutorial_lib.gym_setup import Table

    start = ladder_configs()["start"]
    rows = []
    for ours, theirs in [(GUIDE, start), (GUIDE_RUN, TUNED_RUN)]:
        for f in dataclasses.fields(ours):
            a, b = getattr(ours, f.name), getattr(theirs, f.name)
            if f.name == "exploration_steps" and ours.epsilon_schedule == "guide":
                a = "(not used by its schedule)"  # the guide's epsilon follows the episode
            if a != b:
                rows.append((f.name, a, b))
    return Table(("setting", "the guide", "the ladder's start"), rows)


def ladder_run(stage, seed, budget=TUNED_RUN.max_steps):
    """Train one stage of the ladder on one seed with :func:`~tutorial_lib.dqn.train_dqn`.

    Args:
        stage: a key of :func:`ladder_configs`.
        seed: the seed.
        budget: the step budget.

    Returns:
        dict: ``solved_step`` (-1 if not solved within the budget) and
        ``wall_s`` (seconds of training).
    """
    configs = ladder_configs()
    if stage not in configs:
        raise ValueError(f"stage must be one of {list(configs)}, got {stage!r}")
    run = TUNED_RUN.replace(max_steps=budget)
    r = train_dqn("CartPole-v1", configs[stage], seed=seed, run=run, progress=False)
    return {"solved_step": r.solved_step if r.solved else -1, "wall_s": r.wall_time_s}


def _ladder_job(job):
    return ladder_run(*job)


def _map_in_processes(function, work, jobs):
    """``function(job)`` for each job of ``work``, in order, as each is done.

    Computed in ``jobs`` processes (each run uses one core), or in this one
    for ``jobs=1``.
    """
    if jobs == 1:
        yield from map(function, work)
        return
    import multiprocessing

    # spawn, not fork: a forked torch can hang on its thread pool
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        yield from pool.imap(function, work)


def run_ladder(seeds, budget=TUNED_RUN.max_steps, jobs=1, report=None):
    """Every stage of the ladder on every seed: the data of the page's ladder.

    Args:
        seeds: the seeds (the same for every stage).
        budget: the step budget of each run.
        jobs: processes to train in (each run uses one core; 1: in this process).
        report: called with one line of text after each run (e.g. ``print``), or None.

    Returns:
        dict: ``stages`` (names), ``seeds``, ``budget``, and arrays of shape
        ``(stages, seeds)``: ``solved_step`` (-1: not solved) and ``wall_s``.
    """
    stages, seeds = list(ladder_configs()), [int(s) for s in seeds]
    work = [(stage, seed, budget) for stage in stages for seed in seeds]
    results = []
    runs = _map_in_processes(_ladder_job, work, check_positive_int("jobs", jobs))
    for (stage, seed, _), result in zip(work, runs, strict=True):
        results.append(result)
        if report is not None:
            step = result["solved_step"]
            report(
                f"{stage:34s} seed {seed:3d}: "
                + (f"solved at step {step}" if step >= 0 else "not solved")
                + f" ({result['wall_s']:.1f} s)"
            )
    shape = (len(stages), len(seeds))
    return {
        "stages": stages,
        "seeds": np.array(seeds),
        "budget": int(budget),
        "solved_step": np.array([r["solved_step"] for r in results]).reshape(shape),
        "wall_s": np.array([r["wall_s"] for r in results]).reshape(shape),
    }


def save_ladder(ladder, path=LADDER_FILE):
    """Write :func:`run_ladder`'s result to ``path`` (an ``.npz`` file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v for k, v in ladder.items() if k != "stages"}
    np.savez(path, stages=np.array(ladder["stages"]), **arrays)
    return path


def load_ladder(path=LADDER_FILE):
    """Read the ladder's results written by :func:`save_ladder`.

    Raises:
        FileNotFoundError: if the file is missing, saying how to make it.
    """
    with _load_shipped(path, "bench_ladder.py") as data:
        ladder = {key: data[key] for key in data.files}
    ladder["stages"] = [str(s) for s in ladder["stages"]]
    ladder["budget"] = int(ladder["budget"])
    return ladder


def ladder_median_steps(solved_steps):
    """The median steps to solve over all seeds, an unsolved run (-1) counting as never.

    Returns:
        float: the median, or ``inf`` if half of the runs or more never solved.
    """
    steps = np.where(np.asarray(solved_steps) < 0, np.inf, solved_steps).astype(float)
    return float(np.median(steps))


def _steps_text(steps):
    return "never" if not np.isfinite(steps) else f"{steps:,.0f}".replace(",", " ")


def ladder_lines(ladder):
    """One line of text per stage: runs solved, median steps to solve and every seed's."""
    lines = []
    for stage, row in zip(ladder["stages"], ladder["solved_step"], strict=True):
        per_seed = ["-" if s < 0 else f"{s / 1000:.1f}k" for s in row]
        lines.append(
            f"{stage:34s} solved {int(np.sum(row >= 0))}/{len(row)}; median steps to solve "
            f"{_steps_text(ladder_median_steps(row))}; per seed: {' '.join(per_seed)}"
        )
    return lines


def ladder_numbers(ladder):
    """The glued numbers of the fixes ladder.

    ``ch4_ladder_seeds``, ``ch4_ladder_budget`` (as text, ``"60 000"``),
    ``ch4_ladder_cpu_min`` (minutes of training, all runs together), the
    preset's ``ch4_explore_steps``, ``ch4_tuned_train_every`` and
    ``ch4_tuned_target_every``, the start's ``ch4_start_train_every``,
    ``ch4_ladder_target_lag`` (the most environment steps between two target
    copies while the start updates so rarely), ``ch4_tuned_n_step``, and per
    stage ``k`` (0 to 6):
    ``ch4_ladder_k_solved``, ``ch4_ladder_k_median`` (the median steps to
    solve as text, ``"never"`` if half the seeds never solved),
    ``ch4_ladder_k_worst`` (the slowest seed's steps, ``"never"`` if one never
    solved) and ``ch4_ladder_k_seconds`` (median seconds of a run); and
    ``ch4_ladder_target_ratio``, how many times the median grew when the
    target network came in (stage 1 over stage 0), and
    ``ch4_ladder_n_step_ratio``, how many times it shrank with multi-step
    returns (the stage before :data:`TUNED_STAGE` over it).
    """
    start = ladder_configs()["start"]
    numbers = {
        "ch4_ladder_seeds": len(ladder["seeds"]),
        "ch4_ladder_budget": _steps_text(ladder["budget"]),
        "ch4_ladder_cpu_min": float(np.sum(ladder["wall_s"]) / 60),
        "ch4_explore_steps": TUNED.exploration_steps,
        "ch4_start_train_every": start.train_every,
        "ch4_tuned_train_every": TUNED.train_every,
        "ch4_tuned_target_every": TUNED.target_update_every,
        "ch4_ladder_target_lag": TUNED.target_update_every * start.train_every,
        "ch4_tuned_n_step": TUNED.n_step,
    }
    medians = [ladder_median_steps(row) for row in ladder["solved_step"]]
    for k, (row, wall) in enumerate(zip(ladder["solved_step"], ladder["wall_s"], strict=True)):
        numbers[f"ch4_ladder_{k}_solved"] = int(np.sum(row >= 0))
        numbers[f"ch4_ladder_{k}_median"] = _steps_text(medians[k])
        numbers[f"ch4_ladder_{k}_worst"] = _steps_text(np.inf if (row < 0).any() else row.max())
        numbers[f"ch4_ladder_{k}_seconds"] = float(np.median(wall))
    numbers["ch4_ladder_target_ratio"] = medians[1] / medians[0]
    if TUNED_STAGE in ladder["stages"]:
        k = ladder["stages"].index(TUNED_STAGE)
        numbers["ch4_ladder_n_step_ratio"] = medians[k - 1] / medians[k]
    return numbers


def plot_ladder(ladder):
    """Each stage's steps to solve, one dot per seed (a cross: never), with the median."""
    budget = ladder["budget"]
    fig, ax = plt.subplots(figsize=(9, 3.8))
    never_y = 1.08 * budget
    for k, row in enumerate(ladder["solved_step"]):
        x = np.full(len(row), k) + np.linspace(-0.2, 0.2, len(row))
        solved = row >= 0
        ax.scatter(x[solved], row[solved], s=18, color=f"C{k}")
        ax.scatter(x[~solved], np.full((~solved).sum(), never_y), marker="x", s=22, color=f"C{k}")
        median = ladder_median_steps(row)
        if np.isfinite(median):
            ax.hlines(median, k - 0.3, k + 0.3, color="k")
    ax.axhline(budget, color="0.5", ls="--", lw=1)
    ax.text(len(ladder["stages"]) - 0.5, never_y, "never solved", ha="right", va="center")
    ax.set_xticks(range(len(ladder["stages"])), ladder["stages"], rotation=20, fontsize=8)
    ax.set_ylim(0, 1.15 * budget)
    ax.set(
        ylabel="environment steps to solve",
        title=f"each dot a seed (budget {_steps_text(budget)} steps, dashed); bar: median",
    )
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# The tuned preset
# ---------------------------------------------------------------------------


def _tuned_job(job):
    config, run, seed = job
    return train_dqn("CartPole-v1", config, seed=seed, run=run, progress=False)


#: The seeds of the tuned runs on the page: held out, since TUNED was chosen on seeds 0-19.
TUNED_SEEDS = range(100, 110)

#: The first seed of the fresh greedy episodes a tuned run is scored on afterwards. The
#: solved checks that stop training use seeds from 10 000 + the episode (below 20 000 in
#: a run of 60 000 steps), so no stopping decision has seen these.
HELD_OUT_EVAL_SEED = 50_000


def tuned_runs(budget=None, seeds=TUNED_SEEDS, jobs=2, eval_trigger=None, config=TUNED):
    """:data:`~tutorial_lib.dqn.TUNED` (or ``config``) on CartPole-v1, one run per seed.

    Each run is the reader's :func:`~tutorial_lib.dqn.train_dqn`, ``jobs`` runs
    at a time in separate processes.

    Args:
        budget: step budget of each run (None: :data:`~tutorial_lib.dqn.TUNED_RUN`'s).
        seeds: the seeds.
        jobs: processes to train in (1: in this process).
        eval_trigger: ``TUNED_RUN``'s ``eval_trigger`` replaced by this, if given
            (``-math.inf``: a solved check after every episode).
        config: the :class:`~tutorial_lib.dqn.DQNConfig` to train (Chapter 7 trains its
            search's best under the same rule).

    Returns:
        list: a :class:`~tutorial_lib.dqn.TrainResult` per seed, in the order of ``seeds``.
    """
    run = TUNED_RUN if budget is None else TUNED_RUN.replace(max_steps=budget)
    if eval_trigger is not None:
        run = run.replace(eval_trigger=eval_trigger)
    work = [(config, run, check_positive_int("seeds", s, minimum=0)) for s in seeds]
    return list(_map_in_processes(_tuned_job, work, check_positive_int("jobs", jobs)))


def detection_numbers(shipped, every_episode):
    """The glued numbers of when the same runs are found solved, checked two ways.

    Args:
        shipped: :func:`tuned_runs` as the preset checks (after a training
            episode that reaches 475).
        every_episode: the same seeds and budget with a check after every
            episode (``eval_trigger=-math.inf``). Training is the same: the
            checks draw no training random numbers.

    Returns:
        dict: ``ch4_every_median_steps`` (median steps to solved, checked after
        every episode; NaN if none solved), ``ch4_every_earlier`` (seeds found
        solved earlier that way), ``ch4_every_most_earlier`` (the most steps
        earlier, 0 if none), ``ch4_every_check_s`` and ``ch4_shipped_check_s``
        (seconds of checks, all runs together, each way) and ``ch4_every_saved_s``
        (seconds of training saved by checking every episode, all the seeds
        solved both ways together).
    """
    if [r.seed for r in shipped] != [r.seed for r in every_episode]:
        raise ValueError("shipped and every_episode must be runs of the same seeds, in order")
    steps = [r.solved_step for r in every_episode if r.solved]
    both = [(a, b) for a, b in zip(shipped, every_episode, strict=True) if a.solved and b.solved]
    gains = [a.solved_step - b.solved_step for a, b in both]
    # seconds of training (checks left out) until each solve was seen
    saved = [
        (a.solved_wall_time_s - a.eval_time_s) - (b.solved_wall_time_s - b.eval_time_s)
        for a, b in both
    ]
    return {
        "ch4_every_median_steps": float(np.median(steps)) if steps else float("nan"),
        "ch4_every_earlier": sum(g > 0 for g in gains),
        "ch4_every_most_earlier": max(gains, default=0),
        "ch4_every_check_s": float(sum(r.eval_time_s for r in every_episode)),
        "ch4_shipped_check_s": float(sum(r.eval_time_s for r in shipped)),
        "ch4_every_saved_s": float(sum(saved)),
    }


def held_out_means(runs, episodes=100, seed=HELD_OUT_EVAL_SEED):
    """Each run's final network scored on fresh greedy episodes that no decision used.

    The check that stopped a run passed at 475 or more by construction, so its
    score is the one that picked the moment to stop; these episodes (seeds from
    :data:`HELD_OUT_EVAL_SEED`) are new to every run.

    Returns:
        numpy.ndarray: the mean greedy return of each run, in order.
    """
    check_positive_int("episodes", episodes)
    return np.array([evaluate(r.network, "CartPole-v1", episodes, seed).mean() for r in runs])


def tuned_numbers(runs, held_out):
    """The glued numbers of :func:`tuned_runs`, scored by :func:`held_out_means`.

    ``ch4_tuned_solved`` (runs solved), ``ch4_tuned_seeds`` (runs),
    ``ch4_tuned_first_seed`` and ``ch4_tuned_last_seed``,
    ``ch4_tuned_median_steps`` and ``ch4_tuned_max_steps`` (median and largest
    environment steps to solve, NaN and 0 if none solved), and of the held-out
    scores of the solved runs: ``ch4_tuned_heldout_min``, ``ch4_tuned_heldout_median``
    (NaN if none solved) and ``ch4_tuned_heldout_pass`` (how many still reach 475), and
    ``ch4_tuned_check_median``, the median score of the checks that stopped them.
    """
    held_out = np.asarray(held_out, dtype=float)
    if held_out.shape != (len(runs),):
        raise ValueError(
            f"held_out must hold one score per run ({len(runs)}), got {held_out.shape}"
        )
    solved_steps = [r.solved_step for r in runs if r.solved]
    scores = [float(score) for r, score in zip(runs, held_out, strict=True) if r.solved]
    checks = [float(r.eval_returns.mean()) for r in runs if r.solved]
    return {
        "ch4_tuned_solved": sum(r.solved for r in runs),
        "ch4_tuned_seeds": len(runs),
        "ch4_tuned_first_seed": min(r.seed for r in runs),
        "ch4_tuned_last_seed": max(r.seed for r in runs),
        "ch4_tuned_median_steps": float(np.median(solved_steps)) if solved_steps else float("nan"),
        "ch4_tuned_max_steps": max(solved_steps) if solved_steps else 0,
        "ch4_tuned_heldout_min": min(scores, default=float("nan")),
        "ch4_tuned_heldout_median": float(np.median(scores)) if scores else float("nan"),
        "ch4_tuned_heldout_pass": int(sum(score >= SOLVED_V1 for score in scores)),
        "ch4_tuned_check_median": float(np.median(checks)) if checks else float("nan"),
    }


def tuned_lines(runs, held_out):
    """One line of text per run: when it was solved, the check that stopped it, its held-out score."""
    lines = []
    for r, score in zip(runs, held_out, strict=True):
        if r.solved:
            lines.append(
                f"seed {r.seed}: solved after {r.solved_step} steps (the check that stopped it: "
                f"{r.eval_returns.mean():.1f}); 100 fresh episodes: {score:.1f}"
            )
        else:
            lines.append(f"seed {r.seed}: NOT solved; 100 fresh episodes: {score:.1f}")
    return lines


def greedy_episode(network, seed=2024):
    """One greedy episode of ``network`` on CartPole-v1, every frame rendered.

    Returns:
        :class:`~tutorial_lib.gym_setup.EpisodeResult`: with its ``frames``.
    """
    use_headless_rendering()
    env = make_cartpole("v1", render_mode="rgb_array")
    try:
        return run_episode(env, greedy_policy(network), seed=seed, record_frames=True)
    finally:
        env.close()


# ---------------------------------------------------------------------------
# Everything, in page order
# ---------------------------------------------------------------------------


def items(quick=False):
    """Yield the chapter's figures and numbers, in page order, as Item objects.

    The last item, ``page_time``, is the time since the first item started
    (the page glues its own execution time under the same name).
    """
    t0 = time.perf_counter()
    budget = budgets(quick)
    net = make_network(obs_dim=4, n_actions=2, config=GUIDE, seed=0)
    yield Item("network", numbers=network_numbers(net))
    yield Item("replay_targets", numbers=target_numbers(replay_targets_demo()))
    yield Item("max_bias", numbers=bias_numbers(maximisation_bias()))
    yield Item("epsilon_schedules", figure=plot_epsilon_schedules(), numbers=epsilon_numbers())
    study = load_study()  # shipped: see benchmarks/bench_study.py
    yield Item("guide_study", figure=plot_guide_study(study), numbers=study_numbers(study))
    sample = rerun_sample(study, episodes=budget["study_episodes"], names=[GUIDE_STUDY_NAME])
    yield Item("study_rerun", figure=plot_rerun(sample), numbers=rerun_numbers(sample))
    diagnosis = diagnose_study(study)
    yield Item(
        "why_unreliable", figure=plot_diagnosis(diagnosis), numbers=diagnosis_numbers(diagnosis)
    )
    ladder = load_ladder()  # shipped: see benchmarks/bench_ladder.py
    yield Item("fixes_ladder", figure=plot_ladder(ladder), numbers=ladder_numbers(ladder))
    tuned = tuned_runs(budget=budget["tuned_budget"])
    yield Item("tuned", numbers=tuned_numbers(tuned, held_out_means(tuned)))
    episode = greedy_episode(tuned[0].network)
    yield Item(
        "tuned_agent", frames=even_frames(episode.frames, ANIMATION_FRAMES), fps=ANIMATION_FPS
    )
    every = tuned_runs(budget=budget["tuned_budget"], eval_trigger=-math.inf)
    yield Item("detection", numbers=detection_numbers(tuned, every))
    yield Item("page_time", numbers={"ch4_page_time": time.perf_counter() - t0})
