"""Where the book's repository lives, and the Colab set-up cell of the labs.

:data:`REPOSITORY_URL` is the one setting: ``_config.yml``'s ``repository.url`` (which every
launch button reads), the install commands of the README and the pages, and the Colab cells
of the labs and chapter pages all spell this address. ``tests/test_links.py`` fails if any of
them says something else. To move the repository, change :data:`REPOSITORY_URL` and
``repository.url``, then fix what the test lists.

A notebook opened in Colab cannot import this module before it has installed the library, so
its set-up cell holds the address as text: :data:`LAB_COLAB_CELL` is that cell, and every lab
starts with an exact copy of it.
"""

REPOSITORY_URL = "https://github.com/deep-q-swing/deep-q-swing"
"""The book's repository on GitHub."""

REPOSITORY_NAME = REPOSITORY_URL.rstrip("/").rsplit("/", 1)[-1]
"""The folder ``git clone`` makes."""

PIP_REQUIREMENT = f"tutorial_lib @ git+{REPOSITORY_URL}"
"""What ``pip install`` takes to install the library from the repository."""

PIP_INSTALL = f'pip install "{PIP_REQUIREMENT}"'
"""The command that installs the library alone, without the book's tools."""

LAB_COLAB_CELL = f"""\
# On Colab, install the book's library first (anywhere else it is already installed).
import sys

if "google.colab" in sys.modules:
    from IPython import get_ipython

    get_ipython().run_line_magic(
        "pip", 'install -q "{PIP_REQUIREMENT}"'
    )"""
"""The first code cell of every lab."""

PAGE_COLAB_CELL = f"""\
# Running this page as a notebook on Google Colab? This cell first fetches the book's
# repository (its code and checkpoints) and installs tutorial_lib; anywhere else it does nothing.
import sys

if "google.colab" in sys.modules:
    import os
    import subprocess

    repo = "{REPOSITORY_URL}"
    subprocess.run(["git", "clone", "-q", "--depth", "1", repo, "/content/book"], check=True)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "-e", "/content/book[tune]"], check=True)
    sys.path.insert(0, "/content/book")
    os.chdir("/content/book/book")"""
"""The hidden Colab cell of every chapter page, after its ``:tags: [hide-cell]`` line."""
