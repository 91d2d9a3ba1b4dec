"""Tests of ``tutorial-lib evaluate`` (tutorial_lib.cli.evaluate): a saved agent's greedy
returns, a GIF of one episode, and every checkpoint it must refuse in one line.

The agents are written by the library (untrained, in a blink), not trained by the command:
``test_cli_train.py`` checks that ``evaluate`` reads what ``train`` writes.
"""

import math
import re

import gymnasium as gym
import numpy as np
import pytest
import torch
from PIL import Image
from test_cli import assert_one_line_error, mean_return, run

import tutorial_lib.cli.evaluate
from tutorial_lib import qtable
from tutorial_lib.dqn import (
    TUNED,
    TUNED_RUN,
    RunConfig,
    evaluate,
    greedy_policy,
    make_network,
    save_checkpoint,
)
from tutorial_lib.qtable import TUNED_CONFIG, cartpole_discretizer
from tutorial_lib.swing import SWING, SWING_RUN, evaluate_swing


def gif_frames(path):
    """Number of frames and size of a GIF file."""
    with Image.open(path) as image:
        assert image.format == "GIF"
        return image.n_frames, image.size


@pytest.fixture
def q_table_run(tmp_path):
    """A folder like the one ``train tabular`` writes, with a random Q-table for CartPole."""
    discretizer = cartpole_discretizer(TUNED_CONFIG.bins)
    q_table = np.random.default_rng(0).normal(size=(discretizer.n_states, 2))
    folder = tmp_path / "tabular"
    folder.mkdir()
    qtable.save_checkpoint(folder / "checkpoint.npz", q_table, discretizer, "CartPole-v1")
    return folder


@pytest.fixture
def dqn_run(tmp_path):
    """A folder like the one ``train dqn`` writes, with an untrained network for CartPole."""
    folder = tmp_path / "dqn"
    folder.mkdir()
    save_checkpoint(folder / "checkpoint.pt", make_network(4, 2, TUNED, seed=0), TUNED, TUNED_RUN)
    return folder


# ---------------------------------------------------------------- each kind of agent


def test_evaluate_a_q_table(q_table_run, tmp_path, capsys):
    status, text, _ = run(capsys, "evaluate", q_table_run, "--episodes", "3", "--seed", "5",
                          "--gif", tmp_path / "q.gif")  # fmt: skip
    assert status == 0
    assert "tabular agent" in text and "checkpoint.npz" in text
    assert "on CartPole-v1, 3 greedy episodes from seed 5" in text
    # the returns of qtable.evaluate_greedy: episode i from reset(seed=5 + i)
    q_table, discretizer, _ = qtable.load_checkpoint(q_table_run / "checkpoint.npz")
    expected = qtable.evaluate_greedy(gym.make("CartPole-v1"), q_table, discretizer, 3, 5)
    assert mean_return(text) == pytest.approx(expected.mean(), abs=0.051)  # printed to 1 decimal

    # The GIF is the episode from --seed.
    steps = float(re.search(r"return ([\d.]+), (\d+) frames", text).group(1))
    assert steps == expected[0]
    frames, size = gif_frames(tmp_path / "q.gif")
    assert size == (600, 400)  # CartPole's frames
    # One frame every 2 steps (a 500-step episode would give 251), the first state included.
    assert frames == math.ceil((steps + 1) / 2) > 1

    # The checkpoint file itself, instead of its folder.
    status, text_file, _ = run(capsys, "evaluate", q_table_run / "checkpoint.npz",
                               "--episodes", "3", "--seed", "5")  # fmt: skip
    assert status == 0 and mean_return(text_file) == mean_return(text)


def test_evaluate_a_dqn(dqn_run, tmp_path, capsys):
    gif = tmp_path / "gifs" / "dqn.gif"  # its folder is created
    status, text, _ = run(capsys, "evaluate", dqn_run, "--episodes", "4", "--seed", "7",
                          "--gif", gif)  # fmt: skip
    assert status == 0 and "dqn agent" in text
    network = make_network(4, 2, TUNED, seed=0)
    expected = evaluate(network, "CartPole-v1", 4, 7).mean()
    assert mean_return(text) == pytest.approx(expected, abs=0.051)  # printed to 1 decimal
    frames, _ = gif_frames(gif)
    assert f"{frames} frames" in text and frames > 1


@pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date:DeprecationWarning")
def test_evaluate_on_another_cartpole(dqn_run, capsys):
    """--env replaces the env the agent was trained on, when the agent fits it."""
    status, text, _ = run(capsys, "evaluate", dqn_run, "--episodes", "2", "--env", "CartPole-v0")
    assert status == 0 and "on CartPole-v0, 2 greedy episodes" in text


def test_evaluate_the_swing(tmp_path, capsys, monkeypatch):
    network = make_network(6, 5, SWING, seed=0)
    save_checkpoint(tmp_path / "swing.pt", network, SWING, SWING_RUN)
    # Both numbers come from swing.evaluate_swing: the returns and the largest angles.
    expected = evaluate_swing(greedy_policy(network), 1, 4)
    angle = expected["peak_rope_deg"][0]

    # one frame every 180 steps of the 1 800: a fast test
    monkeypatch.setattr(tutorial_lib.cli.evaluate, "GIF_MAX_FRAMES", 10)
    status, text, _ = run(capsys, "evaluate", tmp_path / "swing.pt", "--episodes", "1",
                          "--seed", "4", "--gif", tmp_path / "swing.gif")  # fmt: skip
    assert status == 0
    assert "on tutorial_lib/Swing-v0, 1 greedy episodes from seed 4" in text
    assert mean_return(text) == pytest.approx(expected["return"][0], abs=0.051)
    assert f"largest swing angle of an episode: mean {angle:.1f} deg" in text
    assert f"largest swing angle {angle:.1f} deg, 11 frames" in text  # the GIF's episode
    assert gif_frames(tmp_path / "swing.gif") == (11, (480, 300))


# ---------------------------------------------------------------- agents that do not fit --env


def test_a_swing_agent_on_cartpole(tmp_path, capsys):
    save_checkpoint(tmp_path / "swing.pt", make_network(6, 5, SWING, seed=0), SWING, SWING_RUN)
    status, out, err = run(capsys, "evaluate", tmp_path / "swing.pt", "--env", "CartPole-v1")
    assert_one_line_error(status, out, err)
    assert "takes observations of size 6 and chooses among 5 actions" in err
    assert "(CartPole-v1) has observations of size 4 and 2 actions" in err


@pytest.mark.parametrize(
    "agent, shapes",
    [
        (
            "q_table_run",
            [
                "the Q-table takes observations of shape (4,) and has 2 actions",
                "Acrobot-v1 has observations of shape (6,) and action space Discrete(3)",
            ],
        ),
        (
            "dqn_run",
            [
                "the network takes observations of size 4 and chooses among 2 actions",
                "(Acrobot-v1) has observations of size 6 and 3 actions",
            ],
        ),
    ],
)
def test_a_cartpole_agent_on_acrobot(agent, shapes, request, tmp_path, capsys):
    """One line naming both shapes, and nothing written (not even the --gif folder)."""
    folder = request.getfixturevalue(agent)
    before = sorted(tmp_path.rglob("*"))
    status, out, err = run(capsys, "evaluate", folder, "--env", "Acrobot-v1",
                           "--gif", tmp_path / "gifs" / "a.gif")  # fmt: skip
    assert_one_line_error(status, out, err)
    for shape in shapes:
        assert shape in err
    assert sorted(tmp_path.rglob("*")) == before


def test_an_unknown_env(dqn_run, capsys):
    status, out, err = run(capsys, "evaluate", dqn_run, "--env", "NoSuchEnv-v0")
    assert_one_line_error(status, out, err)
    assert "NoSuchEnv" in err


def test_a_checkpoint_that_names_no_env(tmp_path, capsys):
    path = tmp_path / "any.pt"
    run_config = RunConfig(env_id=None, max_steps=10)
    save_checkpoint(path, make_network(4, 2, TUNED, seed=0), TUNED, run_config)
    status, out, err = run(capsys, "evaluate", path)
    assert_one_line_error(status, out, err)
    assert "the checkpoint names no environment: pass --env" in err
    status, text, _ = run(capsys, "evaluate", path, "--env", "CartPole-v1", "--episodes", "1")
    assert status == 0 and "on CartPole-v1" in text


# ---------------------------------------------------------------- files that are no checkpoint


def test_a_missing_checkpoint(tmp_path, capsys):
    status, out, err = run(capsys, "evaluate", tmp_path / "none.pt", "--gif",
                           tmp_path / "gifs" / "x.gif")  # fmt: skip
    assert_one_line_error(status, out, err)
    assert f"checkpoint '{tmp_path / 'none.pt'}' does not exist" in err
    assert not any(tmp_path.iterdir()), "the --gif folder was left behind"


@pytest.mark.parametrize(
    "name, message",
    [
        ("junk.pt", "is not a readable DQN checkpoint (nor a Q-table), or it is damaged"),
        ("junk.npz", "is not a readable Q-table checkpoint"),
    ],
)
def test_a_file_that_is_not_a_checkpoint(name, message, tmp_path, capsys):
    junk = tmp_path / name
    junk.write_text("not a checkpoint")
    status, out, err = run(capsys, "evaluate", junk)
    assert_one_line_error(status, out, err)
    assert f"{junk} {message}" in err


@pytest.mark.parametrize(
    "agent, message",
    [
        ("q_table_run", "is not a readable Q-table checkpoint"),
        ("dqn_run", "is not a readable DQN checkpoint (nor a Q-table), or it is damaged"),
    ],
)
def test_a_damaged_checkpoint(agent, message, request, tmp_path, capsys):
    """A checkpoint cut in half (a copy that did not finish)."""
    (whole,) = request.getfixturevalue(agent).iterdir()
    cut = tmp_path / f"cut{whole.suffix}"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    status, out, err = run(capsys, "evaluate", cut)
    assert_one_line_error(status, out, err)
    assert f"{cut} {message}" in err


def test_a_dqn_checkpoint_of_an_older_format(dqn_run, tmp_path, capsys):
    """The command says which format it found, and to train again."""
    data = torch.load(dqn_run / "checkpoint.pt", weights_only=True)
    data["format"] = "tutorial_lib.dqn/2"
    torch.save(data, tmp_path / "old.pt")
    status, out, err = run(capsys, "evaluate", tmp_path / "old.pt")
    assert_one_line_error(status, out, err)
    assert "found 'tutorial_lib.dqn/2'" in err and "train it again" in err


def test_damaged_q_table_checkpoints(tmp_path, capsys):
    discretizer = cartpole_discretizer(TUNED_CONFIG.bins)
    parts = {
        "format": qtable.CHECKPOINT_FORMAT,
        "env_id": "CartPole-v1",
        "q_table": np.zeros((discretizer.n_states, 2)),
        "low": discretizer.low,
        "high": discretizer.high,
        "bins": np.asarray(discretizer.bins),
    }
    for name, changes, message in [
        ("other_format", {"format": "tutorial_lib.qtable/0"}, "found"),
        ("no_table", {"q_table": None, "low": None, "high": None, "bins": None},
         "is a Q-table checkpoint without q_table, low, high, bins"),
        ("misfit", {"q_table": np.zeros((7, 2))},
         f"its Q-table has shape (7, 2), but its discretizer has {discretizer.n_states} states"),
        ("bad_bins", {"bins": np.array([0, 1, 6, 12])}, "holds a bad discretiser"),
    ]:  # fmt: skip
        saved = {k: v for k, v in {**parts, **changes}.items() if v is not None}
        path = tmp_path / f"{name}.npz"
        np.savez(path, **saved)
        status, out, err = run(capsys, "evaluate", path)
        assert_one_line_error(status, out, err)
        assert message in err, (name, err)


def test_evaluate_a_folder_without_one_checkpoint(tmp_path, capsys):
    status, out, err = run(capsys, "evaluate", tmp_path)
    assert_one_line_error(status, out, err)
    assert "holds no checkpoint.npz or checkpoint.pt" in err
    (tmp_path / "checkpoint.npz").write_bytes(b"")
    (tmp_path / "checkpoint.pt").write_bytes(b"")
    status, out, err = run(capsys, "evaluate", tmp_path)
    assert_one_line_error(status, out, err)
    assert "holds two checkpoints" in err
