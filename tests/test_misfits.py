"""An agent, a network or an environment given where it does not fit: one clear error, early.

Every public function of the library that takes a network, a Q-table, a checkpoint or an
environment, given one that does not fit, stops before the first step with an
``ArgumentError`` (a ``ValueError``) that names both shapes or says what was expected, never
deep inside torch or pymunk. (Study names that are not names: ``tests/test_tune.py``;
checkpoints that are not checkpoints: ``tests/test_dqn.py``, ``tests/test_qtable.py`` and
``tests/test_cli_evaluate.py``.)
"""

import gymnasium as gym
import numpy as np
import pytest

from tutorial_lib import control, qtable
from tutorial_lib.cli import main
from tutorial_lib.dqn import GUIDE, TUNED, evaluate, greedy_policy, make_network, save_checkpoint
from tutorial_lib.dqn_fixes import start_state_values
from tutorial_lib.errors import ArgumentError
from tutorial_lib.gym_setup import evaluate_policy, make_cartpole, run_episode
from tutorial_lib.planning import model_of
from tutorial_lib.swing import (
    PumpingController,
    action_table,
    evaluate_swing,
    make_swing,
    observation_table,
    run_swing_episode,
)

CARTPOLE_NET = make_network(4, 2, TUNED, seed=0)
SWING_NET = make_network(6, 5, TUNED, seed=0)


class StepCounter(gym.Wrapper):
    """Counts the steps taken, to show an error comes before the first one."""

    steps = 0

    def step(self, action):
        self.steps += 1
        return self.env.step(action)


def test_a_cartpole_network_on_the_swing_names_both_shapes_before_the_first_step():
    expected = (
        r"the network takes observations of size 4 and chooses among 2 actions, but env "
        r"\(tutorial_lib/Swing-v0\) has observations of size 6 and 5 actions"
    )
    with pytest.raises(ArgumentError, match=expected):
        evaluate_swing(greedy_policy(CARTPOLE_NET), 2, 0)
    with pytest.raises(ArgumentError, match=expected):
        evaluate(CARTPOLE_NET, "tutorial_lib/Swing-v0", 2, 0)
    env = StepCounter(make_swing())
    with pytest.raises(ArgumentError, match=expected):
        run_swing_episode(env, greedy_policy(CARTPOLE_NET), seed=0)
    assert env.steps == 0


def test_a_swing_network_on_cartpole_names_both_shapes_before_the_first_step():
    env = StepCounter(make_cartpole("v1"))
    expected = r"takes observations of size 6 and chooses among 5 actions, but env \(CartPole-v1\)"
    with pytest.raises(ArgumentError, match=expected):
        run_episode(env, greedy_policy(SWING_NET), seed=0)
    with pytest.raises(ArgumentError, match=expected):
        evaluate_policy(greedy_policy(SWING_NET), env, episodes=3, seed=0)
    with pytest.raises(ArgumentError, match=expected):
        start_state_values(SWING_NET, env, episodes=3, seed=0, gamma=0.99)
    assert env.steps == 0


def test_a_cartpole_q_table_elsewhere_names_both_shapes():
    discretizer = qtable.cartpole_discretizer()
    table = np.zeros((discretizer.n_states, 2))
    acrobot = gym.make("Acrobot-v1")
    with pytest.raises(ArgumentError, match=r"observations of shape \(4,\).*Acrobot-v1.*\(6,\)"):
        evaluate_policy(qtable.greedy_policy(table, discretizer), acrobot, episodes=2, seed=0)
    with pytest.raises(ArgumentError, match=r"Acrobot-v1"):
        qtable.evaluate_greedy(acrobot, table, discretizer, episodes=2, seed=0)
    # the right environment plays
    assert len(evaluate_policy(qtable.greedy_policy(table, discretizer), gym.make("CartPole-v1"),
                               episodes=2, seed=0)) == 2  # fmt: skip


@pytest.mark.parametrize(
    "call",
    [
        lambda env: PumpingController.for_env(env),
        lambda env: run_swing_episode(env, lambda obs: 4, seed=0),
        lambda env: action_table(env),
        lambda env: observation_table(env),
    ],
)
def test_the_swings_tools_refuse_another_environment(call):
    with pytest.raises(ArgumentError, match=r"env must be a swing .*, got CartPoleEnv"):
        call(make_cartpole("v1"))


def test_a_checkpoint_keeps_the_network_of_its_config(tmp_path):
    """Saving a network with another network's config would write a file that lies."""
    with pytest.raises(ArgumentError, match=r"network is not the network of config"):
        save_checkpoint(tmp_path / "c.pt", make_network(4, 2, GUIDE, seed=0), TUNED)
    assert not (tmp_path / "c.pt").exists()


def test_the_command_evaluates_a_cartpole_dqn_on_the_swing_in_one_line(tmp_path, capsys):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, CARTPOLE_NET, TUNED)
    with pytest.raises(SystemExit) as stopped:
        main(["evaluate", str(path), "--env", "tutorial_lib/Swing-v0", "--episodes", "1"])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "takes observations of size 4" in err and "tutorial_lib/Swing-v0" in err


def test_a_training_result_is_not_a_network():
    from tutorial_lib.dqn import RunConfig, train_dqn

    result = train_dqn("CartPole-v1", TUNED, 0, run=RunConfig(max_episodes=1), progress=False)
    with pytest.raises(ArgumentError, match=r"got TrainResult \(pass its .network\)"):
        evaluate(result, "CartPole-v1", 2, 0)
    assert len(evaluate(result.network, "CartPole-v1", 2, 0)) == 2


@pytest.mark.parametrize(
    "episode", [control.sarsa_episode, control.q_learning_episode, control.expected_sarsa_episode]
)
def test_a_lake_q_table_on_the_cliff_names_both_shapes_before_the_first_step(episode):
    """The tabular chapter's episodes check the table and the spaces before they reset."""
    cliff = StepCounter(gym.make("CliffWalking-v1"))
    rng = np.random.default_rng(0)
    with pytest.raises(ArgumentError, match=r"\(n_states, n_actions\) = \(48, 4\), got \(16, 4\)"):
        episode(cliff, np.zeros((16, 4)), 0.5, 1.0, 0.1, rng)
    with pytest.raises(ArgumentError, match="must be gymnasium.spaces.Discrete for a table"):
        episode(make_cartpole(), np.zeros((48, 4)), 0.5, 1.0, 0.1, rng)
    assert cliff.steps == 0


class NoModel(gym.Env):
    """Discrete states and actions, but no table of p(s', r | s, a)."""

    observation_space = gym.spaces.Discrete(3)
    action_space = gym.spaces.Discrete(2)


def test_planning_without_a_model_says_what_it_needs():
    with pytest.raises(ArgumentError, match="env must expose its model as env.unwrapped.P"):
        model_of(NoModel())
