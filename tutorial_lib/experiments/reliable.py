"""Making DQN reliable, the page: its experiments, figures and glued numbers.

In page order (``book/06_reliable.md``): why the guide's recipe is unreliable, read from
the previous chapter's shipped study (:func:`diagnose_study`, :func:`plot_diagnosis`); what
each fix does (:func:`plot_huber`; Baird's counterexample, :func:`baird_curves`; overestimation
on CartPole, :func:`run_overestimation`, shipped by ``benchmarks/bench_overestimation.py`` and
read by :func:`load_overestimation`); the fixes added one at a time (:mod:`tutorial_lib.experiments.ladder`, re-exported here); the tuned preset on held-out seeds
(:func:`tuned_numbers`, on :func:`~tutorial_lib.experiments.runs.tuned_runs`), and one
episode of the tuned agent (:func:`~tutorial_lib.experiments.runs.greedy_episode`); staying
solved, :mod:`tutorial_lib.experiments.stability` (re-exported here); the last section's are
:mod:`tutorial_lib.experiments.transfer`.

Each ``*_numbers`` function returns the numbers the page glues, keyed by their glue names
(prefix ``reliable_``). :func:`items` yields all of it, as ``tutorial-lib figures`` wants.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib._stats import median_or_nan, spaced
from tutorial_lib._validate import check_choice, check_positive_int
from tutorial_lib.dqn import GUIDE, TUNED, TUNED_RUN, RunConfig, train_dqn
from tutorial_lib.dqn_fixes import baird_td, huber_gradient, huber_loss, start_state_values
from tutorial_lib.experiments import CHECKPOINT_DIR, Item, stability, transfer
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
    ladder_few_seeds,
    ladder_lines,
    ladder_median_steps,
    ladder_numbers,
    ladder_ratios,
    ladder_run,
    ladder_steps,
    ladder_table,
    load_ladder,
    plot_ladder,
    plot_ladder_profiles,
    run_ladder,
    save_ladder,
)
from tutorial_lib.experiments.runs import (  # greedy_episode: re-exported
    HELD_OUT_EVAL_SEED,
    greedy_episode,
    held_out_means,
    load_shipped,
    map_in_processes,
    tuned_runs,
)
from tutorial_lib.experiments.stability import (  # re-exported: "Staying solved"
    endings_budget,
    endings_numbers,
    endings_run,
    load_stability,
    plot_endings,
    plot_stability,
    stability_lines,
    stability_numbers,
)
from tutorial_lib.gym_setup import even_frames, make_cartpole

__all__ = [
    "ANIMATION_FPS",
    "ANIMATION_FRAMES",
    "BAIRD_VARIANTS",
    "LADDER_FILE",
    "OVERESTIMATION_BUDGET",
    "OVERESTIMATION_FILE",
    "OVERESTIMATION_SEEDS",
    "OVERESTIMATION_STARTS",
    "OVERESTIMATION_VARIANTS",
    "TUNED_SEEDS",
    "TUNED_STAGE",
    "baird_curves",
    "budgets",
    "count_collapses",
    "diagnose_study",
    "diagnosis_numbers",
    "endings_budget",
    "endings_numbers",
    "endings_run",
    "greedy_episode",
    "guide_to_start_changes",
    "items",
    "ladder_configs",
    "ladder_few_seeds",
    "ladder_lines",
    "ladder_median_steps",
    "ladder_numbers",
    "ladder_ratios",
    "ladder_run",
    "ladder_steps",
    "ladder_table",
    "load_ladder",
    "load_overestimation",
    "load_stability",
    "overestimation_numbers",
    "overestimation_run",
    "plot_baird",
    "plot_diagnosis",
    "plot_endings",
    "plot_huber",
    "plot_ladder",
    "plot_ladder_profiles",
    "plot_overestimation",
    "plot_stability",
    "run_ladder",
    "run_overestimation",
    "save_ladder",
    "save_overestimation",
    "stability_lines",
    "stability_numbers",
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
        start state), ``updates`` (median gradient steps of a tanh/linear run).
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
        "updates": float(np.median(updates_per_run)),
    }


def diagnosis_numbers(diagnosis):
    """The glued numbers of :func:`diagnose_study`.

    ``reliable_steps_per_update``, ``reliable_random_steps``, ``reliable_n_peaked``,
    ``reliable_n_collapsed``, ``reliable_q_ratio_median`` (median over the tanh/linear
    runs of predicted start Q / greedy return), ``reliable_dead_relu`` and
    ``reliable_lr_factor`` (how many times smaller the guide's decayed learning rate
    ``lr / (1 + lr_decay * k)`` is after a run's median ``k`` updates).
    """
    ratio = diagnosis["q_start"] / diagnosis["greedy_return"]
    return {
        "reliable_steps_per_update": diagnosis["steps_per_update"],
        "reliable_random_steps": diagnosis["random_steps"],
        "reliable_n_peaked": diagnosis["n_peaked"],
        "reliable_n_collapsed": diagnosis["n_collapsed"],
        "reliable_q_ratio_median": float(np.median(ratio)),
        "reliable_dead_relu": diagnosis["dead_relu"],
        "reliable_lr_factor": 1.0 + GUIDE.lr_decay * diagnosis["updates"],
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
# What each fix does: the Huber loss, Baird's counterexample
# ---------------------------------------------------------------------------


def plot_huber(delta=1.0):
    """Left: the squared error and the Huber loss of a TD error; right: their slopes."""
    error = np.linspace(-4, 4, 401)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    axes[0].plot(error, 0.5 * error**2, label=r"squared: $\frac{1}{2}x^2$")
    axes[0].plot(error, huber_loss(error, delta), label="Huber")
    axes[1].plot(error, error, label="squared: $x$")
    axes[1].plot(error, huber_gradient(error, delta), label=r"Huber: $x$ clipped to $\pm 1$")
    for ax, name in zip(axes, ["loss", "slope (the size of the gradient step)"], strict=True):
        ax.set(xlabel="TD error $x$", ylabel=name)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


#: The variants of :func:`~tutorial_lib.dqn_fixes.baird_td` on the page.
BAIRD_VARIANTS = {
    "no target network": {},
    "target copied every 100 updates": {"target_every": 100},
    r"Polyak average, $\tau$ = 0.01": {"tau": 0.01},
}


def baird_curves(updates=5_000):
    """The largest ``|v(s)|`` after each update of every :data:`BAIRD_VARIANTS`."""
    return {name: baird_td(updates, **kwargs) for name, kwargs in BAIRD_VARIANTS.items()}


def plot_baird(curves):
    """The curves of :func:`baird_curves` on a log scale."""
    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    for name, curve in curves.items():
        ax.semilogy(np.arange(1, len(curve) + 1), curve, label=name)
    ax.set(
        xlabel="update",
        ylabel=r"largest $|v(s)|$ (every true value is 0)",
        title="Baird's counterexample: semi-gradient TD, off-policy",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# Overestimation, measured (shipped: benchmarks/bench_overestimation.py)
# ---------------------------------------------------------------------------

#: Seeds of the shipped overestimation runs; the budget was chosen on seeds 0 and 1.
OVERESTIMATION_SEEDS = range(300, 304)
#: Steps of each overestimation run (no early stop), and start states scored per network.
OVERESTIMATION_BUDGET, OVERESTIMATION_STARTS = 20_000, 20
OVERESTIMATION_FILE = CHECKPOINT_DIR / "reliable_overestimation.npz"
#: The two recipes compared: TUNED as it is, and with Double DQN targets.
OVERESTIMATION_VARIANTS = {"DQN": TUNED, "Double DQN": TUNED.replace(double_dqn=True)}


def overestimation_run(variant, seed, budget=OVERESTIMATION_BUDGET):
    """Train ``variant`` for ``budget`` steps of CartPole-v1, then score its start states.

    Returns:
        tuple: ``(predicted, obtained)`` of
        :func:`~tutorial_lib.dqn_fixes.start_state_values` on
        :data:`OVERESTIMATION_STARTS` start states (reset seeds from
        :data:`~tutorial_lib.experiments.runs.HELD_OUT_EVAL_SEED`).
    """
    config = OVERESTIMATION_VARIANTS[check_choice("variant", variant, OVERESTIMATION_VARIANTS)]
    run = RunConfig(env_id="CartPole-v1", max_episodes=None, max_steps=budget)
    result = train_dqn("CartPole-v1", config, seed=seed, run=run, progress=False)
    env = make_cartpole("v1")
    try:
        return start_state_values(
            result.network, env, OVERESTIMATION_STARTS, HELD_OUT_EVAL_SEED, config.gamma
        )
    finally:
        env.close()


def _overestimation_job(job):
    return overestimation_run(*job)


def run_overestimation(seeds=OVERESTIMATION_SEEDS, budget=OVERESTIMATION_BUDGET, jobs=2):
    """:func:`overestimation_run` of both variants on every seed, ``jobs`` at a time.

    Returns:
        dict: ``variants`` (names), ``seeds``, ``budget``, ``predicted`` and ``obtained``
        (arrays ``(variant, seed, start state)``).
    """
    seeds = [check_positive_int("seeds", s, minimum=0) for s in seeds]
    work = [(v, s, budget) for v in OVERESTIMATION_VARIANTS for s in seeds]
    pairs = list(map_in_processes(_overestimation_job, work, jobs))
    shape = (len(OVERESTIMATION_VARIANTS), len(seeds), -1)
    return {
        "variants": list(OVERESTIMATION_VARIANTS),
        "seeds": np.array(seeds),
        "budget": budget,
        "predicted": np.array([p for p, _ in pairs]).reshape(shape),
        "obtained": np.array([o for _, o in pairs]).reshape(shape),
    }


def save_overestimation(data, path=OVERESTIMATION_FILE):
    """Write :func:`run_overestimation`'s result to ``path`` (npz); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **{k: np.asarray(v) for k, v in data.items()})
    return path


def load_overestimation(path=OVERESTIMATION_FILE):
    """Read a file of :func:`save_overestimation` (the shipped one by default)."""
    with load_shipped(path, "bench_overestimation.py") as f:
        return {
            "variants": [str(v) for v in f["variants"]],
            "seeds": f["seeds"],
            "budget": int(f["budget"]),
            "predicted": f["predicted"],
            "obtained": f["obtained"],
        }


def overestimation_numbers(data):
    """``reliable_over_dqn`` and ``reliable_over_double`` (median over seeds of the mean
    overestimate, predicted minus obtained, of each network's start states),
    ``reliable_over_above_max`` (DQN networks whose mean prediction exceeds the largest
    value a return can have, ``reliable_over_ceiling = 1 / (1 - gamma)``) and
    ``reliable_over_seeds``."""
    gap = (data["predicted"] - data["obtained"]).mean(axis=2)
    ceiling = 1.0 / (1.0 - TUNED.gamma)
    dqn = data["variants"].index("DQN")
    return {
        "reliable_over_dqn": float(np.median(gap[dqn])),
        "reliable_over_double": float(np.median(gap[data["variants"].index("Double DQN")])),
        "reliable_over_above_max": int((data["predicted"][dqn].mean(axis=1) > ceiling).sum()),
        "reliable_over_ceiling": ceiling,
        "reliable_over_seeds": len(data["seeds"]),
    }


def plot_overestimation(data):
    """Per network: its mean predicted start value against the mean discounted return."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ceiling = 1.0 / (1.0 - TUNED.gamma)
    for k, (name, marker) in enumerate(zip(data["variants"], "os", strict=False)):
        ax.scatter(
            data["obtained"][k].mean(axis=1), data["predicted"][k].mean(axis=1),
            marker=marker, label=name, alpha=0.8,
        )  # fmt: skip
    low = min(data["obtained"].mean(axis=2).min(), data["predicted"].mean(axis=2).min()) - 2
    ax.plot([low, ceiling + 2], [low, ceiling + 2], "k--", lw=0.8, label="predicted = obtained")
    ax.axhline(ceiling, color="grey", lw=0.8, ls=":", label=r"$1/(1-\gamma)$, the largest value")
    ax.set(
        xlabel="discounted return the greedy policy obtains",
        ylabel=r"predicted $\max_a Q(s_0, a)$",
        title=f"start states, after {spaced(data['budget'])} steps",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------
# The tuned preset on held-out seeds
# ---------------------------------------------------------------------------


def tuned_numbers(runs, held_out):
    """The glued numbers of :func:`~tutorial_lib.experiments.runs.tuned_runs`, scored by
    :func:`~tutorial_lib.experiments.runs.held_out_means`.

    ``reliable_tuned_solved`` (runs solved), ``reliable_tuned_seeds`` (runs),
    ``reliable_tuned_median_steps`` (median environment steps to solve, NaN if none solved),
    and of the held-out scores of the solved runs ``reliable_tuned_heldout_min`` and
    ``reliable_tuned_heldout_median`` (NaN if none solved), and
    ``reliable_tuned_check_median``, the median score of the checks that stopped them.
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
        "reliable_tuned_solved": sum(r.solved for r in runs),
        "reliable_tuned_seeds": len(runs),
        "reliable_tuned_median_steps": median_or_nan(solved_steps),
        "reliable_tuned_heldout_min": min(scores, default=float("nan")),
        "reliable_tuned_heldout_median": median_or_nan(scores),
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
    yield Item("huber", figure=plot_huber())
    yield Item("baird", figure=plot_baird(baird_curves()))
    over = load_overestimation()  # shipped: see benchmarks/bench_overestimation.py
    yield Item(
        "overestimation", figure=plot_overestimation(over), numbers=overestimation_numbers(over)
    )
    ladder = load_ladder()  # shipped: see benchmarks/bench_ladder.py
    yield Item("fixes_ladder", figure=plot_ladder(ladder), numbers=ladder_numbers(ladder))
    yield Item("ladder_profiles", figure=plot_ladder_profiles(ladder))
    tuned = tuned_runs(TUNED_SEEDS, budget=budget["tuned_budget"])
    yield Item("tuned", numbers=tuned_numbers(tuned, held_out_means(tuned)))
    episode = greedy_episode(tuned[0].network)
    yield Item(
        "tuned_agent", frames=even_frames(episode.frames, ANIMATION_FRAMES), fps=ANIMATION_FPS
    )
    yield from stability.items(quick)  # "Staying solved"
    yield from transfer.items(quick)  # "Moving DQN to a new environment"
