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

# A glue role in the prose: {glue}`name`, {glue:text}`name:.1f`, {glue:md}`name`, and one
# pasted from another page, {glue:text}`05_reliable::name:.0f`.
GLUE_ROLE = re.compile(r"\{glue(?::\w+)?\}`(?:[\w/.]+::)?([A-Za-z_][A-Za-z0-9_]*)")

# The pages that quote each experiments module (the module keeps its number when the pages
# are renumbered: ch4 serves Chapters 4 and 5, ch5 the swing of Chapter 6), and the
# measurement appendix, which quotes ch4's and ch5's.
PAGES = {
    1: ["01_gym_setup.md"],
    2: ["02_qtables.md"],
    3: ["03_bellman.md"],
    4: ["04_dqn.md", "05_reliable.md", "measuring.md"],
    5: ["06_swing.md", "measuring.md"],
    7: ["07_tuning.md"],
}


def page_of(chapter):
    """The main page of experiments module ``chapter``."""
    return BOOK / PAGES[chapter][0]


def quoted_names(chapter):
    """The glue names of module ``chapter`` its pages quote in their prose."""
    names = set()
    for page in PAGES[chapter]:
        names |= set(GLUE_ROLE.findall((BOOK / page).read_text(encoding="utf-8")))
    return {name for name in names if name.startswith(f"ch{chapter}_")}


def test_every_module_has_its_pages():
    assert sorted(PAGES) == sorted(CHAPTERS)
    assert all((BOOK / page).is_file() for pages in PAGES.values() for page in pages)


def test_the_glue_pattern():
    text = (
        "mean {glue:text}`ch4_mean:.1f` of {glue}`ch4_n` and {glue:md}`ch4_verdict`, `x`, "
        "{glue:text}`05_reliable.md::ch4_n:d`"
    )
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
