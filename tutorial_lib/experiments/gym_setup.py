"""Gymnasium setup, the page: its figures, animations and quoted numbers.

The page ``book/01_gym_setup.md`` calls these functions; :func:`items` calls
the same ones, in page order, for ``tutorial-lib figures --chapter 1``.
"""

import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib.experiments import Item
from tutorial_lib.gym_setup import (
    Table,
    evaluate_policy,
    even_frames,
    heuristic_policy,
    lookahead_policy,
    make_cartpole,
    random_policy,
    run_episode,
    termination_limits,
)

#: The policies :func:`policy_returns` knows by name.
POLICY_NAMES = ("random", "heuristic", "lookahead")

#: At most this many frames of an animation go into an :class:`~tutorial_lib.experiments.Item`.
MAX_ITEM_FRAMES = 250

#: Frames per second of the chapter's CartPole animations.
ANIMATION_FPS = 15


def cap_frames(frames, max_frames=MAX_ITEM_FRAMES):
    """Keep at most ``max_frames`` evenly spaced frames, first and last included.

    Args:
        frames: a list of frames.
        max_frames: the most frames to keep, an integer ``>= 2``.

    Returns:
        A list of frames (the input list itself when it is short enough).
    """
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    return even_frames(frames, max_frames)


# --------------------------------------------------------------------------
# Observations, limits and versions
# --------------------------------------------------------------------------


def bound_numbers():
    """The observation-space bounds of CartPole-v1 the page quotes.

    Returns:
        dict with ``gym_setup_angle_bound_deg`` (the pole-angle bound, in degrees) and
        ``gym_setup_x_bound`` (the cart-position bound).
    """
    high = make_cartpole("v1").observation_space.high
    return {
        "gym_setup_angle_bound_deg": float(np.degrees(high[2])),
        "gym_setup_x_bound": float(high[0]),
    }


def version_limits():
    """:func:`~tutorial_lib.gym_setup.termination_limits` of both CartPole versions.

    Returns:
        dict ``{"v0": limits, "v1": limits}``.
    """
    return {version: termination_limits(make_cartpole(version)) for version in ("v0", "v1")}


def limit_numbers(limits):
    """The termination limits, time limits and thresholds the page quotes.

    Args:
        limits: the dict of :func:`version_limits`.

    Returns:
        dict of the glue names ``gym_setup_angle_deg``, ``gym_setup_angle_rad``, ``gym_setup_x_limit``
        (from v1), ``gym_setup_v0_steps``, ``gym_setup_v1_steps``, ``gym_setup_v0_threshold`` and
        ``gym_setup_v1_threshold``.
    """
    v0, v1 = limits["v0"], limits["v1"]
    return {
        "gym_setup_angle_deg": v1["angle_deg"],
        "gym_setup_angle_rad": v1["angle_rad"],
        "gym_setup_x_limit": v1["x"],
        "gym_setup_v0_steps": v0["max_episode_steps"],
        "gym_setup_v1_steps": v1["max_episode_steps"],
        "gym_setup_v0_threshold": v0["reward_threshold"],
        "gym_setup_v1_threshold": v1["reward_threshold"],
    }


def versions_table(limits):
    """The table of the two versions' time limits and solve thresholds.

    Args:
        limits: the dict of :func:`version_limits`.

    Returns:
        A :class:`~tutorial_lib.gym_setup.Table`, one row per version.
    """
    return Table(
        ("version", "time limit (steps)", "solved at (mean of 100 episodes)"),
        [
            (f"CartPole-{v}", limits[v]["max_episode_steps"], limits[v]["reward_threshold"])
            for v in ("v0", "v1")
        ],
    )


# --------------------------------------------------------------------------
# Episodes and returns
# --------------------------------------------------------------------------


def random_episode(seed=1):
    """One recorded episode of CartPole-v1 with the random policy, rendered off-screen.

    Args:
        seed: the seed of the episode and of the random policy.

    Returns:
        An :class:`~tutorial_lib.gym_setup.EpisodeResult` with its frames.
    """
    env = make_cartpole("v1", render_mode="rgb_array")
    policy = random_policy(env.action_space, seed=seed)
    return run_episode(env, policy, seed=seed, record_frames=True)


def heuristic_episode(seed=0):
    """One recorded episode of CartPole-v1 with the lean heuristic.

    Args:
        seed: the seed of the episode.

    Returns:
        An :class:`~tutorial_lib.gym_setup.EpisodeResult` with its frames.
    """
    env = make_cartpole("v1", render_mode="rgb_array")
    return run_episode(env, heuristic_policy, seed=seed, record_frames=True)


def policy_returns(policy, episodes=100, seed=0):
    """The returns of a policy over seeded episodes of CartPole-v1.

    Args:
        policy: ``"random"`` (its own generator seeded with ``seed``),
            ``"heuristic"``, ``"lookahead"``, or a function from an observation
            to an action.
        episodes: how many episodes, seeded ``seed, seed + 1, ...``.
        seed: seed of the first episode.

    Returns:
        A numpy array of the episodes' returns.

    Raises:
        ValueError: if ``policy`` is an unknown name.
    """
    env = make_cartpole("v1")
    if policy == "random":
        policy = random_policy(env.action_space, seed=seed)
    elif policy == "heuristic":
        policy = heuristic_policy
    elif policy == "lookahead":
        policy = lookahead_policy
    elif not callable(policy):
        raise ValueError(f"policy must be one of {POLICY_NAMES} or a function, got {policy!r}")
    return evaluate_policy(policy, env, episodes=episodes, seed=seed)


def random_numbers(random_returns):
    """``gym_setup_random_mean`` and ``gym_setup_random_max`` of the random policy's returns."""
    return {
        "gym_setup_random_mean": float(np.mean(random_returns)),
        "gym_setup_random_max": float(np.max(random_returns)),
    }


def heuristic_numbers(heuristic_returns, random_returns):
    """``gym_setup_heuristic_mean`` and ``gym_setup_heuristic_ratio`` (its mean over the random one's)."""
    mean = float(np.mean(heuristic_returns))
    return {
        "gym_setup_heuristic_mean": mean,
        "gym_setup_heuristic_ratio": mean / float(np.mean(random_returns)),
    }


def lookahead_numbers(lookahead_returns):
    """``gym_setup_lookahead_mean``, the mean return of the exercise's solution."""
    return {"gym_setup_lookahead_mean": float(np.mean(lookahead_returns))}


# --------------------------------------------------------------------------
# Figures
# --------------------------------------------------------------------------


def plot_random_returns(random_returns):
    """Histogram of the random policy's returns, with their mean.

    Args:
        random_returns: the returns of :func:`policy_returns` ``("random")``.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.hist(random_returns, bins=20, color="tab:gray")
    ax.axvline(np.mean(random_returns), color="black", linestyle="--", label="mean")
    ax.set(
        xlabel="return (steps the pole stayed up)",
        ylabel="episodes",
        title=f"Random policy, {len(random_returns)} episodes of CartPole-v1",
    )
    ax.legend()
    return fig


def plot_two_policies(random_returns, heuristic_returns):
    """Histograms of the random policy's and the lean heuristic's returns, same bins.

    Args:
        random_returns: returns of the random policy.
        heuristic_returns: returns of the heuristic on the same seeds.

    Returns:
        A matplotlib ``Figure``.
    """
    fig, ax = plt.subplots(figsize=(6, 3))
    bins = np.arange(0, 80, 3)
    ax.hist(random_returns, bins=bins, alpha=0.6, label="random", color="tab:gray")
    ax.hist(heuristic_returns, bins=bins, alpha=0.6, label="lean heuristic", color="tab:blue")
    ax.set(
        xlabel="return",
        ylabel="episodes",
        title=f"Same {len(random_returns)} seeds, two policies",
    )
    ax.legend()
    return fig


def items(quick=False):
    """Yield the chapter's figures, animations and numbers, in page order.

    The page takes seconds, so ``quick`` changes nothing (the page does not
    read ``TUTORIAL_QUICK_BUILD`` either).

    Args:
        quick: accepted for the common interface of the chapter modules.

    Yields:
        :class:`~tutorial_lib.experiments.Item` objects.
    """
    yield Item("observation_bounds", numbers=bound_numbers())
    yield Item("termination_limits", numbers=limit_numbers(version_limits()))
    yield Item(
        "random_episode", frames=cap_frames(random_episode(seed=1).frames), fps=ANIMATION_FPS
    )
    random_returns = policy_returns("random", episodes=100, seed=0)
    yield Item(
        "random_returns",
        figure=plot_random_returns(random_returns),
        numbers=random_numbers(random_returns),
    )
    heuristic_returns = policy_returns("heuristic", episodes=100, seed=0)
    yield Item(
        "two_policies",
        figure=plot_two_policies(random_returns, heuristic_returns),
        numbers=heuristic_numbers(heuristic_returns, random_returns),
    )
    yield Item(
        "heuristic_episode",
        frames=cap_frames(heuristic_episode(seed=0).frames),
        fps=ANIMATION_FPS,
    )
    lookahead_returns = policy_returns(lookahead_policy, episodes=100, seed=0)
    yield Item("lookahead", numbers=lookahead_numbers(lookahead_returns))
