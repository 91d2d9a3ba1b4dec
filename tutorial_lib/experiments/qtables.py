"""Q-tables, the page: its figures, tables, animation and quoted numbers.

The page ``book/02_qtables.md`` calls these functions; :func:`items` calls
the same ones, in page order, for ``tutorial-lib figures --chapter 2``.
"""

import dataclasses
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib._stats import median_or_nan
from tutorial_lib.experiments import Item
from tutorial_lib.experiments.gym_setup import cap_frames
from tutorial_lib.gym_setup import Table, make_cartpole, random_policy
from tutorial_lib.qtable import (
    CHAN_CONFIG,
    TUNED_CONFIG,
    cartpole_discretizer,
    evaluate_greedy,
    greedy_policy,
    train_q_learning,
)

#: The chapter's bins for (x, x_dot, theta, theta_dot), those of ``TUNED_CONFIG``.
BINS = TUNED_CONFIG.bins

#: Frames per second of the greedy agent's animation.
ANIMATION_FPS = 30


# --------------------------------------------------------------------------
# Bins
# --------------------------------------------------------------------------


def plot_table_size(max_bins=20):
    """The number of Q-table entries against the bins per dimension (log scale).

    Args:
        max_bins: the largest number of bins per dimension drawn.

    Returns:
        A matplotlib ``Figure``.
    """
    bins_per_dim = np.arange(1, max_bins + 1)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.semilogy(bins_per_dim, 2 * bins_per_dim**4, "o-", label="4 dimensions binned, 2 actions")
    ax.semilogy(bins_per_dim, 2 * bins_per_dim**2, "s-", label="only angle and angular velocity")
    ax.axhline(2 * 6 * 3, color="C3", lw=0.8, ls="--")
    ax.annotate("this chapter's table: 6 x 3 bins, 36 entries", (1.2, 2 * 6 * 3 * 1.4), color="C3")
    ax.set(xlabel="bins per dimension", ylabel="entries in the Q-table", xticks=bins_per_dim[::2])
    ax.legend(loc="lower right")
    fig.tight_layout()
    return fig


def random_visits(episodes=200, seed=0):
    """Every observation a random policy sees in CartPole-v1 episodes.

    Args:
        episodes: number of episodes, reset with seeds ``0, 1, ..., episodes - 1``.
        seed: seed of the random policy.

    Returns:
        numpy array of shape ``(steps, 4)``: the observation before every step.
    """
    env = make_cartpole("v1")
    policy = random_policy(env.action_space, seed=seed)
    visited = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        done = False
        while not done:
            visited.append(obs)
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            done = terminated or truncated
    return np.array(visited)


def plot_bin_edges(visited, discretizer):
    """Histograms of the visited pole angles and angular velocities, with the bin edges.

    Args:
        visited: observations, shape ``(steps, 4)``, e.g. from :func:`random_visits`.
        discretizer: the :class:`~tutorial_lib.qtable.Discretizer` whose edges are drawn.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    for ax, dim, name, unit in [
        (axes[0], 2, "pole angle", "degrees"),
        (axes[1], 3, "pole angular velocity", "degrees/s"),
    ]:
        ax.hist(np.degrees(visited[:, dim]), bins=60, color="0.75")
        for edge in np.degrees(discretizer.edges[dim]):
            ax.axvline(edge, color="C3", lw=1)
        ax.set(xlabel=f"{name} ({unit})", ylabel="steps", title=f"{discretizer.bins[dim]} bins")
    fig.suptitle("Bin edges (red) over the states a random policy visits", y=1.0)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------


@dataclass
class TrainingStudy:
    """Both recipes trained on the same seeds.

    Attributes:
        seeds: the seeds, in order.
        runs: one :class:`~tutorial_lib.qtable.QLearningResult` per seed, book recipe.
        chan_runs: one per seed, Chan's recipe.
    """

    seeds: list
    runs: list
    chan_runs: list


def training_study(seeds=range(5), episodes=250, chan_episodes=600):
    """Train the book's recipe and Chan's on CartPole-v1 with the same seeds.

    The book's recipe (``TUNED_CONFIG``) trains for all ``episodes``, not
    stopping at the solve point; Chan's (``CHAN_CONFIG``) stops when solved.

    Args:
        seeds: the training seeds.
        episodes: episodes of every run of the book's recipe.
        chan_episodes: at most this many episodes of every run of Chan's recipe.

    Returns:
        A :class:`TrainingStudy`.
    """
    seeds = list(seeds)
    runs = [
        train_q_learning(
            make_cartpole("v1"),
            config=TUNED_CONFIG,
            episodes=episodes,
            seed=seed,
            stop_when_solved=False,
            progress=False,
        )
        for seed in seeds
    ]
    chan_runs = [
        train_q_learning(
            make_cartpole("v1"),
            config=CHAN_CONFIG,
            episodes=chan_episodes,
            seed=seed,
            progress=False,
        )
        for seed in seeds
    ]
    return TrainingStudy(seeds, runs, chan_runs)


def training_numbers(study):
    """The numbers the page quotes about the training runs.

    Args:
        study: a :class:`TrainingStudy`.

    Returns:
        dict of the glue names ``qtables_n_seeds``, ``qtables_n_solved``,
        ``qtables_median_solved``, ``qtables_min_solved``, ``qtables_max_solved`` (episodes
        to solve, book recipe), ``qtables_chan_n_solved``, ``qtables_chan_median``,
        ``qtables_median_time`` (seconds of training until solved),
        ``qtables_failures`` (the seeds that did not solve, or ``"none"``) and
        ``qtables_eps_floor_episode`` (first episode at the epsilon floor, first seed).
    """
    runs = study.runs
    solved = [r.solved_episode for r in runs if r.solved]
    chan_solved = [r.solved_episode for r in study.chan_runs if r.solved]
    failed = [seed for seed, r in zip(study.seeds, runs, strict=True) if not r.solved]
    # Wall-clock time until the solve point, pro rata of the steps taken by then.
    time_to_solved = [
        r.wall_time_s * r.lengths[: r.solved_episode].sum() / r.env_steps for r in runs if r.solved
    ]
    at_floor = np.flatnonzero(runs[0].epsilons <= runs[0].config.epsilon_floor)
    return {
        "qtables_n_seeds": len(runs),
        "qtables_n_solved": len(solved),
        "qtables_median_solved": median_or_nan(solved),
        "qtables_min_solved": min(solved) if solved else 0,
        "qtables_max_solved": max(solved) if solved else 0,
        "qtables_chan_n_solved": len(chan_solved),
        "qtables_chan_median": median_or_nan(chan_solved),
        "qtables_median_time": median_or_nan(time_to_solved),
        "qtables_failures": ", ".join(map(str, failed)) if failed else "none",
        "qtables_eps_floor_episode": int(at_floor[0]) if at_floor.size else None,
    }


def plot_training(study):
    """The training returns of every seed of the book's recipe, their median and solve points.

    Args:
        study: a :class:`TrainingStudy`.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, ax = plt.subplots(figsize=(8, 3.8))
    returns = np.array([r.returns for r in study.runs])
    for seed, r in zip(study.seeds, study.runs, strict=True):
        ax.plot(r.returns, lw=0.6, alpha=0.6, label=f"seed {seed}")
        if r.solved:
            ax.axvline(r.solved_episode, color="0.5", lw=0.5, ls=":")
    ax.plot(np.median(returns, axis=0), color="k", lw=2, label="median of the seeds")
    ax.axhline(475, color="C3", lw=0.8, ls="--", label="threshold 475")
    ax.set(
        xlabel="episode",
        ylabel="return (steps balanced)",
        ylim=(0, 520),
        title="Tabular Q-learning on CartPole-v1, book recipe (dotted: solve points)",
    )
    ax.legend(loc="lower right", fontsize=8, ncol=2)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# The learned table
# --------------------------------------------------------------------------


def _describe(edges, i, unit):
    lo = "-inf" if i == 0 else f"{edges[i]:.0f}"
    hi = "+inf" if i == len(edges) - 2 else f"{edges[i + 1]:.0f}"
    return f"{lo} to {hi} {unit}"


def learned_table(result):
    """The rows of a trained table, each state described by its angle and angular-velocity bins.

    Args:
        result: a :class:`~tutorial_lib.qtable.QLearningResult` of a table that
            bins only the pole's angle and angular velocity.

    Returns:
        A :class:`~tutorial_lib.gym_setup.Table`: row, pole angle, angular
        velocity, both Q-values and the greedy action.
    """
    disc, q = result.discretizer, result.q_table
    theta_edges = np.degrees(disc.edges[2])
    omega_edges = np.degrees(disc.edges[3])
    rows = []
    for s in range(disc.n_states):
        _, _, i_theta, i_omega = disc.unravel(s)
        left, right = q[s]
        best = "left" if left > right else "right"
        rows.append(
            (
                s,
                _describe(theta_edges, i_theta, "deg"),
                _describe(omega_edges, i_omega, "deg/s"),
                float(left),
                float(right),
                best,
            )
        )
    headers = ("row", "pole angle", "angular velocity", "Q(s, left)", "Q(s, right)", "greedy")
    return Table(headers, rows)


def plot_greedy_action(result):
    """Heatmap of ``Q(s, right) - Q(s, left)`` over the angle and angular-velocity bins.

    Each cell is labelled with its greedy action (R, L, or ? for a tie).

    Args:
        result: a :class:`~tutorial_lib.qtable.QLearningResult` of a table that
            bins only the pole's angle and angular velocity.

    Returns:
        A matplotlib ``Figure``.
    """
    disc = result.discretizer
    theta_edges = np.degrees(disc.edges[2])
    omega_edges = np.degrees(disc.edges[3])
    grid = result.q_table.reshape(disc.bins[2], disc.bins[3], 2)
    advantage = grid[..., 1] - grid[..., 0]  # > 0: push right is better
    fig, ax = plt.subplots(figsize=(5.5, 4))
    limit = np.abs(advantage).max() or 1.0
    im = ax.pcolormesh(
        omega_edges, theta_edges, advantage, cmap="coolwarm", vmin=-limit, vmax=limit
    )
    for i in range(disc.bins[2]):
        for j in range(disc.bins[3]):
            label = "R" if advantage[i, j] > 0 else ("L" if advantage[i, j] < 0 else "?")
            x = (omega_edges[j] + omega_edges[j + 1]) / 2
            y = (theta_edges[i] + theta_edges[i + 1]) / 2
            ax.text(x, y, label, ha="center", va="center", fontsize=12)
    fig.colorbar(im, label="Q(s, right) - Q(s, left)")
    ax.set(
        xlabel="pole angular velocity (degrees/s; outer bins extend to infinity)",
        ylabel="pole angle (degrees)",
        title="Greedy action of the learned table",
    )
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# The trained agent
# --------------------------------------------------------------------------


def greedy_returns(result, episodes=20, seed=1000):
    """Returns of the table's greedy policy on new CartPole-v1 episodes.

    Args:
        result: a :class:`~tutorial_lib.qtable.QLearningResult`.
        episodes: number of episodes.
        seed: seed of the first reset.

    Returns:
        numpy array of the returns.
    """
    return evaluate_greedy(
        make_cartpole("v1"), result.q_table, result.discretizer, episodes=episodes, seed=seed
    )


@dataclass
class GreedyEpisode:
    """One recorded episode of a table's greedy policy.

    Attributes:
        frames: the rendered frames, the first state included.
        cart_x: the cart's position after every step.
        length: the number of steps.
    """

    frames: list
    cart_x: np.ndarray
    length: int


def greedy_episode(result, seed=1000):
    """Run and render one episode of the table's greedy policy on CartPole-v1.

    Args:
        result: a :class:`~tutorial_lib.qtable.QLearningResult`.
        seed: the seed of the episode.

    Returns:
        A :class:`GreedyEpisode`.
    """
    env = make_cartpole("v1", render_mode="rgb_array")
    policy = greedy_policy(result.q_table, result.discretizer)
    obs, _ = env.reset(seed=seed)
    frames, cart_x, done = [env.render()], [], False
    while not done:
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        frames.append(env.render())
        cart_x.append(float(obs[0]))
        done = terminated or truncated
    return GreedyEpisode(frames, np.array(cart_x), len(cart_x))


def greedy_numbers(returns, episode):
    """``qtables_greedy_mean``, and ``qtables_cart_min`` / ``qtables_cart_max`` of the recorded episode.

    Args:
        returns: the returns of :func:`greedy_returns`.
        episode: the :class:`GreedyEpisode` of :func:`greedy_episode`.

    Returns:
        dict of the three numbers.
    """
    return {
        "qtables_greedy_mean": float(np.mean(returns)),
        "qtables_cart_min": float(episode.cart_x.min()),
        "qtables_cart_max": float(episode.cart_x.max()),
    }


#: The finer bins of the page's finer-bins exercise: four times as many angular-velocity bins.
FINE_BINS = (1, 1, 6, 12)


def finer_bins_numbers(seeds=range(5), episodes=300):
    """The finer-bins exercise: the book's recipe with :data:`FINE_BINS`, how many seeds solve.

    Args:
        seeds: the training seeds.
        episodes: at most this many episodes per run (it stops when solved).

    Returns:
        dict: ``qtables_fine_solved`` (runs that solved CartPole-v1), ``qtables_fine_seeds`` and
        ``qtables_fine_episodes``.
    """
    config = dataclasses.replace(TUNED_CONFIG, bins=FINE_BINS)
    runs = [
        train_q_learning(
            make_cartpole("v1"), config=config, episodes=episodes, seed=s, progress=False
        )
        for s in seeds
    ]
    return {
        "qtables_fine_solved": sum(r.solved_episode is not None for r in runs),
        "qtables_fine_seeds": len(runs),
        "qtables_fine_episodes": episodes,
    }


def items(quick=False):
    """Yield the chapter's figures, animation and numbers, in page order.

    The page's budgets are five seeds of 250 episodes (and at most 600 for
    Chan's recipe), about half a minute.

    Args:
        quick: two seeds of 60 episodes each instead, to check the plumbing
            in seconds (the numbers are then not the book's).

    Yields:
        :class:`~tutorial_lib.experiments.Item` objects.
    """
    yield Item("table_size", figure=plot_table_size())
    disc = cartpole_discretizer(bins=BINS)
    yield Item("bin_edges", figure=plot_bin_edges(random_visits(episodes=200, seed=0), disc))
    if quick:
        study = training_study(seeds=range(2), episodes=60, chan_episodes=60)
    else:
        study = training_study(seeds=range(5), episodes=250, chan_episodes=600)
    yield Item("training", figure=plot_training(study), numbers=training_numbers(study))
    result = study.runs[0]
    yield Item("greedy_action", figure=plot_greedy_action(result))
    returns = greedy_returns(result, episodes=20, seed=1000)
    episode = greedy_episode(result, seed=1000)
    yield Item(
        "greedy_episode",
        frames=cap_frames(episode.frames),
        fps=ANIMATION_FPS,
        numbers=greedy_numbers(returns, episode),
    )
    fine = finer_bins_numbers(seeds=range(2), episodes=60) if quick else finer_bins_numbers()
    yield Item("finer_bins", numbers=fine)
