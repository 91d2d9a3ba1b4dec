"""Making DQN reliable, the page: its experiments, figures and glued numbers.

In page order (``book/05_reliable.md``): why the guide's recipe is unreliable, read from
the previous chapter's shipped study (:func:`diagnose_study`, :func:`plot_diagnosis`); the fixes
added one at a time (:func:`run_ladder`, read back from its shipped file by
:func:`load_ladder`, drawn by :func:`plot_ladder`); the tuned preset on held-out seeds
(:func:`tuned_numbers`, on :func:`~tutorial_lib.experiments.runs.tuned_runs`), and one
episode of the tuned agent (:func:`greedy_episode`).

Each ``*_numbers`` function returns the numbers the page glues, keyed by their glue names
(prefix ``reliable_``). :func:`items` yields all of it, as ``tutorial-lib figures`` wants.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib.dqn import GUIDE, GUIDE_RUN, TUNED, TUNED_RUN, Steps, greedy_policy, train_dqn
from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.dqn import (
    GUIDE_STUDY_NAME,
    RELU_RELU,
    epsilon_floor_episode,
    load_study,
)
from tutorial_lib.experiments.runs import (
    held_out_means,
    load_shipped,
    map_in_processes,
    tuned_runs,
)
from tutorial_lib.gym_setup import even_frames, make_cartpole, run_episode, use_headless_rendering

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
        target_update_every=None,
        loss="mse",
        max_grad_norm=None,
        n_step=1,
        train_every=Steps(2 * TUNED.train_every.n),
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
    runs = map_in_processes(_ladder_job, work, jobs)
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
    with load_shipped(path, "bench_ladder.py") as data:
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

    ``reliable_ladder_seeds``, ``reliable_ladder_budget`` (as text, ``"60 000"``),
    ``reliable_ladder_cpu_min`` (minutes of training, all runs together), the
    preset's ``reliable_explore_steps`` (steps of its epsilon's decay),
    ``reliable_tuned_train_every`` and ``reliable_tuned_target_every`` (environment
    steps between gradient steps, and between target copies), the start's
    ``reliable_start_train_every``, ``reliable_ladder_target_updates`` (gradient steps
    between two target copies while the start updates so rarely),
    ``reliable_tuned_n_step``, and per stage ``k`` (0 to 6):
    ``reliable_ladder_k_solved``, ``reliable_ladder_k_median`` (the median steps to
    solve as text, ``"never"`` if half the seeds never solved),
    ``reliable_ladder_k_worst`` (the slowest seed's steps, ``"never"`` if one never
    solved) and ``reliable_ladder_k_seconds`` (median seconds of a run); and
    ``reliable_ladder_target_ratio``, how many times the median grew when the
    target network came in (stage 1 over stage 0), and
    ``reliable_ladder_n_step_ratio``, how many times it shrank with multi-step
    returns (the stage before :data:`TUNED_STAGE` over it).
    """
    start = ladder_configs()["start"]
    numbers = {
        "reliable_ladder_seeds": len(ladder["seeds"]),
        "reliable_ladder_budget": _steps_text(ladder["budget"]),
        "reliable_ladder_cpu_min": float(np.sum(ladder["wall_s"]) / 60),
        "reliable_explore_steps": TUNED.epsilon.steps,
        "reliable_start_train_every": start.train_every.n,
        "reliable_tuned_train_every": TUNED.train_every.n,
        "reliable_tuned_target_every": TUNED.target_update_every.n,
        "reliable_ladder_target_updates": TUNED.target_update_every.n / start.train_every.n,
        "reliable_tuned_n_step": TUNED.n_step,
    }
    medians = [ladder_median_steps(row) for row in ladder["solved_step"]]
    for k, (row, wall) in enumerate(zip(ladder["solved_step"], ladder["wall_s"], strict=True)):
        numbers[f"reliable_ladder_{k}_solved"] = int(np.sum(row >= 0))
        numbers[f"reliable_ladder_{k}_median"] = _steps_text(medians[k])
        numbers[f"reliable_ladder_{k}_worst"] = _steps_text(
            np.inf if (row < 0).any() else row.max()
        )
        numbers[f"reliable_ladder_{k}_seconds"] = float(np.median(wall))
    numbers["reliable_ladder_target_ratio"] = medians[1] / medians[0]
    if TUNED_STAGE in ladder["stages"]:
        k = ladder["stages"].index(TUNED_STAGE)
        numbers["reliable_ladder_n_step_ratio"] = medians[k - 1] / medians[k]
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
        "reliable_tuned_median_steps": float(np.median(solved_steps))
        if solved_steps
        else float("nan"),
        "reliable_tuned_max_steps": max(solved_steps) if solved_steps else 0,
        "reliable_tuned_heldout_min": min(scores, default=float("nan")),
        "reliable_tuned_heldout_median": float(np.median(scores)) if scores else float("nan"),
        "reliable_tuned_heldout_pass": int(sum(score >= threshold for score in scores)),
        "reliable_tuned_check_median": float(np.median(checks)) if checks else float("nan"),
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
