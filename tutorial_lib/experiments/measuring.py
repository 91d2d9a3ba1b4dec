"""The appendix "How the numbers are measured": the checks it makes, and its glued numbers.

In page order (``book/measuring.md``): how often a tuned run is checked
(:func:`detection_numbers`, on two sets of :func:`~tutorial_lib.experiments.runs.tuned_runs`;
the chapter "Making DQN reliable" trains both while it is built and glues these numbers, and the
appendix quotes them from there),
a seed of the guide's shipped study trained again (:func:`rerun_sample`,
:func:`plot_rerun`), the fixes ladder's cost ("Making DQN reliable"'s
:func:`~tutorial_lib.experiments.reliable.ladder_numbers`), the swing environment's speed
(:func:`measure_env_speed`) and how long the shipped swing runs trained
(:func:`swing_training_numbers`).

Glue names have the prefix ``measuring_``. :func:`items` yields all of it, as
``tutorial-lib figures`` wants.
"""

from __future__ import annotations

import dataclasses
import math
import time

import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib._stats import median_or_nan
from tutorial_lib._validate import check_positive_int
from tutorial_lib.experiments import Item
from tutorial_lib.experiments.dqn import GUIDE_STUDY_NAME, guide_study, load_study, study_numbers
from tutorial_lib.experiments.reliable import TUNED_SEEDS, ladder_numbers, load_ladder
from tutorial_lib.experiments.reliable import budgets as reliable_budgets
from tutorial_lib.experiments.runs import tuned_runs
from tutorial_lib.experiments.swing import load_runs

__all__ = [
    "budgets",
    "detection_numbers",
    "items",
    "measure_env_speed",
    "plot_rerun",
    "rerun_numbers",
    "rerun_sample",
    "swing_training_numbers",
]


def budgets(quick=False):
    """The page's training budgets (``quick=True``: the ``TUTORIAL_QUICK_BUILD`` ones).

    Returns:
        dict: ``study_episodes`` (episodes of the re-run seed of the guide's study) and
        ``tuned_budget`` (step budget of the tuned runs, those of "Making DQN reliable").
    """
    return {"study_episodes": 60 if quick else 2000, **reliable_budgets(quick)}


# ---------------------------------------------------------------------------
# How often a run is checked
# ---------------------------------------------------------------------------


def detection_numbers(shipped, every_episode):
    """The glued numbers of when the same runs are found solved, checked two ways.

    Args:
        shipped: :func:`tuned_runs` as the preset checks (after a training
            episode that reaches 475).
        every_episode: the same seeds and budget with a check after every
            episode (``eval_trigger=-math.inf``). Training is the same: the
            checks draw no training random numbers.

    Returns:
        dict: ``measuring_shipped_median_steps`` and ``measuring_every_median_steps``
        (median steps to solved, checked the preset's way and after every episode; NaN if
        none solved), ``measuring_every_earlier`` (seeds found
        solved earlier that way), ``measuring_every_most_earlier`` (the most steps
        earlier, 0 if none), ``measuring_every_check_s`` and ``measuring_shipped_check_s``
        (seconds of checks, all runs together, each way) and ``measuring_every_saved_s``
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
        "measuring_shipped_median_steps": median_or_nan(
            [r.solved_step for r in shipped if r.solved]
        ),
        "measuring_every_median_steps": median_or_nan(steps),
        "measuring_every_earlier": sum(g > 0 for g in gains),
        "measuring_every_most_earlier": max(gains, default=0),
        "measuring_every_check_s": float(sum(r.eval_time_s for r in every_episode)),
        "measuring_shipped_check_s": float(sum(r.eval_time_s for r in shipped)),
        "measuring_every_saved_s": float(sum(saved)),
    }


# ---------------------------------------------------------------------------
# A seed of the guide's study, trained again
# ---------------------------------------------------------------------------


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

    ``measuring_rerun_seed``, ``measuring_rerun_time`` (seconds), ``measuring_rerun_same`` (how many
    of the re-runs gave the shipped returns exactly), ``measuring_rerun_configs`` (how
    many were re-run) and ``measuring_rerun_max_gap`` (the largest gap between a
    re-run's final 100-episode mean and the shipped one).
    """
    pairs = [(sample["runs"][n], sample["shipped"][n]) for n in sample["runs"]]
    gaps = [abs(a.running_mean()[-1] - b.running_mean()[-1]) for a, b in pairs]
    return {
        "measuring_rerun_seed": sample["seed"],
        "measuring_rerun_time": sample["seconds"],
        "measuring_rerun_same": sum(np.array_equal(a.returns, b.returns) for a, b in pairs),
        "measuring_rerun_configs": len(pairs),
        "measuring_rerun_max_gap": float(max(gaps)),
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


# ---------------------------------------------------------------------------
# The swing: the environment's speed, and the shipped runs' training time
# ---------------------------------------------------------------------------


def measure_env_speed(steps=30_000, seed=0):
    """Time random-action steps of the bare :class:`tutorial_lib.swing.SwingEnv`.

    A timing: the wall-clock figure falls when other jobs share the machine.

    Args:
        steps: how many steps to time.
        seed: the seed of the reset and of the random actions.

    Returns:
        dict: ``measuring_steps_wall`` and ``measuring_steps_cpu``, steps per second of
        wall-clock and of CPU time.
    """
    from tutorial_lib.swing import SwingEnv

    check_positive_int("steps", steps)
    env = SwingEnv()
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 5, steps).tolist()
    wall, cpu = time.perf_counter(), time.process_time()
    for a in actions:
        env.step(a)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {
        "measuring_steps_wall": float(steps / wall),
        "measuring_steps_cpu": float(steps / max(cpu, 1e-9)),
    }


def reach_text(times_s, angle_deg):
    """A phrase on how long the runs took to first reach ``angle_deg`` (``None``: never)."""
    reached = [t for t in times_s if t is not None]
    if not reached:
        return f"no training episode reached {angle_deg} degrees in any run"
    return (
        f"a training episode first reached {angle_deg} degrees after a median of "
        f"{np.median(reached):.0f} s of training, in {len(reached)} of {len(times_s)} runs"
    )


def swing_training_numbers(runs):
    """How long the shipped runs trained, from the runs file's ``info``.

    Returns:
        dict: ``measuring_train_s`` (median wall-clock seconds of a run) and
        ``measuring_reach`` (a Markdown sentence on the time to reach 20 and 45 degrees).
    """
    info = runs["info"]
    reach = f"{reach_text(info['time_to_20_s'], 20)}; {reach_text(info['time_to_45_s'], 45)}."
    return {"measuring_train_s": float(np.median(info["train_wall_s"])), "measuring_reach": reach}


# ---------------------------------------------------------------------------
# Everything, in page order
# ---------------------------------------------------------------------------


def items(quick=False):
    """Yield the appendix's figures and numbers, in page order, as Item objects."""
    budget = budgets(quick)
    shipped = tuned_runs(TUNED_SEEDS, budget=budget["tuned_budget"])
    every = tuned_runs(TUNED_SEEDS, budget=budget["tuned_budget"], eval_trigger=-math.inf)
    yield Item("detection", numbers=detection_numbers(shipped, every))
    study = load_study()
    yield Item("study", numbers=study_numbers(study))
    sample = rerun_sample(study, episodes=budget["study_episodes"], names=[GUIDE_STUDY_NAME])
    yield Item("study_rerun", figure=plot_rerun(sample), numbers=rerun_numbers(sample))
    yield Item("ladder_cost", numbers=ladder_numbers(load_ladder()))
    speed = measure_env_speed(3_000 if quick else 30_000)
    yield Item("swing_speed", numbers={**swing_training_numbers(load_runs()), **speed})
