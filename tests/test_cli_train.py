"""Tests of ``tutorial-lib train`` (tutorial_lib.cli.train_tabular, train_dqn, train_swing and
the output folder of tutorial_lib.cli.common): each agent on a tiny budget."""

import csv
import math
import re

import numpy as np
import pytest
from PIL import Image
from test_cli import assert_one_line_error, mean_return, run

from tutorial_lib import qtable
from tutorial_lib.dqn import (
    ACROBOT,
    GUIDE,
    GUIDE_RUN,
    PROMPT,
    PROMPT_RUN,
    TUNED,
    TUNED_RUN,
    Episodes,
    epsilon_at,
    evaluate,
    load_checkpoint,
    preset_for,
)
from tutorial_lib.qtable import TUNED_CONFIG, cartpole_discretizer
from tutorial_lib.swing import SWING, SWING_RUN, SWING_TUNED


def read_metrics(path):
    """The rows of a metrics.csv as dicts of floats, and its column names."""
    with open(path, newline="") as file:
        reader = csv.DictReader(file)
        rows = [{k: float(v) for k, v in row.items()} for row in reader]
    return rows, reader.fieldnames


def check_png(path, width, height):
    """The file is a PNG of the given size (in pixels, up to a few for tight layouts)."""
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert abs(image.width - width) <= 2 and abs(image.height - height) <= 2, image.size
        pixels = np.asarray(image.convert("L"))
    assert pixels.std() > 5, f"{path} is (nearly) blank"


# ---------------------------------------------------------------- each agent


def test_train_tabular(tmp_path, capsys):
    out = tmp_path / "run"
    status, text, _ = run(capsys, "train", "tabular", "--episodes", "5", "--seed", "3",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "CartPole-v1, seed 3: 5 episodes" in text
    assert f"wrote {out / 'checkpoint.npz'}, {out / 'metrics.csv'}" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "checkpoint.npz",
        "learning_curve.png",
        "metrics.csv",
    ]
    # The checkpoint is qtable's format: the table, its discretiser and its environment.
    q_table, discretizer, env_id = qtable.load_checkpoint(out / "checkpoint.npz")
    assert env_id == "CartPole-v1"
    assert discretizer.bins == cartpole_discretizer(TUNED_CONFIG.bins).bins
    assert q_table.shape == (discretizer.n_states, 2)
    assert q_table.any(), "five episodes of learning left the table at zero"

    rows, columns = read_metrics(out / "metrics.csv")
    assert columns == ["episode", "return", "length", "epsilon", "alpha"]
    assert [r["episode"] for r in rows] == [1, 2, 3, 4, 5]
    assert all(r["return"] == r["length"] >= 8 for r in rows)  # CartPole: +1 per step
    np.testing.assert_allclose([r["epsilon"] for r in rows],
                               [TUNED_CONFIG.epsilon(k) for k in range(5)])  # fmt: skip
    np.testing.assert_allclose([r["alpha"] for r in rows],
                               [TUNED_CONFIG.alpha(k) for k in range(5)])  # fmt: skip
    check_png(out / "learning_curve.png", 800, 340)

    # Same seed, same table and metrics: the command passes its seed through.
    again = tmp_path / "again"
    run(capsys, "train", "tabular", "--episodes", "5", "--seed", "3", "--out", again,
        "--no-progress")  # fmt: skip
    np.testing.assert_array_equal(qtable.load_checkpoint(again / "checkpoint.npz")[0], q_table)
    assert (again / "metrics.csv").read_text() == (out / "metrics.csv").read_text()

    # evaluate takes the folder train wrote, or the file in it.
    status, text, _ = run(capsys, "evaluate", out, "--episodes", "3")
    assert status == 0 and "tabular agent" in text and "checkpoint.npz" in text
    status, text_file, _ = run(capsys, "evaluate", out / "checkpoint.npz", "--episodes", "3")
    assert status == 0 and mean_return(text_file) == mean_return(text)


def test_train_writes_into_a_default_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, _, _ = run(capsys, "train", "tabular", "--episodes", "2", "--no-progress")
    assert status == 0
    rows, _ = read_metrics(tmp_path / "runs" / "tabular" / "metrics.csv")
    assert len(rows) == 2


def test_train_dqn(tmp_path, capsys):
    out = tmp_path / "deep" / "er"  # parents are created too
    status, text, _ = run(capsys, "train", "dqn", "--max-steps", "300", "--seed", "1",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "DQN on CartPole-v1, seed 1: 300 steps" in text
    network, config, run_config = load_checkpoint(out / "checkpoint.pt")
    # the tuned recipe is the default: CartPole's recommended preset, PROMPT, with its protocol
    assert config == preset_for("CartPole-v1") == PROMPT
    # the budget goes to the run protocol, in place of the recipe's own
    assert (run_config.env_id, run_config.max_steps, run_config.max_episodes) == (
        "CartPole-v1",
        300,
        None,
    )
    assert run_config == PROMPT_RUN.replace(max_steps=300)

    episodes = int(re.search(r"300 steps, (\d+) episodes", text).group(1))
    rows, columns = read_metrics(out / "metrics.csv")
    assert columns == ["episode", "return", "length", "epsilon"]
    assert len(rows) == episodes >= 3  # 300 steps of a random start are several episodes
    assert sum(r["length"] for r in rows) <= 300
    # epsilon at the start of each episode: the linear schedule at the steps taken before it
    starts = np.cumsum([0] + [r["length"] for r in rows[:-1]])
    expected = [epsilon_at(config, k, int(s)) for k, s in enumerate(starts)]
    np.testing.assert_allclose([r["epsilon"] for r in rows], expected, rtol=1e-8)
    check_png(out / "learning_curve.png", 800, 340)

    # evaluate reads the folder: the returns of dqn.evaluate, episode i from seed + i
    status, text, _ = run(capsys, "evaluate", out, "--episodes", "4", "--seed", "7")
    assert status == 0 and "dqn agent" in text
    expected = evaluate(network, "CartPole-v1", 4, 7).mean()
    assert mean_return(text) == pytest.approx(expected, abs=0.051)  # printed to 1 decimal


def test_train_dqn_on_another_environment_and_evaluate_it(tmp_path, capsys):
    # any env with discrete actions and a flat observation: Acrobot's 6 numbers, 3 actions
    out = tmp_path / "acrobot"
    status, text, _ = run(capsys, "train", "dqn", "--env", "Acrobot-v1", "--max-steps", "600",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "DQN on Acrobot-v1, seed 0: 600 steps" in text and "not solved" in text
    network, config, run_config = load_checkpoint(out / "checkpoint.pt")
    assert network.architecture()["obs_dim"] == 6 and network.architecture()["n_actions"] == 3
    assert run_config == TUNED_RUN.replace(env_id="Acrobot-v1", max_steps=600)
    # the tuned recipe on another env is that env's preset: for Acrobot, ACROBOT
    assert config == preset_for("Acrobot-v1") == ACROBOT and config != TUNED
    # evaluate reads the env back from the checkpoint and plays Acrobot's episodes
    status, text, _ = run(capsys, "evaluate", out, "--episodes", "2", "--seed", "5")
    assert status == 0 and "on Acrobot-v1" in text
    assert mean_return(text) == pytest.approx(
        evaluate(network, "Acrobot-v1", 2, 5).mean(), abs=0.051
    )


# The guide's recipe is for CartPole-v0, which Gymnasium flags as out of date.
@pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date:DeprecationWarning")
def test_train_dqn_guide_recipe_on_its_cartpole(tmp_path, capsys):
    out = tmp_path / "guide"
    status, text, _ = run(capsys, "train", "dqn", "--recipe", "guide", "--max-episodes", "3",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "on CartPole-v0" in text and "3 episodes" in text
    _, config, run_config = load_checkpoint(out / "checkpoint.pt")
    assert config == GUIDE and (config.gamma, config.train_every) == (1.0, Episodes(1))
    assert run_config == GUIDE_RUN.replace(max_episodes=3, max_steps=None)
    assert run_config.env_id == "CartPole-v0"
    rows, _ = read_metrics(out / "metrics.csv")
    assert len(rows) == 3
    # the guide's epsilon, 1 - log10((episode + 1) * 0.995) capped at 1, per episode
    guide = [1.0, 1 - math.log10(2 * 0.995), 1 - math.log10(3 * 0.995)]
    np.testing.assert_allclose([r["epsilon"] for r in rows], guide, rtol=1e-8)


def test_train_swing(tmp_path, capsys):
    out = tmp_path / "swing"
    status, text, _ = run(capsys, "train", "swing", "--max-episodes", "1", "--reward", "apex",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "reward apex" in text and "tutorial_lib/Swing-v0" in text and "600 steps" in text
    network, config, run_config = load_checkpoint(out / "checkpoint.pt")
    assert (network.obs_dim, network.n_actions) == (6, 5)
    assert config == SWING
    assert run_config == SWING_RUN.replace(max_episodes=1, max_steps=None)
    assert run_config.env_id == "tutorial_lib/Swing-v0"

    rows, columns = read_metrics(out / "metrics.csv")
    assert columns == ["episode", "return", "length", "epsilon", "max_angle_deg", "wall_time_s"]
    assert len(rows) == 1 and rows[0]["length"] == 600  # one 20 s training episode
    largest = float(re.search(r"training episode: ([\d.]+) deg", text).group(1))
    assert rows[0]["max_angle_deg"] == pytest.approx(largest, abs=0.051)
    assert 0 < largest < 90
    assert rows[0]["wall_time_s"] > 0
    check_png(out / "learning_curve.png", 800, 560)  # two panels: returns and angles


def test_train_swing_with_the_searched_recipe_trains_on_60_s_episodes(tmp_path, capsys):
    out = tmp_path / "tuned"
    status, text, _ = run(capsys, "train", "swing", "--preset", "SWING_TUNED", "--max-episodes",
                          "1", "--out", out, "--no-progress")  # fmt: skip
    assert status == 0 and "1800 steps" in text
    network, config, run_config = load_checkpoint(out / "checkpoint.pt")
    assert config == SWING_TUNED and network.hidden == (256, 256)
    assert run_config == SWING_RUN.replace(max_episodes=1, max_steps=None)
    rows, _ = read_metrics(out / "metrics.csv")
    assert len(rows) == 1 and rows[0]["length"] == 1800  # one 60 s training episode
    status, text, err = run(capsys, "train", "swing", "--preset", "FAST")
    assert_one_line_error(status, text, err)
    assert "invalid choice: 'FAST'" in err


def test_a_swing_run_too_short_for_an_episode(tmp_path, capsys):
    out = tmp_path / "short"
    status, text, _ = run(capsys, "train", "swing", "--max-steps", "100", "--out", out,
                          "--no-progress")  # fmt: skip
    assert status == 0
    assert "0 episodes" in text and "no episode finished" in text
    rows, columns = read_metrics(out / "metrics.csv")
    assert rows == [] and columns[0] == "episode"
    check_png(out / "learning_curve.png", 800, 560)


# ---------------------------------------------------------------- an earlier run in --out


def folder_bytes(folder):
    """``{name: content}`` of the files in ``folder``."""
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir())}


@pytest.mark.parametrize(
    "kind, budget",
    [
        ("tabular", ["--episodes", "2"]),
        ("dqn", ["--max-steps", "50"]),
        ("swing", ["--max-steps", "50"]),
    ],
)
def test_train_refuses_to_overwrite_an_earlier_run(kind, budget, tmp_path, capsys):
    out = tmp_path / "run"
    first = ["train", kind, *budget, "--seed", "0", "--out", out, "--no-progress"]
    status, _, _ = run(capsys, *first)
    assert status == 0
    before = folder_bytes(out)
    assert "metrics.csv" in before and len(before) == 3

    # Another seed into the same folder: refused at once, in one line, the first run untouched.
    second = ["train", kind, *budget, "--seed", "1", "--out", out, "--no-progress"]
    status, text, err = run(capsys, *second)
    assert_one_line_error(status, text, err)
    assert f"the output folder {out} already holds an earlier run" in err
    assert "pass --force to overwrite it, or choose another --out" in err
    assert folder_bytes(out) == before

    # With --force the second run replaces the first (another seed: another agent).
    status, text, _ = run(capsys, *second, "--force")
    assert status == 0 and "seed 1" in text
    after = folder_bytes(out)
    assert sorted(after) == sorted(before)
    checkpoint = "checkpoint.npz" if kind == "tabular" else "checkpoint.pt"
    assert after[checkpoint] != before[checkpoint]


def test_an_earlier_run_is_any_of_its_files(tmp_path, capsys):
    for name in ("checkpoint.npz", "checkpoint.pt", "metrics.csv", "learning_curve.png"):
        out = tmp_path / name.replace(".", "_")
        out.mkdir()
        (out / name).write_bytes(b"earlier")
        status, text, err = run(capsys, "train", "dqn", "--max-steps", "5", "--out", out,
                                "--no-progress")  # fmt: skip
        assert_one_line_error(status, text, err)
        assert f"({name})" in err, err
        assert folder_bytes(out) == {name: b"earlier"}
    # A folder with other files in it is no earlier run.
    (tmp_path / "notes.txt").write_text("mine")
    status, _, _ = run(capsys, "train", "tabular", "--episodes", "1", "--out", tmp_path,
                       "--no-progress")  # fmt: skip
    assert status == 0 and (tmp_path / "notes.txt").read_text() == "mine"


def test_force_over_another_kind_of_run_leaves_one_checkpoint(tmp_path, capsys):
    out = tmp_path / "run"
    run(capsys, "train", "tabular", "--episodes", "2", "--out", out, "--no-progress")
    status, _, _ = run(capsys, "train", "dqn", "--max-steps", "50", "--out", out,
                       "--no-progress", "--force")  # fmt: skip
    assert status == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "checkpoint.pt",
        "learning_curve.png",
        "metrics.csv",
    ]
    status, text, _ = run(capsys, "evaluate", out, "--episodes", "2")
    assert status == 0 and "dqn agent" in text


def test_help_of_train_mentions_force(capsys):
    for kind in ("tabular", "dqn", "swing"):
        _, out, _ = run(capsys, "train", kind, "--help")
        assert "--force" in out and "earlier run" in out
