"""``tutorial-lib figures``: redraw the book's figures and print the numbers it quotes."""

import argparse
import time
from pathlib import Path

from tutorial_lib.cli.common import UsageError, prepare_out_dir
from tutorial_lib.experiments import CHAPTERS, PAGES, chapter_number, page_name


def page_arg(text):
    """An argparse type: a chapter's number (``4``) or a page's name (``dqn``, ``measuring``)."""
    try:
        return page_name(int(text) if text.isdigit() else text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_parser(commands):
    """Add ``figures`` to the subcommands."""
    chapters = ", ".join(f"{n} {name}" for n, name in enumerate(CHAPTERS, start=1))
    parser = commands.add_parser(
        "figures",
        help="redraw the book's figures and print the numbers it quotes",
        description=(
            "Run the functions the book's pages call (tutorial_lib.experiments) and save every "
            "figure as <page>_<name>.png, every animation as <page>_<name>.gif, and the numbers "
            "the pages quote in numbers.json. With the book's budgets some chapters take minutes."
        ),
    )
    parser.add_argument(
        "--chapter",
        type=page_arg,
        default=None,
        metavar="N|PAGE",
        help=f"only this chapter, by number or name ({chapters}), or the appendix "
        "'measuring' (default: every page)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("figures"),
        metavar="DIR",
        help="folder to write into (default figures)",
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="tiny budgets (as TUTORIAL_QUICK_BUILD=1), to check that everything runs; "
        "the numbers are not the book's",
    )
    parser.set_defaults(run=run)


def _files_of(folder, page):
    """``{name: modification time}`` of the files of ``page`` in ``folder``."""
    return {path.name: path.stat().st_mtime_ns for path in folder.glob(f"{page}_*")}


def _title(page):
    number = chapter_number(page)
    return f"Chapter {number} ({page})" if number else f"the appendix {page}"


def run(args):
    """Redraw the book's figures (every page or one) and print the numbers the pages quote."""
    from tutorial_lib.experiments import save_items

    out = prepare_out_dir(args.out, args.created)
    pages = [args.chapter] if args.chapter is not None else list(PAGES)
    budgets = "quick budgets, not the book's numbers" if args.quick else "the book's budgets"
    n_files = n_numbers = 0
    start = time.perf_counter()
    for page in pages:
        print(f"== {_title(page)}, {budgets}", flush=True)
        before = _files_of(out, page)
        page_start = time.perf_counter()
        try:
            numbers = save_items(page, out, quick=args.quick, report=print)
        except ModuleNotFoundError as error:
            if error.name is None or error.name.startswith("tutorial_lib"):
                raise  # one of our own modules is broken: a bug, with its traceback
            raise UsageError(
                f"the figures of {_title(page)} need {error.name}, which is not installed "
                "(the 'tune' page needs the extra: pip install 'tutorial_lib[tune]')"
            ) from None
        after = _files_of(out, page)
        written = sorted(name for name, mtime in after.items() if before.get(name) != mtime)
        n_files += len(written)
        n_numbers += len(numbers)
        print(
            f"{_title(page)}: {len(written)} files and {len(numbers)} numbers "
            f"in {time.perf_counter() - page_start:.1f} s",
            flush=True,
        )
    print(
        f"done: {n_files} files in {out}, {n_numbers} numbers in {out / 'numbers.json'} "
        f"({len(pages)} page{'s' if len(pages) > 1 else ''}, "
        f"{time.perf_counter() - start:.1f} s)"
    )
