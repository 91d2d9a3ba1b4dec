"""What several chapters' experiments share: training runs in worker processes, shipped files.

- :func:`map_in_processes`: a job per run, ``jobs`` processes at a time (each run uses one
  core), in the order given;
- :func:`tuned_runs`: a :class:`~tutorial_lib.dqn.DQNConfig` (the tuned preset by default)
  trained under :data:`~tutorial_lib.dqn.TUNED_RUN` on several seeds ("Making DQN reliable", "Tuning the DQN"
  and the measurement appendix);
- :func:`held_out_means`: each run's final network scored on greedy episodes no decision
  used;
- :func:`load_shipped`: a file of ``tutorial_lib/checkpoints/``, or an error naming the
  script that writes it (:func:`shipped_path`, the check alone, for a file of another kind); :func:`load_shipped_runs`, the same as a dict with its ``"info"``
  decoded;
- :func:`greedy_episode`: one rendered greedy episode of a network, for an animation.
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import TUNED, TUNED_RUN, evaluate, greedy_policy, train_dqn
from tutorial_lib.gym_setup import run_episode, use_headless_rendering

__all__ = [
    "HELD_OUT_EVAL_SEED",
    "greedy_episode",
    "held_out_means",
    "load_shipped",
    "load_shipped_runs",
    "shipped_path",
    "map_in_processes",
    "tuned_runs",
]


def map_in_processes(function, work, jobs):
    """``function(job)`` for each job of ``work``, in order, as each is done.

    Computed in ``jobs`` processes (each run uses one core), or in this one
    for ``jobs=1``.
    """
    jobs = check_positive_int("jobs", jobs)
    if jobs == 1:
        yield from map(function, work)
        return
    import multiprocessing

    # spawn, not fork: a forked torch can hang on its thread pool
    with multiprocessing.get_context("spawn").Pool(jobs) as pool:
        yield from pool.imap(function, work)


def shipped_path(path, script):
    """``path`` as a ``Path`` if the file exists, else a FileNotFoundError that names the script
    writing it."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"{path} is missing: it is written by `python benchmarks/{script} --save`"
        )
    return path


def load_shipped(path, script):
    """``np.load(path)``, or a FileNotFoundError that names the script writing the file
    (:func:`shipped_path`)."""
    return np.load(shipped_path(path, script))


def load_shipped_runs(path, script):
    """A shipped runs file (:func:`load_shipped`) as a dict of its arrays by key, with the JSON
    of its ``"info"`` array decoded."""
    with load_shipped(path, script) as data:
        runs = {key: data[key] for key in data.files}
    runs["info"] = json.loads(str(runs["info"]))
    return runs


def _tuned_job(job):
    config, run, seed = job
    return train_dqn("CartPole-v1", config, seed=seed, run=run, progress=False)


def tuned_runs(seeds, budget=None, jobs=2, eval_trigger=None, config=TUNED):
    """:data:`~tutorial_lib.dqn.TUNED` (or ``config``) on CartPole-v1, one run per seed.

    Each run is the reader's :func:`~tutorial_lib.dqn.train_dqn` under
    :data:`~tutorial_lib.dqn.TUNED_RUN`, ``jobs`` runs at a time in separate processes.

    Args:
        seeds: the seeds.
        budget: step budget of each run (None: ``TUNED_RUN``'s).
        jobs: processes to train in (1: in this process).
        eval_trigger: ``TUNED_RUN``'s ``eval_trigger`` replaced by this, if given
            (``-math.inf``: a solved check after every episode).
        config: the :class:`~tutorial_lib.dqn.DQNConfig` to train ("Tuning the DQN" trains its
            search's best under the same rule).

    Returns:
        list: a :class:`~tutorial_lib.dqn.TrainResult` per seed, in the order of ``seeds``.
    """
    run = TUNED_RUN if budget is None else TUNED_RUN.replace(max_steps=budget)
    if eval_trigger is not None:
        run = run.replace(eval_trigger=eval_trigger)
    work = [(config, run, check_positive_int("seeds", s, minimum=0)) for s in seeds]
    return list(map_in_processes(_tuned_job, work, jobs))


#: The first seed of the fresh greedy episodes a tuned run is scored on afterwards. The
#: solved checks that stop training use seeds from 10 000 + the episode (below 20 000 in
#: a run of 60 000 steps), so no stopping decision has seen these.
HELD_OUT_EVAL_SEED = 50_000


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


def greedy_episode(network, seed=2024, env_id="CartPole-v1"):
    """One greedy episode of ``network`` on ``env_id``, every frame rendered.

    Returns:
        :class:`~tutorial_lib.gym_setup.EpisodeResult`: with its ``frames``.
    """
    use_headless_rendering()
    env = gym.make(env_id, render_mode="rgb_array")
    try:
        return run_episode(env, greedy_policy(network), seed=seed, record_frames=True)
    finally:
        env.close()
