"""Tests of Chapter 5's figures and numbers (tutorial_lib.experiments.ch5)."""

import re
import shutil
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from tutorial_lib.experiments import Item, ch5  # noqa: E402
from tutorial_lib.swing import SwingEpisode  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "book" / "06_swing.md"
# the measurement appendix quotes the swing's speed and training times
APPENDIX = ROOT / "book" / "measuring.md"

NAMES = [
    "pendulum",
    "robot",
    "exploit",
    "controller",
    "phase_sweep",
    "dqn_curves",
    "shipped_angles",
    "shipped_swing",
    "action_shares",
    "posture_by_phase",
    "comparison",
    "speed",
]


@pytest.fixture(scope="module")
def quick_items():
    """All of the chapter's items in quick mode (a few seconds)."""
    items = list(ch5.items(quick=True))
    yield items
    plt.close("all")


@pytest.fixture(scope="module")
def numbers(quick_items):
    merged = {}
    for item in quick_items:
        merged.update(item.numbers)
    return merged


def _episode(observations, actions):
    observations = np.asarray(observations, dtype=float)
    return SwingEpisode(
        np.degrees(observations[:, 0]),
        np.asarray(actions, dtype=np.int64),
        np.zeros(len(actions)),
        observations=observations,
    )


# ------------------------------------------------------------------ items
def test_items_come_in_page_order_with_unique_names(quick_items):
    assert all(isinstance(item, Item) for item in quick_items)
    assert [item.name for item in quick_items] == NAMES
    assert len(set(NAMES)) == len(NAMES)


def test_every_figure_has_axes_with_data(quick_items):
    figures = [item.figure for item in quick_items if item.figure is not None]
    assert len(figures) == 7
    for fig in figures:
        assert isinstance(fig, Figure)
        drawn = [ax.lines or ax.patches or ax.images or ax.collections for ax in fig.axes]
        assert any(drawn)


def test_the_animation_is_rgb_frames_of_the_shipped_network(quick_items):
    frames = next(item.frames for item in quick_items if item.name == "shipped_swing")
    # quick mode keeps one frame in 15 of the 1800 steps, plus the first.
    assert len(frames) == 121
    assert all(f.dtype == np.uint8 and f.ndim == 3 and f.shape[2] == 3 for f in frames)
    assert not np.array_equal(frames[0], frames[60])  # the swing moves


def test_items_give_every_number_the_page_quotes(numbers):
    page = PAGE.read_text() + APPENDIX.read_text()
    quoted = set(re.findall(r"\{glue:(?:text|md)\}`(ch5_\w+)", page))
    assert len(quoted) >= 25
    assert quoted <= set(numbers)


def test_quick_numbers_are_plausible(numbers):
    assert numbers["ch5_mass"] == pytest.approx(4.8)
    assert 2.0 < numbers["ch5_period"] < 3.5
    assert 1.5 < numbers["ch5_distance"] < 2.0
    # The first reward pays more for jiggling than for pumping: the exploit.
    assert numbers["ch5_exploit_jiggle"] > 5 * numbers["ch5_exploit_pump"] > 0
    ratio = numbers["ch5_exploit_jiggle"] / numbers["ch5_exploit_pump"]
    assert numbers["ch5_exploit_ratio"] == pytest.approx(ratio)
    # The controller pumps to tens of degrees; the torso does most of the work.
    assert numbers["ch5_controller_deg"] > 35
    assert numbers["ch5_controller_min"] <= numbers["ch5_controller_deg"]
    assert numbers["ch5_legs_only"] < numbers["ch5_torso_only"] < numbers["ch5_controller_deg"]
    assert 0 <= numbers["ch5_best_phase"] <= 90
    assert numbers["ch5_ckpt_deg"] >= 20
    assert 0 <= numbers["ch5_nothing_pct"] <= 100
    assert numbers["ch5_torso_switches"] > numbers["ch5_pump_switches"] > 0
    assert numbers["ch5_torso_forward"] > numbers["ch5_torso_back"]
    assert numbers["ch5_steps_wall"] > 0 and numbers["ch5_steps_cpu"] > 0
    assert "seeds reach 20 degrees" in numbers["ch5_verdict"]
    assert numbers["ch5_reach"].endswith(".")


def test_numbers_from_the_runs_file_match_the_file(numbers):
    """The per-seed numbers do not depend on quick mode: they are read from the shipped file."""
    with np.load(ch5.CHECKPOINT_DIR / ch5.RUNS_FILE) as runs:
        greedy, controller, seeds = runs["greedy_deg"], runs["controller_deg"], runs["seeds"]
    per_seed = greedy.mean(axis=1)
    assert numbers["ch5_dqn_seeds"] == len(seeds)
    assert numbers["ch5_dqn_mean"] == pytest.approx(per_seed.mean())
    assert numbers["ch5_dqn_best"] == pytest.approx(per_seed.max())
    assert numbers["ch5_eval_episodes"] == greedy.size
    # every seed counts, not the best one
    assert numbers["ch5_dqn_ratio"] == pytest.approx(100 * per_seed.mean() / controller.mean())


# ---------------------------------------------------------- shipped files
def test_missing_checkpoint_files_raise_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="swing_dqn_runs.npz, swing_dqn.pt"):
        ch5.load_runs(tmp_path)
    shutil.copy(ch5.CHECKPOINT_DIR / ch5.RUNS_FILE, tmp_path)
    with pytest.raises(FileNotFoundError, match="lacks swing_dqn.pt;.*bench_swing.py"):
        ch5.load_agent(tmp_path)


def test_runs_and_agent_load_from_another_folder(tmp_path):
    for name in (ch5.RUNS_FILE, ch5.NETWORK_FILE):
        shutil.copy(ch5.CHECKPOINT_DIR / name, tmp_path)
    runs = ch5.load_runs(tmp_path)
    assert isinstance(runs["info"], dict) and "train_wall_s" in runs["info"]
    assert runs["max_angles_deg"].shape[0] == len(runs["seeds"])
    action = ch5.load_agent(tmp_path)(np.zeros(6, dtype=np.float32))
    assert action in range(5)


# ------------------------------------------------- computations, by hand
def _runs(greedy, controller):
    return {
        "seeds": np.arange(len(greedy)),
        "greedy_deg": np.array(greedy, dtype=float),
        "controller_deg": np.array(controller, dtype=float),
    }


def test_seed_numbers_by_hand():
    runs = _runs([[40, 50], [5, 25], [30, 30]], [50, 50])  # per seed: 45, 15, 30
    assert ch5.seed_numbers(runs) == {
        "ch5_dqn_seeds": 3,
        "ch5_dqn_best": 45.0,
        "ch5_dqn_worst": 15.0,
        "ch5_dqn_mean": 30.0,
        "ch5_dqn_over20": 2,
        "ch5_failed_starts": 1,
        "ch5_eval_episodes": 6,
        "ch5_dqn_ratio": 60.0,
        "ch5_dqn_per_seed": "45.0, 15.0 and 30.0",
    }


def test_verdict_counts_the_seeds_meeting_each_target():
    runs = _runs([[40, 50], [5, 25], [30, 30]], [0])  # per seed: 45, 15, 30
    verdict = ch5.verdict_numbers(runs, controller_deg=[40, 60])["ch5_verdict"]
    assert verdict.startswith("2 of 3 seeds reach 20 degrees")
    assert "1 reaches 45, and 1 reaches 90% of the controller." in verdict


def test_controller_and_phase_numbers_by_hand():
    study = {
        "whole body": np.array([40.0, 44.0]),
        "torso only": np.array([30.0, 31.0]),
        "legs only": np.array([10.0, 12.0]),
    }
    assert ch5.controller_numbers(study) == {
        "ch5_controller_deg": 42.0,
        "ch5_controller_min": 40.0,
        "ch5_torso_only": 30.5,
        "ch5_legs_only": 11.0,
    }
    sweep = {"phase_deg": np.array([-90, 0, 90]), "largest_deg": np.array([1.0, 5.0, 3.0])}
    assert ch5.phase_numbers(sweep, period_s=2.0) == {
        "ch5_best_phase": 0.0,
        "ch5_best_phase_s": 0.0,
    }
    sweep["largest_deg"] = np.array([1.0, 5.0, 9.0])
    assert ch5.phase_numbers(sweep, period_s=2.0)["ch5_best_phase_s"] == pytest.approx(0.5)


def test_training_numbers_and_runs_that_never_reached_an_angle():
    runs = {"info": {"train_wall_s": [100, 300, 200], "time_to_20_s": [10, None, 30]}}
    runs["info"]["time_to_45_s"] = [None, None, None]
    numbers = ch5.training_numbers(runs)
    assert numbers["ch5_train_s"] == 200.0
    assert numbers["ch5_reach"] == (
        "a training episode first reached 20 degrees after a median of 20 s of training, "
        "in 2 of 3 runs; no training episode reached 45 degrees in any run."
    )


def test_swing_phase_at_the_four_quarters_of_the_cycle():
    # theta, theta_dot: front apex, passing the bottom backwards, back apex, bottom forwards.
    obs = np.zeros((5, 6))
    obs[:4, :2] = [[0.3, 0.0], [0.0, -0.6], [-0.3, 0.0], [0.0, 0.6]]
    phase = ch5.swing_phase(_episode(obs, [4, 4, 4, 4]), omega_rad_s=2.0)
    np.testing.assert_allclose(phase, [0, 90, 180, 270])


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the phase bins this episode never visits
def test_action_shares_torso_switches_and_postures():
    obs = np.zeros((5, 6))
    obs[:4, :3] = [[0.3, 0.0, 0.2], [0.0, -0.6, 0.4], [0.3, 0.0, 0.0], [0.0, 0.6, -0.2]]
    episode = _episode(obs, [2, 4, 3, 2])
    shares = ch5.action_shares(episode, omega_rad_s=2.0)
    assert shares.shape == (5, 12)
    # Bin 0 (phase 0) holds steps 0 and 2: actions 2 and 3, half each.
    np.testing.assert_allclose(shares[:, 0], [0, 0, 0.5, 0.5, 0])
    np.testing.assert_allclose(shares[:, 3], [0, 0, 0, 0, 1])  # phase 90: "do nothing"
    assert ch5.torso_switches(episode) == 2  # 2 -> 3 -> 2
    numbers = ch5.action_numbers(episode, _episode(obs, [2, 2, 4, 4]))
    assert numbers == {"ch5_torso_switches": 2, "ch5_pump_switches": 0, "ch5_nothing_pct": 25.0}
    posture = ch5.posture_by_phase(episode, omega_rad_s=2.0)
    assert posture["torso"][0] == pytest.approx(np.degrees(0.1))  # mean of 0.2 and 0.0 rad
    assert posture["torso"][9] == pytest.approx(np.degrees(-0.2))  # phase 270
    forward_back = ch5.posture_numbers(episode)
    assert forward_back["ch5_torso_forward"] == pytest.approx(np.degrees(-0.2))
    assert forward_back["ch5_torso_back"] == pytest.approx(np.degrees(0.2))


def test_format_exploit_table_has_one_line_per_behaviour():
    table = {
        (reward, name): (value, angle)
        for reward, value in [("apex_theta2", 191.0), ("apex", 559.0), ("amplitude_gain", 0.36)]
        for name, angle in [("pumping", 42.3), ("jiggling the torso", 4.9)]
    }
    lines = ch5.format_exploit_table(table).splitlines()
    assert lines[0].split()[-3:] == ["apex_theta2", "apex", "amplitude_gain"]
    assert lines[2].split() == ["jiggling", "the", "torso", "4.9", "°", "191", "559", "0.36"]
    numbers = ch5.exploit_numbers(table)
    assert numbers["ch5_exploit_ratio"] == 1.0


def test_animation_frames_keeps_evenly_spaced_frames():
    frames = [np.full((2, 2, 3), i // 3, dtype=np.uint8) for i in range(601)]
    episode = SwingEpisode(np.zeros(2), np.zeros(1, dtype=np.int64), np.zeros(1), frames)
    kept = ch5.animation_frames(episode, max_frames=5)
    assert [int(f[0, 0, 0]) for f in kept] == [0, 50, 100, 150, 200]  # frames 0, 150, ... 600
    assert len(ch5.animation_frames(episode)) == ch5.MAX_FRAMES
    with pytest.raises(ValueError, match="max_frames"):
        ch5.animation_frames(episode, max_frames=0)
    with pytest.raises(ValueError, match="no frames"):
        ch5.animation_frames(SwingEpisode(np.zeros(1), np.zeros(0), np.zeros(0)))


def test_measure_env_speed_checks_its_argument():
    speed = ch5.measure_env_speed(steps=300)
    assert set(speed) == {"ch5_steps_wall", "ch5_steps_cpu"}
    assert speed["ch5_steps_cpu"] > 100
    with pytest.raises(ValueError, match="steps"):
        ch5.measure_env_speed(steps=0)


def test_checkpoint_numbers_report_both_measures_on_the_held_out_starts():
    scores = {
        "DQN": {"peak_rope_deg": np.array([30.0, 40.0]), "com_deg": np.array([25.0, 35.0])},
        "controller": {"peak_rope_deg": np.array([44.0, 46.0]), "com_deg": np.array([40.0, 40.0])},
    }
    assert ch5.checkpoint_numbers(scores, seeds=range(7, 9)) == {
        "ch5_ckpt_deg": 35.0,
        "ch5_ckpt_com_deg": 30.0,
        "ch5_ctrl_heldout_deg": 45.0,
        "ch5_ctrl_heldout_com_deg": 40.0,
        "ch5_ckpt_com_pct": 75.0,
        "ch5_heldout_n": 2,
        "ch5_heldout_first": 7,
        "ch5_heldout_last": 8,
    }


def test_held_out_starts_are_not_the_starts_that_chose_the_network():
    assert not set(ch5.HELD_OUT_SEEDS) & set(ch5.EVAL_SEEDS)
    with np.load(ch5.CHECKPOINT_DIR / ch5.RUNS_FILE) as runs:
        assert not set(ch5.HELD_OUT_SEEDS) & set(runs["eval_seeds"].tolist())
    assert ch5.DEMO_SEED in ch5.HELD_OUT_SEEDS
    scores = ch5.held_out_scores(ch5.load_agent(), ch5.HELD_OUT_SEEDS[:2])
    for name in ("DQN", "controller"):
        assert scores[name]["peak_rope_deg"].shape == (2,)
        # the energy measure is never far above the rope's peak, and both are a real swing
        assert np.all(scores[name]["com_deg"] < scores[name]["peak_rope_deg"] + 2)
        assert np.all(scores[name]["com_deg"] > 15)
