"""Tests of tutorial_lib.cli, the ``tutorial-lib`` command as a whole: its parser, its help,
and which errors become one line (an error the user causes) and which keep their traceback
(a bug).

Each subcommand has its own file: ``test_cli_train.py``, ``test_cli_evaluate.py``,
``test_cli_figures.py`` (``tune`` is tested in ``test_tune.py``). They share the helpers
defined here.
"""

import re
import subprocess
import sys

import gymnasium
import pytest

from tutorial_lib.cli import PROG, UsageError, main
from tutorial_lib.errors import ArgumentError, CheckpointError

# ---------------------------------------------------------------- helpers (for every test_cli_*)


def run(capsys, *argv):
    """Run the command in-process; return (exit status, stdout, stderr)."""
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exit_:
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


# Every error, found by the parser or later, starts with the program's name and is one line.
ONE_LINE_ERROR = re.compile(rf"{PROG}: error: \S[^\n]*\n")


def assert_one_line_error(status, out, err):
    """The command stopped with status 2 and one line on stderr, no traceback, no output."""
    assert status == 2, (status, err)
    assert out == ""
    assert ONE_LINE_ERROR.fullmatch(err), err


def mean_return(text):
    """The mean return ``evaluate`` printed."""
    return float(re.search(r"mean return (-?[\d.]+)", text).group(1))


# ---------------------------------------------------------------- help


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["train"],
        ["train", "tabular"],
        ["train", "dqn"],
        ["train", "swing"],
        ["evaluate"],
        ["figures"],
        ["tune"],
    ],
)
def test_help_everywhere(argv, capsys):
    status, out, _ = run(capsys, *argv, "--help")
    assert status == 0
    assert out.startswith("usage: tutorial-lib")


def test_help_names_the_output_files(capsys):
    _, out, _ = run(capsys, "train", "--help")
    assert "checkpoint.npz" in out and "metrics.csv" in out and "learning_curve.png" in out
    _, out, _ = run(capsys, "evaluate", "--help")
    assert "--gif PATH" in out


def test_python_dash_m():
    done = subprocess.run(
        [sys.executable, "-m", "tutorial_lib", "train", "dqn", "--help"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0
    assert "--max-steps" in done.stdout and "--out DIR" in done.stdout


def test_python_dash_m_stops_a_user_error_in_one_line(tmp_path):
    """The real command, in its own process: status 2, one line, nothing written."""
    done = subprocess.run(
        [sys.executable, "-m", "tutorial_lib", "evaluate", "missing.pt", "--gif", "gifs/x.gif"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert_one_line_error(done.returncode, done.stdout, done.stderr)
    assert done.stderr == "tutorial-lib: error: checkpoint 'missing.pt' does not exist\n"
    assert not any(tmp_path.iterdir()), "the --gif folder was left behind"


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    "argv, message",
    [
        ([], "required: COMMAND"),
        (["train"], "required: AGENT"),
        (["fly"], "invalid choice: 'fly'"),
        (["train", "tabular", "--episodes", "0"], "--episodes: expected an integer >= 1, got 0"),
        (["train", "tabular", "--recipe", "fast"], "invalid choice: 'fast'"),
        (["train", "tabular", "--env", "Acrobot-v1"], "invalid choice: 'Acrobot-v1'"),
        (["train", "tabular", "--out", "q.npz"], "--out names a folder"),
        (["train", "dqn", "--seed", "-1"], "--seed: expected an integer >= 0, got -1"),
        (["train", "dqn", "--max-steps", "many"], "expected an integer >= 1, got 'many'"),
        (["train", "dqn", "--env", "Pendulum-v1", "--max-steps", "5"], "Discrete action space"),
        (["train", "dqn", "--env", "NoSuchEnv-v0", "--max-steps", "5"], "NoSuchEnv"),
        (["train", "swing", "--reward", "height"], "invalid choice: 'height'"),
        (["evaluate"], "required: CHECKPOINT"),
        (["evaluate", "no-such-file.pt"], "does not exist"),
        (["evaluate", "x.pt", "--episodes", "-2"], "--episodes: expected an integer >= 1"),
        (["evaluate", "x.pt", "--episodes", "0"], "--episodes: expected an integer >= 1, got 0"),
        (["evaluate", "x.pt", "--gif", "x.png"], "--gif must name a .gif file"),
        (["figures", "--chapter", "two"], "got 'two'"),  # more in test_cli_figures.py
        (["tune"], "required: --study"),
        (["tune", "--study", "s", "--trials", "0"], "--trials: expected an integer >= 1, got 0"),
    ],
)
def test_bad_arguments_fail_in_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capsys, *argv)
    assert_one_line_error(status, out, err)
    assert message in err
    assert not any(tmp_path.iterdir()), "a failed command must not write anything"


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("not a folder")
    return path


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "tabular", "--episodes", "1", "--out", "{file}"],
        ["train", "dqn", "--max-steps", "5", "--out", "{file}/run"],
        ["train", "swing", "--max-steps", "5", "--out", "{file}/run"],
        ["figures", "--chapter", "1", "--out", "{file}"],
        ["figures", "--chapter", "1", "--out", "{file}/figures"],
        ["evaluate", "x.pt", "--gif", "{file}/x.gif"],
    ],
)
def test_an_output_folder_that_cannot_be_written(argv, a_file, capsys):
    # (A file where a folder should be: root may write into any folder, even a read-only one.)
    status, out, err = run(capsys, *(arg.format(file=a_file) for arg in argv))
    assert_one_line_error(status, out, err)
    assert "is a file, not a folder" in err or "Not a directory" in err, err
    assert [p.name for p in a_file.parent.iterdir()] == ["a_file"]
    assert a_file.read_text() == "not a folder"


# ---------------------------------------------------------------- user errors and bugs

# A library function each subcommand calls, and the arguments that reach it.
CALLS = {
    "train tabular": (
        "tutorial_lib.qtable.train_q_learning",
        ["train", "tabular", "--episodes", "1", "--out", "run", "--no-progress"],
    ),
    "train dqn": (
        "tutorial_lib.dqn.train_dqn",
        ["train", "dqn", "--max-steps", "5", "--out", "run", "--no-progress"],
    ),
    "train swing": (
        "tutorial_lib.swing.train_swing_dqn",
        ["train", "swing", "--max-steps", "5", "--out", "run", "--no-progress"],
    ),
    "evaluate": ("tutorial_lib.qtable.load_checkpoint", ["evaluate", "q.npz"]),
    "figures": ("tutorial_lib.experiments.save_items", ["figures", "--chapter", "1"]),
    "tune": ("tutorial_lib.tune.tune", ["tune", "--study", "s", "--trials", "1"]),
}


def raising(error):
    """A stand-in for a library function: it raises ``error``, whatever it is given."""

    def function(*args, **kwargs):
        raise error

    return function


@pytest.fixture
def in_tmp_path(tmp_path, monkeypatch):
    """Run in an empty folder holding only a file ``q.npz`` for ``evaluate`` to find."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "q.npz").write_bytes(b"")
    return tmp_path


@pytest.mark.parametrize("command", CALLS)
@pytest.mark.parametrize(
    "bug", [ValueError, RuntimeError, KeyError, TypeError, gymnasium.error.ResetNeeded]
)
def test_a_bug_keeps_its_traceback(command, bug, in_tmp_path, monkeypatch, capsys):
    """An exception that is not a user's error is not turned into one line (nor exit 2)."""
    function, argv = CALLS[command]
    error = bug("boom")
    monkeypatch.setattr(function, raising(error))
    with pytest.raises(bug, match="boom") as caught:
        main(argv)
    assert caught.value is error
    assert "error:" not in capsys.readouterr().err


@pytest.mark.parametrize("command", CALLS)
@pytest.mark.parametrize(
    "user_error",
    [ArgumentError, CheckpointError, UsageError, gymnasium.error.NameNotFound],
)
def test_a_user_error_is_one_line(command, user_error, in_tmp_path, monkeypatch, capsys):
    """The library's named errors (and Gymnasium's) stop the command in one line, exit 2,
    and the folders the command made are removed."""
    function, argv = CALLS[command]
    monkeypatch.setattr(function, raising(user_error("what is wrong, and what is allowed")))
    status, _, err = run(capsys, *argv)
    assert status == 2
    assert err == "tutorial-lib: error: what is wrong, and what is allowed\n"
    assert [p.name for p in in_tmp_path.iterdir()] == ["q.npz"], "a folder was left behind"


def test_a_message_on_several_lines_is_printed_on_one(in_tmp_path, monkeypatch, capsys):
    function, argv = CALLS["train tabular"]
    monkeypatch.setattr(function, raising(ArgumentError("first line\n  second line")))
    status, _, err = run(capsys, *argv)
    assert status == 2 and err == "tutorial-lib: error: first line second line\n"


def test_ctrl_c_outside_training(in_tmp_path, monkeypatch, capsys):
    function, argv = CALLS["train dqn"]
    monkeypatch.setattr(function, raising(KeyboardInterrupt()))
    status, _, err = run(capsys, *argv)
    assert status == 130 and err == "tutorial-lib: interrupted\n"
    assert not (in_tmp_path / "run").exists()
