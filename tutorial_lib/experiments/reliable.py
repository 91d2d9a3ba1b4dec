"""Making DQN reliable, the page: its experiments, figures and glued numbers.

In page order (``book/06_reliable.md``): why the guide's recipe is unreliable, read from
the previous chapter's shipped study (:func:`diagnose_study`, :func:`plot_diagnosis`); the fixes
added one at a time (:mod:`tutorial_lib.experiments.ladder`, re-exported here); the tuned preset on held-out seeds
(:func:`tuned_numbers`, on :func:`~tutorial_lib.experiments.runs.tuned_runs`), and one
episode of the tuned agent (:func:`greedy_episode`).

Each ``*_numbers`` function returns the numbers the page glues, keyed by their glue names
(prefix ``reliable_``). :func:`items` yields all of it, as ``tutorial-lib figures`` wants.
"""

from __future__ import annotations

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib._stats import median_or_nan
from tutorial_lib.dqn import TUNED_RUN, greedy_policy
from tutorial_lib.experiments import Item
from tutorial_lib.experiments.dqn import (
    GUIDE_STUDY_NAME,
    RELU_RELU,
    epsilon_floor_episode,
    load_study,
)
from tutorial_lib.experiments.ladder import (  # re-exported: the page's fixes ladder
    LADDER_FILE,
    TUNED_STAGE,
    guide_to_start_changes,
    ladder_configs,
    ladder_lines,
    ladder_median_steps,
    ladder_numbers,
    ladder_ratios,
    ladder_run,
    load_ladder,
    plot_ladder,
    run_ladder,
    save_ladder,
)
from tutorial_lib.experiments.runs import (
    held_out_means,
    tuned_runs,
)
from tutorial_lib.gym_setup import even_frames, make_cartpole, run_episode, use_headless_rendering

__all__ = [
    "ANIMATION_FPS",
    "ANIMATION_FRAMES",
    "LADDER_FILE",
    "TUNED_SEEDS",
    "TUNED_STAGE",
    "budgets",
    "count_collapses",
    "diagnose_study",
    "diagnosis_numbers",
    "greedy_episode",
    "guide_to_start_changes",
    "items",
    "ladder_configs",
    "ladder_lines",
    "ladder_median_steps",
    "ladder_numbers",
    "ladder_ratios",
    "ladder_run",
    "load_ladder",
    "plot_diagnosis",
    "plot_ladder",
    "run_ladder",
    "save_ladder",
    "tuned_lines",
    "tuned_numbers",
]

#: Frames per second, and most frames kept, of the tuned agent's animation.
ANIMATION_FPS, ANIMATION_FRAMES = 50, 250

#: The seeds of the tuned runs on the page: held out, since TUNED was chosen on seeds 0-19.
TUNED_SEEDS = range(100, 110)


def budgets(quick=False):
    """The page's training budgets (``quick=True``: the ``TUTORIAL_QUICK_BUILD`` ones).

    Returns:
        dict: ``tuned_budget``, the step budget of the tuned runs (the preset's own
        ``max_steps`` in a full build).
    """
    return {"tuned_budget": 1_500 if quick else TUNED_RUN.max_steps}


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
    tl = study["runs"][GUIDE_STUDY_NAME]
    rr = study["runs"][RELU_RELU]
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

    ``reliable_steps_per_update``, ``reliable_random_steps``, ``reliable_n_peaked``,
    ``reliable_n_collapsed``, ``reliable_q_ratio_median`` (median over the tanh/linear
    runs of predicted start Q / greedy return) and ``reliable_dead_relu``.
    """
    ratio = diagnosis["q_start"] / diagnosis["greedy_return"]
    return {
        "reliable_steps_per_update": diagnosis["steps_per_update"],
        "reliable_random_steps": diagnosis["random_steps"],
        "reliable_n_peaked": diagnosis["n_peaked"],
        "reliable_n_collapsed": diagnosis["n_collapsed"],
        "reliable_q_ratio_median": float(np.median(ratio)),
        "reliable_dead_relu": diagnosis["dead_relu"],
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
# The tuned preset on held-out seeds
# ---------------------------------------------------------------------------


def tuned_numbers(runs, held_out):
    """The glued numbers of :func:`~tutorial_lib.experiments.runs.tuned_runs`, scored by
    :func:`~tutorial_lib.experiments.runs.held_out_means`.

    ``reliable_tuned_solved`` (runs solved), ``reliable_tuned_seeds`` (runs),
    ``reliable_tuned_first_seed`` and ``reliable_tuned_last_seed``,
    ``reliable_tuned_median_steps`` and ``reliable_tuned_max_steps`` (median and largest
    environment steps to solve, NaN and 0 if none solved), and of the held-out
    scores of the solved runs: ``reliable_tuned_heldout_min``, ``reliable_tuned_heldout_median``
    (NaN if none solved) and ``reliable_tuned_heldout_pass`` (how many still reach 475), and
    ``reliable_tuned_check_median``, the median score of the checks that stopped them.
    """
    threshold = gym.spec("CartPole-v1").reward_threshold
    held_out = np.asarray(held_out, dtype=float)
    if held_out.shape != (len(runs),):
        raise ValueError(
            f"held_out must hold one score per run ({len(runs)}), got {held_out.shape}"
        )
    solved_steps = [r.solved_step for r in runs if r.solved]
    scores = [float(score) for r, score in zip(runs, held_out, strict=True) if r.solved]
    checks = [float(r.eval_returns.mean()) for r in runs if r.solved]
    return {
        "reliable_tuned_solved": sum(r.solved for r in runs),
        "reliable_tuned_seeds": len(runs),
        "reliable_tuned_first_seed": min(r.seed for r in runs),
        "reliable_tuned_last_seed": max(r.seed for r in runs),
        "reliable_tuned_median_steps": median_or_nan(solved_steps),
        "reliable_tuned_max_steps": max(solved_steps) if solved_steps else 0,
        "reliable_tuned_heldout_min": min(scores, default=float("nan")),
        "reliable_tuned_heldout_median": median_or_nan(scores),
        "reliable_tuned_heldout_pass": int(sum(score >= threshold for score in scores)),
        "reliable_tuned_check_median": median_or_nan(checks),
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
    """Yield the chapter's figures and numbers, in page order, as Item objects."""
    budget = budgets(quick)
    diagnosis = diagnose_study(load_study())  # the previous chapter's shipped study
    yield Item(
        "why_unreliable", figure=plot_diagnosis(diagnosis), numbers=diagnosis_numbers(diagnosis)
    )
    ladder = load_ladder()  # shipped: see benchmarks/bench_ladder.py
    yield Item("fixes_ladder", figure=plot_ladder(ladder), numbers=ladder_numbers(ladder))
    tuned = tuned_runs(TUNED_SEEDS, budget=budget["tuned_budget"])
    yield Item("tuned", numbers=tuned_numbers(tuned, held_out_means(tuned)))
    episode = greedy_episode(tuned[0].network)
    yield Item(
        "tuned_agent", frames=even_frames(episode.frames, ANIMATION_FRAMES), fps=ANIMATION_FPS
    )
