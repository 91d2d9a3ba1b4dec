"""Tests of tutorial_lib.gym_setup ("Gymnasium setup")."""

import base64
import io
import re

import gymnasium as gym
import numpy as np
import pytest

from tutorial_lib.gym_setup import (
    action_table,
    env_name,
    evaluate_policy,
    frames_to_html,
    heuristic_policy,
    make_cartpole,
    observation_table,
    random_policy,
    run_episode,
    save_gif,
    termination_limits,
)


@pytest.fixture(scope="module")
def env():
    return make_cartpole("v1")


def test_make_cartpole_versions():
    v0, v1 = make_cartpole("v0"), make_cartpole("v1")
    assert (v0.spec.max_episode_steps, v0.spec.reward_threshold) == (200, 195.0)
    assert (v1.spec.max_episode_steps, v1.spec.reward_threshold) == (500, 475.0)


def test_unknown_version_names_the_argument():
    with pytest.raises(ValueError, match=r"version must be one of \('v0', 'v1'\), got 'v2'"):
        make_cartpole("v2")


def test_random_policy_mean_return_in_measured_band(env):
    # Measured: 23.68 for these seeds; over 20 other seed sets the 100-episode
    # mean ranged 20.7 .. 24.6. A random CartPole episode averages about 22 steps.
    returns = evaluate_policy(random_policy(env.action_space, seed=0), env, episodes=100, seed=0)
    assert returns.shape == (100,)
    assert returns.mean() == pytest.approx(23.68)
    assert 18 <= returns.mean() <= 28
    assert returns.min() >= 8  # the pole cannot fall in fewer than 8 steps from upright


def test_heuristic_beats_random(env):
    random_returns = evaluate_policy(random_policy(env.action_space, seed=0), env, 100, seed=0)
    heuristic_returns = evaluate_policy(heuristic_policy, env, 100, seed=0)
    # Measured: 41.0 for the heuristic against 23.7 for random.
    assert heuristic_returns.mean() > random_returns.mean() + 10
    assert 30 <= heuristic_returns.mean() <= 55


def test_heuristic_pushes_toward_the_lean():
    assert heuristic_policy(np.array([0.0, 0.0, 0.05, 0.0])) == 1
    assert heuristic_policy(np.array([0.0, 0.0, -0.05, 0.0])) == 0
    with pytest.raises(ValueError, match=r"obs must be a CartPole observation of shape \(4,\)"):
        heuristic_policy(np.zeros(3))


def test_same_seed_same_episode(env):
    policy_a = random_policy(env.action_space, seed=3)
    policy_b = random_policy(env.action_space, seed=3)
    a = run_episode(
        make_cartpole("v1", render_mode="rgb_array"), policy_a, seed=5, record_frames=True
    )
    b = run_episode(
        make_cartpole("v1", render_mode="rgb_array"), policy_b, seed=5, record_frames=True
    )
    assert a.length == b.length and a.total_reward == b.total_reward
    assert all(np.array_equal(x, y) for x, y in zip(a.frames, b.frames, strict=True))
    c = run_episode(env, random_policy(env.action_space, seed=3), seed=6)
    first_obs_5, _ = env.reset(seed=5)
    first_obs_6, _ = env.reset(seed=6)
    assert not np.array_equal(first_obs_5, first_obs_6)
    assert c.length > 0


def test_episode_ends_and_reports_why(env):
    fallen = run_episode(env, lambda obs: 0, seed=0)
    assert fallen.terminated and not fallen.truncated
    assert fallen.total_reward == fallen.length < 20
    balancer = run_episode(env, lambda obs: int(obs[2] + 0.5 * obs[3] > 0), seed=0)
    assert balancer.truncated and not balancer.terminated
    assert balancer.length == 500
    cut = run_episode(env, lambda obs: int(obs[2] + 0.5 * obs[3] > 0), seed=0, max_steps=50)
    assert cut.length == 50 and not (cut.terminated or cut.truncated)


def test_rendered_frame_shape(env):
    render_env = make_cartpole("v1", render_mode="rgb_array")
    result = run_episode(render_env, heuristic_policy, seed=0, record_frames=True)
    assert len(result.frames) == result.length + 1
    frame = result.frames[0]
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8
    assert frame.min() < 100 < frame.max()  # a picture, not a blank


def test_policy_returning_bad_action_is_named(env):
    with pytest.raises(ValueError, match=r"policy returned 2.*allowed actions are 0 \.\. 1"):
        run_episode(env, lambda obs: 2, seed=0)


def test_record_frames_needs_rgb_array(env):
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        run_episode(env, heuristic_policy, record_frames=True)


def test_termination_limits_are_12_degrees_and_2_4_m(env):
    limits = termination_limits(env)
    assert limits["angle_deg"] == pytest.approx(12.0)
    assert limits["angle_rad"] == pytest.approx(0.2094395, abs=1e-6)
    assert limits["x"] == 2.4
    assert (limits["max_episode_steps"], limits["reward_threshold"]) == (500, 475.0)


def test_episode_terminates_just_past_12_degrees(env):
    env.reset(seed=0)
    env.unwrapped.state = np.array([0.0, 0.0, np.radians(11.9), 0.0])
    _, _, terminated, _, _ = env.step(1)
    assert not terminated
    env.reset(seed=0)
    env.unwrapped.state = np.array([0.0, 0.0, np.radians(12.5), 0.5])
    _, _, terminated, _, _ = env.step(1)
    assert terminated


def test_observation_table_matches_env_bounds(env):
    table = observation_table(env)
    assert [row[0] for row in table.rows] == [0, 1, 2, 3]
    np.testing.assert_allclose([row[3] for row in table.rows], env.observation_space.low)
    np.testing.assert_allclose([row[4] for row in table.rows], env.observation_space.high)
    assert table.rows[2][4] == pytest.approx(np.radians(24), rel=1e-6)  # twice the 12-degree limit
    html = table._repr_html_()
    assert html.count("<tr>") == 5 and "Pole angular velocity" in html
    assert table.to_markdown().splitlines()[3].startswith("| 1 | Cart velocity | m/s | -inf | inf")


def test_action_table(env):
    table = action_table(env)
    assert table.rows == [(0, "Push the cart to the left"), (1, "Push the cart to the right")]


def test_tables_reject_other_envs():
    other = gym.make("MountainCar-v0")
    with pytest.raises(ValueError, match="Box\\(4\\)"):
        observation_table(other)
    with pytest.raises(ValueError, match="Discrete\\(2\\)"):
        action_table(other)


def test_env_name_is_the_id_or_the_class_of_an_env_made_by_hand(env):
    from gymnasium.envs.classic_control import CartPoleEnv

    assert env_name(env) == "CartPole-v1"
    assert env_name(CartPoleEnv()) == "CartPoleEnv"


def test_random_policy_needs_discrete_space():
    with pytest.raises(ValueError, match="action_space must be a Discrete space"):
        random_policy(gym.spaces.Box(-1, 1, (2,)))


def test_evaluate_policy_rejects_bad_episodes(env):
    with pytest.raises(ValueError, match="episodes must be an integer >= 1, got 0"):
        evaluate_policy(heuristic_policy, env, episodes=0)


def _frames(n=5):
    return [np.full((40, 60, 3), (20 * i) % 256, dtype=np.uint8) for i in range(n)]


# One embedded frame of matplotlib's player: `frames[i] = "data:image/png;base64,..."`, its
# base64 broken into lines that end with a backslash (a JavaScript line continuation).
EMBEDDED_FRAME = re.compile(r'frames\[(\d+)\] = "data:image/png;base64,([^"]*)"')


def _embedded(html):
    """The frames of a ``frames_to_html`` player, in order, as ``(H, W, 4)`` arrays."""
    from PIL import Image

    found = EMBEDDED_FRAME.findall(html)
    assert [int(i) for i, _ in found] == list(range(len(found)))
    return [
        np.asarray(Image.open(io.BytesIO(base64.b64decode(data.replace("\\\n", "")))))
        for _, data in found
    ]


def test_frames_to_html_embeds_every_frame():
    html = frames_to_html(_frames(5), fps=10, scale=0.5).data
    assert html.startswith('<div class="tl-animation">') and html.endswith("</div>")
    assert html.count('<div class="tl-animation">') == 1
    frames = _embedded(html)
    assert len(frames) == 5 and "var frames = new Array(5);" in html
    for i, frame in enumerate(frames):
        assert frame.shape == (20, 30, 4)  # 60 x 40 frames at scale 0.5
        assert np.abs(frame[..., :3].astype(int) - 20 * i).max() <= 1  # frame i, in order
    assert re.search(r"new Animation\(frames, img_id, slider_id, 100(\.0)?,", html)  # 10 fps
    assert re.search(r'value="loop" id="[^"]+"\s+checked>', html)  # loops once played
    assert "http://" not in html and "https://" not in html  # nothing loads from the internet


def test_frames_to_html_caps_frame_count():
    frames = _embedded(frames_to_html(_frames(50), max_frames=10).data)
    kept = np.linspace(0, 49, 10).round().astype(int)  # even_frames: first and last kept
    assert len(frames) == 10
    shown = np.array([f[..., 0].mean() for f in frames])
    assert np.abs(shown - (20 * kept) % 256).max() <= 1
    assert len(_embedded(frames_to_html(_frames(3), max_frames=10).data)) == 3


def test_frames_to_html_rejects_bad_arguments():
    with pytest.raises(ValueError, match="fps must be > 0, got 0"):
        frames_to_html(_frames(2), fps=0)
    for scale in (0, 1.5):
        with pytest.raises(ValueError, match=r"scale must be in \(0, 1\]"):
            frames_to_html(_frames(2), scale=scale)
    with pytest.raises(ValueError, match=r"max_frames must be an integer >= 1"):
        frames_to_html(_frames(2), max_frames=0)


def test_empty_frames_are_refused(tmp_path):
    with pytest.raises(ValueError, match="frames must contain at least one frame"):
        frames_to_html([])
    with pytest.raises(ValueError, match="frames must contain at least one frame"):
        save_gif([], tmp_path / "x.gif")
    with pytest.raises(ValueError, match=r"\(height, width, 3\) uint8"):
        frames_to_html([np.zeros((4, 4), dtype=np.uint8)])


def test_save_gif_writes_all_frames(tmp_path):
    from PIL import Image

    path = save_gif(_frames(4), tmp_path / "episode.gif", fps=20)
    with Image.open(path) as gif:
        assert gif.n_frames == 4
        assert gif.size == (60, 40)
        assert gif.info["duration"] == 50


def test_even_frames_keeps_evenly_spaced_frames():
    from tutorial_lib.gym_setup import even_frames

    frames = list(range(10))
    assert even_frames(frames, 4) == [0, 3, 6, 9]
    assert even_frames(frames, 10) is frames
    assert even_frames(frames, 1) == [0]
    with pytest.raises(ValueError, match=r"max_frames must be an integer >= 1"):
        even_frames(frames, 0)
