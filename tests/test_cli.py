"""Tests of tutorial_lib.cli, the ``tutorial-lib`` command: each subcommand on a tiny budget."""

import re
import subprocess
import sys

import numpy as np
import pytest

from tutorial_lib.cli import main
from tutorial_lib.dqn import evaluate, load_checkpoint
from tutorial_lib.qtable import TUNED_CONFIG, cartpole_discretizer


def run(capsys, *argv):
    """Run the command in-process; return (exit status, stdout, stderr)."""
    try:
        status = main(list(argv))
    except SystemExit as exit_:
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def mean_return(text):
    return float(re.search(r"mean return (-?[\d.]+)", text).group(1))


def test_train_tabular_then_evaluate(tmp_path, capsys):
    path = tmp_path / "q.npz"
    status, out, _ = run(capsys, "train", "tabular", "--episodes", "5", "--seed", "3",
                         "--out", str(path), "--no-progress")  # fmt: skip
    assert status == 0
    assert "CartPole-v1, seed 3: 5 episodes" in out
    saved = np.load(path)
    assert saved["q_table"].shape == (cartpole_discretizer(TUNED_CONFIG.bins).n_states, 2)
    assert saved["q_table"].any(), "five episodes of learning left the table at zero"

    # Same seed, same table: the command passes its seed through.
    again = tmp_path / "again.npz"
    run(capsys, "train", "tabular", "--episodes", "5", "--seed", "3", "--out", str(again),
        "--no-progress")  # fmt: skip
    np.testing.assert_array_equal(np.load(again)["q_table"], saved["q_table"])

    status, out, _ = run(capsys, "evaluate", str(path), "--episodes", "3")
    assert status == 0
    assert "3 greedy episodes" in out
    assert 8 <= mean_return(out) <= 500  # CartPole-v1 episodes last 8 to 500 steps


def test_train_dqn_then_evaluate(tmp_path, capsys):
    path = tmp_path / "dqn.pt"
    status, out, _ = run(capsys, "train", "dqn", "--max-steps", "300", "--seed", "1",
                         "--out", str(path), "--no-progress")  # fmt: skip
    assert status == 0
    assert "DQN on CartPole-v1, seed 1: 300 steps" in out
    network, config = load_checkpoint(path)
    assert (config.env_id, config.max_steps, config.max_episodes) == ("CartPole-v1", 300, None)
    assert config.double_dqn  # the tuned recipe is the default

    status, out, _ = run(capsys, "evaluate", str(path), "--episodes", "4", "--seed", "7")
    assert status == 0
    expected = evaluate(network, "CartPole-v1", 4, 7).mean()
    assert mean_return(out) == pytest.approx(expected, abs=0.051)  # printed to 1 decimal


# The guide's recipe is for CartPole-v0, which Gymnasium flags as out of date.
@pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date:DeprecationWarning")
def test_train_dqn_guide_recipe_on_its_cartpole(tmp_path, capsys):
    path = tmp_path / "guide.pt"
    status, out, _ = run(capsys, "train", "dqn", "--recipe", "guide", "--max-episodes", "3",
                         "--out", str(path), "--no-progress")  # fmt: skip
    assert status == 0
    assert "on CartPole-v0" in out and "3 episodes" in out
    _, config = load_checkpoint(path)
    assert (config.gamma, config.train_unit, config.max_episodes) == (1.0, "episode", 3)


def test_train_swing(tmp_path, capsys):
    path = tmp_path / "swing.pt"
    status, out, _ = run(capsys, "train", "swing", "--max-steps", "200", "--reward", "apex",
                         "--out", str(path), "--no-progress")  # fmt: skip
    assert status == 0
    assert "reward apex" in out and "tutorial_lib/Swing-v0" in out and "200 steps" in out
    network, config = load_checkpoint(path)
    assert (network.obs_dim, network.n_actions) == (6, 5)
    assert config.env_id == "tutorial_lib/Swing-v0"

    # A swing agent cannot be evaluated on CartPole: one clear line, exit status 2.
    status, _, err = run(capsys, "evaluate", str(path), "--env", "CartPole-v1")
    assert status == 2
    assert "takes 6 observations and chooses among 5 actions" in err


@pytest.mark.parametrize(
    "argv, message",
    [
        ([], "required: COMMAND"),
        (["train"], "required: AGENT"),
        (["fly"], "invalid choice: 'fly'"),
        (["train", "tabular", "--episodes", "0"], "--episodes: expected an integer >= 1, got 0"),
        (["train", "tabular", "--recipe", "fast"], "invalid choice: 'fast'"),
        (["train", "dqn", "--seed", "-1"], "--seed: expected an integer >= 0, got -1"),
        (["train", "dqn", "--max-steps", "many"], "expected an integer >= 1, got 'many'"),
        (["train", "dqn", "--env", "Pendulum-v1", "--max-steps", "5"], "Discrete action space"),
        (["train", "dqn", "--env", "NoSuchEnv-v0", "--max-steps", "5"], "NoSuchEnv"),
        (["train", "swing", "--reward", "height"], "invalid choice: 'height'"),
        (["evaluate"], "required: CHECKPOINT"),
        (["evaluate", "no-such-file.pt"], "does not exist"),
        (["evaluate", "x.pt", "--episodes", "-2"], "--episodes: expected an integer >= 1"),
    ],
)
def test_bad_arguments_fail_in_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capsys, *argv)
    assert status == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("tutorial-lib"), err
    assert message in err
    assert "Traceback" not in err


def test_a_file_that_is_not_a_checkpoint(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    status, _, err = run(capsys, "evaluate", str(junk))
    assert status == 2
    assert "neither a Q-table" in err and err.count("\n") == 1


@pytest.mark.parametrize(
    "argv",
    [[], ["train"], ["train", "tabular"], ["train", "dqn"], ["train", "swing"], ["evaluate"]],
)
def test_help_everywhere(argv, capsys):
    status, out, _ = run(capsys, *argv, "--help")
    assert status == 0
    assert out.startswith("usage: tutorial-lib")


def test_python_dash_m():
    done = subprocess.run(
        [sys.executable, "-m", "tutorial_lib", "train", "dqn", "--help"],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0
    assert "--max-steps" in done.stdout
