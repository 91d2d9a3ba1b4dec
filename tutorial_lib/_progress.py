"""A progress bar shared by the training loops (notebook-aware, can be turned off)."""

import contextlib

from tqdm.auto import tqdm


@contextlib.contextmanager
def progress_bar(total, desc, enabled=True, unit="episode", stopped_early=None):
    """A tqdm bar of ``total`` steps, as a context manager that always closes it.

    ``tqdm.auto`` draws a widget in Jupyter and text in a terminal; ``enabled=False``
    gives a silent bar. A loop that ends before ``total`` (a run that stopped because
    it solved) would leave a bar that looks broken: red and unfinished in a notebook.
    So when the ``with`` block ends there, ``stopped_early()`` is asked why, in a few
    words (``"solved at episode 158"``), and if it says, the bar ends as done with that
    reason after its count. A bar left unfinished by an error or Ctrl-C stays unfinished.
    """
    bar = tqdm(total=total, desc=desc, unit=unit, disable=not enabled, leave=True)
    try:
        yield bar
        if stopped_early is not None and not bar.disable and bar.n < bar.total:
            reason = stopped_early()
            if reason:
                _end_here(bar, reason)
    finally:
        bar.close()


def _end_here(bar, reason):
    """Make ``bar``'s count its total, so it closes as done, and say ``reason`` after it."""
    bar.total = bar.n
    container = getattr(bar, "container", None)  # tqdm.notebook's widget box
    if container is not None:
        container.children[1].max = bar.n
    bar.set_postfix_str(reason)
