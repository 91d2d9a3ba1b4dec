"""One setting holds the repository's address: every link, install command and Colab cell agrees.

``tutorial_lib.links.REPOSITORY_URL`` and ``_config.yml``'s ``repository.url`` (read by every
launch button) must be equal, and every GitHub address, ``pip install ... git+`` requirement
and Colab cell of the README, the pages and the labs must be spelled from them.
"""

import json
import re
from pathlib import Path

import yaml

from tutorial_lib.links import (
    LAB_COLAB_CELL,
    PAGE_COLAB_CELL,
    PIP_REQUIREMENT,
    REPOSITORY_NAME,
    REPOSITORY_URL,
)

REPO = Path(__file__).resolve().parents[1]
LABS = sorted((REPO / "notebooks").glob("*_lab.ipynb"))
CHAPTERS = sorted((REPO / "book").glob("0*.md"))
TEXTS = [REPO / "README.md", REPO / "CONTRIBUTING.md", REPO / "_config.yml", REPO / "pyproject.toml",
         *sorted((REPO / "book").rglob("*.md")), *LABS]  # fmt: skip

GITHUB = re.compile(r"https?://github\.com/[A-Za-z0-9_.\-/]*[A-Za-z0-9_\-]")
REQUIREMENT = re.compile(r"tutorial_lib\s*@\s*git\+[^\s\"'\\]+")


def wrong_addresses(text):
    """Every GitHub address and git requirement of ``text`` that is not the one setting's."""
    wrong = [url for url in GITHUB.findall(text) if url != REPOSITORY_URL]
    wrong += [req for req in REQUIREMENT.findall(text) if req != PIP_REQUIREMENT]
    return wrong


def code_cells(notebook):
    cells = json.loads(notebook.read_text())["cells"]
    return ["".join(cell["source"]) for cell in cells if cell["cell_type"] == "code"]


def test_the_checker_catches_an_address_that_disagrees():
    assert wrong_addresses(f"see {REPOSITORY_URL} or pip install '{PIP_REQUIREMENT}'") == []
    other = "https://github.com/someone-else/deep-q-swing"
    assert wrong_addresses(f"clone {other}.") == [other]
    assert wrong_addresses('pip install "tutorial_lib @ git+https://example.org/x"') == [
        "tutorial_lib @ git+https://example.org/x"
    ]


def test_the_book_configuration_uses_the_setting():
    config = yaml.safe_load((REPO / "_config.yml").read_text())
    assert config["repository"]["url"] == REPOSITORY_URL
    assert REPOSITORY_URL.startswith("https://github.com/") and REPOSITORY_NAME == "deep-q-swing"


def test_every_link_and_install_command_uses_the_setting():
    found = {}
    for path in TEXTS:
        text = path.read_text()
        assert wrong_addresses(text) == [], f"{path.relative_to(REPO)} disagrees with links.py"
        found[path.relative_to(REPO).as_posix()] = text.count(REPOSITORY_URL)
    # The places that install or clone from the repository really name it.
    for name in ["README.md", "_config.yml", "book/reproducing.md", "book/api/index.md",
                 *[f"notebooks/{lab.name}" for lab in LABS]]:  # fmt: skip
        assert found[name] >= 1, name
    assert f"cd {REPOSITORY_NAME}\n" in (REPO / "book" / "reproducing.md").read_text()


def test_every_lab_starts_with_the_one_colab_cell():
    assert len(LABS) == 9  # one per chapter, and Lab 9: a new environment
    for lab in LABS:
        cells = code_cells(lab)
        assert cells[0] == LAB_COLAB_CELL, f"{lab.name}: its first code cell is not LAB_COLAB_CELL"
        assert sum("google.colab" in cell for cell in cells) == 1, lab.name
        first = json.loads(lab.read_text())["cells"][0]
        assert first["cell_type"] == "markdown" and first["source"][0].startswith("# "), lab.name


def test_every_chapter_page_has_the_one_page_colab_cell():
    assert len(CHAPTERS) >= 5
    for page in CHAPTERS:
        text = page.read_text()
        assert text.count(PAGE_COLAB_CELL) == 1, f"{page.name}: no exact copy of PAGE_COLAB_CELL"
        assert text.count("google.colab") == 1, page.name


def test_the_colab_buttons_read_the_book_configuration():
    # The launch buttons are built from html_theme_options["repository_url"], which Jupyter
    # Book fills from _config.yml: no address of their own.
    source = (REPO / "book" / "_ext" / "notebook_buttons.py").read_text()
    assert 'options["repository_url"]' in source
    assert "github.com" not in source
