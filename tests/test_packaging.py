"""The library installs on its own: ``pip install .`` (not editable) into a bare virtualenv.

A reader who only wants ``tutorial_lib`` must get the library and its runtime dependencies, none
of the book's tools (Jupyter Book, myst-nb, pytest, selenium); every module of the package
must be in the installed copy, and so must the shipped results its experiments read. This installs torch into a fresh environment, so it takes about a
minute; it is the one slow test of ``make unit``.
"""

import json
import shutil
import subprocess
import sys
import venv
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BOOK_TOOLS = [
    "jupyter_book",
    "myst_nb",
    "sphinx",
    "pytest",
    "nbmake",
    "selenium",
    "ruff",
    "nbgrader",
    "optuna",
]

PROBE = """
import importlib.util, json, pkgutil, sys
import gymnasium
import tutorial_lib
names = sorted(m.name for m in pkgutil.walk_packages(tutorial_lib.__path__, "tutorial_lib."))
tune_errors = {}
for name in names:
    if name.startswith("tutorial_lib.tune"):  # needs the `tune` extra, not installed here
        try:
            importlib.import_module(name)
        except ImportError as error:
            tune_errors[name] = str(error)
    elif not name.endswith(".__main__"):  # importing it would run the command
        importlib.import_module(name)
# The shipped results come with the library: the loaders work from the installed copy.
from tutorial_lib.experiments import dqn, reliable, swing
study, ladder, runs = dqn.load_study(), reliable.load_ladder(), swing.load_runs()
agent = swing.load_agent()
shipped = {
    "study_runs": sum(len(r) for r in study["runs"].values()),
    "ladder_stages": len(ladder["stages"]),
    "swing_seeds": len(runs["seeds"]),
    "agent_action": int(agent([0.0] * 6)),
    "dir": str(dqn.STUDY_FILE.parent),
}
from tutorial_lib.experiments import tuning
shipped["tune_files"] = [
    p.is_file() for p in (tuning.STUDY_FILE, tuning.HELDOUT_FILE, tuning.SCALING_FILE)
]
shipped["tune_report_seeds"] = len(tuning.load_heldout()["seeds"])
shipped["tune_errors"] = tune_errors
print(json.dumps({
    "shipped": shipped,
    "file": tutorial_lib.__file__,
    "modules": names,
    "swing_registered": tutorial_lib.SWING_ENV_ID in gymnasium.registry,
    "absent": [m for m in sys.argv[1:] if importlib.util.find_spec(m) is None],
}))
"""


def source_modules():
    """Every module of the package in the checkout, as dotted names."""
    package = REPO / "tutorial_lib"
    names = []
    for path in package.rglob("*.py"):
        parts = path.relative_to(REPO).with_suffix("").parts
        names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return sorted(n for n in names if n != "tutorial_lib")


def test_pip_install_gives_the_library_alone(tmp_path):
    # Build from a copy so that setuptools' build/ and *.egg-info never land in the checkout.
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    shutil.copytree(
        REPO / "tutorial_lib", src / "tutorial_lib", ignore=shutil.ignore_patterns("__pycache__")
    )

    # A bare environment without pip (fast to create); this interpreter's pip installs into it.
    # --no-compile: byte-compiling torch's thousands of files is most of the install's time.
    env = tmp_path / "env"
    venv.create(env, with_pip=False)
    python = env / "bin" / "python"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-compile",
         "-c", str(REPO / "constraints.txt"), str(src)],
        capture_output=True, text=True, cwd=tmp_path,
    )  # fmt: skip
    assert install.returncode == 0, install.stdout + install.stderr

    # Run from tmp_path, so the checkout is not on sys.path and the installed copy is imported.
    probe = subprocess.run(
        [str(python), "-c", PROBE, *BOOK_TOOLS], capture_output=True, text=True, cwd=tmp_path
    )
    assert probe.returncode == 0, probe.stderr
    found = json.loads(probe.stdout.strip().splitlines()[-1])

    assert Path(found["file"]).is_relative_to(env), f"imported {found['file']}, not the install"
    assert found["modules"] == source_modules()
    assert found["swing_registered"]
    shipped = found["shipped"]
    assert Path(shipped["dir"]).is_relative_to(env), "the shipped results were read elsewhere"
    assert shipped["study_runs"] == 30 and shipped["ladder_stages"] == 7
    assert shipped["swing_seeds"] >= 3 and 0 <= shipped["agent_action"] <= 4
    assert shipped["tune_files"] == [True, True, True] and shipped["tune_report_seeds"] == 20
    tune_modules = [m for m in found["modules"] if m.startswith("tutorial_lib.tune")]
    assert sorted(shipped["tune_errors"]) == [
        "tutorial_lib.tune", "tutorial_lib.tune_search", "tutorial_lib.tune_storage",
        "tutorial_lib.tune_workers",
    ]  # fmt: skip
    # the swing's search space and a seed's amplitude, and the third search's seed value, need
    # no Optuna (a trial is duck-typed)
    assert tune_modules == ["tutorial_lib.tune", "tutorial_lib.tune_fast",
                            "tutorial_lib.tune_search", "tutorial_lib.tune_storage",
                            "tutorial_lib.tune_swing",
                            "tutorial_lib.tune_workers"]  # fmt: skip
    assert all("pip install 'tutorial_lib[tune]'" in e for e in shipped["tune_errors"].values())
    assert found["absent"] == BOOK_TOOLS, "book tools installed with the library"

    # The console script of [project.scripts] is installed and runs.
    script = subprocess.run(
        [str(env / "bin" / "tutorial-lib"), "--help"], capture_output=True, text=True, cwd=tmp_path
    )
    assert script.returncode == 0 and script.stdout.startswith("usage: tutorial-lib"), script

    # Not an editable install: pip recorded a plain directory source, without "editable".
    direct_url = next(
        env.glob("lib/python*/site-packages/tutorial_lib-*.dist-info/direct_url.json")
    )
    assert json.loads(direct_url.read_text()).get("dir_info", {}).get("editable", False) is False
