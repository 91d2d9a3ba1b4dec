"""Tests of tutorial_lib.swing_env ("The pymunk swing"): the environment's API, motion, rewards."""

import math
import os

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tutorial_lib
from tutorial_lib.errors import ArgumentError
from tutorial_lib.swing_control import PumpingController
from tutorial_lib.swing_env import ACTION_MEANINGS, OBSERVATION_MEANINGS, SwingEnv, make_swing
from tutorial_lib.swing_physics import com_amplitude_deg


def rope_angles(env, steps, action=4):
    """Rope angle (rad) after each of ``steps`` steps of one repeated action."""
    return np.array([env.step(action)[0][0] for _ in range(steps)], dtype=float)


# ----------------------------------------------------------------- Gymnasium API
def test_check_env_passes_on_the_class_and_the_registered_env():
    check_env(SwingEnv(), skip_render_check=True)
    env = gymnasium.make(tutorial_lib.SWING_ENV_ID, render_mode="rgb_array")
    check_env(env.unwrapped)  # with a spec, so the render modes are checked too


def test_registered_env_truncates_after_60_s_and_never_terminates():
    env = make_swing()
    assert env.spec.max_episode_steps == 1800
    assert env.spec.max_episode_steps * env.unwrapped.dt_s == pytest.approx(60.0)
    env.reset(seed=0)
    flags = [env.step(i % 5)[2:4] for i in range(1800)]
    assert not any(terminated for terminated, _ in flags)
    assert [truncated for _, truncated in flags].index(True) == 1799


def test_make_swing_passes_its_arguments_and_seeds_the_action_space():
    env = make_swing(seed=5, pump_range=0.5, reward="apex")
    assert env.unwrapped.pump_range == 0.5 and env.unwrapped.reward_name == "apex"
    samples = [env.action_space.sample() for _ in range(20)]
    again, other = make_swing(seed=5), make_swing(seed=6)
    assert [again.action_space.sample() for _ in range(20)] == samples
    assert [other.action_space.sample() for _ in range(20)] != samples


def test_make_swing_leaves_the_sdl_video_driver_alone(monkeypatch):
    """Choosing pygame's video driver is the caller's business, not the environment's."""
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    make_swing(render_mode="rgb_array").reset(seed=0)
    assert "SDL_VIDEODRIVER" not in os.environ


def test_spaces_match_the_manual():
    env = SwingEnv()
    assert env.action_space == gymnasium.spaces.Discrete(5)
    assert len(ACTION_MEANINGS) == 5 and ACTION_MEANINGS[4] == "do nothing"
    assert env.observation_space.shape == (len(OBSERVATION_MEANINGS),) == (6,)
    assert env.observation_space.dtype == np.float32
    np.testing.assert_allclose(env.observation_space.high[:2], [math.pi, 10.0], rtol=1e-6)
    # Limb bounds sit 0.1 rad outside the joint limits.
    np.testing.assert_allclose(env.observation_space.low[2:4], [-0.45, -0.6], rtol=1e-6)
    np.testing.assert_allclose(env.observation_space.high[2:4], [1.15, 1.55], rtol=1e-6)


def test_same_seed_same_episode_and_different_seeds_differ():
    def episode(seed):
        env = SwingEnv()
        obs, _ = env.reset(seed=seed)
        out, rewards = [obs], []
        actions = np.random.default_rng(7).integers(0, 5, 300)
        for a in actions:
            obs, r, *_ = env.step(int(a))
            out.append(obs)
            rewards.append(r)
        return np.array(out), np.array(rewards)

    (o1, r1), (o2, r2), (o3, _) = episode(3), episode(3), episode(4)
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    assert abs(o1[0, 0] - o3[0, 0]) > 1e-4


def test_start_state_is_at_rest_within_the_start_angle():
    env = SwingEnv(start_angle_deg=5.0)
    starts = [env.reset(seed=s)[0] for s in range(50)]
    angles = np.degrees([o[0] for o in starts])
    assert np.all(np.abs(angles) <= 5.0) and np.ptp(angles) > 5.0
    assert all(np.all(o[1:] == 0) for o in starts)
    obs, _ = env.reset(seed=0, options={"angle_deg": -20.0})
    assert math.degrees(obs[0]) == pytest.approx(-20.0, abs=1e-4)


# ----------------------------------------------------------------- the bodies
def test_bodies_are_the_swing_torso_and_legs_and_follow_the_observation():
    """``bodies`` is the swing, the torso, the lower legs: their angles are the observation's."""
    env = SwingEnv()
    env.reset(seed=0, options={"angle_deg": 12.0})
    for _ in range(20):
        obs, *_ = env.step(2)  # torso out
    swing, torso, legs = env.bodies
    assert swing.mass == pytest.approx(0.3 + 0.5 + 0.15 * 4.0)  # rope, seat, thighs
    assert torso.mass == pytest.approx((0.40 + 0.20) * 4.0)  # chest and head
    assert legs.mass == pytest.approx(0.25 * 4.0)
    assert obs[0] == pytest.approx(swing.angle, abs=1e-6)
    assert obs[1] == pytest.approx(swing.angular_velocity, abs=1e-5)
    assert obs[2] == pytest.approx(torso.angle - swing.angle, abs=1e-6)
    assert obs[3] == pytest.approx(legs.angle - swing.angle, abs=1e-6)
    # reset builds a fresh world: new bodies, at rest
    env.reset(seed=0)
    assert env.bodies[0] is not swing
    assert all(body.angular_velocity == 0 for body in env.bodies)


def test_swing_amplitude_is_the_centre_of_mass_amplitude_of_the_bodies():
    env = make_swing()
    obs, _ = env.reset(seed=2)
    swing = env.unwrapped
    controller = PumpingController.for_env(env)
    for _ in range(300):
        obs, *_ = env.step(controller(obs))
        parts = [(body, body.mass, body.center_of_gravity) for body in swing.bodies]
        expected = com_amplitude_deg(parts, swing.natural_frequency_rad_s)
        assert swing.swing_amplitude_deg() == pytest.approx(expected, abs=1e-12)
    assert swing.swing_amplitude_deg() > 5.0  # 10 s of pumping swings


# ----------------------------------------------------------------- motion
def test_damping_halves_a_free_swing_in_the_documented_time():
    env = SwingEnv(damping_half_life_s=20.0)
    env.reset(seed=0, options={"angle_deg": 10.0})
    theta = np.degrees(rope_angles(env, 1200))  # 40 s
    x = theta - theta.mean()  # the robot's posture tilts the rest angle a little
    peaks = np.nonzero((np.abs(x[1:-1]) > np.abs(x[:-2])) & (np.abs(x[1:-1]) >= np.abs(x[2:])))[0]
    slope = np.polyfit((peaks + 1) * env.dt_s, np.log(np.abs(x[peaks + 1])), 1)[0]
    assert len(peaks) >= 20
    assert -math.log(2) / slope == pytest.approx(20.0, rel=0.05)


def test_limbs_take_time_to_move_and_stop_at_their_targets():
    env = SwingEnv()
    env.reset(seed=0)
    obs, *_ = env.step(0)  # legs out: target 1.40 rad
    assert 0.05 < obs[3] < 0.3  # one step of 1/30 s at most 4 rad/s
    for _ in range(30):
        obs, *_ = env.step(4)
    assert obs[3] == pytest.approx(1.40, abs=0.03)
    obs, *_ = env.step(2)  # torso out: target 1.00 rad
    assert obs[2] < 0.3
    for _ in range(30):
        obs, *_ = env.step(4)
    assert obs[2] == pytest.approx(1.00, abs=0.03)
    for _ in range(40):
        obs, *_ = env.step(1)  # legs in, held
    assert obs[3] == pytest.approx(-0.45, abs=0.03)


def test_pump_range_scales_the_targets():
    env = SwingEnv(pump_range=0.5)
    env.reset(seed=0)
    for _ in range(40):
        obs, *_ = env.step(0)
    assert obs[3] == pytest.approx(0.70, abs=0.03)


def test_100_000_random_steps_stay_finite_and_inside_the_bounds():
    env = SwingEnv()
    actions = np.random.default_rng(0).integers(0, 5, 100_000).tolist()
    low, high = env.observation_space.low, env.observation_space.high
    obs, _ = env.reset(seed=0)
    observations = np.empty((len(actions), 6), dtype=np.float32)
    for t, a in enumerate(actions):
        if t % 1800 == 0:
            obs, _ = env.reset(seed=t)
        obs, reward, *_ = env.step(a)
        observations[t] = obs
        assert math.isfinite(reward)
    assert np.all(np.isfinite(observations))
    # Strictly inside: the physics never needed the safety clip.
    assert np.all(observations > low) and np.all(observations < high)


# ----------------------------------------------------------------- rewards
def test_amplitude_gain_rewards_add_up_to_the_amplitude_gained():
    env = SwingEnv()
    obs, _ = env.reset(seed=1)
    start = env.swing_amplitude_deg()
    controller = PumpingController.for_env(env)
    total = 0.0
    for _ in range(900):
        obs, reward, *_ = env.step(controller(obs))
        total += reward
    assert total == pytest.approx(env.swing_amplitude_deg() - start, abs=1e-9)
    assert total > 15.0  # 30 s of pumping gains well over 15 degrees


def test_apex_rewards_pay_only_at_apexes_and_bottoms():
    for name in ("apex", "apex_theta2"):
        env = SwingEnv(reward=name, damping_half_life_s=None)
        obs, _ = env.reset(seed=0, options={"angle_deg": 10.0})
        prev = obs
        for _ in range(200):
            obs, reward, *_ = env.step(4)
            apex = (obs[1] > 0) != (prev[1] > 0)
            bottom = (obs[0] > 0) != (prev[0] > 0)
            if name == "apex_theta2":
                expected = math.degrees(obs[0]) ** 2 if apex else 0.0
            else:
                hit = apex or bottom
                expected = 2 * math.degrees(obs[0]) ** 2 + math.degrees(obs[1]) ** 2 if hit else 0
            assert reward == pytest.approx(expected, rel=1e-4, abs=1e-6)
            prev = obs
    env = SwingEnv(reward="apex", effort_penalty=4.0)
    env.reset(seed=0, options={"angle_deg": 10.0})
    assert env.step(0)[1] == pytest.approx(-4.0)  # not an apex: only the effort cost


# ----------------------------------------------------------------- bad input
@pytest.mark.parametrize("action", [5, -1, 2.0, "1", None, np.array([1, 2])])
def test_actions_outside_the_space_raise(action):
    env = SwingEnv()
    env.reset(seed=0)
    with pytest.raises(ArgumentError, match=r"action must be an integer in \[0, 4\]"):
        env.step(action)


def test_numpy_integer_actions_are_the_same_actions_as_ints():
    env, twin = SwingEnv(), SwingEnv()
    env.reset(seed=0)
    twin.reset(seed=0)
    moved = [env.step(a)[0] for a in (np.int64(3), np.array(0), np.uint8(2))]
    np.testing.assert_array_equal(moved, [twin.step(a)[0] for a in (3, 0, 2)])
    assert moved[0][2] < 0  # np.int64(3) leant the torso forward


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"reward": "theta2"}, r"reward must be one of \('amplitude_gain', .*got 'theta2'"),
        ({"rope_length_m": 0.0}, r"rope_length_m must be in \(0, inf\], got 0.0"),
        ({"rope_length_m": -2.0}, r"rope_length_m must be in \(0, inf\]"),
        ({"robot_mass_kg": 0}, r"robot_mass_kg must be in \(0, inf\]"),
        ({"gravity": -9.81}, r"gravity must be in \(0, inf\]"),
        ({"damping_half_life_s": 0.0}, r"damping_half_life_s must be in \(0, inf\]"),
        ({"max_torque_nm": 0.0}, r"max_torque_nm must be in \(0, inf\]"),
        ({"limb_speed_rad_s": -1.0}, r"limb_speed_rad_s must be in \(0, inf\]"),
        ({"pump_range": 1.5}, r"pump_range must be in \(0, 1\], got 1.5"),
        ({"control_hz": 0}, r"control_hz must be in \(0, inf\]"),
        ({"substeps": 0}, r"substeps must be an integer >= 1, got 0"),
        ({"start_angle_deg": 120}, r"start_angle_deg must be in \[0, 90\], got 120"),
        ({"effort_penalty": -1.0}, r"effort_penalty must be in \[0, inf\]"),
        ({"render_mode": "ansi"}, r"render_mode must be None or one of"),
    ],
)
def test_bad_arguments_raise_naming_the_argument_and_its_range(kwargs, message):
    with pytest.raises(ArgumentError, match=message):
        SwingEnv(**kwargs)


def test_bad_start_angle_option_raises():
    with pytest.raises(ArgumentError, match=r"angle_deg must be in \[-90, 90\], got 100"):
        SwingEnv().reset(seed=0, options={"angle_deg": 100})


# ----------------------------------------------------------------- rendering
def test_rgb_array_frames_show_the_swing_moving():
    env = SwingEnv(render_mode="rgb_array")
    env.reset(seed=0, options={"angle_deg": 30.0})
    first = env.render()
    assert first.shape == (300, 480, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 5  # more than a blank canvas
    for _ in range(20):
        env.step(4)
    assert np.abs(env.render().astype(int) - first).sum() > 1000
    with pytest.warns(UserWarning, match="without a render_mode"):
        assert SwingEnv().render() is None  # no render mode: nothing drawn


def test_human_mode_draws_in_a_pygame_window(monkeypatch):
    import pygame

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # a window without a screen
    env = SwingEnv(render_mode="human", control_hz=1000.0)  # a fast clock for the test
    env.reset(seed=0)
    env.step(0)
    assert pygame.display.get_surface().get_size() == (480, 300)
    env.close()
    assert not pygame.display.get_init()  # the window is gone
