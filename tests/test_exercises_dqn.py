"""Tests of the Chapter 4 lab's check functions and training widget."""

import pytest
import torch
from torch import nn

from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn import GUIDE, GUIDE_RUN, QNetwork, RunConfig, train_dqn
from tutorial_lib.exercises import ExerciseFailed
from tutorial_lib.exercises.dqn import (
    TrainingWidget,
    check_guide_network,
    check_one_change,
    check_replay_targets,
    check_seed_study,
)

pytestmark = pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date")


def test_check_replay_targets_accepts_a_right_answer():
    def right(rewards, next_q, terminated, gamma):
        return rewards + gamma * next_q.max(dim=1).values * (~terminated)

    assert "Correct" in check_replay_targets(right)
    assert "Correct" in check_replay_targets(bellman_target)


def test_check_replay_targets_explains_a_forgotten_terminal():
    def no_terminal(rewards, next_q, terminated, gamma):
        return rewards + gamma * next_q.max(dim=1).values

    with pytest.raises(
        ExerciseFailed, match=r"transition 1 .*expected 1.0000, got 2.8000.*reward alone"
    ):
        check_replay_targets(no_terminal)


def test_check_replay_targets_explains_mean_instead_of_max_and_bad_shape():
    def mean_q(rewards, next_q, terminated, gamma):
        return rewards + gamma * next_q.mean(dim=1) * (~terminated)

    with pytest.raises(ExerciseFailed, match=r"expected 3.7000, got 2.8000.*largest next Q"):
        check_replay_targets(mean_q)
    with pytest.raises(ExerciseFailed, match=r"shape \(3,\).*got shape \(3, 2\)"):
        check_replay_targets(lambda r, q, t, g: q)


def test_check_guide_network():
    assert "Correct" in check_guide_network(QNetwork(4, 2))
    hand_made = nn.Sequential(
        nn.Linear(4, 24), nn.Tanh(), nn.Linear(24, 48), nn.Tanh(), nn.Linear(48, 2)
    )
    assert "Correct" in check_guide_network(hand_made)
    with pytest.raises(
        ExerciseFailed, match=r"\(4, 24\), \(24, 48\), \(48, 2\).*got \[\(4, 24\), \(24, 2\)\]"
    ):
        check_guide_network(QNetwork(4, 2, hidden=(24,)))
    with pytest.raises(ExerciseFailed, match=r"got activations \['ReLU', 'ReLU'\]"):
        check_guide_network(QNetwork(4, 2, activation="relu"))
    relu_out = nn.Sequential(
        nn.Linear(4, 24), nn.Tanh(), nn.Linear(24, 48), nn.Tanh(), nn.Linear(48, 2), nn.ReLU()
    )
    with pytest.raises(ExerciseFailed, match="nothing after the output"):
        check_guide_network(relu_out)
    with pytest.raises(ExerciseFailed, match="torch.nn.Module"):
        check_guide_network("4-24-48-2")


def test_check_one_change():
    assert "gamma: 1.0 -> 0.99" in check_one_change(GUIDE.replace(gamma=0.99))
    with pytest.raises(ExerciseFailed, match=r"got 2: \['lr', 'gamma'\]"):
        check_one_change(GUIDE.replace(lr=0.001, gamma=0.99))
    with pytest.raises(ExerciseFailed, match="got 0"):
        check_one_change(GUIDE)
    with pytest.raises(ExerciseFailed, match="DQNConfig"):
        check_one_change({"gamma": 0.9})
    # The budget is no hyperparameter: it is the run's, and the message says where it goes.
    with pytest.raises(ExerciseFailed, match=r"got a RunConfig: the budget goes in the RunConfig"):
        check_one_change(GUIDE_RUN.replace(max_episodes=50))
    with pytest.raises(ValueError, match="max_episodes belongs to RunConfig"):
        GUIDE.replace(max_episodes=50)


def test_check_seed_study():
    short = GUIDE_RUN.replace(max_episodes=5)
    base = [train_dqn("CartPole-v0", GUIDE, seed=s, run=short, progress=False) for s in range(3)]
    changed = [
        train_dqn("CartPole-v0", GUIDE.replace(gamma=0.9), seed=s, run=short, progress=False)
        for s in range(3)
    ]
    message = check_seed_study(base, changed)
    assert "over 3 seeds" in message and "baseline" in message
    with pytest.raises(ExerciseFailed, match="at least 3 seeds"):
        check_seed_study(base[:2], changed[:2])
    with pytest.raises(ExerciseFailed, match="same seeds"):
        check_seed_study(base, [changed[0], changed[1], changed[1]])
    with pytest.raises(ExerciseFailed, match="list of TrainResult"):
        check_seed_study(base, [1, 2, 3])


def test_training_widget_trains_with_its_controls_and_draws_the_curve():
    widget = TrainingWidget(env_id="CartPole-v0", update_every=5)
    widget.lr.value = 0.001
    widget.gamma.value = 0.95
    widget.activation.value = "relu"
    widget.target_network.value = True
    widget.episodes.value = 20
    widget.seed.value = 3
    cfg = widget.config()
    assert cfg == GUIDE.replace(lr=0.001, gamma=0.95, activation="relu", target_update_every=10)
    # the budget and the environment are the run's
    run = widget.run_config()
    assert run == RunConfig(env_id="CartPole-v0", max_episodes=20)
    result = widget.run()
    assert len(result.returns) == 20 and result.seed == 3
    assert result.config == cfg and result.run == run
    # the curve drawn is the running mean of what was trained
    episodes, means = zip(*widget.curve_points, strict=True)
    assert list(episodes) == list(range(20))
    assert means[-1] == pytest.approx(result.running_mean()[-1])
    assert widget.status.value.startswith("done: 20 episodes") and not widget.button.disabled
    # the same settings give the same run
    direct = train_dqn("CartPole-v0", cfg, seed=3, run=run, progress=False)
    assert (direct.returns == result.returns).all()
    torch.testing.assert_close(direct.network.layers[0].weight, result.network.layers[0].weight)


def test_training_widget_wants_hyperparameters_as_its_base():
    assert TrainingWidget(base=GUIDE.replace(lr=0.001)).config().lr == 0.001
    with pytest.raises(ValueError, match="base must be a DQNConfig.*got RunConfig"):
        TrainingWidget(base=GUIDE_RUN)
