"""``tutorial-lib figures --chapter N --quick`` on the book's real chapters.

Each chapter's run must write at least one PNG, only sane images and animations, and a
``numbers.json`` holding every number the chapter's page quotes: every ``{glue:text}`` /
``{glue:md}`` name in the page's Markdown. So a number the page shows cannot be missing from
what the command prints.
"""

import importlib
import json
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tutorial_lib.cli import main
from tutorial_lib.experiments import CHAPTERS

BOOK = Path(__file__).resolve().parents[1] / "book"

# A glue role in the prose: {glue}`name`, {glue:text}`name:.1f`, {glue:md}`name`.
GLUE_ROLE = re.compile(r"\{glue(?::\w+)?\}`([A-Za-z_][A-Za-z0-9_]*)")


def page_of(chapter):
    """The page of chapter ``chapter``: ``book/0N_*.md``."""
    (page,) = BOOK.glob(f"{chapter:02d}_*.md")
    return page


def quoted_names(chapter):
    """The glue names the chapter's page quotes in its prose."""
    return set(GLUE_ROLE.findall(page_of(chapter).read_text(encoding="utf-8")))


def test_the_glue_pattern():
    text = "mean {glue:text}`ch4_mean:.1f` of {glue}`ch4_n` and {glue:md}`ch4_verdict`, `x`"
    assert set(GLUE_ROLE.findall(text)) == {"ch4_mean", "ch4_n", "ch4_verdict"}


# Chapter 4 runs the guide's recipe on CartPole-v0, which Gymnasium flags as out of date.
@pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date:DeprecationWarning")
@pytest.mark.parametrize("chapter", sorted(CHAPTERS))
def test_figures_of_a_chapter(chapter, tmp_path, capsys):
    status = main(["figures", "--chapter", str(chapter), "--quick", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert status == 0
    assert out.startswith(f"== Chapter {chapter} (quick budgets")

    numbers = json.loads((tmp_path / "numbers.json").read_text())
    missing = quoted_names(chapter) - set(numbers)
    assert not missing, f"{page_of(chapter).name} quotes {sorted(missing)}, not in numbers.json"
    assert all(name.startswith(f"ch{chapter}_") for name in numbers), sorted(numbers)
    for name in numbers:
        assert f"  {name} = " in out  # every number is printed too

    pngs = sorted(tmp_path.glob(f"ch{chapter}_*.png"))
    gifs = sorted(tmp_path.glob(f"ch{chapter}_*.gif"))
    assert pngs, f"chapter {chapter} wrote no figure"
    assert {p.name for p in tmp_path.iterdir()} == {p.name for p in pngs + gifs} | {"numbers.json"}
    for path in pngs:
        with Image.open(path) as image:
            assert image.format == "PNG"
            assert 150 <= image.width <= 3000 and 100 <= image.height <= 3000, (path, image.size)
            assert np.asarray(image.convert("L")).std() > 5, f"{path.name} is blank"
        assert f"wrote {path.name}" in out or f", {path.name}" in out
    for path in gifs:
        with Image.open(path) as image:
            assert image.format == "GIF" and image.n_frames > 1, path.name
            # played at the speed the page plays it (the module's ANIMATION_FPS). A GIF
            # counts in 10 ms steps, and PIL merges identical neighbouring frames (adding
            # up their durations), so the shortest frame is the one to check.
            fps = importlib.import_module(f"tutorial_lib.experiments.ch{chapter}").ANIMATION_FPS
            durations = []
            for i in range(image.n_frames):
                image.seek(i)
                durations.append(image.info["duration"])
            assert abs(min(durations) - 1000 / fps) < 10, (path.name, min(durations), fps)
