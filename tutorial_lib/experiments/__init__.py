"""Each chapter's experiments: its runs over many seeds, shipped-data loaders, plots and numbers.

One module per chapter (``tutorial_lib.experiments.ch1`` ... ``ch5``). The
teaching code a page shows lives in the chapter's library module
(:mod:`tutorial_lib.dqn`, ...); this layer runs it over seeds and
configurations, reads the results shipped in ``tutorial_lib/checkpoints/``, draws the
figures and returns the numbers a page glues. A page computes nothing itself:
it calls its module here and glues what comes back. ``tutorial-lib figures``
calls the *same* functions, in the same order, through each module's
:func:`items` generator, and saves every figure as a PNG (every animation as a
GIF) and every number in ``numbers.json``. So a figure in the book and the
file the command writes come from one piece of code.

Every chapter module defines::

    def items(quick=False):
        '''Yield the chapter's figures and numbers, in page order, as Item objects.'''

``quick=True`` shrinks every budget (the pages' ``TUTORIAL_QUICK_BUILD=1``), to
check the plumbing in seconds; the numbers it gives are not the book's.
"""

from __future__ import annotations

import importlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

#: Chapter number -> module name under ``tutorial_lib.experiments``.
CHAPTERS = {1: "ch1", 2: "ch2", 3: "ch3", 4: "ch4", 5: "ch5", 7: "ch7"}

#: The folder of the results too long to make at build time (Chapters 4 and 5),
#: ``tutorial_lib/checkpoints/``: package data, so they come with ``pip install`` too.
#:
#: :meta hide-value:
CHECKPOINT_DIR = Path(__file__).resolve().parents[1] / "checkpoints"

__all__ = [
    "CHAPTERS",
    "CHECKPOINT_DIR",
    "Item",
    "chapter_items",
    "glue_numbers",
    "quick_build",
    "save_items",
]


@dataclass
class Item:
    """One output of a chapter: a figure, an animation, or only numbers.

    Attributes:
        name: short file stem, unique within the chapter (e.g. ``"random_returns"``).
        figure: a matplotlib ``Figure`` (saved as ``chN_<name>.png``), or None.
        frames: a list of RGB frames (saved as ``chN_<name>.gif``), or None.
        fps: frames per second of the animation (the page plays it at the same).
        numbers: the numbers the page quotes, keyed by their glue names
            (``"ch1_random_mean"``, ...).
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


def chapter_items(chapter, quick=False):
    """The :class:`Item` generator of chapter ``chapter`` (1 to 5)."""
    if chapter not in CHAPTERS:
        raise ValueError(f"chapter must be one of {sorted(CHAPTERS)}, got {chapter!r}")
    module = importlib.import_module(f"tutorial_lib.experiments.{CHAPTERS[chapter]}")
    return module.items(quick=quick)


def _jsonable(value):
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        return value.item()
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    return str(value)


def save_items(chapter, out_dir, quick=False, report=print):
    """Run a chapter's :func:`items` and write its files into ``out_dir``.

    Figures become ``ch<N>_<name>.png``, animations ``ch<N>_<name>.gif``, and
    the numbers are merged into ``out_dir/numbers.json``. Each item is reported
    through ``report`` (a function of one string) as soon as it is written.

    Returns:
        dict: the chapter's numbers.
    """
    import matplotlib

    matplotlib.use("Agg")  # files only, no window
    import matplotlib.pyplot as plt

    from tutorial_lib.gym_setup import save_gif

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    numbers = {}
    for item in chapter_items(chapter, quick=quick):
        written = []
        if item.figure is not None:
            path = out_dir / f"ch{chapter}_{item.name}.png"
            item.figure.savefig(path, dpi=100, bbox_inches="tight")
            plt.close(item.figure)
            written.append(path.name)
        if item.frames is not None:
            path = out_dir / f"ch{chapter}_{item.name}.gif"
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
