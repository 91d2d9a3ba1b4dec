"""Tests of tutorial_lib.swing_control ("The pymunk swing"): controllers, episodes, measures."""

import numpy as np
import pytest
from fakes import sit_still, swing_episode

from tutorial_lib.errors import ArgumentError
from tutorial_lib.gym_setup import evaluate_policy
from tutorial_lib.swing_control import (
    COM_WINDOW_S,
    Jiggler,
    PumpingController,
    SwingEpisode,
    action_table,
    discounted_return,
    evaluate_swing,
    observation_table,
    plot_angles,
    run_swing_episode,
    swing_phase,
)
from tutorial_lib.swing_env import ACTION_MEANINGS, make_swing


def lean_with_the_swing(obs):
    """A policy without state: torso back while the swing moves forward, forward otherwise."""
    return 2 if obs[1] > 0 else 3


# ----------------------------------------------------------------- controllers
def test_pumping_controller_pumps_and_doing_nothing_does_not():
    env = make_swing()
    controller = PumpingController.for_env(env)
    pumped = run_swing_episode(env, controller, seed=0)
    still = run_swing_episode(env, sit_still, seed=0)
    assert len(pumped.angles_deg) == 1801 and len(pumped.actions) == 1800
    assert pumped.max_amplitude_deg > 35.0
    assert still.max_amplitude_deg <= abs(still.angles_deg[0]) + 1e-6
    # Pumping against the swing (switching half a period late) gains nothing.
    wrong = run_swing_episode(env, PumpingController.for_env(env, phase_deg=-180), seed=0)
    assert wrong.max_amplitude_deg < 10.0
    # The torso alone pumps, less than the whole body; the light legs alone hardly do.
    torso = run_swing_episode(env, PumpingController.for_env(env, use_legs=False), seed=0)
    legs = run_swing_episode(env, PumpingController.for_env(env, use_torso=False), seed=0)
    assert 20.0 < torso.max_amplitude_deg < pumped.max_amplitude_deg
    assert legs.max_amplitude_deg < 5.0


def test_controller_actions_and_prediction():
    controller = PumpingController(phase_deg=0.0, omega_rad_s=2.0)
    moving_forward = np.array([0.0, 0.5, 0, 0, 0, 0], dtype=np.float32)
    assert [controller(moving_forward) for _ in range(3)] == [0, 2, 4]  # legs out, torso out
    # 90 degrees of phase ahead, a swing at its front apex will be moving backward
    ahead = PumpingController(phase_deg=90.0, omega_rad_s=2.0)
    assert ahead.predicted_velocity(0.3, 0.0) == pytest.approx(-0.6)
    assert ahead.predicted_velocity(0.0, 0.5) == pytest.approx(0.0, abs=1e-12)
    env = make_swing(gravity=4.0)
    assert PumpingController.for_env(env).omega_rad_s == env.unwrapped.natural_frequency_rad_s


def test_controller_holds_a_posture_min_hold_steps_and_reset_forgets_it():
    controller = PumpingController(phase_deg=0.0, omega_rad_s=2.0, min_hold_steps=5)
    forward = np.array([0.0, 0.5, 0, 0, 0, 0], dtype=np.float32)
    backward = -forward
    actions = [controller(forward), controller(forward)] + [controller(backward) for _ in range(6)]
    # out (legs, torso), then the backward swing is ignored until 5 steps have passed
    assert actions == [0, 2, 4, 4, 4, 1, 3, 4]
    controller.reset()
    assert controller(backward) == 1  # a new episode: the first command at once


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"phase_deg": 400}, r"phase_deg must be in \[-180, 180\], got 400"),
        ({"omega_rad_s": 0.0}, r"omega_rad_s must be in \(0, inf\]"),
        ({"min_hold_steps": 0}, r"min_hold_steps must be an integer >= 1, got 0"),
        ({"use_legs": False, "use_torso": False}, "use_legs and use_torso cannot both be False"),
    ],
)
def test_controller_rejects_bad_arguments(kwargs, message):
    with pytest.raises(ArgumentError, match=message):
        PumpingController(**kwargs)


def test_jiggler_flips_one_limb_every_few_steps_whatever_the_swing_does():
    jiggler = Jiggler(every_steps=2, limb="legs")
    assert [jiggler(None) for _ in range(8)] == [4, 0, 4, 1, 4, 0, 4, 1]
    torso = Jiggler(every_steps=1, limb="torso")
    assert [torso(None) for _ in range(4)] == [2, 3, 2, 3]
    torso.reset()
    assert torso(None) == 2
    with pytest.raises(ArgumentError, match=r"every_steps must be an integer >= 1, got 0"):
        Jiggler(every_steps=0)
    with pytest.raises(ArgumentError, match=r"limb must be 'legs' or 'torso', got 'arms'"):
        Jiggler(limb="arms")


def test_discounted_return_by_hand():
    assert discounted_return([1.0, 2.0, 4.0], 0.5) == pytest.approx(1 + 1 + 1)
    assert discounted_return([3.0, 5.0], 0.0) == 3.0
    assert discounted_return([1.0] * 10, 1.0) == 10.0
    assert discounted_return([], 0.9) == 0.0
    with pytest.raises(ArgumentError, match=r"gamma must be in \[0, 1\], got 1.5"):
        discounted_return([1.0], 1.5)


# ----------------------------------------------------------------- episodes
def test_episode_frames_are_kept_every_frame_every_steps():
    env = make_swing(render_mode="rgb_array")
    episode = run_swing_episode(env, sit_still, seed=0, record_frames=True, frame_every=100)
    assert len(episode.frames) == 1 + 1800 // 100
    assert episode.frames[0].shape == (300, 480, 3)
    with pytest.raises(ArgumentError, match=r"record_frames=True needs render_mode='rgb_array'"):
        run_swing_episode(make_swing(), sit_still, record_frames=True)
    with pytest.raises(ArgumentError, match=r"frame_every must be an integer >= 1, got 0"):
        run_swing_episode(env, sit_still, record_frames=True, frame_every=0)


def test_episode_records_the_centre_of_mass_amplitude_every_step():
    env = make_swing()
    episode = run_swing_episode(env, sit_still, seed=3)
    assert episode.com_amplitudes_deg.shape == episode.angles_deg.shape
    assert episode.times_s[-1] == pytest.approx(60.0)
    assert episode.total_reward == pytest.approx(episode.rewards.sum())
    # at rest the centre of mass starts near the rope's angle (the robot's mass sits a little
    # off the rope's line), and a free swing only decays
    assert episode.com_amplitudes_deg[0] == pytest.approx(abs(episode.angles_deg[0]), abs=1.5)
    assert episode.com_amplitudes_deg[-1] < episode.com_amplitudes_deg[0]
    last = round(COM_WINDOW_S * 30)
    assert episode.com_amplitude_deg == pytest.approx(episode.com_amplitudes_deg[-last:].mean())
    with pytest.raises(ArgumentError, match="this episode has no com_amplitudes_deg"):
        _ = SwingEpisode(np.zeros(2), np.zeros(1), np.zeros(1)).com_amplitude_deg


# ----------------------------------------------------------------- evaluate_swing
def test_evaluate_swing_plays_episode_i_from_seed_plus_i():
    """Ten-second episodes (``max_episode_steps`` goes to the env) keep the test quick."""
    controller = PumpingController.for_env(make_swing())
    scores = evaluate_swing(controller, episodes=3, seed=7, max_episode_steps=300)
    assert set(scores) == {"return", "peak_rope_deg", "com_deg"}
    env = make_swing(max_episode_steps=300)
    for i in range(3):
        episode = run_swing_episode(env, controller, seed=7 + i)
        assert len(episode.actions) == 300
        assert scores["return"][i] == episode.total_reward
        assert scores["peak_rope_deg"][i] == episode.max_amplitude_deg
        assert scores["com_deg"][i] == episode.com_amplitude_deg
    assert len(set(scores["peak_rope_deg"])) == 3  # three different starts
    # the same rule as the book's other evaluator, on a policy without state (the sums of
    # the rewards are taken in another order, so they agree to the last bits only)
    np.testing.assert_allclose(
        evaluate_swing(lean_with_the_swing, 2, seed=7, max_episode_steps=300)["return"],
        evaluate_policy(lean_with_the_swing, env, episodes=2, seed=7),
        rtol=1e-12,
    )


def test_evaluate_swing_passes_env_arguments_and_plays_60_s_by_default():
    apex = evaluate_swing(sit_still, 1, seed=0, reward="apex")
    default = evaluate_swing(sit_still, 1, seed=0)
    assert apex["peak_rope_deg"] == pytest.approx(default["peak_rope_deg"])  # the same swing
    assert apex["return"][0] > 10 * abs(default["return"][0])  # paid at every apex and bottom
    # the default reward adds up to the centre of mass's amplitude lost in 60 s
    full = run_swing_episode(make_swing(), sit_still, seed=0)
    lost = full.com_amplitudes_deg[-1] - full.com_amplitudes_deg[0]
    assert default["return"][0] == pytest.approx(lost) and lost < 0
    assert default["com_deg"][0] == full.com_amplitude_deg


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"episodes": 0}, r"episodes must be an integer >= 1, got 0"),
        ({"episodes": 2.0}, r"episodes must be an integer >= 1, got 2.0"),
        ({"seed": -1}, r"seed must be an integer >= 0, got -1"),
        ({"seed": [0, 1]}, r"seed must be an integer >= 0, got \[0, 1\]"),
        ({"seed": None}, r"seed must be an integer >= 0, got None"),
    ],
)
def test_evaluate_swing_rejects_a_bad_count_or_seed(kwargs, message):
    with pytest.raises(ArgumentError, match=message):
        evaluate_swing(sit_still, **kwargs)


def test_limb_kicks_inflate_the_rope_angle_but_not_the_com_amplitude():
    scores = evaluate_swing(Jiggler(every_steps=4, limb="torso"), 2, seed=0)
    # the kicks swing the rope several degrees; the swing's energy stays near rest
    assert np.all(scores["peak_rope_deg"] > scores["com_deg"] + 1.0)
    pumping = evaluate_swing(PumpingController.for_env(make_swing()), 1, seed=0)
    assert pumping["com_deg"][0] > 20 > scores["com_deg"].max()


# ----------------------------------------------------------------- phase, tables, plot
def test_swing_phase_at_the_four_quarters_of_the_cycle():
    # theta, theta_dot: front apex, passing the bottom backwards, back apex, bottom forwards.
    obs = np.zeros((5, 6))
    obs[:4, :2] = [[0.3, 0.0], [0.0, -0.6], [-0.3, 0.0], [0.0, 0.6]]
    phase = swing_phase(swing_episode(obs, [4, 4, 4, 4]), omega_rad_s=2.0)
    np.testing.assert_allclose(phase, [0, 90, 180, 270])


def test_action_and_observation_tables_read_the_environment():
    env = make_swing(pump_range=0.5)
    actions = action_table(env)
    assert [row[1] for row in actions.rows] == list(ACTION_MEANINGS)
    assert actions.rows[2][3] == pytest.approx(0.5 * env.unwrapped.TORSO_TARGETS[1])
    assert actions.rows[4][3] == "keep both"
    obs = observation_table(env)
    assert len(obs.rows) == 6
    assert obs.rows[1][3:5] == (-10.0, 10.0)
    assert "| 0 | legs out | knee |" in actions.to_markdown()


def test_plot_angles_draws_one_labelled_line_per_episode():
    still = swing_episode(np.zeros((3, 6)), [4, 4])
    tilted = swing_episode(np.full((3, 6), 0.1), [4, 4])
    ax = plot_angles({"still": still, "tilted": tilted})
    assert [line.get_label() for line in ax.lines] == ["still", "tilted"]
    np.testing.assert_allclose(ax.lines[1].get_ydata(), np.degrees([0.1] * 3))
    np.testing.assert_allclose(ax.lines[1].get_xdata(), [0, 1 / 30, 2 / 30])
