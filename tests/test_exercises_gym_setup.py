"""The Gymnasium setup lab's check functions pass right answers and catch planted wrong ones."""

import numpy as np
import pytest

from tutorial_lib.exercises import ExerciseFailed
from tutorial_lib.exercises.gym_setup import (
    EpisodePlayer,
    check_episode_length,
    check_policy,
    check_termination_angle,
)
from tutorial_lib.gym_setup import heuristic_policy


def right_episode_length(env, policy, seed):
    obs, info = env.reset(seed=seed)
    steps, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        done = terminated or truncated
    return steps


def ignores_truncation(env, policy, seed):
    obs, info = env.reset(seed=seed)
    steps, terminated = 0, False
    while not terminated:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps += 1
    return steps


def old_gym_api(env, policy, seed):
    obs = env.reset(seed=seed)
    steps, done = 0, False
    while not done:
        obs, reward, done, info = env.step(policy(obs))
        steps += 1
    return steps


def test_episode_length_right_answer_passes():
    assert "passes" in check_episode_length(right_episode_length)


def test_episode_length_catches_ignored_truncation():
    with pytest.raises(ExerciseFailed, match="returned 582 .did you stop only on terminated"):
        check_episode_length(ignores_truncation)


def test_episode_length_catches_old_gym_api():
    with pytest.raises(ExerciseFailed, match="step returns five values"):
        check_episode_length(old_gym_api)


def test_episode_length_catches_off_by_one():
    with pytest.raises(ExerciseFailed, match=r"lasts \d+ steps, your function returned \d+"):
        check_episode_length(lambda env, policy, seed: right_episode_length(env, policy, seed) + 1)


def test_termination_angle():
    assert "passes" in check_termination_angle(12)
    with pytest.raises(ExerciseFailed, match="guide's mistake"):
        check_termination_angle(15)
    with pytest.raises(ExerciseFailed, match="in radians"):
        check_termination_angle(0.20944)
    with pytest.raises(ExerciseFailed, match="observation bound"):
        check_termination_angle(24)
    with pytest.raises(ExerciseFailed, match="expected 12 degrees, got 10"):
        check_termination_angle(10)
    with pytest.raises(ExerciseFailed, match="expected a number"):
        check_termination_angle("twelve")


def test_policy_check():
    assert "passes" in check_policy(lambda obs: int(obs[2] + 0.5 * obs[3] > 0))
    with pytest.raises(
        ExerciseFailed, match="mean return over 100 episodes is 41.0.*heuristic's is 41.0"
    ):
        check_policy(lambda obs: int(obs[2] > 0))
    with pytest.raises(
        ExerciseFailed, match="it must return an int, 0 \\(left\\) or 1 \\(right\\)"
    ):
        check_policy(lambda obs: "right")
    with pytest.raises(ExerciseFailed, match="must return an int"):
        check_policy(lambda obs: np.float64(1.0))


def test_episode_player_replays_on_change():
    player = EpisodePlayer(
        {"always left": lambda obs: 0, "heuristic": heuristic_policy}, seed=0, max_steps=100
    )
    assert player.policy_dropdown.value == "always left"
    short = player.result.length
    assert player.frame_slider.max == short
    assert "return" in player.info.value and "terminated" in player.info.value
    first_png = player.image.value
    assert first_png[:4] == b"\x89PNG"
    player.frame_slider.value = short
    assert player.image.value != first_png
    player.policy_dropdown.value = "heuristic"
    assert player.result.length > short
    assert player.frame_slider.value == 0 and player.frame_slider.max == player.result.length
    assert "<b>heuristic</b>, seed 0" in player.info.value
    player.seed_box.value = 4
    assert "seed 4" in player.info.value
