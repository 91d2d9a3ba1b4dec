"""The house rules of the layout, read from the sources: layers, sizes, chapter numbers.

- **Imports only go down** (``CONTRIBUTING.md``): the base (errors, argument checks), then the
  library modules in chapter order, then the experiments and the labs' exercises, then the
  command line. A library module imports only modules of its own or an earlier chapter; an
  experiments module only those of its own or an earlier page and the shared helpers; nothing
  imports a higher layer, and the import graph has no cycle. Imports inside functions count.
- **Sizes a reader can hold**: no module above 500 lines unless its docstring says why it
  must be one file.
- **Chapter numbers are derived, never written**: ``experiments.CHAPTERS`` is the table of
  contents' order, every page glues only names of its experiments modules, and no source
  of the library names a chapter by its number.
"""

import ast
import re
from pathlib import Path

import pytest
from fakes import GLUE_ROLE, chapter_files

from tutorial_lib import experiments

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "tutorial_lib"

#: Layer 0: what every module may use.
BASE = {
    "tutorial_lib",
    "tutorial_lib._cartpoles",
    "tutorial_lib._progress",
    "tutorial_lib._stats",
    "tutorial_lib._validate",
    "tutorial_lib.errors",
    "tutorial_lib.links",
}

#: Layer 1: every library module, with the chapter (its page's module name) that teaches it.
#: A new module goes in this table, at its chapter.
LIBRARY = {
    "tutorial_lib.gym_setup": "gym_setup",
    "tutorial_lib.discretize": "qtables",
    "tutorial_lib.schedules": "qtables",
    "tutorial_lib.qtable": "qtables",
    "tutorial_lib.bellman": "bellman",
    "tutorial_lib.planning": "tabular",
    "tutorial_lib.prediction": "tabular",
    "tutorial_lib.control": "tabular",
    "tutorial_lib.control_runs": "tabular",
    "tutorial_lib.replay": "dqn",
    "tutorial_lib.dqn_config": "dqn",
    "tutorial_lib.dqn_presets": "dqn",
    "tutorial_lib.dqn_network": "dqn",
    "tutorial_lib.dqn_run": "dqn",
    "tutorial_lib.dqn": "dqn",
    "tutorial_lib.statistics": "reliable",
    "tutorial_lib.dqn_fixes": "reliable",
    "tutorial_lib.swing_env": "swing",
    "tutorial_lib.swing_physics": "swing",
    "tutorial_lib.swing_control": "swing",
    "tutorial_lib.swing": "swing",
    "tutorial_lib.tune_storage": "tuning",
    "tutorial_lib.tune_swing": "tuning",
    "tutorial_lib.tune_fast": "tuning",
    "tutorial_lib.tune_search": "tuning",
    "tutorial_lib.tune_workers": "tuning",
    "tutorial_lib.tune": "tuning",
}

#: Experiments modules that serve no single page, and the page a second module belongs to.
SHARED_EXPERIMENTS = {"runs", "plots", "diagrams"}
PAGE_OF = {
    "swing_dqn": "swing",
    "swing_tuned": "swing",
    "ladder": "reliable",
    "stability": "reliable",
    "transfer": "reliable",
    "tuning_heldout": "tuning",
    "tuning_steps": "tuning",
}

#: Modules longer than this need a docstring that says why they must be one file.
MAX_LINES = 500


def module_name(path):
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def all_modules():
    return {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


MODULES = all_modules()


def imports_of(name):
    """The ``tutorial_lib`` modules ``name`` imports, anywhere in its code."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            found.add(base)
            # `from tutorial_lib.experiments import dqn` imports the module dqn
            found |= {f"{base}.{alias.name}" for alias in node.names} & set(MODULES)
    return {m for m in found if m in MODULES and m != name}


def layer(name):
    if name in BASE:
        return 0
    if name in LIBRARY:
        return 1
    if name.startswith(("tutorial_lib.experiments", "tutorial_lib.exercises")):
        return 2
    if name.startswith("tutorial_lib.cli") or name == "tutorial_lib.__main__":
        return 3
    raise AssertionError(f"{name} has no layer: add it to BASE or LIBRARY in {__file__}")


def test_every_module_has_a_layer():
    for name in MODULES:
        layer(name)


def test_imports_only_go_down():
    upward = [
        (name, imported)
        for name in MODULES
        for imported in imports_of(name)
        if layer(imported) > layer(name)
    ]
    assert not upward, f"imports from a lower layer to a higher one: {upward}"


def test_a_library_module_imports_no_later_chapter():
    order = experiments.CHAPTERS
    later = [
        (name, imported)
        for name, chapter in LIBRARY.items()
        for imported in imports_of(name)
        if imported in LIBRARY and order.index(LIBRARY[imported]) > order.index(chapter)
    ]
    assert not later, f"library modules importing a later chapter's module: {later}"


def page_of(short):
    return PAGE_OF.get(short, short)


def test_an_experiments_module_imports_no_later_page_and_no_exercise():
    order = experiments.PAGES
    problems = []
    for name in MODULES:
        if not name.startswith("tutorial_lib.experiments."):
            continue
        short = name.rpartition(".")[2]
        for imported in imports_of(name):
            if imported.startswith("tutorial_lib.exercises"):
                problems.append((name, imported))
            if not imported.startswith("tutorial_lib.experiments."):
                continue
            other = imported.rpartition(".")[2]
            if short in SHARED_EXPERIMENTS and other not in SHARED_EXPERIMENTS:
                problems.append((name, imported))  # a shared helper serves every page
            elif other not in SHARED_EXPERIMENTS and short not in SHARED_EXPERIMENTS:
                if order.index(page_of(other)) > order.index(page_of(short)):
                    problems.append((name, imported))
    assert not problems, f"experiments importing a later page or the labs: {problems}"


def test_the_exercises_import_no_experiments():
    wrong = [
        (name, imported)
        for name in MODULES
        if name.startswith("tutorial_lib.exercises")
        for imported in imports_of(name)
        if imported.startswith("tutorial_lib.experiments")
    ]
    assert not wrong, wrong


def test_the_import_graph_has_no_cycle():
    graph = {name: imports_of(name) - {"tutorial_lib"} for name in MODULES}
    # a package's __init__ importing its own submodules by name (experiments.page_items does
    # it with importlib, which this reading does not see) would be the only excuse: none here
    state, cycles = {}, []

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                cycles.append(path[path.index(nxt) :] + [nxt] if nxt in path else [node, nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])
    assert not cycles, f"import cycles: {cycles}"


def test_the_layer_reader_sees_lazy_imports():
    """An import inside a function is still an import (the old swing.__getattr__ case)."""
    assert "tutorial_lib.experiments.plots" in imports_of("tutorial_lib.cli.common")
    assert "tutorial_lib.dqn" in imports_of("tutorial_lib.cli.train_swing")
    assert "tutorial_lib.exercises.swing" not in imports_of("tutorial_lib.swing")


@pytest.mark.parametrize("name", sorted(MODULES))
def test_a_module_a_reader_can_hold(name):
    path = MODULES[name]
    lines = len(path.read_text().splitlines())
    if lines <= MAX_LINES:
        return
    docstring = ast.get_docstring(ast.parse(path.read_text())) or ""
    assert "Why one file" in docstring, (
        f"{path.relative_to(REPO)} has {lines} lines (at most {MAX_LINES}): split it, or say in "
        "its docstring why it must be one file ('Why one file: ...')"
    )


# ---------------------------------------------------------------- chapter numbers


def toc_chapters():
    """The numbered chapters of ``_toc.yml``, as the topics of their pages (``05_dqn`` -> dqn)."""
    return [re.sub(r"^\d\d_", "", Path(file).name) for file in chapter_files()]


def test_the_chapters_are_the_table_of_contents_order():
    assert list(experiments.CHAPTERS) == toc_chapters()
    for number, name in enumerate(experiments.CHAPTERS, start=1):
        assert experiments.chapter_number(name) == number
        assert experiments.page_name(number) == name
        assert experiments.chapter_number(number) == number  # a number names its chapter too
        assert f"tutorial_lib.experiments.{name}" in MODULES
    for name in experiments.APPENDICES:
        assert (REPO / "book" / f"{name}.md").is_file() and experiments.chapter_number(name) is None
    with pytest.raises(ValueError, match="chapter number 1 to 8"):
        experiments.page_name(len(experiments.CHAPTERS) + 1)


def test_every_glued_name_is_named_after_an_experiments_module():
    prefixes = tuple(f"{page}_" for page in experiments.PAGES) + ("repro_",)
    wrong = {}
    for page in sorted((REPO / "book").glob("*.md")):
        for _, name in GLUE_ROLE.findall(page.read_text()):
            if not name.startswith(prefixes):
                wrong.setdefault(page.name, []).append(name)
    assert not wrong, f"glue names without a page module's prefix: {wrong}"


CHAPTER_NUMBER = re.compile(r"\bChapters? \d")


def test_no_source_names_a_chapter_by_its_number():
    """A number written down goes wrong when a chapter is added: name the chapter instead."""
    found = []
    for path in [*PACKAGE.rglob("*.py"), *(REPO / "book" / "_ext").glob("*.py")]:
        for k, line in enumerate(path.read_text().splitlines(), start=1):
            if CHAPTER_NUMBER.search(line):
                found.append(f"{path.relative_to(REPO)}:{k}: {line.strip()}")
    assert not found, "\n".join(found)
