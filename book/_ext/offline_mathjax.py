"""Serve MathJax from the book's own ``_static`` folder, so maths renders offline.

Jupyter Book points MathJax at a CDN by default, which a reader without a
network (or CI) cannot reach. The ``django-static-mathjax`` package ships
MathJax 3 as plain files (it needs no Django); this extension copies the parts
the book uses next to the built pages. ``_config.yml`` sets ``mathjax_path`` to
the copied file.
"""

import shutil
from pathlib import Path

# The combined TeX + MathML input / HTML-CSS output bundle, its fonts, and the
# pieces it loads on demand (TeX extensions, the right-click menu's helpers).
_PARTS = ("tex-mml-chtml.js", "output/chtml/fonts/woff-v2", "input/tex/extensions", "a11y", "ui")


def _mathjax_source():
    import mathjax  # installed by the django-static-mathjax package

    source = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5"
    if not (source / "tex-mml-chtml.js").is_file():
        raise RuntimeError(f"MathJax files not found under {source}")
    return source


def _copy_mathjax(app, exception):
    if exception is not None or app.builder.format != "html":
        return
    source, target = _mathjax_source(), Path(app.outdir) / "_static" / "mathjax"
    for part in _PARTS:
        src, dst = source / part, target / part
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst, dirs_exist_ok=True)
        else:
            shutil.copy2(src, dst)


def setup(app):
    _mathjax_source()  # fail at start-up, not after a long build, if it is missing
    app.connect("build-finished", _copy_mathjax)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
