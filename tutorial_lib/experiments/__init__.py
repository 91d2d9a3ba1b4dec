"""Each page's experiments: its runs over many seeds, shipped-data loaders, plots and numbers.

One module per page, named after the page's topic, as the page's file is: the page
``book/05_dqn.md`` calls :mod:`tutorial_lib.experiments.dqn`, ``book/07_swing.md``
:mod:`tutorial_lib.experiments.swing`, the appendix ``book/measuring.md``
:mod:`tutorial_lib.experiments.measuring`. (A page whose experiments would not fit in
one module a reader can hold has a second module beside it, which the first re-exports:
``swing`` and ``swing_dqn``.) :data:`CHAPTERS` lists the chapters' modules in the book's
order, so the number of the chapter a module serves is derived, never written down
(``tests/test_layout.py`` checks the list against ``_toc.yml``).

The teaching code a page shows lives in the library's modules
(:mod:`tutorial_lib.dqn`, ...); this layer runs it over seeds and configurations,
reads the results shipped in ``tutorial_lib/checkpoints/``, draws the figures and
returns the numbers a page glues, each named ``<module>_<name>``
(``dqn_n_params``). A page computes nothing itself: it calls its module here and
glues what comes back. ``tutorial-lib figures`` calls the *same* functions, in the
same order, through each module's :func:`items` generator, and saves every figure
as ``<module>_<name>.png`` (every animation as a GIF) and every number in
``numbers.json``. So a figure in the book and the file the command writes come from
one piece of code.

Every page module defines::

    def items(quick=False):
        '''Yield the page's figures and numbers, in page order, as Item objects.'''

``quick=True`` shrinks every budget (the pages' ``TUTORIAL_QUICK_BUILD=1``), to
check the plumbing in seconds; the numbers it gives are not the book's.
"""

from __future__ import annotations

import importlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

#: The chapters' modules under ``tutorial_lib.experiments``, in the book's order:
#: Chapter ``n`` is ``CHAPTERS[n - 1]``.
CHAPTERS = ("gym_setup", "qtables", "bellman", "tabular", "dqn", "reliable", "swing", "tuning")

#: The pages outside the numbered chapters that compute numbers of their own.
APPENDICES = ("measuring",)

#: Every page with an experiments module: the chapters, then the appendices.
PAGES = CHAPTERS + APPENDICES

#: The folder of the results too long to make at build time,
#: ``tutorial_lib/checkpoints/``: package data, so they come with ``pip install`` too.
#:
#: :meta hide-value:
CHECKPOINT_DIR = Path(__file__).resolve().parents[1] / "checkpoints"

__all__ = [
    "APPENDICES",
    "CHAPTERS",
    "CHECKPOINT_DIR",
    "PAGES",
    "Item",
    "chapter_number",
    "glue_numbers",
    "page_items",
    "page_name",
    "quick_build",
    "save_items",
]


@dataclass
class Item:
    """One output of a page: a figure, an animation, or only numbers.

    Attributes:
        name: short file stem, unique within the page (e.g. ``"random_returns"``).
        figure: a matplotlib ``Figure`` (saved as ``<page>_<name>.png``), or None.
        frames: a list of RGB frames (saved as ``<page>_<name>.gif``), or None.
        fps: frames per second of the animation (the page plays it at the same).
        numbers: the numbers the page quotes, keyed by their glue names
            (``"gym_setup_random_mean"``, ...).
    """

    name: str
    figure: object = None
    frames: list | None = None
    fps: float = 30
    numbers: dict = field(default_factory=dict)


def quick_build():
    """True when the environment variable ``TUTORIAL_QUICK_BUILD`` is ``"1"``."""
    return os.environ.get("TUTORIAL_QUICK_BUILD") == "1"


def glue_numbers(numbers):
    """Glue every ``name: value`` of ``numbers`` into the page (``display=False``).

    For use in a page only (needs ``myst_nb``). Returns ``numbers`` unchanged.
    """
    from myst_nb import glue

    for name, value in numbers.items():
        glue(name, value, display=False)
    return numbers


def chapter_number(page):
    """The book's number of the chapter whose module is ``page`` (``None`` for an appendix)."""
    page = page_name(page)
    return CHAPTERS.index(page) + 1 if page in CHAPTERS else None


def page_name(page):
    """The module name of ``page``: a name of :data:`PAGES`, or a chapter's number.

    Raises:
        ValueError: ``page`` is neither.
    """
    from tutorial_lib.errors import ArgumentError

    if isinstance(page, int) and not isinstance(page, bool) and 1 <= page <= len(CHAPTERS):
        return CHAPTERS[page - 1]
    if isinstance(page, str) and page in PAGES:
        return page
    raise ArgumentError(
        f"page must be a chapter number 1 to {len(CHAPTERS)} or one of {list(PAGES)}, got {page!r}"
    )


def page_items(page, quick=False):
    """The :class:`Item` generator of ``page`` (a name of :data:`PAGES` or a chapter number)."""
    module = importlib.import_module(f"tutorial_lib.experiments.{page_name(page)}")
    return module.items(quick=quick)


def _jsonable(value):
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return value.item()
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    return str(value)


def save_items(page, out_dir, quick=False, report=print):
    """Run a page's :func:`items` and write its files into ``out_dir``.

    Figures become ``<page>_<name>.png``, animations ``<page>_<name>.gif``, and
    the numbers are merged into ``out_dir/numbers.json``. Each item is reported
    through ``report`` (a function of one string) as soon as it is written.

    Returns:
        dict: the page's numbers.
    """
    import matplotlib

    matplotlib.use("Agg")  # files only, no window
    import matplotlib.pyplot as plt

    from tutorial_lib.gym_setup import save_gif

    page = page_name(page)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    numbers = {}
    for item in page_items(page, quick=quick):
        written = []
        if item.figure is not None:
            path = out_dir / f"{page}_{item.name}.png"
            item.figure.savefig(path, dpi=100, bbox_inches="tight")
            plt.close(item.figure)
            written.append(path.name)
        if item.frames is not None:
            path = out_dir / f"{page}_{item.name}.gif"
            save_gif(item.frames, path, fps=item.fps)
            written.append(path.name)
        for name, value in item.numbers.items():
            numbers[name] = _jsonable(value)
            report(f"  {name} = {numbers[name]}")
        if written:
            report(f"wrote {', '.join(written)}")
    path = out_dir / "numbers.json"
    merged = json.loads(path.read_text()) if path.is_file() else {}
    merged.update(numbers)
    path.write_text(json.dumps(merged, indent=2, sort_keys=True) + "\n")
    return numbers
