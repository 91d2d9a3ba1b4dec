"""Tests of the swing lab's check functions (tutorial_lib.exercises.swing) and its widget."""

import math

import numpy as np
import pytest

from tutorial_lib.exercises import ExerciseFailed, NotAnswered
from tutorial_lib.exercises.swing import (
    CHECK_SEEDS,
    ControllerExplorer,
    check_pumping_controller,
    check_reward_design,
    score_reward,
)
from tutorial_lib.swing import (
    SWING,
    PumpingController,
    evaluate_swing,
    make_swing,
    run_swing_episode,
)


def apex_theta2(obs, action, next_obs):
    apex = (next_obs[1] > 0) != (obs[1] > 0)
    return math.degrees(next_obs[0]) ** 2 if apex else 0.0


class ApexGain:
    def __init__(self):
        self.reset()

    def reset(self):
        self.last = None

    def __call__(self, obs, action, next_obs):
        if (next_obs[1] > 0) == (obs[1] > 0):
            return 0.0
        apex = abs(math.degrees(next_obs[0]))
        gain = 0.0 if self.last is None else apex - self.last
        self.last = apex
        return gain


def test_the_book_controller_passes_the_pumping_check_with_the_books_peak_angles():
    """The check plays the episodes evaluate_swing plays from its first seed."""
    message = check_pumping_controller(PumpingController(), target_deg=35.0)
    assert message.startswith("Correct")
    assert CHECK_SEEDS == (11, 12, 13)
    peaks = evaluate_swing(PumpingController(), len(CHECK_SEEDS), CHECK_SEEDS[0])["peak_rope_deg"]
    assert f"({np.round(peaks, 1).tolist()} deg)" in message


def test_sitting_still_fails_with_the_amplitudes_and_a_hint():
    with pytest.raises(ExerciseFailed) as error:
        check_pumping_controller(lambda obs: 4, target_deg=25.0)
    text = str(error.value)
    assert "expected a largest angle of at least 25.0 deg" in text
    assert "do nothing: 5400" in text and "never moved the torso" in text


def test_invalid_actions_are_reported():
    with pytest.raises(ExerciseFailed, match=r"integers in \[0, 4\].*got 7"):
        check_pumping_controller(lambda obs: 7)


def test_the_first_reward_is_caught_preferring_jiggling():
    scores = score_reward(apex_theta2)
    assert scores["jiggling the torso"] > 2 * scores["pumping"]
    with pytest.raises(ExerciseFailed, match="expected pumping to score highest, got 'jiggling"):
        check_reward_design(apex_theta2)


def test_an_apex_gain_reward_passes_a_far_sighted_agent_and_state_is_reset_per_behaviour():
    reward = ApexGain()
    scores = score_reward(reward, gamma=0.995)
    assert max(scores, key=scores.get) == "pumping"
    assert score_reward(reward, gamma=0.995) == scores  # reset() makes the scores repeatable
    assert check_reward_design(ApexGain(), gamma=0.995).startswith("Correct")


def test_the_default_discount_is_the_swing_dqns_and_games_the_rope_apex_gain():
    # The chapter's 0.98 looks about 50 steps ahead: from the rope angle alone, the torso's
    # kicks pay before pumping does (the chapter's reward uses the centre of mass instead).
    assert SWING.gamma == 0.98
    scores = score_reward(ApexGain())
    assert scores == score_reward(ApexGain(), gamma=0.98)
    assert max(scores, key=scores.get) == "jiggling the torso"
    with pytest.raises(ExerciseFailed, match="got 'jiggling the torso'"):
        check_reward_design(ApexGain())


def test_an_unanswered_stub_is_not_answered_yet():
    def stub(*args):
        raise NotImplementedError()

    for check in (check_reward_design, check_pumping_controller):
        with pytest.raises(NotAnswered, match="not answered yet"):
            check(stub)
        with pytest.raises(NotAnswered, match="not answered yet"):
            check(None)


def test_non_finite_rewards_are_reported():
    with pytest.raises(ExerciseFailed, match="finite"):
        check_reward_design(lambda obs, action, next_obs: math.nan)


def test_controller_explorer_controls_drive_the_run():
    explorer = ControllerExplorer(seed=0)
    first = explorer.episode.max_amplitude_deg
    expected = run_swing_episode(make_swing(), PumpingController.for_env(make_swing()), seed=0)
    assert first == pytest.approx(expected.max_amplitude_deg)
    assert f"{first:.1f} deg" in explorer.label.value
    explorer.phase.value = 180  # half a period late: pumps against the swing
    explorer.amplitude.value = 0.5
    explorer.run_button.click()
    assert explorer.episode.max_amplitude_deg < 10.0 < first
    assert "phase 180 deg, amplitude 0.50" in explorer.label.value
