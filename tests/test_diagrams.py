"""Tests of tutorial_lib.experiments.diagrams: the diagrams drawn by code."""

import numpy as np
from matplotlib.patches import FancyArrowPatch, Polygon

from tutorial_lib.experiments import diagrams
from tutorial_lib.experiments.plots import figure_frame
from tutorial_lib.swing import make_swing


def arrows(fig):
    return [p for ax in fig.axes for p in ax.patches if isinstance(p, FancyArrowPatch)]


def test_agent_environment_loop_names_both_sides_and_the_signals():
    fig = diagrams.draw_agent_environment_loop()
    text = " ".join(diagrams.figure_texts(fig))
    for word in ["agent", "environment", "action $A_t$", "reward $R_{t+1}$", "$S_{t+1}$"]:
        assert word in text
    assert len(arrows(fig)) == 2  # the action goes down, the answer comes back up


def test_dqn_data_flow_has_the_four_parts_and_no_gradient_through_the_target():
    fig = diagrams.draw_dqn_data_flow()
    text = " ".join(diagrams.figure_texts(fig))
    for part in ["online network", "target network", "replay memory", "loss", "Huber"]:
        assert part in text
    assert "no gradient through $y$" in text
    assert "\\theta^- \\leftarrow \\theta" in text
    assert len(arrows(fig)) == 8


def test_swing_bodies_label_every_action_and_observation():
    env = make_swing()
    fig = diagrams.draw_swing_bodies(env)
    text = " ".join(diagrams.figure_texts(fig))
    for k in range(6):
        assert f"obs {k}" in text
    for label in ["0 legs out", "1 legs in", "2 torso out", "3 torso in", "action 4"]:
        assert label in text
    # seat, torso and lower legs are drawn from the environment's own geometry
    polygons = [p for p in fig.axes[0].patches if isinstance(p, Polygon)]
    assert len(polygons) == 3
    torso = polygons[1].get_xy()[:4]
    sides = sorted(float(np.hypot(*(torso[i] - torso[i - 1]))) for i in range(4))
    width, height = env.unwrapped.TORSO_SIZE
    assert np.allclose(sides, [width, width, height, height])


def test_figure_frame_is_the_figures_pixels():
    fig = diagrams.draw_agent_environment_loop()
    frame = figure_frame(fig)
    width, height = fig.get_size_inches() * fig.dpi
    assert frame.shape == (round(height), round(width), 3)
    assert frame.dtype.name == "uint8"
    assert frame.min() < 100 < 250 <= frame.max()  # dark text on a light page
