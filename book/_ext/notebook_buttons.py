"""The header buttons of an executed page: its notebook to download, its lab to open in Colab.

Two fixes to what sphinx-book-theme puts in the header of a MyST (``.md``) page:

* Download: the menu should offer the executed notebook (``.ipynb``) beside the ``.md`` and
  ``.pdf``. The theme's launch-button handler copies ``jupyter_execute/<page>.ipynb`` to
  ``_sources/`` and sets ``ipynb_source``, but only when launch buttons are configured, and the
  download menu only shows it if that handler ran first. Here every executed page gets the
  copy and the menu entry, whatever ran before.
* Colab: the theme's Colab button opens ``book/<page>.md`` on GitHub, which Colab cannot read.
  A chapter page (``book/NN_<topic>.md``) gets a Colab button that opens the chapter's lab
  notebook (:data:`LAB_OF_CHAPTER`, by the page's topic) instead, saying so; other pages (the
  index, Reproducing, the API reference) get no Colab button. The Binder button is left as it
  is.

Both run on ``html-page-context`` after the theme's handlers (priority 501), so the buttons
exist and the download menu is built.
"""

import re
import shutil
from pathlib import Path

from sphinx.util import logging

LOGGER = logging.getLogger(__name__)

# After sphinx-book-theme's add_launch_buttons / add_header_buttons (priority 501).
PRIORITY = 600

CHAPTER_PAGE = re.compile(r"^book/\d\d_([^/]+)$")

#: The lab of each chapter, by the topic of its page (``book/NN_<topic>.md``), not its number: a
#: new chapter adds its line, and renumbered labs change only their file names here (the browser
#: test opens every chapter's Colab link, so a stale name fails it). "Tuning the DQN" has no
#: lab (``None``): no Colab button.
LAB_OF_CHAPTER = {
    "gym_setup": "01_gym_setup_lab.ipynb",
    "qtables": "02_qtable_lab.ipynb",
    "bellman": "03_bellman_lab.ipynb",
    "tabular": "04_tabular_lab.ipynb",
    "dqn": "05_dqn_lab.ipynb",
    "reliable": "06_reliable_lab.ipynb",
    "swing": "07_swing_lab.ipynb",
    "tuning": "08_tuning_lab.ipynb",
}

#: The labs that are not a chapter's own, with the topic of the chapter they follow: "A new
#: environment" takes "Making DQN reliable"'s last section into the student's hands. The
#: chapter's Colab button stays on its own lab.
LAB_AFTER_CHAPTER = {"09_transfer_lab.ipynb": "reliable"}


def lab_notebook(srcdir, pagename):
    """The lab notebook of a chapter page, as a path relative to ``srcdir``, or None.

    ``book/02_qtables`` -> ``notebooks/02_qtable_lab.ipynb``, by :data:`LAB_OF_CHAPTER`.
    """
    match = CHAPTER_PAGE.match(pagename)
    if not match:
        return None
    topic = match.group(1)
    if topic not in LAB_OF_CHAPTER:
        LOGGER.warning(
            f"{pagename}: no entry in LAB_OF_CHAPTER for its Colab button", location=pagename
        )
        return None
    lab = LAB_OF_CHAPTER[topic]
    if lab is None:
        return None
    if not Path(srcdir, "notebooks", lab).is_file():
        LOGGER.warning(f"{pagename}: its lab notebooks/{lab} does not exist", location=pagename)
        return None
    return f"notebooks/{lab}"


def _group(context, label):
    for button in context.get("header_buttons", []):
        if button.get("type") == "group" and button.get("label") == label:
            return button
    return None


def add_notebook_download(app, pagename, templatename, context, doctree):
    """Copy the page's executed notebook into ``_sources`` and list it in the download menu."""
    if app.builder.format != "html":
        return
    executed = Path(app.outdir).parent / "jupyter_execute" / f"{pagename}.ipynb"
    downloads = _group(context, "download-buttons")
    if downloads is None or not executed.is_file():
        return
    target = Path(app.outdir) / "_sources" / f"{pagename}.ipynb"
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy2(executed, target)
    context["ipynb_source"] = f"{pagename}.ipynb"
    buttons = downloads["buttons"]
    if any(button.get("label") == "download-notebook-button" for button in buttons):
        return
    buttons.insert(
        0,
        {
            "type": "link",
            "url": f"{context['pathto']('_sources', 1)}/{pagename}.ipynb",
            "text": ".ipynb",
            "icon": "fas fa-code",
            "tooltip": "Download notebook file (executed, with its outputs)",
            "label": "download-notebook-button",
        },
    )


def point_colab_at_the_lab(app, pagename, templatename, context, doctree):
    """A chapter page's Colab button opens its lab notebook; other pages get none."""
    launch = _group(context, "launch-buttons")
    if launch is None:
        return
    buttons = launch["buttons"]
    colab = [button for button in buttons if button.get("text") == "Colab"]
    if not colab:
        return
    lab = lab_notebook(app.srcdir, pagename)
    if lab is None:
        for button in colab:
            buttons.remove(button)
        if not buttons:
            context["header_buttons"].remove(launch)
        return
    options = app.config.html_theme_options
    colab_url = options.get("launch_buttons", {}).get("colab_url", "").strip("/")
    org, repo = options["repository_url"].strip("/").split("/")[-2:]
    branch = options.get("repository_branch") or "main"
    prefix = options.get("path_to_docs", "").strip("/")
    path = f"{prefix}/{lab}" if prefix else lab
    for button in colab:
        button["url"] = f"{colab_url}/github/{org}/{repo}/blob/{branch}/{path}"
        button["text"] = "Colab: lab notebook"
        button["tooltip"] = f"Open this chapter's lab notebook ({lab}) in Colab"


def setup(app):
    app.connect("html-page-context", add_notebook_download, priority=PRIORITY)
    app.connect("html-page-context", point_colab_at_the_lab, priority=PRIORITY)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
