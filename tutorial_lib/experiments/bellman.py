"""The Bellman update, the page: its figures and quoted numbers.

The page ``book/03_bellman.md`` calls these functions; :func:`items` calls
the same ones, in page order, for ``tutorial-lib figures --chapter 3``.
"""

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from tutorial_lib.bellman import (
    TabularQLearner,
    bellman_target,
    corridor,
    q_update,
    q_value_iteration,
    td_error,
)
from tutorial_lib.experiments import Item
from tutorial_lib.experiments.plots import figure_frame
from tutorial_lib.qtable import (
    TUNED_CONFIG,
    exponential_schedule,
    linear_schedule,
    log10_schedule,
)

#: Name of the guide's schedule in :func:`exploration_schedules`.
GUIDE = "the guide: log10, decay 0.995"
#: Name of M. Chan's schedule in :func:`exploration_schedules`.
CHAN = "Chan: log10, decay 1/25"
#: Name of the book's schedule (the ``TUNED_CONFIG`` of "Q-tables") in :func:`exploration_schedules`.
BOOK = "this book (Q-tables): log10, decay 1/10"


# --------------------------------------------------------------------------
# The worked example
# --------------------------------------------------------------------------


def worked_example_numbers(q_value=2.0, reward=1.0, next_q_values=(3.0, 5.0), gamma=0.9, alpha=0.1):
    """The worked example's target, TD error and new value.

    Args:
        q_value: the old estimate ``Q(s, a)``.
        reward: the reward of the step.
        next_q_values: the Q-values of the state reached.
        gamma: the discount factor.
        alpha: the learning rate.

    Returns:
        dict of the glue names ``bellman_target``, ``bellman_new_q`` and ``bellman_td``.
    """
    target = bellman_target(reward, np.array(next_q_values), terminated=False, gamma=gamma)
    return {
        "bellman_target": target,
        "bellman_new_q": q_update(q_value=q_value, target=target, alpha=alpha),
        "bellman_td": td_error(q_value, target),
    }


def plot_corridor(n_states=5):
    """The corridor's cells, with the goal on the right and the fall on the left.

    Args:
        n_states: number of cells.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, ax = plt.subplots(figsize=(7, 1.3))
    for s in range(n_states):
        ax.add_patch(Rectangle((s, 0), 0.95, 0.9, fc="#e8eef7", ec="k"))
        ax.text(s + 0.47, 0.45, str(s), ha="center", va="center", fontsize=14)
    ax.add_patch(Rectangle((n_states + 0.05, 0), 0.9, 0.9, fc="#b9e6b1", ec="k"))
    ax.text(n_states + 0.5, 0.45, "goal\n+1", ha="center", va="center")
    ax.add_patch(Rectangle((-1.0, 0), 0.9, 0.9, fc="#f4c7c3", ec="k"))
    ax.text(-0.55, 0.45, "fall\n0", ha="center", va="center")
    ax.set(xlim=(-1.1, n_states + 1.1), ylim=(-0.1, 1.0))
    ax.axis("off")
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# Q-learning on the corridor
# --------------------------------------------------------------------------


def error_curve(mdp, gamma, alpha, seed, n_updates=3000, epsilon=0.3):
    """The largest ``|Q - Q*|`` of a Q-learning run, before and after every update.

    Args:
        mdp: a :class:`~tutorial_lib.bellman.DeterministicMDP`.
        gamma: the discount factor.
        alpha: the learning rate.
        seed: the seed of the :class:`~tutorial_lib.bellman.TabularQLearner`.
        n_updates: number of updates.
        epsilon: the exploration probability.

    Returns:
        numpy array of ``n_updates + 1`` errors.
    """
    q_star = q_value_iteration(mdp, gamma).q
    learner = TabularQLearner(mdp, gamma=gamma, alpha=alpha, epsilon=epsilon, seed=seed)
    history = learner.run(n_updates)
    return np.abs(history - q_star).max(axis=(1, 2))


def error_curves(mdp, gamma=0.9, alpha=0.5, seeds=range(5), n_updates=3000):
    """:func:`error_curve` for every seed.

    Returns:
        numpy array of shape ``(len(seeds), n_updates + 1)``.
    """
    return np.array([error_curve(mdp, gamma, alpha, seed, n_updates) for seed in seeds])


def first_below(curve, tol=1e-3):
    """The first update after which the error is below ``tol``, or None if it never is."""
    below = np.flatnonzero(np.asarray(curve) < tol)
    return int(below[0]) if below.size else None


def convergence_numbers(curves):
    """``bellman_updates_1e3_median`` and ``bellman_final_err_max`` of the seeds' error curves.

    Args:
        curves: the array of :func:`error_curves`.

    Returns:
        dict: the median number of updates to get within 0.001 of Q* (None
        unless every seed does), and the largest final error.
    """
    below = [first_below(c) for c in curves]
    return {
        "bellman_updates_1e3_median": None if None in below else float(np.median(below)),
        "bellman_final_err_max": float(curves[:, -1].max()),
    }


def plot_error_curves(curves, gamma=0.9, alpha=0.5):
    """The error curves of :func:`error_curves`, one line per seed, log scale.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, ax = plt.subplots(figsize=(7, 3.3))
    for seed, curve in enumerate(curves):
        ax.semilogy(np.maximum(curve, 1e-16), lw=1, label=f"seed {seed}")
    ax.set(
        xlabel="updates",
        ylabel="max |Q - Q*|",
        ylim=(1e-16, 2),
        title=f"Q-learning on the corridor (gamma {gamma}, alpha {alpha})",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def alpha_study(mdp, alphas=(0.1, 0.2, 0.5, 1.0), gamma=0.9, seeds=range(5)):
    """:func:`error_curves` for several learning rates.

    Returns:
        dict from each alpha to its array of error curves.
    """
    return {alpha: error_curves(mdp, gamma, alpha, seeds) for alpha in alphas}


def alpha_numbers(study):
    """The alpha study's numbers the page quotes.

    Args:
        study: the dict of :func:`alpha_study`; it must hold alphas 0.1, 0.2 and 1.

    Returns:
        dict with ``bellman_alpha_small_final`` (median final error for alpha 0.1)
        and ``bellman_alpha_02`` / ``bellman_alpha_one`` (median updates to get within
        0.001 of Q* for alpha 0.2 and 1, None unless every seed does).
    """
    to_1e3 = {}
    for alpha, runs in study.items():
        reached = [first_below(r) for r in runs]
        to_1e3[alpha] = None if None in reached else float(np.median(reached))
    return {
        "bellman_alpha_small_final": float(np.median(study[0.1][:, -1])),
        "bellman_alpha_02": to_1e3[0.2],
        "bellman_alpha_one": to_1e3[1.0],
    }


def plot_alpha_study(study):
    """The median error curve of every alpha of :func:`alpha_study`.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, ax = plt.subplots(figsize=(7, 3.3))
    for alpha, runs in study.items():
        ax.semilogy(np.median(np.maximum(runs, 1e-16), axis=0), label=f"alpha = {alpha}")
    n_seeds = len(next(iter(study.values())))
    ax.set(xlabel="updates", ylabel=f"median over {n_seeds} seeds of max |Q - Q*|", ylim=(1e-16, 2))
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# Gamma
# --------------------------------------------------------------------------


def endless_corridor(n_states=5):
    """The corridor made to look like CartPole: +1 every step, and the left wall bounces."""
    return corridor(n_states, goal_reward=1.0, step_reward=1.0, left_wall="bounce")


def plot_gamma_study(mdp, sweeps=200):
    """Left: ``Q*(cell, right)`` for several gammas. Right: value iteration on the endless corridor.

    Args:
        mdp: the corridor of the left panel.
        sweeps: value-iteration sweeps drawn on the right.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.3))
    for gamma in [0.5, 0.9, 0.99, 1.0]:
        axes[0].plot(q_value_iteration(mdp, gamma).q[:, 1], "o-", label=f"gamma = {gamma}")
    axes[0].set(
        xlabel="cell",
        ylabel="Q*(cell, right)",
        xticks=range(mdp.n_states),
        title="Corridor: the goal seen from each cell",
    )
    axes[0].legend(fontsize=8)

    endless = endless_corridor(mdp.n_states)
    for gamma in [0.9, 0.99, 1.0]:
        n = q_value_iteration(endless, gamma, max_iterations=sweeps).iterations
        # The largest Q-value after k sweeps, for k = 1 .. n.
        largest = [
            q_value_iteration(endless, gamma, max_iterations=k).q.max() for k in range(1, n + 1)
        ]
        converges = q_value_iteration(endless, gamma).converged
        label = f"gamma = {gamma}" + ("" if converges else " (no limit)")
        axes[1].plot(np.arange(1, n + 1), largest, label=label)
    axes[1].set(
        xlabel="value-iteration sweeps",
        ylabel="largest Q-value",
        title="+1 per step, and the episode never ends",
    )
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


def gamma_numbers(mdp):
    """``bellman_gamma1_sweeps`` (sweeps to converge with gamma 1) and ``bellman_endless_099``.

    Args:
        mdp: the corridor.

    Returns:
        dict of the two numbers; the second is the largest Q-value of the
        endless corridor with gamma 0.99.
    """
    return {
        "bellman_gamma1_sweeps": q_value_iteration(mdp, 1.0).iterations,
        "bellman_endless_099": float(
            q_value_iteration(endless_corridor(mdp.n_states), 0.99).q.max()
        ),
    }


# --------------------------------------------------------------------------
# Exploration schedules
# --------------------------------------------------------------------------


def exploration_schedules(episodes=500):
    """Epsilon over the episodes for the guide's, Chan's, the book's and two other schedules.

    Args:
        episodes: number of episodes, from 0.

    Returns:
        dict from a schedule's name (:data:`GUIDE`, :data:`CHAN`, :data:`BOOK`
        and two more) to its list of values.
    """
    e = range(episodes)
    return {
        GUIDE: [log10_schedule(i, 1.0, 0.01, 0.995) for i in e],
        CHAN: [log10_schedule(i, 1.0, 0.01, 1 / 25) for i in e],
        BOOK: [TUNED_CONFIG.epsilon(i) for i in e],
        "exponential, x0.99 per episode": [exponential_schedule(i, 1.0, 0.01, 0.99) for i in e],
        "linear over 300 episodes": [linear_schedule(i, 1.0, 0.01, 300) for i in e],
    }


def floor_episodes(schedules, floor=0.01):
    """The first episode at which each schedule is at ``floor`` (None if never)."""
    first = {}
    for name, values in schedules.items():
        at_floor = np.flatnonzero(np.array(values) <= floor)
        first[name] = int(at_floor[0]) if at_floor.size else None
    return first


def schedule_numbers(schedules):
    """The schedules' numbers the page quotes.

    Args:
        schedules: the dict of :func:`exploration_schedules`.

    Returns:
        dict with ``bellman_guide_floor``, ``bellman_chan_floor`` and ``bellman_book_floor``
        (first episode at the floor) and ``bellman_guide_eps8`` (the guide's
        epsilon at episode 8).
    """
    floor_at = floor_episodes(schedules)
    return {
        "bellman_guide_floor": floor_at[GUIDE],
        "bellman_guide_eps8": schedules[GUIDE][8],
        "bellman_chan_floor": floor_at[CHAN],
        "bellman_book_floor": floor_at[BOOK],
    }


def plot_schedules(schedules):
    """Every schedule of :func:`exploration_schedules`, labelled with its floor episode.

    Returns:
        A matplotlib ``Figure``.
    """
    floor_at = floor_episodes(schedules)
    n_episodes = len(next(iter(schedules.values())))
    fig, ax = plt.subplots(figsize=(8, 3.5))
    styles = ["-", "--", "-", ":", "-."]
    for (name, values), style in zip(schedules.items(), styles, strict=True):
        ax.plot(
            np.arange(n_episodes),
            values,
            style,
            lw=2 if "guide" in name else 1.2,
            label=f"{name} (at the floor from episode {floor_at[name]})",
        )
    ax.set(xlabel="episode", ylabel="epsilon", xlim=(0, n_episodes))
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# Two lab widgets as players of precomputed frames (no kernel needed)
# --------------------------------------------------------------------------

#: Frames per second of the two players of precomputed frames (stepper and explorer).
ANIMATION_FPS = 2

#: The decays of the schedule explorer's frames, slowest decay last.
EXPLORER_DECAYS = (1.0, 0.995, 0.5, 0.25, 0.1, 1 / 25, 1 / 50, 1 / 100)


def schedule_explorer_frames(decays=EXPLORER_DECAYS, episodes=300, floor=0.01):
    """The epsilon-schedule explorer as frames: one picture of the log10 schedule per decay.

    Each frame draws ``log10_schedule(e, 1.0, floor, d)`` over the episodes for one decay
    ``d`` (the guide's 0.995 among them, drawn in grey on every frame for comparison) and
    writes the episode at which it reaches the floor. A page plays them with
    :func:`~tutorial_lib.gym_setup.frames_to_html`: its slider is the decay.

    Args:
        decays: the decays, one frame each, in slider order.
        episodes: the episodes drawn, from 0.
        floor: the schedule's floor.

    Returns:
        tuple: ``(frames, floors)``, a list of RGB frames and, per decay, the first
        episode at the floor (``None`` when it is not reached within ``episodes``).
    """
    e = np.arange(episodes)
    guide = [log10_schedule(i, 1.0, floor, 0.995) for i in e]
    frames, floors = [], []
    for d in decays:
        values = np.array([log10_schedule(i, 1.0, floor, d) for i in e])
        at_floor = np.flatnonzero(values <= floor)
        first = int(at_floor[0]) if at_floor.size else None
        floors.append(first)
        fig = plt.Figure(figsize=(6.4, 2.8), dpi=80)
        ax = fig.add_subplot()
        ax.plot(e, guide, color="0.7", lw=1.5, label="the guide (decay 0.995)")
        ax.plot(e, values, color="C0", lw=2.2, label=f"decay d = {d:.3g}")
        where = "never" if first is None else f"at episode {first}"
        ax.set_title(
            f"epsilon = max({floor}, min(1, 1 - log10((e + 1) d))): floor reached {where}",
            fontsize=9,
        )
        ax.set(xlabel="episode e", ylabel="epsilon", ylim=(-0.03, 1.05), xlim=(0, episodes - 1))
        ax.legend(fontsize=8, loc="upper right")
        fig.tight_layout()
        frames.append(figure_frame(fig))
    return frames, floors


def _draw_table(ax, q, highlight, n_states):
    ax.imshow(q.T, cmap="Blues", vmin=0, vmax=1, aspect="auto")
    for s in range(n_states):
        for a in range(2):
            ax.text(s, a, f"{q[s, a]:.3f}", ha="center", va="center", fontsize=9)
    if highlight is not None:
        s, a = highlight
        ax.add_patch(Rectangle((s - 0.5, a - 0.5), 1, 1, fill=False, ec="tab:red", lw=3))
    ax.set_xticks(range(n_states), [f"cell {s}" for s in range(n_states)])
    ax.set_yticks([0, 1], ["left", "right"])


def bellman_stepper_frames(n_updates=60, gamma=0.9, alpha=0.5, epsilon=0.3, seed=0, n_states=5):
    """The Bellman step-through as frames: the corridor's Q-table after each update.

    A :class:`~tutorial_lib.bellman.TabularQLearner` on ``corridor(n_states)`` takes
    ``n_updates`` steps; frame 0 is the all-zero table and frame ``k`` the table after
    update ``k``, with the changed entry framed in red and the update's arithmetic written
    out (the target, the TD error and the new value). A page plays them with
    :func:`~tutorial_lib.gym_setup.frames_to_html`: its slider is the update.

    Args:
        n_updates: how many updates (frames after the first).
        gamma: the discount.
        alpha: the learning rate.
        epsilon: the exploration probability.
        seed: the learner's seed.
        n_states: the corridor's cells.

    Returns:
        tuple: ``(frames, transitions)``, the ``n_updates + 1`` RGB frames and the
        :class:`~tutorial_lib.bellman.Transition` of each update.
    """
    learner = TabularQLearner(
        corridor(n_states), gamma=gamma, alpha=alpha, epsilon=epsilon, seed=seed
    )
    frames, transitions = [], []
    for k in range(n_updates + 1):
        step = None if k == 0 else learner.step()
        fig = plt.Figure(figsize=(6.4, 3.0), dpi=80)
        ax = fig.add_axes([0.12, 0.12, 0.85, 0.5])
        _draw_table(ax, learner.q, None if step is None else (step.state, step.action), n_states)
        if step is None:
            text = "update 0: every Q starts at 0"
        else:
            transitions.append(step)
            ending = "the episode ends, no bootstrap" if step.terminated else (
                f"{step.reward:g} + {gamma} x max Q(cell {step.next_state}, .)")  # fmt: skip
            action = ["left", "right"][step.action]
            text = (
                f"update {k}: cell {step.state}, {action} -> reward {step.reward:g}, "
                f"{'end' if step.terminated else f'cell {step.next_state}'}\n"
                f"target y = {ending} = {step.target:.3f}\n"
                f"Q <- {step.old_q:.3f} + {alpha} x ({step.target:.3f} - {step.old_q:.3f})"
                f" = {step.new_q:.3f}"
            )
        fig.text(0.02, 0.97, text, va="top", fontsize=9, family="monospace")
        frames.append(figure_frame(fig))
    return frames, transitions


def items(quick=False):
    """Yield the chapter's figures and numbers, in page order.

    The page takes seconds, so ``quick`` changes nothing (the page does not
    read ``TUTORIAL_QUICK_BUILD`` either).

    Args:
        quick: accepted for the common interface of the chapter modules.

    Yields:
        :class:`~tutorial_lib.experiments.Item` objects.
    """
    yield Item("worked_example", numbers=worked_example_numbers())
    mdp = corridor(n_states=5)
    yield Item("corridor", figure=plot_corridor(mdp.n_states))
    yield Item("bellman_stepper", frames=bellman_stepper_frames()[0], fps=ANIMATION_FPS)
    curves = error_curves(mdp, gamma=0.9, alpha=0.5, seeds=range(5))
    yield Item(
        "corridor_errors",
        figure=plot_error_curves(curves, gamma=0.9, alpha=0.5),
        numbers=convergence_numbers(curves),
    )
    study = alpha_study(mdp, alphas=(0.1, 0.2, 0.5, 1.0), gamma=0.9, seeds=range(5))
    yield Item("alpha", figure=plot_alpha_study(study), numbers=alpha_numbers(study))
    yield Item("gamma", figure=plot_gamma_study(mdp, sweeps=200), numbers=gamma_numbers(mdp))
    schedules = exploration_schedules(episodes=500)
    yield Item("schedules", figure=plot_schedules(schedules), numbers=schedule_numbers(schedules))
    yield Item("schedule_explorer", frames=schedule_explorer_frames()[0], fps=ANIMATION_FPS)
