"""Diagrams drawn by code: boxes and arrows in matplotlib, built with the book.

- :func:`draw_agent_environment_loop` ("Gymnasium setup"): the agent acts, the environment answers
  with the next state and a reward;
- :func:`draw_dqn_data_flow` ("The Deep Q-Network"): the online network, the target network, the
  replay memory and the loss between them;
- :func:`draw_swing_bodies` ("The pymunk swing"): the swing's rope, seat and robot, with the
  actions that move each limb and the observations that measure it.

Each returns a ``matplotlib.figure.Figure`` whose text labels say what the boxes are, so a
test can read them back (:func:`figure_texts`).
"""

from __future__ import annotations

import math

from matplotlib.patches import Circle, FancyArrowPatch, FancyBboxPatch, Polygon

__all__ = [
    "draw_agent_environment_loop",
    "draw_dqn_data_flow",
    "draw_swing_bodies",
    "figure_texts",
]


def _canvas(width_in, height_in, xlim, ylim):
    import matplotlib.pyplot as plt

    # through pyplot, so that a notebook (and the built page) shows the figure as an image
    fig = plt.figure(figsize=(width_in, height_in))
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_axis_off()
    return fig, ax


def _box(ax, x, y, w, h, text, colour):
    """A rounded box centred on ``(x, y)`` with ``text`` in it."""
    ax.add_patch(
        FancyBboxPatch(
            (x - w / 2, y - h / 2),
            w,
            h,
            boxstyle="round,pad=0.02,rounding_size=0.15",
            facecolor=colour,
            edgecolor="0.2",
        )
    )
    ax.text(x, y, text, ha="center", va="center", fontsize=11)


def _arrow(ax, start, end, text=None, text_xy=None, rad=0.0, style="-|>", colour="0.15"):
    """An arrow from ``start`` to ``end``, optionally labelled at ``text_xy``."""
    ax.add_patch(
        FancyArrowPatch(
            start,
            end,
            arrowstyle=style,
            mutation_scale=16,
            connectionstyle=f"arc3,rad={rad}",
            color=colour,
            linewidth=1.6,
        )
    )
    if text is not None:
        ax.text(*text_xy, text, ha="center", va="center", fontsize=10)


def figure_texts(fig):
    """Every text drawn in ``fig``'s axes, in drawing order (for tests and alt text)."""
    return [t.get_text() for ax in fig.axes for t in ax.texts]


def draw_agent_environment_loop():
    """The agent-environment loop of reinforcement learning.

    The agent sees the state ``S_t`` and picks the action ``A_t`` with its policy; the
    environment answers with the reward ``R_{t+1}`` and the next state ``S_{t+1}`` (and
    whether the episode terminated or was truncated); then the loop turns again.

    Returns:
        matplotlib.figure.Figure: the diagram.
    """
    fig, ax = _canvas(7.0, 3.2, (0, 10), (0, 4.6))
    _box(ax, 5, 3.7, 3.6, 1.0, "agent\npolicy $\\pi(a \\mid s)$", "#dbe8f6")
    _box(ax, 5, 0.9, 3.6, 1.0, "environment\n(CartPole, the swing)", "#e3f1dc")
    _arrow(ax, (6.8, 3.7), (6.8, 0.9), rad=-0.9)
    ax.text(9.0, 2.3, "action $A_t$", ha="center", va="center", fontsize=10)
    _arrow(ax, (3.2, 0.75), (3.2, 3.55), rad=-0.9)
    ax.text(1.05, 2.55, "next state $S_{t+1}$", ha="center", va="center", fontsize=10)
    ax.text(1.05, 2.05, "reward $R_{t+1}$", ha="center", va="center", fontsize=10)
    ax.text(
        5, 2.3, "$t \\leftarrow t + 1$\n(until terminated\nor truncated)", ha="center",
        va="center", fontsize=9, color="0.35",
    )  # fmt: skip
    return fig


def draw_dqn_data_flow():
    """How a DQN learns: acting, remembering, and one gradient step on a sampled batch.

    The online network ``Q_theta`` chooses the actions (epsilon-greedy); every transition
    ``(s, a, r, s', d)`` goes into the replay memory; a random batch from it feeds the loss,
    whose target comes from the target network ``Q_theta^-`` (no gradient flows through it)
    and whose prediction ``Q_theta(s, a)`` comes from the online network; the gradient
    updates ``theta``, and every so often ``theta^-`` is set to ``theta``.

    Returns:
        matplotlib.figure.Figure: the diagram.
    """
    fig, ax = _canvas(9.0, 4.4, (0, 14), (0, 6.8))
    _box(ax, 2.2, 5.6, 3.4, 1.1, "environment", "#e3f1dc")
    _box(ax, 7.0, 5.6, 3.6, 1.1, "online network\n$Q_\\theta(s, a)$", "#dbe8f6")
    _box(ax, 2.2, 1.3, 3.4, 1.3, "replay memory\n$(s, a, r, s', d)$", "#f6ecd6")
    _box(ax, 7.0, 1.3, 3.6, 1.3, "loss $\\ell(y - Q_\\theta(s, a))$\n(squared or Huber)", "#f4dcdc")
    _box(ax, 12.0, 3.4, 3.4, 1.1, "target network\n$Q_{\\theta^-}(s', a')$", "#e6def4")
    # acting
    _arrow(ax, (5.2, 5.85), (3.9, 5.85), "action $a$ ($\\varepsilon$-greedy)", (4.55, 6.45))
    _arrow(ax, (3.9, 5.35), (5.2, 5.35))
    ax.text(4.55, 4.85, "state $s$", ha="center", va="center", fontsize=10)
    # remembering
    _arrow(ax, (2.2, 5.05), (2.2, 1.95), "store\n$(s, a, r, s', d)$", (1.0, 3.5))
    # sampling and the loss
    _arrow(ax, (3.9, 1.3), (5.2, 1.3), "batch", (4.55, 1.75))
    _arrow(ax, (7.0, 5.05), (7.0, 1.95), "$Q_\\theta(s, a)$", (6.2, 3.5))
    _arrow(ax, (12.0, 2.85), (8.8, 1.5), "target $y$", (10.9, 2.45))
    ax.text(
        11.9,
        1.55,
        "$y = r + \\gamma (1 - d) \\max_{a'} Q_{\\theta^-}(s', a')$",
        ha="center",
        va="center",
        fontsize=10,
    )
    ax.text(
        11.9, 1.05, "no gradient through $y$", ha="center", va="center", fontsize=9, color="0.35"
    )
    _arrow(ax, (7.6, 1.95), (7.6, 5.05), rad=0.0, colour="tab:red")
    ax.text(
        8.55,
        3.5,
        "gradient step\non $\\theta$",
        ha="center",
        va="center",
        fontsize=10,
        color="tab:red",
    )
    # syncing
    _arrow(ax, (8.8, 5.6), (12.0, 3.95), rad=-0.25, colour="0.45")
    ax.text(
        11.6,
        5.6,
        "every $C$ updates:\n$\\theta^- \\leftarrow \\theta$",
        ha="center",
        va="center",
        fontsize=10,
    )
    return fig


def draw_swing_bodies(env=None):
    """The swing's bodies, with the actions that move each limb and the observations.

    Drawn from :class:`~tutorial_lib.swing.SwingEnv`'s own geometry (rope length, seat,
    hip and knee positions, torso, head and shin sizes), the robot upright at rest with the
    rope swung forward, enlarged around the seat so the limbs can be labelled.

    Args:
        env: a swing environment (``make_swing()``); ``None`` makes one.

    Returns:
        matplotlib.figure.Figure: the diagram.
    """
    from tutorial_lib.swing import make_swing

    swing = (env or make_swing()).unwrapped
    length = swing.rope_length_m
    theta = math.radians(20)  # the rope swung forward, so its angle can be drawn
    fig, ax = _canvas(8.0, 5.6, (-1.9, 2.3), (-length - 0.65, 0.35))

    def at(x, y):
        """A point of the swinging body (rope frame) in the world, the rope turned by theta."""
        c, s = math.cos(theta), math.sin(theta)
        return (x * c - y * s, x * s + y * c)

    seat_w, seat_h = swing.SEAT_SIZE
    seat_y = -length
    # the rope and its angle
    ax.plot([0, at(0, seat_y)[0]], [0, at(0, seat_y)[1]], color="0.35", linewidth=2)
    ax.plot([0, 0], [0, -length * 0.55], color="0.6", linestyle="--", linewidth=1)
    ax.add_patch(Circle((0, 0), 0.04, color="black"))
    ax.text(0.1, 0.12, "pivot", fontsize=10)
    ax.add_patch(
        FancyArrowPatch(
            (0, -0.9), at(0, -0.9), connectionstyle="arc3,rad=0.25", arrowstyle="-|>",
            mutation_scale=12, color="0.2",
        )
    )  # fmt: skip
    ax.text(
        0.28,
        -0.78,
        "rope angle $\\theta$ (obs 0)\nand its rate $\\dot\\theta$ (obs 1)",
        fontsize=10,
    )
    # the seat, the torso (with the head) at the hip, the lower legs at the knee
    corners = [(-seat_w / 2, seat_y - seat_h / 2), (seat_w / 2, seat_y - seat_h / 2),
               (seat_w / 2, seat_y + seat_h / 2), (-seat_w / 2, seat_y + seat_h / 2)]  # fmt: skip
    ax.add_patch(Polygon([at(*p) for p in corners], color="#6e5032"))
    tw, th = swing.TORSO_SIZE
    hx, ky = swing.HIP_X, seat_y + seat_h / 2
    torso = [(hx - tw / 2, ky), (hx + tw / 2, ky), (hx + tw / 2, ky + th), (hx - tw / 2, ky + th)]
    ax.add_patch(Polygon([at(*p) for p in torso], color="#3c6ec8"))
    ax.add_patch(Circle(at(hx, ky + th + swing.HEAD_RADIUS), swing.HEAD_RADIUS, color="#e6b43c"))
    sw, sh = swing.SHIN_SIZE
    kx = swing.KNEE_X
    shin = [(kx - sw / 2, ky), (kx + sw / 2, ky), (kx + sw / 2, ky - sh), (kx - sw / 2, ky - sh)]
    ax.add_patch(Polygon([at(*p) for p in shin], color="#2850a0"))
    hip, knee = at(hx, ky), at(kx, ky)
    ax.add_patch(Circle(hip, 0.025, color="white", zorder=3))
    ax.add_patch(Circle(knee, 0.025, color="white", zorder=3))
    # labels: what moves each limb, and what the agent observes of it
    head = at(hx, ky + th + swing.HEAD_RADIUS)
    ax.annotate(
        "torso (hip motor)\nactions 2 torso out (lean back), 3 torso in\n"
        "observed: torso angle (obs 2), its rate (obs 4)",
        xy=head, xytext=(-1.85, head[1] + 0.1), fontsize=10,
        arrowprops={"arrowstyle": "-", "color": "0.4"},
    )  # fmt: skip
    foot = at(kx, ky - sh)
    ax.annotate(
        "lower legs (knee motor)\nactions 0 legs out (stretch), 1 legs in (tuck)\n"
        "observed: legs angle (obs 3), its rate (obs 5)",
        xy=foot, xytext=(0.55, foot[1] - 0.35), fontsize=10,
        arrowprops={"arrowstyle": "-", "color": "0.4"},
    )  # fmt: skip
    seat = at(0, seat_y - seat_h)
    ax.annotate(
        "seat and thighs\n(action 4: do nothing,\nkeep both targets)",
        xy=seat, xytext=(-1.85, seat_y - 0.45), fontsize=10,
        arrowprops={"arrowstyle": "-", "color": "0.4"},
    )  # fmt: skip
    return fig
