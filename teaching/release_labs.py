"""Make the student copies of the labs with nbgrader: ``python teaching/release_labs.py --out DIR``.

The labs in ``notebooks/`` are nbgrader *source* assignments: each answer cell holds the
reference answer between ``### BEGIN SOLUTION`` and ``### END SOLUTION``, and each check cell
is an autograded test worth points. This script writes an nbgrader course directory

    DIR/nbgrader_config.py            the course's settings (teaching/nbgrader_config.py)
    DIR/source/<lab>/<lab>.ipynb      the source labs, one assignment per lab
    DIR/release/<lab>/<lab>.ipynb     the student copies, made by nbgrader generate_assignment

and checks every student copy: no reference answer, no outputs, every answer cell a stub that
raises NotImplementedError, every written answer (graded by hand) nbgrader's "YOUR ANSWER HERE". ``make labs`` runs it with ``--out _build/labs``. nbgrader runs as a
command on that folder (no server, no network); its gradebook is not kept (``--no-db``): a
course records the assignments in its own gradebook when it runs generate_assignment itself.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LABS = sorted((REPO / "notebooks").glob("*_lab.ipynb"))
STUB = "raise NotImplementedError()"
TEXT_STUB = "YOUR ANSWER HERE"  # nbgrader's stub of a written answer


def write_course(out, labs=LABS):
    """Write ``out/nbgrader_config.py`` and ``out/source/<lab>/<lab>.ipynb`` for each lab."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy(REPO / "teaching" / "nbgrader_config.py", out / "nbgrader_config.py")
    for lab in labs:
        folder = out / "source" / lab.stem
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copy(lab, folder / lab.name)
    return out


def nbgrader_env():
    """The environment for nbgrader: this interpreter's scripts first on PATH.

    nbgrader runs ``alembic`` (its database migrations) from PATH, which a virtualenv's
    interpreter started by its full path does not put there.
    """
    scripts = str(Path(sys.executable).parent)
    return os.environ | {"PATH": os.pathsep.join([scripts, os.environ.get("PATH", "")])}


def generate(course, assignment, database=True):
    """Run ``nbgrader generate_assignment`` in ``course``; raise with its output if it fails.

    ``assignment`` may be ``"*"``: every assignment of ``course/source`` in one run (only
    with ``database=False``, as a gradebook records one named assignment at a time).
    """
    command = [sys.executable, "-m", "nbgrader", "generate_assignment", assignment, "--force"]
    if not database:
        command.append("--no-db")
    done = subprocess.run(command, cwd=course, capture_output=True, text=True, env=nbgrader_env())
    if done.returncode != 0:
        raise RuntimeError(
            f"nbgrader generate_assignment {assignment} failed:\n{done.stdout}{done.stderr}"
        )
    return Path(course) / "release" / assignment / f"{assignment}.ipynb"


def student_copy_problems(path):
    """What is wrong with a student copy: reference answers, outputs, answer cells not stubs."""
    problems = []
    cells = json.loads(Path(path).read_text())["cells"]
    for i, cell in enumerate(cells):
        source = "".join(cell["source"])
        meta = cell["metadata"].get("nbgrader", {})
        if "BEGIN SOLUTION" in source or "END SOLUTION" in source:
            problems.append(f"cell {i} still holds a reference answer")
        if cell.get("outputs"):
            problems.append(f"cell {i} has outputs")
        if meta.get("solution") and cell["cell_type"] == "code" and STUB not in source:
            problems.append(f"answer cell {i} ({meta['grade_id']}) is not a stub")
        if meta.get("solution") and cell["cell_type"] == "markdown" and source != TEXT_STUB:
            problems.append(f"written answer {i} ({meta['grade_id']}) is not {TEXT_STUB!r}")
    if not any(cell["metadata"].get("nbgrader", {}).get("grade") for cell in cells):
        problems.append("no graded check cell")
    return problems


def points(lab):
    """A lab's graded cells, read from its nbgrader metadata: how many, and their points.

    Returns ``{"checks": n, "check_points": p, "written": n, "written_points": p}``: the
    autograded check cells, and the written answers graded by hand.
    """
    graded = [
        cell["metadata"]["nbgrader"]
        for cell in json.loads(Path(lab).read_text())["cells"]
        if cell["metadata"].get("nbgrader", {}).get("grade")
    ]
    checks = [cell for cell in graded if not cell["solution"]]
    written = [cell for cell in graded if cell["solution"]]
    return {
        "checks": len(checks),
        "check_points": sum(cell["points"] for cell in checks),
        "written": len(written),
        "written_points": sum(cell["points"] for cell in written),
    }


def release(out, labs=LABS):
    """Write the course directory and every lab's student copy; return the copies' paths."""
    course = write_course(out, labs)
    generate(course, "*", database=False)  # one nbgrader run for all the labs
    copies = []
    for lab in labs:
        copy = Path(course) / "release" / lab.stem / lab.name
        problems = student_copy_problems(copy) if copy.is_file() else ["not written"]
        if problems:
            raise RuntimeError(f"{copy}: " + "; ".join(problems))
        copies.append(copy)
    return copies


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(REPO / "_build" / "labs"), help="course directory")
    args = parser.parse_args(argv)
    out = Path(args.out)
    for folder in ("source", "release"):
        shutil.rmtree(out / folder, ignore_errors=True)  # no stale lab survives a rename
    for copy in release(out):
        print(f"student copy: {copy.relative_to(out.resolve()) if copy.is_absolute() else copy}")


if __name__ == "__main__":
    main()
