"""The labs as nbgrader assignments, end to end: release, submit, autograde, read the gradebook.

Lab 1 goes the whole way in a temporary course directory with nbgrader's default SQLite
gradebook. Three students submit: one the reference answers (full marks), one the untouched
student copy (zero, and autograding does not crash), one a broken copy (a syntax error in one
answer cell, an endless loop in another: graded cell by cell, the loop stopped by the course's
timeout). The scores are read back from the gradebook. For every lab, the cheaper check: its
student copy made by ``teaching/release_labs.py`` holds no reference answer and no output, and
every answer cell is a stub.

nbgrader runs as a command on the course directory (no server, no network); the library
itself never imports it (the last test).
"""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "teaching"))
import release_labs  # noqa: E402

LAB = "01_gym_setup_lab"
CELL_TIMEOUT_S = 30  # the course's Execute.timeout: Lab 1's slowest cell takes a few seconds


def nbgrader(course, *args):
    done = subprocess.run([sys.executable, "-m", "nbgrader", *args], cwd=course,
                          capture_output=True, text=True, timeout=600,
                          env=release_labs.nbgrader_env())  # fmt: skip
    assert done.returncode == 0, f"nbgrader {' '.join(args)}:\n{done.stdout}{done.stderr}"
    return done.stdout + done.stderr


def strip_markers(source):
    return "".join(line for line in source.splitlines(True) if "### " not in line)


def cells_by_id(notebook):
    return {c["metadata"]["nbgrader"]["grade_id"]: c for c in notebook["cells"]
            if "nbgrader" in c["metadata"]}  # fmt: skip


def submit(course, student, notebook):
    folder = course / "submitted" / student / LAB
    folder.mkdir(parents=True)
    (folder / f"{LAB}.ipynb").write_text(json.dumps(notebook))


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """A course with Lab 1 released, three submissions autograded; its gradebook's scores."""
    from nbgrader.api import Gradebook

    course = release_labs.write_course(tmp_path_factory.mktemp("course"), [REPO / "notebooks" /
                                                                          f"{LAB}.ipynb"])  # fmt: skip
    config = course / "nbgrader_config.py"
    config.write_text(config.read_text() + f"\nc.Execute.timeout = {CELL_TIMEOUT_S}\n")
    nbgrader(course, "generate_assignment", LAB)
    student_copy = json.loads((course / "release" / LAB / f"{LAB}.ipynb").read_text())
    answers = cells_by_id(json.loads((REPO / "notebooks" / f"{LAB}.ipynb").read_text()))

    reference = json.loads(json.dumps(student_copy))
    for grade_id, cell in cells_by_id(reference).items():
        if cell["metadata"]["nbgrader"]["solution"]:
            cell["source"] = strip_markers("".join(answers[grade_id]["source"]))
    broken = json.loads(json.dumps(reference))
    cells = cells_by_id(broken)
    cells["termination_angle"]["source"] = "termination_angle_deg = np.degrees(\n"  # SyntaxError
    cells["my_policy"]["source"] = "while True:  # an endless loop\n    pass\n"

    submit(course, "reference", reference)
    submit(course, "untouched", student_copy)
    submit(course, "broken", broken)
    log = nbgrader(course, "autograde", LAB)

    scores = {}
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("PATH", release_labs.nbgrader_env()["PATH"])  # the Gradebook runs alembic
        gradebook = Gradebook(f"sqlite:///{course / 'gradebook.db'}")
        for student in ("reference", "untouched", "broken"):
            submission = gradebook.find_submission(LAB, student)
            notebook = gradebook.find_submission_notebook(LAB, LAB, student)
            scores[student] = {
                "total": submission.score,
                "max": submission.max_score,
                "cells": {grade.name: grade.score for grade in notebook.grades},
            }
        gradebook.close()
    print("gradebook scores (expected: reference 3/3, untouched 0/3, broken 1/3):", scores)
    autograded = {s: json.loads((course / "autograded" / s / LAB / f"{LAB}.ipynb").read_text())
                  for s in scores}  # fmt: skip
    return scores, autograded, log


CHECKS = {"check_episode_length": 1, "check_termination_angle": 1, "check_policy": 1}


def test_the_reference_answers_get_full_marks(graded):
    scores, _, _ = graded
    assert scores["reference"] == {"total": 3.0, "max": 3.0, "cells": CHECKS}


def test_the_untouched_student_copy_gets_zero_and_each_check_says_not_answered_yet(graded):
    scores, autograded, _ = graded
    assert scores["untouched"] == {"total": 0.0, "max": 3.0, "cells": dict.fromkeys(CHECKS, 0)}
    checks = cells_by_id(autograded["untouched"])
    for name in CHECKS:
        (error,) = [o for o in checks[name]["outputs"] if o["output_type"] == "error"]
        assert error["ename"] == "NotAnswered", name
        assert "not answered yet" in error["evalue"], name
        assert len(error["traceback"]) == 1, f"{name}: a traceback instead of the message"


def test_the_broken_copy_is_graded_cell_by_cell_and_the_loop_is_stopped(graded):
    scores, autograded, _ = graded
    expected = {"check_episode_length": 1, "check_termination_angle": 0, "check_policy": 0}
    assert scores["broken"] == {"total": 1.0, "max": 3.0, "cells": expected}
    cells = cells_by_id(autograded["broken"])
    errors = {name: [o for o in cell.get("outputs", []) if o["output_type"] == "error"]
              for name, cell in cells.items()}  # fmt: skip
    assert errors["termination_angle"][0]["ename"] == "SyntaxError"
    assert errors["my_policy"][0]["ename"] in {"KeyboardInterrupt", "CellTimeoutError"}
    assert errors["check_episode_length"] == []
    # The cells after the loop ran: the check that follows it failed on its own.
    assert errors["check_policy"][0]["ename"] in {"NameError", "NotAnswered"}


@pytest.fixture(scope="module")
def student_copies(tmp_path_factory):
    """The student copies of the five labs, made as `make labs` makes them."""
    copies = release_labs.release(tmp_path_factory.mktemp("labs"))
    return {copy.stem: copy for copy in copies}


@pytest.mark.parametrize("lab", release_labs.LABS, ids=lambda lab: lab.stem)
def test_every_student_copy_has_no_answer_and_no_output(lab, student_copies):
    copy = student_copies[lab.stem]
    assert copy.parent.parent.name == "release" and copy.name == lab.name
    assert release_labs.student_copy_problems(copy) == []
    text = copy.read_text()
    assert "BEGIN SOLUTION" not in text and "NotImplementedError" in text
    source = json.loads(lab.read_text())
    released = json.loads(text)
    # The checks are kept, locked, with their points; the answer cells are the only change.
    checks = {k: c for k, c in cells_by_id(source).items()
              if c["metadata"]["nbgrader"]["grade"] and not c["metadata"]["nbgrader"]["solution"]}  # fmt: skip
    assert checks and {k: c["source"] for k, c in checks.items()} == {
        k: c["source"] for k, c in cells_by_id(released).items() if k in checks
    }
    assert len(released["cells"]) == len(source["cells"])


def test_the_student_copy_checker_finds_a_left_answer(tmp_path):
    lab = release_labs.LABS[0]
    path = tmp_path / lab.name
    path.write_text(lab.read_text())  # the source itself: answers, no stubs
    problems = release_labs.student_copy_problems(path)
    assert any("reference answer" in p for p in problems)
    assert any("is not a stub" in p for p in problems)


def test_the_library_never_imports_nbgrader():
    sources = [p.read_text() for p in (REPO / "tutorial_lib").rglob("*.py")]
    assert not any(re.search(r"^\s*(import|from)\s+nbgrader", s, re.M) for s in sources)
    probe = "import sys, tutorial_lib.exercises.dqn, tutorial_lib.links; print('nbgrader' in sys.modules)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.stdout.strip() == "False", done.stderr
    assert shutil.which("nbgrader", path=str(Path(sys.executable).parent))


def test_the_points_the_teaching_page_lists_are_the_labs_own():
    # The page's table is made by release_labs.points when the page is built; the browser test
    # checks that it links every student copy.
    assert "release_labs.points(lab)" in (REPO / "book" / "teaching.md").read_text()
    total = 0
    for lab in release_labs.LABS:
        cells = [c["metadata"].get("nbgrader", {}) for c in json.loads(lab.read_text())["cells"]]
        checks = [c["points"] for c in cells if c.get("grade") and not c.get("solution")]
        written = [c["points"] for c in cells if c.get("grade") and c.get("solution")]
        assert release_labs.points(lab) == {
            "checks": len(checks),
            "check_points": sum(checks),
            "written": len(written),
            "written_points": sum(written),
        }, lab.name
        assert checks and all(p >= 1 for p in checks + written), lab.name
        total += sum(checks)
    # A student who does every lab can earn at least 30 autograded points.
    assert total >= 30, f"{total} autograded points in all"


def test_every_lab_cell_has_an_id():
    # nbformat 4.5 cell ids: without them nbformat warns now and will refuse the notebook later.
    for lab in release_labs.LABS:
        cells = json.loads(lab.read_text())["cells"]
        ids = [cell.get("id") for cell in cells]
        assert all(ids) and len(set(ids)) == len(ids), lab.name
