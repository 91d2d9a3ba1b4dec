"""Fixtures shared by several test modules, and matplotlib's backend for all of them."""

import matplotlib
import pytest

# No window ever opens: every figure a test draws is drawn off screen.
matplotlib.use("Agg")


@pytest.fixture(scope="session")
def tiny_study():
    """The guide's study on 2 seeds of 20 episodes (the real code, a few seconds)."""
    from tutorial_lib.experiments import dqn

    return dqn.guide_study(episodes=20, seeds=[0, 1], jobs=2)


@pytest.fixture
def one_torch_thread():
    """Tiny networks: one thread is faster and avoids stalls on a busy machine."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(autouse=True)
def _close_figures():
    """Every test leaves no matplotlib figure open behind it."""
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
