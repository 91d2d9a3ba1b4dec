"""Exploration and learning-rate schedules ("Q-tables"; the Bellman and DQN chapters reuse them).

Pure functions of a counter, 0-based: the episode number for the tabular agent and the
guide's DQN, the environment step for the tuned DQN's linear epsilon. Each returns the value
(an exploration probability or a learning rate) for that episode or step:

- :func:`log10_schedule`, the guide's (and M. Chan's) ``1 - log10((t + 1) * decay)``;
- :func:`exponential_schedule`, ``start * decay ** t``;
- :func:`linear_schedule`, a straight line down to a floor, then flat.
"""

import math

from tutorial_lib._validate import check_positive_int, check_range


def log10_schedule(episode, start=1.0, floor=0.01, decay=0.995):
    """The guide's schedule ``max(floor, min(start, 1 - log10((episode + 1) * decay)))``.

    With the guide's values (start 1, floor 0.01, decay 0.995) it falls to the
    floor at episode 9. M. Chan's tabular recipe is the same formula with
    ``decay = 1/25``: it stays at ``start`` for 25 episodes and reaches the
    floor at episode 244.

    Args:
        episode: episode number, 0-based, ``>= 0``.
        start: cap of the value, in [0, 1].
        floor: smallest value, in [0, start].
        decay: multiplies ``episode + 1`` inside the logarithm, ``> 0``.

    Returns:
        float, the value for that episode.
    """
    episode = check_positive_int("episode", episode, minimum=0)
    start = check_range("start", start, 0.0, 1.0)
    floor = check_range("floor", floor, 0.0, start)
    decay = check_range("decay", decay, 0.0, math.inf, low_open=True)
    return max(floor, min(start, 1.0 - math.log10((episode + 1) * decay)))


def exponential_schedule(episode, start=1.0, floor=0.01, decay=0.97):
    """Exponential decay ``max(floor, start * decay ** episode)``.

    Args:
        episode: episode number, 0-based, ``>= 0``.
        start: value at episode 0, in [0, 1].
        floor: smallest value, in [0, start].
        decay: factor per episode, in (0, 1].

    Returns:
        float, the value for that episode.
    """
    episode = check_positive_int("episode", episode, minimum=0)
    start = check_range("start", start, 0.0, 1.0)
    floor = check_range("floor", floor, 0.0, start)
    decay = check_range("decay", decay, 0.0, 1.0, low_open=True)
    return max(floor, start * decay**episode)


def linear_schedule(episode, start=1.0, floor=0.01, duration=100):
    """Straight line from ``start`` at episode 0 to ``floor`` at ``duration``, then flat.

    The tuned DQN's epsilon is this line over environment steps instead of episodes.

    Args:
        episode: episode (or step) number, 0-based, ``>= 0``.
        start: value at episode 0, in [0, 1].
        floor: value from episode ``duration`` on, in [0, start].
        duration: episodes (or steps) the decay takes, an integer ``>= 1``.

    Returns:
        float, the value for that episode.
    """
    episode = check_positive_int("episode", episode, minimum=0)
    start = check_range("start", start, 0.0, 1.0)
    floor = check_range("floor", floor, 0.0, start)
    duration = check_positive_int("duration", duration)
    if episode >= duration:
        return floor  # exactly, not start + (floor - start) with its rounding error
    return start + (floor - start) * episode / duration


SCHEDULES = {
    "log10": log10_schedule,
    "exponential": exponential_schedule,
    "linear": linear_schedule,
}
"""The schedules by name, for widgets and configs."""
