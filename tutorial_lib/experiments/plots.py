"""Plots shared by several chapters and by the ``tutorial-lib`` command.

``tutorial-lib train`` draws its ``learning_curve.png`` with
:func:`plot_learning_curve`; a page can call the same function on a training
result.
"""

from __future__ import annotations

import numpy as np

from tutorial_lib._stats import running_mean

__all__ = ["figure_frame", "plot_learning_curve", "running_mean"]


def figure_frame(fig):
    """Render a matplotlib figure into an RGB frame, for a player of precomputed frames.

    A page shows a list of such frames with :func:`tutorial_lib.gym_setup.frames_to_html`:
    a slider over pictures computed while the book was built, which works without a kernel.

    Args:
        fig: a matplotlib ``Figure`` (drawn with the Agg canvas; it is left open).

    Returns:
        numpy.ndarray: the ``(height, width, 3)`` uint8 pixels of the figure.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def plot_learning_curve(returns, threshold=None, window=100, title=None, angles_deg=None):
    """Plot the return of every training episode and its running mean.

    Args:
        returns: the return of every finished training episode, in order.
        threshold: the return that counts as solving the task (CartPole-v1:
            475, v0: 195), drawn as a dashed line; ``None`` draws none.
        window: episodes in the running mean (the "solved" rule uses 100).
        title: the title of the plot, or ``None`` for none.
        angles_deg: for the swing, the largest swing angle of every episode
            (same length as ``returns``); drawn in a second panel below.

    Returns:
        matplotlib.figure.Figure: the figure (one panel, or two with ``angles_deg``).

    Raises:
        ValueError: if ``returns`` is not 1-D, or ``angles_deg`` does not have
            one value per episode.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    returns = np.asarray(returns, dtype=float)
    if returns.ndim != 1:
        raise ValueError(f"returns must be a 1-D sequence, got shape {returns.shape}")
    if angles_deg is not None:
        angles_deg = np.asarray(angles_deg, dtype=float)
        if angles_deg.shape != returns.shape:
            raise ValueError(
                f"angles_deg must have one value per episode ({len(returns)}), "
                f"got shape {angles_deg.shape}"
            )
    rows = 1 if angles_deg is None else 2
    height = 3.4 if rows == 1 else 5.6
    fig, axes = plt.subplots(rows, 1, figsize=(8, height), sharex=True, squeeze=False)
    ax = axes[0, 0]
    episodes = np.arange(1, len(returns) + 1)
    if len(returns):
        ax.plot(episodes, returns, color="C0", lw=0.8, alpha=0.5, label="return of the episode")
        ax.plot(
            episodes,
            running_mean(returns, window),
            color="C0",
            lw=2,
            label=f"mean of the last {window} episodes",
        )
    else:
        ax.text(0.5, 0.5, "no episode finished", ha="center", va="center", transform=ax.transAxes)
    if threshold is not None:
        ax.axhline(threshold, color="C3", ls="--", lw=1, label=f"{threshold:g}: solved")
    ax.set_ylabel("return")
    if title:
        ax.set_title(title)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    if angles_deg is not None:
        low = axes[1, 0]
        if len(angles_deg):
            low.plot(episodes, angles_deg, color="C2", marker=".", lw=1)
        low.set_ylabel("largest angle (deg)")
    axes[-1, 0].set_xlabel("training episode")
    axes[-1, 0].xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout()
    return fig
