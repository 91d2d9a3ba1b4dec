"""Tests of tutorial_lib.cli, the ``tutorial-lib`` command: each subcommand on a tiny budget.

The real chapters' ``figures`` runs are in ``test_cli_figures.py``; here ``figures`` runs on
small fake chapter modules, so these tests do not depend on the chapters' budgets.
"""

import csv
import json
import math
import re
import subprocess
import sys
import types

import numpy as np
import pytest
import torch
from PIL import Image

import tutorial_lib
from tutorial_lib import cli
from tutorial_lib.cli import main
from tutorial_lib.dqn import (
    GUIDE,
    GUIDE_RUN,
    TUNED,
    TUNED_RUN,
    epsilon_at,
    evaluate,
    greedy_policy,
    load_checkpoint,
    save_checkpoint,
)
from tutorial_lib.experiments import CHAPTERS, Item
from tutorial_lib.qtable import TUNED_CONFIG, cartpole_discretizer
from tutorial_lib.swing import SWING, SWING_RUN, evaluate_amplitude


def run(capsys, *argv):
    """Run the command in-process; return (exit status, stdout, stderr)."""
    try:
        status = main([str(a) for a in argv])
    except SystemExit as exit_:
        status = exit_.code
    out, err = capsys.readouterr()
    return status, out, err


def mean_return(text):
    return float(re.search(r"mean return (-?[\d.]+)", text).group(1))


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


def check_tight_png(path):
    """The file is a PNG saved with a tight bounding box: a plausible size, not blank."""
    with Image.open(path) as image:
        assert image.format == "PNG"
        assert 100 <= image.width <= 2000 and 100 <= image.height <= 2000, image.size
        assert np.asarray(image.convert("L")).std() > 5, f"{path} is (nearly) blank"


def gif_frames(path):
    """Number of frames and size of a GIF file."""
    with Image.open(path) as image:
        assert image.format == "GIF"
        return image.n_frames, image.size


# ---------------------------------------------------------------- train and evaluate


def test_train_tabular_then_evaluate(tmp_path, capsys):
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
    saved = np.load(out / "checkpoint.npz")
    assert saved["q_table"].shape == (cartpole_discretizer(TUNED_CONFIG.bins).n_states, 2)
    assert saved["q_table"].any(), "five episodes of learning left the table at zero"

    rows, columns = read_metrics(out / "metrics.csv")
    assert columns == ["episode", "return", "length", "epsilon", "alpha"]
    assert [r["episode"] for r in rows] == [1, 2, 3, 4, 5]
    assert all(r["return"] == r["length"] >= 8 for r in rows)  # CartPole: +1 per step
    np.testing.assert_allclose([r["epsilon"] for r in rows],
                               [TUNED_CONFIG.epsilon(k) for k in range(5)])  # fmt: skip
    check_png(out / "learning_curve.png", 800, 340)

    # Same seed, same table and metrics: the command passes its seed through.
    again = tmp_path / "again"
    run(capsys, "train", "tabular", "--episodes", "5", "--seed", "3", "--out", again,
        "--no-progress")  # fmt: skip
    np.testing.assert_array_equal(np.load(again / "checkpoint.npz")["q_table"], saved["q_table"])
    assert (again / "metrics.csv").read_text() == (out / "metrics.csv").read_text()

    # evaluate takes the folder or the file in it, and saves one greedy episode as a GIF.
    status, text, _ = run(capsys, "evaluate", out, "--episodes", "3", "--gif", tmp_path / "q.gif")
    assert status == 0
    assert "3 greedy episodes" in text and "checkpoint.npz" in text
    assert 8 <= mean_return(text) <= 500  # CartPole-v1 episodes last 8 to 500 steps
    steps = float(re.search(r"return ([\d.]+), (\d+) frames", text).group(1))
    frames, size = gif_frames(tmp_path / "q.gif")
    assert size == (600, 400)  # CartPole's frames
    # One frame every 2 steps (a 500-step episode would give 251), the first state included.
    assert frames == math.ceil((steps + 1) / 2) > 1
    status, text_file, _ = run(capsys, "evaluate", out / "checkpoint.npz", "--episodes", "3")
    assert status == 0 and mean_return(text_file) == mean_return(text)


def test_train_writes_into_a_default_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, _, _ = run(capsys, "train", "tabular", "--episodes", "2", "--no-progress")
    assert status == 0
    rows, _ = read_metrics(tmp_path / "runs" / "tabular" / "metrics.csv")
    assert len(rows) == 2


def test_train_dqn_then_evaluate(tmp_path, capsys):
    out = tmp_path / "deep" / "er"  # parents are created too
    status, text, _ = run(capsys, "train", "dqn", "--max-steps", "300", "--seed", "1",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "DQN on CartPole-v1, seed 1: 300 steps" in text
    network, config, run_config = load_checkpoint(out / "checkpoint.pt")
    assert config == TUNED  # the tuned recipe is the default
    # the budget goes to the run protocol, in place of the recipe's own
    assert (run_config.env_id, run_config.max_steps, run_config.max_episodes) == (
        "CartPole-v1",
        300,
        None,
    )
    assert run_config == TUNED_RUN.replace(max_steps=300)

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

    status, text, _ = run(capsys, "evaluate", out, "--episodes", "4", "--seed", "7",
                          "--gif", tmp_path / "gifs" / "dqn.gif")  # fmt: skip
    assert status == 0
    expected = evaluate(network, "CartPole-v1", 4, 7).mean()
    assert mean_return(text) == pytest.approx(expected, abs=0.051)  # printed to 1 decimal
    frames, _ = gif_frames(tmp_path / "gifs" / "dqn.gif")
    assert f"{frames} frames" in text and frames > 1


# The guide's recipe is for CartPole-v0, which Gymnasium flags as out of date.
@pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date:DeprecationWarning")
def test_train_dqn_guide_recipe_on_its_cartpole(tmp_path, capsys):
    out = tmp_path / "guide"
    status, text, _ = run(capsys, "train", "dqn", "--recipe", "guide", "--max-episodes", "3",
                          "--out", out, "--no-progress")  # fmt: skip
    assert status == 0
    assert "on CartPole-v0" in text and "3 episodes" in text
    _, config, run_config = load_checkpoint(out / "checkpoint.pt")
    assert config == GUIDE and (config.gamma, config.train_unit) == (1.0, "episode")
    assert run_config == GUIDE_RUN.replace(max_episodes=3, max_steps=None)
    assert run_config.env_id == "CartPole-v0"
    rows, _ = read_metrics(out / "metrics.csv")
    assert len(rows) == 3
    # the guide's epsilon, 1 - log10((episode + 1) * 0.995) capped at 1, per episode
    guide = [1.0, 1 - math.log10(2 * 0.995), 1 - math.log10(3 * 0.995)]
    np.testing.assert_allclose([r["epsilon"] for r in rows], guide, rtol=1e-8)


def test_train_swing_then_evaluate(tmp_path, capsys, monkeypatch):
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
    check_png(out / "learning_curve.png", 800, 560)  # two panels: returns and angles

    # Evaluate: the returns of dqn.evaluate and the angles of swing.evaluate_amplitude.
    monkeypatch.setattr(cli, "GIF_MAX_FRAMES", 10)  # one frame every 180 steps: a fast test
    status, text, _ = run(capsys, "evaluate", out, "--episodes", "1", "--seed", "4",
                          "--gif", tmp_path / "swing.gif")  # fmt: skip
    assert status == 0
    expected = evaluate(network, tutorial_lib.SWING_ENV_ID, 1, 4).mean()
    assert mean_return(text) == pytest.approx(expected, abs=0.051)
    angle = evaluate_amplitude(greedy_policy(network), [4])[0]
    assert f"largest swing angle of an episode: mean {angle:.1f} deg" in text
    assert f"largest swing angle {angle:.1f} deg, 11 frames" in text  # the GIF's episode
    assert gif_frames(tmp_path / "swing.gif") == (11, (480, 300))

    # A swing agent cannot be evaluated on CartPole: one clear line, exit status 2.
    status, _, err = run(capsys, "evaluate", out, "--env", "CartPole-v1")
    assert status == 2
    assert "takes 6 observations and chooses among 5 actions" in err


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
    assert status == 2 and text == ""
    assert err.count("\n") == 1 and "Traceback" not in err, err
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
        status, _, err = run(capsys, "train", "dqn", "--max-steps", "5", "--out", out,
                             "--no-progress")  # fmt: skip
        assert status == 2 and f"({name})" in err, err
        assert (out / name).read_bytes() == b"earlier"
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


# ---------------------------------------------------------------- figures (fake chapters)


def fake_chapter(chapter):
    """A module with the interface of tutorial_lib.experiments.chN: items(quick)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def items(quick=False):
        fig, ax = plt.subplots(figsize=(4, 3))
        ax.plot([0, 1, 2], [0, 1, 4])
        yield Item("curve", figure=fig, numbers={f"ch{chapter}_quick": quick})
        frames = [np.full((20, 30, 3), 60 * k, dtype=np.uint8) for k in range(3)]
        yield Item("anim", frames=frames)
        yield Item("numbers", numbers={f"ch{chapter}_mean": np.float64(1.5), f"ch{chapter}_n": 3})

    module = types.ModuleType(f"tutorial_lib.experiments.fake{chapter}")
    module.items = items
    return module


@pytest.fixture
def fake_chapters(monkeypatch):
    """Replace the book's chapters by fake chapters 6 and 7."""
    for chapter in list(CHAPTERS):
        monkeypatch.delitem(CHAPTERS, chapter)
    for chapter in (6, 7):
        monkeypatch.setitem(CHAPTERS, chapter, f"fake{chapter}")
        monkeypatch.setitem(sys.modules, f"tutorial_lib.experiments.fake{chapter}",
                            fake_chapter(chapter))  # fmt: skip


def test_figures_of_one_chapter(fake_chapters, tmp_path, capsys):
    out = tmp_path / "figs"
    status, text, _ = run(capsys, "figures", "--chapter", "6", "--out", out)
    assert status == 0
    assert text.startswith("== Chapter 6 (the book's budgets)")
    assert "ch6_mean = 1.5" in text and "wrote ch6_curve.png" in text
    assert "chapter 6: 2 files and 3 numbers" in text
    assert sorted(p.name for p in out.iterdir()) == [
        "ch6_anim.gif",
        "ch6_curve.png",
        "numbers.json",
    ]
    check_tight_png(out / "ch6_curve.png")
    assert gif_frames(out / "ch6_anim.gif") == (3, (30, 20))
    assert json.loads((out / "numbers.json").read_text()) == {
        "ch6_quick": False,
        "ch6_mean": 1.5,
        "ch6_n": 3,
    }


def test_figures_of_every_chapter_quick(fake_chapters, tmp_path, capsys):
    status, text, _ = run(capsys, "figures", "--quick", "--out", tmp_path)
    assert status == 0
    assert text.count("== Chapter") == 2 and "== Chapter 7 (quick budgets" in text
    assert re.search(r"done: 4 files in .*, 6 numbers in .*numbers\.json \(2 chapters", text)
    numbers = json.loads((tmp_path / "numbers.json").read_text())
    assert numbers["ch6_quick"] is True and numbers["ch7_quick"] is True and len(numbers) == 6


def test_figures_of_a_chapter_whose_module_is_missing(fake_chapters, monkeypatch, tmp_path,
                                                      capsys):  # fmt: skip
    monkeypatch.setitem(CHAPTERS, 6, "no_such_module")
    status, out, err = run(capsys, "figures", "--chapter", "6", "--out", tmp_path)
    assert status == 2
    assert "figures of chapter 6 cannot be made" in err and err.count("\n") == 1


# ---------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    "argv, message",
    [
        ([], "required: COMMAND"),
        (["train"], "required: AGENT"),
        (["fly"], "invalid choice: 'fly'"),
        (["train", "tabular", "--episodes", "0"], "--episodes: expected an integer >= 1, got 0"),
        (["train", "tabular", "--recipe", "fast"], "invalid choice: 'fast'"),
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
        (["figures", "--chapter", "6"], "invalid choice: 6 (choose from 1, 2, 3, 4, 5, 7)"),
        (["figures", "--chapter", "two"], "invalid int value: 'two'"),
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
    assert not (tmp_path / "runs").exists(), "a failed command must not leave a run folder"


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
        ["figures", "--chapter", "1", "--out", "{file}/figures"],
        ["evaluate", "x.pt", "--gif", "{file}/x.gif"],
    ],
)
def test_an_output_folder_that_cannot_be_written(argv, a_file, capsys):
    # (A file where a folder should be: root may write into any folder, even a read-only one.)
    status, out, err = run(capsys, *(arg.format(file=a_file) for arg in argv))
    assert status == 2 and out == ""
    assert err.count("\n") == 1, err
    assert "is a file, not a folder" in err or "Not a directory" in err, err


def test_a_file_that_is_not_a_checkpoint(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    status, _, err = run(capsys, "evaluate", junk)
    assert status == 2
    assert "neither a Q-table" in err and err.count("\n") == 1


def test_damaged_checkpoints(tmp_path, capsys):
    run(capsys, "train", "tabular", "--episodes", "2", "--out", tmp_path / "tab", "--no-progress")
    run(capsys, "train", "dqn", "--max-steps", "50", "--out", tmp_path / "dqn", "--no-progress")
    for name in ("tab/checkpoint.npz", "dqn/checkpoint.pt"):
        whole = (tmp_path / name).read_bytes()
        cut = tmp_path / f"cut_{name.replace('/', '_')}"
        cut.write_bytes(whole[: len(whole) // 2])
        status, _, err = run(capsys, "evaluate", cut)
        assert status == 2, name
        assert "neither a Q-table" in err and "damaged" in err and err.count("\n") == 1

    # A DQN checkpoint of an older format: the command says to train again.
    network, config, run_config = load_checkpoint(tmp_path / "dqn" / "checkpoint.pt")
    old = tmp_path / "old.pt"
    save_checkpoint(old, network, config, run_config)
    data = torch.load(old, weights_only=True)
    data["format"] = "tutorial_lib.dqn/1"
    torch.save(data, old)
    status, _, err = run(capsys, "evaluate", old)
    assert status == 2 and err.count("\n") == 1
    assert "found 'tutorial_lib.dqn/1'" in err and "train it again" in err

    # A Q-table file without its table
    np.savez(tmp_path / "empty.npz", format=cli.TABULAR_FORMAT, env_id="CartPole-v1")
    status, _, err = run(capsys, "evaluate", tmp_path / "empty.npz")
    assert status == 2 and "without q_table, low, high, bins" in err


def test_evaluate_a_folder_without_one_checkpoint(tmp_path, capsys):
    status, _, err = run(capsys, "evaluate", tmp_path)
    assert status == 2 and "holds no checkpoint.npz or checkpoint.pt" in err
    (tmp_path / "checkpoint.npz").write_bytes(b"")
    (tmp_path / "checkpoint.pt").write_bytes(b"")
    status, _, err = run(capsys, "evaluate", tmp_path)
    assert status == 2 and "holds two checkpoints" in err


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
