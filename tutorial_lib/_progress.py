"""A progress bar shared by the training loops (notebook-aware, can be turned off)."""

from tqdm.auto import tqdm


def progress_bar(total, desc, enabled=True, unit="episode"):
    """Return a tqdm bar of ``total`` steps; ``enabled=False`` gives a silent bar.

    ``tqdm.auto`` draws a widget in Jupyter and text in a terminal. The bar is
    used as a context manager so it always closes, even on Ctrl-C.
    """
    return tqdm(total=total, desc=desc, unit=unit, disable=not enabled, leave=False)
