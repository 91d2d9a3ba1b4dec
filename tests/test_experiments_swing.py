"""Tests of tutorial_lib.experiments.swing (the studies, figures and numbers of "The pymunk swing")."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from fakes import glued_names, sit_still, swing_episode
from matplotlib.figure import Figure

from tutorial_lib.experiments import CHECKPOINT_DIR, Item, swing, swing_dqn
from tutorial_lib.swing import (
    PumpingController,
    SwingEpisode,
    evaluate_swing,
    make_swing,
    run_swing_episode,
)
from tutorial_lib.swing_physics import compound_pendulum_period, pendulum_constants

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "book" / "07_swing.md"
# the measurement appendix quotes the swing's speed and training times
APPENDIX = ROOT / "book" / "measuring.md"

NAMES = [
    "pendulum",
    "robot",
    "apex_turns",
    "exploit",
    "controller",
    "phase_sweep",
    "dqn_curves",
    "shipped_angles",
    "shipped_swing",
    "action_shares",
    "posture_by_phase",
    "comparison",
    "controller_early",
    "tuned_seeds",
    "tuned_replay",
]


@pytest.fixture(scope="module")
def quick_items():
    """All of the page's items in quick mode (a few seconds)."""
    return list(swing.items(quick=True))


@pytest.fixture(scope="module")
def numbers(quick_items):
    merged = {}
    for item in quick_items:
        merged.update(item.numbers)
    return merged


# ------------------------------------------------------------------ items
def test_items_come_in_page_order_with_unique_names(quick_items):
    assert all(isinstance(item, Item) for item in quick_items)
    assert [item.name for item in quick_items] == NAMES
    assert len({item.name for item in quick_items}) == len(quick_items)


def test_every_figure_has_axes_with_data(quick_items):
    figures = [item.figure for item in quick_items if item.figure is not None]
    assert len(figures) == 8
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
    quoted = glued_names("swing")  # the swing page's, and the measuring appendix's
    assert len(quoted) >= 25
    assert quoted <= set(numbers)
    assert all(name.startswith("swing_") for name in numbers)


def test_every_name_the_page_calls_is_in_the_module():
    """The page calls ``experiments.<name>`` with ``experiments`` this module: each must exist."""
    called = set(re.findall(r"\bexperiments\.(\w+)", PAGE.read_text()))
    assert {"pendulum_numbers", "robot_postures", "held_out_scores"} <= called
    assert sorted(name for name in called if not hasattr(swing, name)) == []


def test_quick_numbers_are_plausible(numbers):
    assert numbers["swing_mass"] == pytest.approx(4.8)
    assert 2.0 < numbers["swing_period"] < 3.5
    assert 1.5 < numbers["swing_distance"] < 2.0
    # The first reward pays more for jiggling than for pumping: the exploit.
    assert numbers["swing_exploit_jiggle"] > 5 * numbers["swing_exploit_pump"] > 0
    ratio = numbers["swing_exploit_jiggle"] / numbers["swing_exploit_pump"]
    assert numbers["swing_exploit_ratio"] == pytest.approx(ratio)
    # The controller pumps to tens of degrees; the torso does most of the work.
    assert numbers["swing_controller_deg"] > 35
    assert numbers["swing_controller_min"] <= numbers["swing_controller_deg"]
    assert 30 < numbers["swing_controller_com_deg"] < numbers["swing_controller_deg"]
    assert numbers["swing_controller_n"] == 3  # quick mode: three held-out starts
    # on the same held-out starts, the controller's study and its score beside the DQN agree
    assert numbers["swing_controller_deg"] == numbers["swing_ctrl_heldout_deg"]
    # gamma 0.98 at 30 Hz: 50 steps, 1.7 s, a little more than half the period
    assert numbers["swing_horizon_steps"] == pytest.approx(50)
    assert numbers["swing_horizon_s"] == pytest.approx(50 / 30)
    assert 0.5 < numbers["swing_horizon_periods"] < 0.7
    assert numbers["swing_horizon_periods"] == pytest.approx(
        numbers["swing_horizon_s"] / numbers["swing_period"]
    )
    # a turn at an apex that moves the centre of mass outward gains, the other one loses
    assert numbers["swing_apex_back_lean_back"] > 0 > numbers["swing_apex_back_sit_up"]
    assert numbers["swing_apex_front_sit_up"] > 0 > numbers["swing_apex_front_lean_back"]
    legs, torso = numbers["swing_legs_only"], numbers["swing_torso_only"]
    assert legs < torso < numbers["swing_controller_deg"]
    assert 0 <= numbers["swing_best_phase"] <= 90
    assert numbers["swing_ckpt_deg"] >= 20
    assert 0 <= numbers["swing_nothing_pct"] <= 100
    assert numbers["swing_torso_switches"] > numbers["swing_pump_switches"] > 0
    assert numbers["swing_torso_forward"] > numbers["swing_torso_back"]
    assert numbers["swing_verdict"].startswith("by the peak rope angle, ")
    assert "by the centre-of-mass amplitude" in numbers["swing_verdict"]


def test_numbers_from_the_runs_file_match_the_file(numbers):
    """The per-seed numbers do not depend on quick mode: they are the file's held-out scores."""
    with np.load(CHECKPOINT_DIR / swing_dqn.RUNS_FILE) as runs:
        rope, com, seeds = runs["heldout_rope_deg"], runs["heldout_com_deg"], runs["seeds"]
        controller = runs["controller_heldout_rope_deg"]
        controller_com = runs["controller_heldout_com_deg"]
    per_seed, per_seed_com = rope.mean(axis=1), com.mean(axis=1)
    assert numbers["swing_dqn_seeds"] == len(seeds)
    assert numbers["swing_dqn_mean"] == pytest.approx(per_seed.mean())
    assert numbers["swing_dqn_best"] == pytest.approx(per_seed.max())
    assert numbers["swing_dqn_com_mean"] == pytest.approx(per_seed_com.mean())
    assert numbers["swing_eval_episodes"] == rope.size == len(seeds) * len(swing.HELD_OUT_SEEDS)
    # every seed counts, not the best one
    assert numbers["swing_dqn_ratio"] == pytest.approx(100 * per_seed.mean() / controller.mean())
    ratio = 100 * per_seed_com.mean() / controller_com.mean()
    assert numbers["swing_dqn_com_ratio"] == pytest.approx(ratio)


# ---------------------------------------------------------- the studies
def test_peak_angles_is_evaluate_swings_peak_by_the_seeding_rule():
    controller = PumpingController.for_env(make_swing())
    peaks = swing.peak_angles(controller, range(3, 5))
    np.testing.assert_array_equal(peaks, evaluate_swing(controller, 2, 3)["peak_rope_deg"])
    env = make_swing()
    assert peaks[1] == run_swing_episode(env, controller, seed=4).max_amplitude_deg


@pytest.mark.parametrize("seeds", [[0, 1], range(0, 4, 2), range(3, 3), 5])
def test_peak_angles_wants_a_range_of_consecutive_seeds(seeds):
    with pytest.raises(ValueError, match="seeds must be a non-empty range of consecutive seeds"):
        swing.peak_angles(sit_still, seeds)


def test_robot_postures_are_the_reset_frame_and_a_leaning_robot():
    upright, leaning = swing.robot_postures(seed=0)
    assert upright.shape == leaning.shape == (300, 480, 3) and upright.dtype == np.uint8
    env = make_swing(render_mode="rgb_array")
    env.reset(seed=0)
    np.testing.assert_array_equal(upright, env.render())
    assert np.abs(leaning.astype(int) - upright).sum() > 1000  # the robot has moved


def test_exploit_table_scores_four_behaviours_under_three_rewards():
    table = swing.exploit_table(seed=0, gamma=0.98)
    rewards = ["apex_theta2", "apex", "amplitude_gain"]
    behaviours = ["pumping", "jiggling the torso", "jiggling the legs", "sitting still"]
    assert list(table) == [(r, b) for r in rewards for b in behaviours]
    # the angles are the rope's, the same whatever the reward
    for b in behaviours:
        assert table["apex", b][1] == pytest.approx(table["amplitude_gain", b][1])
    assert table["apex", "pumping"][1] > 35 > 10 > table["apex", "sitting still"][1]
    # the first reward prefers jiggling; the book's reward prefers pumping to every exploit
    assert table["apex_theta2", "jiggling the torso"][0] > table["apex_theta2", "pumping"][0]
    best = max(behaviours, key=lambda b: table["amplitude_gain", b][0])
    assert best == "pumping"
    assert table["apex_theta2", "sitting still"][0] > 0  # a free swing still has apexes


def test_controller_study_plays_the_three_controllers_on_the_seeds():
    study = swing.controller_study(range(0, 1))
    assert list(study) == ["whole body", "torso only", "legs only"]
    env = make_swing()
    legs = run_swing_episode(env, PumpingController.for_env(env, use_torso=False), seed=0)
    np.testing.assert_array_equal(study["legs only"]["peak_rope_deg"], [legs.max_amplitude_deg])
    np.testing.assert_array_equal(study["legs only"]["com_deg"], [legs.com_amplitude_deg])
    peak = {name: score["peak_rope_deg"][0] for name, score in study.items()}
    assert peak["legs only"] < peak["torso only"] < peak["whole body"]
    assert list(swing.controller_study.__defaults__[0]) == list(swing.HELD_OUT_SEEDS)
    with pytest.raises(ValueError, match="seeds must be a non-empty range"):
        swing.controller_study([0, 1])


def test_apex_turns_gain_when_the_centre_of_mass_turns_outward():
    """Leaning back turns the centre of mass backward: outward at the back apex only."""
    gains = swing.apex_turns(angle_deg=20)
    assert list(gains) == [
        ("back", "lean back"), ("back", "sit up"), ("front", "lean back"), ("front", "sit up")
    ]  # fmt: skip
    assert gains["back", "lean back"] > 0.05 and gains["front", "sit up"] > 0.1
    assert gains["back", "sit up"] < -0.1 and gains["front", "lean back"] < -0.5
    # against doing nothing from the same start: the gain is the difference of amplitudes
    env = make_swing()
    env.reset(options={"angle_deg": -20})
    for action in [2] + [4] * 14:
        env.step(action)
    leaned = env.unwrapped.swing_amplitude_deg()
    env.reset(options={"angle_deg": -20})
    for _ in range(15):
        env.step(4)
    assert gains["back", "lean back"] == pytest.approx(leaned - env.unwrapped.swing_amplitude_deg())
    assert swing.apex_numbers(gains)["swing_apex_front_lean_back"] == gains["front", "lean back"]
    with pytest.raises(ValueError, match=r"angle_deg must be in \(0, 90\], got 0"):
        swing.apex_turns(angle_deg=0)


def test_horizon_numbers_by_hand():
    assert swing.horizon_numbers(0.9, period_s=2.0, control_hz=5.0) == {
        "swing_horizon_steps": pytest.approx(10.0),
        "swing_horizon_s": pytest.approx(2.0),
        "swing_horizon_periods": pytest.approx(1.0),
    }
    with pytest.raises(ValueError, match=r"gamma must be in \[0, 1\), got 1"):
        swing.horizon_numbers(1, period_s=2.0)


def test_phase_sweep_finds_pumping_in_time_beats_pumping_against_the_swing():
    sweep = swing.phase_sweep(phases_deg=[30, -180], seed=0)
    np.testing.assert_array_equal(sweep["phase_deg"], [30, -180])
    assert sweep["largest_deg"][0] > 35 > 10 > sweep["largest_deg"][1]
    assert swing.phase_numbers(sweep, period_s=2.4)["swing_best_phase_s"] == pytest.approx(0.2)


def test_pendulum_numbers_are_the_physics_of_the_bodies():
    env = make_swing(rope_length_m=1.0)
    env.reset(seed=0)
    bodies = env.unwrapped.bodies
    _, mass, distance = pendulum_constants(bodies)
    assert swing.pendulum_numbers(env) == {
        "swing_mass": pytest.approx(mass),
        "swing_period": pytest.approx(compound_pendulum_period(bodies, 9.81)),
        "swing_distance": pytest.approx(distance),
    }
    assert swing.pendulum_numbers()["swing_period"] > swing.pendulum_numbers(env)["swing_period"]


# ---------------------------------------------------------- shipped files
def test_missing_checkpoint_files_raise_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="swing_dqn_runs.npz, swing_dqn.pt"):
        swing.load_runs(tmp_path)
    shutil.copy(CHECKPOINT_DIR / swing_dqn.RUNS_FILE, tmp_path)
    with pytest.raises(FileNotFoundError, match="lacks swing_dqn.pt;.*bench_swing.py"):
        swing.load_agent(tmp_path)


def test_runs_and_agent_load_from_another_folder(tmp_path):
    for name in (swing_dqn.RUNS_FILE, swing_dqn.NETWORK_FILE):
        shutil.copy(CHECKPOINT_DIR / name, tmp_path)
    runs = swing.load_runs(tmp_path)
    assert isinstance(runs["info"], dict) and "train_wall_s" in runs["info"]
    assert runs["max_angles_deg"].shape[0] == len(runs["seeds"])
    action = swing.load_agent(tmp_path)(np.zeros(6, dtype=np.float32))
    assert action in range(5)


# ------------------------------------------------- computations, by hand
def _runs(rope, com, controller, controller_com):
    return {
        "seeds": np.arange(len(rope)),
        "heldout_rope_deg": np.array(rope, dtype=float),
        "heldout_com_deg": np.array(com, dtype=float),
        "controller_heldout_rope_deg": np.array(controller, dtype=float),
        "controller_heldout_com_deg": np.array(controller_com, dtype=float),
    }


def test_seed_numbers_by_hand():
    # per seed: rope 45, 15, 30; centre of mass 40, 10, 25
    runs = _runs([[40, 50], [5, 25], [30, 30]], [[35, 45], [5, 15], [25, 25]], [50, 50], [25, 25])
    assert swing.seed_numbers(runs) == {
        "swing_dqn_seeds": 3,
        "swing_dqn_best": 45.0,
        "swing_dqn_worst": 15.0,
        "swing_dqn_mean": 30.0,
        "swing_dqn_over20": 2,
        "swing_dqn_ratio": 60.0,
        "swing_dqn_per_seed": "45.0, 15.0 and 30.0",
        "swing_dqn_com_best": 40.0,
        "swing_dqn_com_worst": 10.0,
        "swing_dqn_com_mean": 25.0,
        "swing_dqn_com_ratio": 100.0,
        "swing_dqn_com_per_seed": "40.0, 10.0 and 25.0",
        "swing_failed_starts": 1,
        "swing_eval_episodes": 6,
    }


def test_verdict_counts_the_seeds_meeting_each_mark_by_each_measure():
    # per seed: rope 45, 15, 30 against a controller of 50 (90%: 45);
    # centre of mass 44, 10, 25 against a controller of 30 (90%: 27)
    runs = _runs([[40, 50], [5, 25], [30, 30]], [[44, 44], [5, 15], [25, 25]], [40, 60], [30, 30])
    verdict = swing.verdict_numbers(runs)["swing_verdict"]
    assert verdict == (
        "by the peak rope angle, 2 of 3 seeds reach 20 degrees on average over the held-out "
        "starts, 1 reaches 45 and 1 reaches 90% of the controller; by the centre-of-mass "
        "amplitude, 2, 0 and 1."
    )
    assert swing_dqn.MARKS_DEG == (20.0, 45.0) and swing_dqn.MARK_CONTROLLER_SHARE == 0.9


def test_controller_and_phase_numbers_by_hand():
    study = {
        "whole body": {"peak_rope_deg": np.array([40.0, 44.0]), "com_deg": np.array([36.0, 38.0])},
        "torso only": {"peak_rope_deg": np.array([30.0, 31.0]), "com_deg": np.array([0.0, 0.0])},
        "legs only": {"peak_rope_deg": np.array([10.0, 12.0]), "com_deg": np.array([0.0, 0.0])},
    }
    assert swing.controller_numbers(study) == {
        "swing_controller_deg": 42.0,
        "swing_controller_com_deg": 37.0,
        "swing_controller_min": 40.0,
        "swing_torso_only": 30.5,
        "swing_legs_only": 11.0,
        "swing_controller_n": 2,
    }
    sweep = {"phase_deg": np.array([-90, 0, 90]), "largest_deg": np.array([1.0, 5.0, 3.0])}
    assert swing.phase_numbers(sweep, period_s=2.0) == {
        "swing_best_phase": 0.0,
        "swing_best_phase_s": 0.0,
    }
    sweep["largest_deg"] = np.array([1.0, 5.0, 9.0])
    assert swing.phase_numbers(sweep, period_s=2.0)["swing_best_phase_s"] == pytest.approx(0.5)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the phase bins this episode never visits
def test_action_shares_torso_switches_and_postures():
    obs = np.zeros((5, 6))
    obs[:4, :3] = [[0.3, 0.0, 0.2], [0.0, -0.6, 0.4], [0.3, 0.0, 0.0], [0.0, 0.6, -0.2]]
    episode = swing_episode(obs, [2, 4, 3, 2])
    shares = swing.action_shares(episode, omega_rad_s=2.0)
    assert shares.shape == (5, 12)
    # Bin 0 (phase 0) holds steps 0 and 2: actions 2 and 3, half each.
    np.testing.assert_allclose(shares[:, 0], [0, 0, 0.5, 0.5, 0])
    np.testing.assert_allclose(shares[:, 3], [0, 0, 0, 0, 1])  # phase 90: "do nothing"
    assert swing_dqn.torso_switches(episode) == 2  # 2 -> 3 -> 2
    numbers = swing.action_numbers(episode, swing_episode(obs, [2, 2, 4, 4]))
    assert numbers == {
        "swing_torso_switches": 2,
        "swing_pump_switches": 0,
        "swing_nothing_pct": 25.0,
    }
    posture = swing.posture_by_phase(episode, omega_rad_s=2.0)
    assert posture["torso"][0] == pytest.approx(np.degrees(0.1))  # mean of 0.2 and 0.0 rad
    assert posture["torso"][9] == pytest.approx(np.degrees(-0.2))  # phase 270
    forward_back = swing.posture_numbers(episode)
    assert forward_back["swing_torso_forward"] == pytest.approx(np.degrees(-0.2))
    assert forward_back["swing_torso_back"] == pytest.approx(np.degrees(0.2))


def test_format_exploit_table_has_one_line_per_behaviour():
    table = {
        (reward, name): (value, angle)
        for reward, value in [("apex_theta2", 191.0), ("apex", 559.0), ("amplitude_gain", 0.36)]
        for name, angle in [("pumping", 42.3), ("jiggling the torso", 4.9)]
    }
    lines = swing.format_exploit_table(table).splitlines()
    assert lines[0].split()[-3:] == ["apex_theta2", "apex", "amplitude_gain"]
    assert lines[2].split() == ["jiggling", "the", "torso", "4.9", "°", "191", "559", "0.36"]
    numbers = swing.exploit_numbers(table)
    assert numbers["swing_exploit_ratio"] == 1.0


def test_animation_frames_keeps_evenly_spaced_frames():
    frames = [np.full((2, 2, 3), i // 3, dtype=np.uint8) for i in range(601)]
    episode = SwingEpisode(np.zeros(2), np.zeros(1, dtype=np.int64), np.zeros(1), frames)
    kept = swing.animation_frames(episode, max_frames=5)
    assert [int(f[0, 0, 0]) for f in kept] == [0, 50, 100, 150, 200]  # frames 0, 150, ... 600
    assert len(swing.animation_frames(episode)) == swing_dqn.MAX_FRAMES
    with pytest.raises(ValueError, match="max_frames"):
        swing.animation_frames(episode, max_frames=0)
    with pytest.raises(ValueError, match="no frames"):
        swing.animation_frames(SwingEpisode(np.zeros(1), np.zeros(0), np.zeros(0)))


def test_checkpoint_numbers_report_both_measures_on_the_held_out_starts():
    scores = {
        "DQN": {"peak_rope_deg": np.array([30.0, 40.0]), "com_deg": np.array([25.0, 35.0])},
        "controller": {"peak_rope_deg": np.array([44.0, 46.0]), "com_deg": np.array([40.0, 40.0])},
    }
    assert swing.checkpoint_numbers(scores, seeds=range(7, 9)) == {
        "swing_ckpt_deg": 35.0,
        "swing_ckpt_com_deg": 30.0,
        "swing_ctrl_heldout_deg": 45.0,
        "swing_ctrl_heldout_com_deg": 40.0,
        "swing_ckpt_com_pct": 75.0,
        "swing_heldout_n": 2,
        "swing_heldout_first": 7,
        "swing_heldout_last": 8,
    }


def test_held_out_starts_are_not_the_starts_that_chose_the_network():
    assert not set(swing.HELD_OUT_SEEDS) & set(swing.EVAL_SEEDS)
    # nor seed 0 (the exploit table, the phase sweep), nor the training runs' seeds
    assert not set(swing.HELD_OUT_SEEDS) & set(range(0, 10_000))
    with np.load(CHECKPOINT_DIR / swing_dqn.RUNS_FILE) as runs:
        assert not set(swing.HELD_OUT_SEEDS) & set(runs["eval_seeds"].tolist())
        # the file's held-out scores were played from these very starts
        np.testing.assert_array_equal(runs["heldout_seeds"], list(swing.HELD_OUT_SEEDS))
    assert swing_dqn.DEMO_SEED in swing.HELD_OUT_SEEDS
    scores = swing.held_out_scores(swing.load_agent(), swing.HELD_OUT_SEEDS[:2])
    for name in ("DQN", "controller"):
        assert scores[name]["peak_rope_deg"].shape == (2,)
        # the energy measure is never far above the rope's peak, and both are a real swing
        assert np.all(scores[name]["com_deg"] < scores[name]["peak_rope_deg"] + 2)
        assert np.all(scores[name]["com_deg"] > 15)
    # played by the seeding rule from the first held-out start
    controller = PumpingController.for_env(make_swing())
    np.testing.assert_array_equal(
        scores["controller"]["com_deg"], evaluate_swing(controller, 2, 20_000)["com_deg"]
    )
