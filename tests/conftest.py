"""Fixtures shared by several test modules."""

import pytest


@pytest.fixture(scope="session")
def tiny_study():
    """The guide's study on 2 seeds of 20 episodes (the real code, a few seconds)."""
    from tutorial_lib.experiments import dqn

    return dqn.guide_study(episodes=20, seeds=[0, 1], jobs=2)


@pytest.fixture(autouse=True)
def _close_figures():
    """Every test leaves no matplotlib figure open behind it."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
