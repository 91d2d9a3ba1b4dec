"""Tests of ``tutorial-lib figures`` (tutorial_lib.cli.figures).

``--chapter`` takes a chapter's number or a page's name. The command runs on small fake page
modules first (so these tests do not depend on the pages' budgets), then on two real pages
that take seconds with ``--quick``: each must write at least one PNG, only sane images and
animations named ``<page>_<name>``, and a ``numbers.json`` holding every number of the page
the book quotes (every ``{glue:text}`` / ``{glue:md}`` name with the page's prefix, on any
page). The other pages take up to a minute even with ``--quick``; their glue names are checked
against their ``items`` by their own experiments tests.
"""

import importlib
import json
import re
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from fakes import GLUE_ROLE, glued_names
from PIL import Image
from test_cli import assert_one_line_error, run

from tutorial_lib.cli import main
from tutorial_lib.experiments import APPENDICES, CHAPTERS, PAGES, Item

BOOK = Path(__file__).resolve().parents[1] / "book"


def gif_frames(path):
    """Number of frames and size of a GIF file."""
    with Image.open(path) as image:
        assert image.format == "GIF"
        return image.n_frames, image.size


def check_tight_png(path):
    """The file is a PNG saved with a tight bounding box: a plausible size, not blank."""
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert 100 <= image.width <= 3000 and 100 <= image.height <= 3000, (path, image.size)
        assert np.asarray(image.convert("L")).std() > 5, f"{path.name} is (nearly) blank"


def without_times(text, out):
    """The command's output without the seconds it took, and its --out folder called OUT."""
    return re.sub(r"[\d.]+ s\b", "T s", text.replace(str(out), "OUT"))


# ---------------------------------------------------------------- fake pages


def fake_page(page):
    """A module with the interface of a page of tutorial_lib.experiments: items(quick)."""
    import matplotlib.pyplot as plt

    def items(quick=False):
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.plot([0, 1, 2], [0, 1, 4])
        yield Item("curve", figure=fig, numbers={f"{page}_quick": quick})
        frames = [np.full((20, 30, 3), 60 * k, dtype=np.uint8) for k in range(3)]
        yield Item("anim", frames=frames)
        yield Item("numbers", numbers={f"{page}_mean": np.float64(1.5), f"{page}_n": 3})

    module = types.ModuleType(f"tutorial_lib.experiments.{page}")
    module.items = items
    return module


@pytest.fixture
def fake_pages(monkeypatch):
    """Replace every page's module of tutorial_lib.experiments by a fake one."""
    for page in PAGES:
        monkeypatch.setitem(sys.modules, f"tutorial_lib.experiments.{page}", fake_page(page))


def number_of(page):
    """The chapter number of ``page``, as ``--chapter`` takes it (its place in CHAPTERS)."""
    return str(CHAPTERS.index(page) + 1)


def test_figures_of_one_chapter(fake_pages, tmp_path, capsys):
    out = tmp_path / "figs"
    swing = number_of("swing")
    status, text, _ = run(capsys, "figures", "--chapter", swing, "--out", out)
    assert status == 0
    assert text.startswith(f"== Chapter {swing} (swing), the book's budgets\n")
    assert "  swing_mean = 1.5\n" in text and "wrote swing_curve.png\n" in text
    assert f"Chapter {swing} (swing): 2 files and 3 numbers in" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "numbers.json",
        "swing_anim.gif",
        "swing_curve.png",
    ]
    check_tight_png(out / "swing_curve.png")
    assert gif_frames(out / "swing_anim.gif") == (3, (30, 20))
    assert json.loads((out / "numbers.json").read_text()) == {
        "swing_quick": False,
        "swing_mean": 1.5,
        "swing_n": 3,
    }


@pytest.mark.parametrize(
    "number, page", [(number_of(p), p) for p in ("gym_setup", "dqn", "tuning")]
)
def test_a_chapter_by_its_number_or_its_name(number, page, fake_pages, tmp_path, capsys):
    """``--chapter 4`` and ``--chapter dqn`` draw the same page."""
    status, by_number, _ = run(capsys, "figures", "--chapter", number, "--quick",
                               "--out", tmp_path / "number")  # fmt: skip
    assert status == 0
    status, by_name, _ = run(capsys, "figures", "--chapter", page, "--quick",
                             "--out", tmp_path / "name")  # fmt: skip
    assert status == 0
    assert by_number.startswith(f"== Chapter {number} ({page}), quick budgets")
    assert without_times(by_name, tmp_path / "name") == without_times(
        by_number, tmp_path / "number"
    )
    files = {p.name for p in (tmp_path / "number").iterdir()}
    assert files == {"numbers.json", f"{page}_anim.gif", f"{page}_curve.png"}
    assert {p.name for p in (tmp_path / "name").iterdir()} == files
    numbers = (tmp_path / "number" / "numbers.json").read_text()
    assert (tmp_path / "name" / "numbers.json").read_text() == numbers


def test_figures_of_the_appendix(fake_pages, tmp_path, capsys):
    status, text, _ = run(capsys, "figures", "--chapter", "measuring", "--out", tmp_path)
    assert status == 0
    assert text.startswith("== the appendix measuring, the book's budgets\n")
    assert "the appendix measuring: 2 files and 3 numbers in" in text
    assert {p.name for p in tmp_path.iterdir()} == {
        "numbers.json",
        "measuring_anim.gif",
        "measuring_curve.png",
    }


def test_figures_of_every_page_quick(fake_pages, tmp_path, capsys):
    status, text, _ = run(capsys, "figures", "--quick", "--out", tmp_path)
    assert status == 0
    headers = re.findall(r"^== (.*), quick budgets", text, flags=re.MULTILINE)
    assert headers == [f"Chapter {n} ({page})" for n, page in enumerate(CHAPTERS, start=1)] + [
        f"the appendix {page}" for page in APPENDICES
    ]
    n = len(PAGES)  # each fake page: a figure, an animation and three numbers
    assert re.search(rf"done: {2 * n} files in .*, {3 * n} numbers in .*numbers\.json \({n} pages, ",
                     text)  # fmt: skip
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    assert len(numbers) == 3 * n
    assert all(numbers[f"{page}_quick"] is True for page in PAGES)
    assert len(list(tmp_path.glob("*.png"))) == len(list(tmp_path.glob("*.gif"))) == n


def test_figures_of_a_page_that_needs_a_missing_module(fake_pages, monkeypatch, tmp_path,
                                                       capsys):  # fmt: skip
    """A page that needs an optional dependency (not installed) stops in one line."""

    def items(quick=False):
        raise ModuleNotFoundError("No module named 'optuna'", name="optuna")
        yield

    monkeypatch.setattr(sys.modules["tutorial_lib.experiments.tuning"], "items", items)
    tuning = number_of("tuning")
    status, _, err = run(capsys, "figures", "--chapter", tuning, "--out", tmp_path / "figs")
    assert status == 2
    assert err == (
        f"tutorial-lib: error: the figures of Chapter {tuning} (tuning) need optuna, which is not "
        "installed (the 'tune' page needs the extra: pip install 'tutorial_lib[tune]')\n"
    )
    assert not (tmp_path / "figs").exists()


def test_figures_of_a_page_whose_own_module_is_broken_keep_the_traceback(
    fake_pages, monkeypatch, tmp_path, capsys
):
    """A missing module of tutorial_lib itself is a bug, not a dependency to install."""

    def items(quick=False):
        raise ModuleNotFoundError("No module named 'tutorial_lib.nope'", name="tutorial_lib.nope")
        yield

    monkeypatch.setattr(sys.modules["tutorial_lib.experiments.tuning"], "items", items)
    with pytest.raises(ModuleNotFoundError, match="tutorial_lib.nope"):
        main(["figures", "--chapter", number_of("tuning"), "--out", str(tmp_path / "figs")])


# ---------------------------------------------------------------- --chapter


@pytest.mark.parametrize("chapter", [str(len(CHAPTERS) + 1), "0", "-1", "nope", "ch4", "Dqn"])
def test_an_unknown_chapter_fails_in_one_line(chapter, capsys, tmp_path, monkeypatch):
    """The message lists what is allowed; nothing is written."""
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capsys, "figures", "--chapter", chapter)
    assert_one_line_error(status, out, err)
    assert f"page must be a chapter number 1 to {len(CHAPTERS)} or one of {list(PAGES)}" in err
    assert repr(int(chapter) if chapter.lstrip("-").isdigit() else chapter) in err
    assert not any(tmp_path.iterdir())


def test_help_lists_the_chapters(capsys):
    _, out, _ = run(capsys, "figures", "--help")
    listed = " ".join(out.split())
    assert (
        "1 gym_setup, 2 qtables, 3 bellman, 4 tabular, 5 dqn, 6 reliable, 7 swing, 8 tuning"
        in listed
    )
    assert "'measuring'" in listed and "<page>_<name>.png" in listed


# ---------------------------------------------------------------- real pages


def book_page(page):
    """The book's Markdown file of ``page`` (``05_dqn.md``, ``measuring.md``)."""
    if page in CHAPTERS:
        # The file's number only orders the files (CONTRIBUTING.md), so it is not derived here.
        (path,) = BOOK.glob(f"[0-9][0-9]_{page}.md")
        return path
    return BOOK / f"{page}.md"


def test_every_page_has_its_book_page():
    assert PAGES == CHAPTERS + APPENDICES
    for page in PAGES:
        assert book_page(page).is_file(), book_page(page)
        assert glued_names(page), f"{book_page(page).name} quotes no {page}_ number"


def test_the_glue_pattern():
    text = (
        "mean {glue:text}`dqn_mean:.1f` of {glue}`dqn_n` and {glue:md}`dqn_verdict`, `x`, "
        "{glue:text}`06_reliable.md::reliable_n:d`"
    )
    assert GLUE_ROLE.findall(text) == [
        ("", "dqn_mean"), ("", "dqn_n"), ("", "dqn_verdict"), ("06_reliable.md", "reliable_n")
    ]  # fmt: skip


# Two pages that take seconds with --quick (the Q-tables training shrinks to 2 seeds of 60
# episodes), one named by its number, one by its name.
@pytest.mark.parametrize("chapter, page", [("1", "gym_setup"), ("qtables", "qtables")])
def test_figures_of_a_real_page(chapter, page, tmp_path, capsys):
    status, out, _ = run(capsys, "figures", "--chapter", chapter, "--quick", "--out", tmp_path)
    assert status == 0
    number = CHAPTERS.index(page) + 1
    assert out.startswith(f"== Chapter {number} ({page}), quick budgets")

    numbers = json.loads((tmp_path / "numbers.json").read_text())
    missing = glued_names(page) - set(numbers)
    assert not missing, f"the book quotes {sorted(missing)}, not in numbers.json"
    assert all(name.startswith(f"{page}_") for name in numbers), sorted(numbers)
    for name in numbers:
        assert f"  {name} = " in out  # every number is printed too

    pngs = sorted(tmp_path.glob(f"{page}_*.png"))
    gifs = sorted(tmp_path.glob(f"{page}_*.gif"))
    assert pngs, f"{page} wrote no figure"
    assert {p.name for p in tmp_path.iterdir()} == {p.name for p in pngs + gifs} | {"numbers.json"}
    assert f": {len(pngs) + len(gifs)} files and {len(numbers)} numbers in" in out
    for path in pngs:
        check_tight_png(path)
        assert f"wrote {path.name}" in out or f", {path.name}" in out
    fps = importlib.import_module(f"tutorial_lib.experiments.{page}").ANIMATION_FPS
    for path in gifs:
        with Image.open(path) as image:
            assert image.format == "GIF" and image.n_frames > 1, path.name
            # played at the speed the page plays it (the module's ANIMATION_FPS). A GIF
            # counts in 10 ms steps, and PIL merges identical neighbouring frames (adding
            # up their durations), so the shortest frame is the one to check.
            durations = []
            for i in range(image.n_frames):
                image.seek(i)
                durations.append(image.info["duration"])
            assert abs(min(durations) - 1000 / fps) < 10, (path.name, min(durations), fps)
