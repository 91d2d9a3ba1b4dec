"""Tests of tutorial_lib.swing (Chapter 5): the environment's physics, API, rewards and agents."""

import math
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tutorial_lib
from tutorial_lib.swing import (
    ACTION_MEANINGS,
    OBSERVATION_MEANINGS,
    AmplitudeRecorder,
    PumpingController,
    SwingEnv,
    make_swing,
    run_swing_episode,
)


def rope_angles(env, steps, action=4):
    """Rope angle (rad) after each of ``steps`` steps of one repeated action."""
    return np.array([env.step(action)[0][0] for _ in range(steps)], dtype=float)


def crossing_times(x, dt):
    """Times at which ``x`` changes sign, linearly interpolated between samples."""
    i = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    return (i + x[i] / (x[i] - x[i + 1])) * dt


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


# ----------------------------------------------------------------- physics
def test_small_angle_period_matches_the_compound_pendulum():
    env = SwingEnv(damping_half_life_s=None)
    env.reset(seed=0, options={"angle_deg": 3.0})
    predicted = env.compound_pendulum_period()
    theta = rope_angles(env, 900)  # 30 s, about 11 periods
    crossings = crossing_times(theta - theta.mean(), env.dt_s)
    measured = 2 * np.mean(np.diff(crossings))
    assert len(crossings) >= 20
    assert measured == pytest.approx(predicted, rel=0.03)
    # And the numbers behind it are those of the bodies: ~2 m rope, a few kg.
    inertia, mass, distance = env.pendulum_constants()
    assert mass == pytest.approx(0.3 + 0.5 + 4.0)
    assert 1.8 < distance < 2.1
    assert mass * distance**2 < inertia < mass * 2.3**2


def test_energy_is_conserved_without_damping_for_a_minute():
    env = SwingEnv(damping_half_life_s=None)
    env.reset(seed=0, options={"angle_deg": 30.0})
    inertia, mass, distance = env.pendulum_constants()
    bottom = -mass * env.gravity * distance  # energy at rest, hanging straight
    energy = [env.mechanical_energy()]
    for _ in range(1800):
        env.step(4)
        energy.append(env.mechanical_energy())
    swing_energy = energy[0] - bottom
    assert swing_energy > 5.0  # a 30 degree swing carries several joules
    drift = (max(energy) - min(energy)) / swing_energy
    assert drift < 0.01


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
    env.reset(seed=1)
    start = env.swing_amplitude_deg()
    controller = PumpingController.for_env(env)
    obs = env._observation()
    total = 0.0
    for _ in range(900):
        obs, reward, *_ = env.step(controller(obs))
        total += reward
    assert total == pytest.approx(env.swing_amplitude_deg() - start, abs=1e-9)
    assert total > 15.0  # 30 s of pumping gains well over 15 degrees


def test_equivalent_amplitude_of_a_pendulum_state():
    env = SwingEnv()
    w = env.natural_frequency_rad_s
    assert env.equivalent_amplitude_deg(math.radians(20), 0.0) == pytest.approx(20.0)
    # At the bottom with the speed of a 20-degree swing: sqrt(2 (1 - cos 20)) omega.
    speed = math.sqrt(2 * (1 - math.cos(math.radians(20)))) * w
    assert env.equivalent_amplitude_deg(0.0, speed) == pytest.approx(20.0)
    assert env.equivalent_amplitude_deg(0.0, 10 * w) == 180.0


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
    with pytest.raises(ValueError, match=r"action must be an integer in \[0, 4\]"):
        env.step(action)


def test_numpy_integer_actions_are_accepted():
    env = SwingEnv()
    env.reset(seed=0)
    env.step(np.int64(3))
    env.step(np.array(2))


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"reward": "theta2"}, "reward"),
        ({"rope_length_m": 0.0}, "rope_length_m"),
        ({"rope_length_m": -2.0}, "rope_length_m"),
        ({"robot_mass_kg": 0}, "robot_mass_kg"),
        ({"gravity": -9.81}, "gravity"),
        ({"damping_half_life_s": 0.0}, "damping_half_life_s"),
        ({"max_torque_nm": 0.0}, "max_torque_nm"),
        ({"limb_speed_rad_s": -1.0}, "limb_speed_rad_s"),
        ({"pump_range": 1.5}, "pump_range"),
        ({"control_hz": 0}, "control_hz"),
        ({"substeps": 0}, "substeps"),
        ({"start_angle_deg": 120}, "start_angle_deg"),
        ({"render_mode": "ansi"}, "render_mode"),
    ],
)
def test_bad_arguments_raise_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SwingEnv(**kwargs)


def test_bad_start_angle_option_raises():
    with pytest.raises(ValueError, match="angle_deg"):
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
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")  # a window without a screen
    env = SwingEnv(render_mode="human", control_hz=1000.0)  # a fast clock for the test
    env.reset(seed=0)
    env.step(0)
    assert env._screen is not None and env._screen.get_size() == (480, 300)
    env.close()
    assert env._screen is None


# ----------------------------------------------------------------- agents
def test_pumping_controller_pumps_and_doing_nothing_does_not():
    env = make_swing()
    controller = PumpingController.for_env(env)
    pumped = run_swing_episode(env, controller, seed=0)
    still = run_swing_episode(env, lambda obs: 4, seed=0)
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


def test_controller_actions_and_arguments():
    controller = PumpingController(phase_deg=0.0, omega_rad_s=2.0)
    moving_forward = np.array([0.0, 0.5, 0, 0, 0, 0], dtype=np.float32)
    assert [controller(moving_forward) for _ in range(3)] == [0, 2, 4]  # legs out, torso out
    with pytest.raises(ValueError, match="phase_deg"):
        PumpingController(phase_deg=400)
    with pytest.raises(ValueError, match="use_legs"):
        PumpingController(use_legs=False, use_torso=False)


def test_amplitude_recorder_and_episode_frames():
    env = AmplitudeRecorder(make_swing(render_mode="rgb_array"))
    episode = run_swing_episode(env, PumpingController.for_env(env), seed=0, record_frames=True,
                                frame_every=100)  # fmt: skip
    assert len(episode.frames) == 1 + 1800 // 100
    assert env.max_angles_deg == [pytest.approx(episode.max_amplitude_deg, rel=1e-5)]
    with pytest.raises(ValueError, match="rgb_array"):
        run_swing_episode(make_swing(), lambda obs: 4, record_frames=True)


# ----------------------------------------------------------------- the shipped DQN
CHECKPOINTS = Path(tutorial_lib.__file__).resolve().parent / "checkpoints"


def test_swing_preset_is_a_valid_dqn_config_for_this_env():
    from tutorial_lib.swing import SWING, SWING_RUN

    assert SWING_RUN.env_id == tutorial_lib.SWING_ENV_ID
    assert SWING_RUN.max_steps == 120_000 and SWING_RUN.max_episodes is None
    assert not SWING.truncation_is_terminal  # the time limit is not the end of the future


def test_shipped_runs_match_the_code():
    """The first three episodes of the shipped checkpoint's seed, re-trained, land on the
    shipped curves, and the shipped network scores what the runs file says.

    Not bit for bit: torch picks other CPU kernels on other machines, and a greedy action
    whose two Q-values nearly tie can then flip. In these episodes epsilon is still above
    0.95, so the curves stay within a few percent (5% allowed); a greedy evaluation of the
    shipped network is one forward pass per step, each seed within 2%.
    """
    from tutorial_lib.dqn import load_checkpoint
    from tutorial_lib.swing import (
        SWING,
        SWING_RUN,
        TRAIN_EPISODE_STEPS,
        evaluate_amplitude,
        greedy_policy,
        train_swing_dqn,
    )

    runs = np.load(CHECKPOINTS / "swing_dqn_runs.npz")
    seed = int(runs["checkpoint_seed"])
    row = list(runs["seeds"]).index(seed)
    # Same seed and same schedule, a budget of three training episodes (1 800 steps; the
    # gradient steps start after 1 000).
    steps = 3 * TRAIN_EPISODE_STEPS
    replay = train_swing_dqn(seed, SWING, SWING_RUN.replace(max_steps=steps))
    assert len(replay.max_angles_deg) == 3
    np.testing.assert_allclose(replay.max_angles_deg, runs["max_angles_deg"][row][:3], rtol=0.05)
    np.testing.assert_allclose(replay.result.returns, runs["returns"][row][:3], rtol=0.05, atol=0.5)

    network, config, run = load_checkpoint(CHECKPOINTS / "swing_dqn.pt")
    assert config == SWING and run == SWING_RUN
    greedy = evaluate_amplitude(greedy_policy(network), runs["eval_seeds"])
    np.testing.assert_allclose(greedy, runs["greedy_deg"][row], rtol=0.02)
    assert greedy.mean() >= 20.0  # beats the guide's 20 degrees


def test_episode_records_the_centre_of_mass_amplitude_every_step():
    from tutorial_lib.swing import COM_WINDOW_S, SwingEpisode

    env = make_swing()
    episode = run_swing_episode(env, lambda obs: 4, seed=3)
    assert episode.com_amplitudes_deg.shape == episode.angles_deg.shape
    # at rest the centre of mass starts near the rope's angle (the robot's mass sits a little
    # off the rope's line), and a free swing only decays
    assert episode.com_amplitudes_deg[0] == pytest.approx(abs(episode.angles_deg[0]), abs=1.5)
    assert episode.com_amplitudes_deg[-1] < episode.com_amplitudes_deg[0]
    last = round(COM_WINDOW_S * 30)
    assert episode.com_amplitude_deg == pytest.approx(episode.com_amplitudes_deg[-last:].mean())
    with pytest.raises(ValueError, match="com_amplitudes_deg"):
        _ = SwingEpisode(np.zeros(2), np.zeros(1), np.zeros(1)).com_amplitude_deg


def test_limb_kicks_inflate_the_rope_angle_but_not_the_com_amplitude():
    from tutorial_lib.swing import Jiggler, evaluate_amplitude, evaluate_swing

    scores = evaluate_swing(Jiggler(every_steps=4, limb="torso"), [0, 1])
    # the kicks swing the rope several degrees; the swing's energy stays near rest
    assert np.all(scores["peak_rope_deg"] > scores["com_deg"] + 1.0)
    pumping = evaluate_swing(PumpingController.for_env(make_swing()), [0])
    assert pumping["com_deg"][0] > 20 > scores["com_deg"].max()
    peak = evaluate_amplitude(PumpingController.for_env(make_swing()), [0])
    assert pumping["peak_rope_deg"][0] == pytest.approx(peak[0])


def test_action_and_observation_tables_read_the_environment():
    from tutorial_lib.swing import action_table, observation_table

    env = make_swing(pump_range=0.5)
    actions = action_table(env)
    assert [row[1] for row in actions.rows] == list(ACTION_MEANINGS)
    assert actions.rows[2][3] == pytest.approx(0.5 * env.unwrapped.TORSO_TARGETS[1])
    assert actions.rows[4][3] == "keep both"
    obs = observation_table(env)
    assert len(obs.rows) == 6
    assert obs.rows[1][3:5] == (-10.0, 10.0)
    assert "| 0 | legs out | knee |" in actions.to_markdown()
