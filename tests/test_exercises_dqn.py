"""Tests of the DQN lab's check functions and training widget."""

from collections import deque

import pytest
import torch
from torch import nn

from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn import (
    GUIDE,
    GUIDE_RUN,
    TUNED,
    Episodes,
    GuideEpsilon,
    QNetwork,
    RunConfig,
    Steps,
    dqn_targets,
    train_dqn,
)
from tutorial_lib.errors import ArgumentError
from tutorial_lib.exercises import ExerciseFailed, NotAnswered
from tutorial_lib.exercises.dqn import (
    TARGET_EVERY,
    TrainingWidget,
    check_double_dqn_targets,
    check_dqn_loss,
    check_guide_network,
    check_n_step_transitions,
    check_one_change,
    check_replay_targets,
    check_seed_study,
    check_sync_target,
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
    with pytest.raises(ArgumentError, match="max_episodes belongs to RunConfig"):
        GUIDE.replace(max_episodes=50)


def test_check_one_change_counts_a_period_or_a_schedule_as_one_change():
    """A unit is part of its value: a new period, or a new schedule, is one hyperparameter."""
    message = check_one_change(GUIDE.replace(train_every=Steps(4)))
    assert "train_every: Episodes(n=1) -> Steps(n=4)" in message
    message = check_one_change(GUIDE.replace(target_update_every=Steps(100)))
    assert "target_update_every: None -> Steps(n=100)" in message
    message = check_one_change(GUIDE.replace(epsilon=GuideEpsilon(end=0.05)))
    assert "epsilon: GuideEpsilon(start=1.0, end=0.01, decay=0.995) -> GuideEpsilon(" in message
    with pytest.raises(ExerciseFailed, match=r"got 2: \['train_every', 'target_update_every'\]"):
        check_one_change(GUIDE.replace(train_every=Episodes(2), target_update_every=Steps(10)))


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
    assert cfg == GUIDE.replace(
        lr=0.001, gamma=0.95, activation="relu", target_update_every=TARGET_EVERY
    )
    assert isinstance(TARGET_EVERY, Steps)  # a period in environment steps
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
    # the box shows whether the base has a target network, and unticked there is none
    assert not TrainingWidget().target_network.value
    assert TrainingWidget().config().target_update_every is None
    tuned = TrainingWidget(base=TUNED)
    assert tuned.target_network.value
    tuned.target_network.value = False
    assert tuned.config().target_update_every is None
    with pytest.raises(ValueError, match="base must be a DQNConfig.*got RunConfig"):
        TrainingWidget(base=GUIDE_RUN)


# --- The DQN's moving parts: the reference answers of the lab and the usual mistakes ---


def dqn_loss(network, target_network, batch, gamma):
    with torch.no_grad():
        best_next = target_network(batch.next_obs).max(dim=1).values
        targets = batch.rewards + gamma * best_next * (~batch.terminated)
    q_taken = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
    return ((q_taken - targets) ** 2).mean()


def test_check_dqn_loss_accepts_the_answer_and_the_library_loss():
    assert "Correct" in check_dqn_loss(dqn_loss)

    def library(network, target_network, batch, gamma):
        targets = dqn_targets(batch, target_network, gamma)
        q = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        return nn.functional.mse_loss(q, targets)

    assert "Correct" in check_dqn_loss(library)


def test_check_dqn_loss_names_each_mistake():
    def online_next(network, target_network, batch, gamma):
        return dqn_loss(network, network, batch, gamma)

    def no_terminal(network, target_network, batch, gamma):
        with torch.no_grad():
            targets = batch.rewards + gamma * target_network(batch.next_obs).max(dim=1).values
        q = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        return ((q - targets) ** 2).mean()

    def max_not_taken(network, target_network, batch, gamma):
        targets = dqn_targets(batch, target_network, gamma)
        return ((network(batch.obs).max(dim=1).values - targets) ** 2).mean()

    def summed(network, target_network, batch, gamma):
        return dqn_loss(network, target_network, batch, gamma) * len(batch.rewards)

    def target_with_gradient(network, target_network, batch, gamma):
        best_next = target_network(batch.next_obs).max(dim=1).values  # no torch.no_grad()
        targets = batch.rewards + gamma * best_next * (~batch.terminated)
        q = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        return ((q - targets) ** 2).mean()

    for answer, message in [
        (online_next, "your target uses the online network for the next state"),
        (no_terminal, "terminated transition's target is its reward alone"),
        (max_not_taken, "Q-value of the action taken"),
        (summed, "mean over the batch, not the sum"),
        (target_with_gradient, "the target network received gradients"),
        (lambda *args: dqn_loss(*args).item(), "not loss.item()"),
    ]:
        with pytest.raises(ExerciseFailed, match=message):
            check_dqn_loss(answer)


def sync_target(network, target_network):
    target_network.load_state_dict(network.state_dict())


def test_check_sync_target_accepts_the_answer_and_names_each_mistake():
    assert "Correct" in check_sync_target(sync_target)

    def rebind(network, target_network):
        target_network = network  # noqa: F841 (the mistake under test)

    def backwards(network, target_network):
        network.load_state_dict(target_network.state_dict())

    def shared(network, target_network):
        for mine, theirs in zip(target_network.parameters(), network.parameters(), strict=True):
            mine.data = theirs.data  # the same storage: the target follows every update

    for answer, message in [
        (rebind, "target_network is unchanged: writing target_network = network"),
        (backwards, "you copied the target network into the online network"),
        (shared, "shares its tensors with network"),
    ]:
        with pytest.raises(ExerciseFailed, match=message):
            check_sync_target(answer)


def double_dqn_targets(rewards, next_obs, terminated, gamma, network, target_network):
    with torch.no_grad():
        best = network(next_obs).argmax(dim=1, keepdim=True)
        value = target_network(next_obs).gather(1, best).squeeze(1)
    return rewards + gamma * value * (~terminated)


def test_check_double_dqn_targets_accepts_the_answer_and_names_each_mistake():
    assert "Correct" in check_double_dqn_targets(double_dqn_targets)

    def plain_dqn(rewards, next_obs, terminated, gamma, network, target_network):
        with torch.no_grad():
            return rewards + gamma * target_network(next_obs).max(dim=1).values * (~terminated)

    def swapped(rewards, next_obs, terminated, gamma, network, target_network):
        return double_dqn_targets(rewards, next_obs, terminated, gamma, target_network, network)

    def online_only(rewards, next_obs, terminated, gamma, network, target_network):
        return double_dqn_targets(rewards, next_obs, terminated, gamma, network, network)

    def no_terminal(rewards, next_obs, terminated, gamma, network, target_network):
        none = torch.zeros_like(terminated)
        return double_dqn_targets(rewards, next_obs, none, gamma, network, target_network)

    def with_gradient(rewards, next_obs, terminated, gamma, network, target_network):
        best = network(next_obs).argmax(dim=1, keepdim=True)
        return rewards + gamma * target_network(next_obs).gather(1, best).squeeze(1) * (~terminated)

    for answer, message in [
        (plain_dqn, "target network's own max, which is plain DQN"),
        (swapped, "the roles are swapped"),
        (online_only, "your target uses the online network for the next state's value"),
        (no_terminal, "reward alone"),
        (with_gradient, "carry a gradient"),
        (lambda *args: double_dqn_targets(*args)[:3], r"shape \(64,\).*got shape \(3,\)"),
    ]:
        with pytest.raises(ExerciseFailed, match=message):
            check_double_dqn_targets(answer)


def n_step_transitions(steps, n, gamma):
    waiting, out = deque(), []
    for obs, action, reward, next_obs, terminated, truncated in steps:
        waiting.append((obs, action, reward))
        while waiting and (terminated or len(waiting) == n):
            g = sum(gamma**k * r for k, (_, _, r) in enumerate(waiting))
            first_obs, first_action, _ = waiting.popleft()
            out.append((first_obs, first_action, g, next_obs, terminated))
        if truncated:
            waiting.clear()
    return out


def test_check_n_step_transitions_accepts_the_answer_and_names_each_mistake():
    assert "Correct" in check_n_step_transitions(n_step_transitions)

    def undiscounted(steps, n, gamma):
        return n_step_transitions(steps, n, 1.0)

    def drops_at_the_end(steps, n, gamma):
        return [t for t in n_step_transitions(steps, n, gamma) if not t[4] or n == 1]

    def keeps_at_truncation(steps, n, gamma):
        out = n_step_transitions(steps, n, gamma)
        if steps[-1][5]:  # flush the waiting ones as if the episode had terminated
            tail = n_step_transitions([(*s[:4], s[5], False) for s in steps], n, gamma)
            out += tail[len(out) :]
        return out

    def first_next_obs(steps, n, gamma):
        return [(o, a, g, o + 1, d) for o, a, g, _, d in n_step_transitions(steps, n, gamma)]

    for answer, message in [
        (undiscounted, "are discounted"),
        (drops_at_the_end, "at a real ending"),
        (keeps_at_truncation, "truncation the transitions still waiting are dropped"),
        (first_next_obs, "the next_obs of the step"),
        (lambda steps, n, gamma: [t[:4] for t in n_step_transitions(steps, n, gamma)], "a list of"),
    ]:
        with pytest.raises(ExerciseFailed, match=message):
            check_n_step_transitions(answer)


def test_the_new_checks_say_not_answered_yet_for_a_stub():
    def stub(*args):
        raise NotImplementedError()

    for check in (check_dqn_loss, check_sync_target, check_double_dqn_targets,
                  check_n_step_transitions, check_replay_targets):  # fmt: skip
        with pytest.raises(NotAnswered, match="not answered yet"):
            check(stub)
        with pytest.raises(NotAnswered, match="not answered yet"):
            check(None)
