"""Tests of the tabular lab's checks (tutorial_lib.exercises.tabular): each passes the reference
answer and names the usual mistake of a wrong one."""

import numpy as np
import pytest

from tutorial_lib.control import sarsa_target
from tutorial_lib.errors import ArgumentError
from tutorial_lib.exercises import ExerciseFailed
from tutorial_lib.exercises.tabular import (
    check_discounted_returns,
    check_policy_evaluation,
    check_sarsa_target,
    check_value_iteration,
    ending_model,
)
from tutorial_lib.planning import linear_solve_v, policy_evaluation, value_iteration
from tutorial_lib.prediction import discounted_returns


def sweeps(P, policy, gamma, cut=True, use_max=False, weigh=True):
    """A student's policy evaluation (or value iteration, ``use_max``), mistakes on request."""
    v = np.zeros(len(P))
    for _ in range(3000):
        q = np.zeros((len(P), len(P[0])))
        for s in P:
            for a in P[s]:
                for prob, s2, r, done in P[s][a]:
                    q[s, a] += (prob if weigh else 1.0) * (
                        r + (0 if done and cut else gamma * v[s2])
                    )
        v = q.max(axis=1) if use_max else (policy * q).sum(axis=1)
    return v


def test_the_ending_model_by_hand():
    # v(2) = 0, v(1) = 1; state 0: ending gives 1, going on -0.1 + gamma (v(1) + v(0)) / 2.
    v = linear_solve_v(ending_model(), np.full((3, 2), 0.5), 0.9)
    assert v[1] == pytest.approx(1.0) and v[2] == 0.0
    assert v[0] == pytest.approx(0.5 * 1 + 0.5 * (-0.1 + 0.9 * (0.5 * 1 + 0.5 * v[0])))


def test_policy_evaluation_check_passes_the_reference_and_the_library():
    assert "Correct" in check_policy_evaluation(lambda P, pi, g: sweeps(P, pi, g))
    assert "Correct" in check_policy_evaluation(lambda P, pi, g: policy_evaluation(P, pi, g).v)


@pytest.mark.parametrize(
    "mistake, message",
    [
        (dict(cut=False), "bootstrap from 0 where terminated is true"),
        (dict(use_max=True), r"max over the actions \(value iteration\)"),
        (dict(weigh=False), "not weighted by their probabilities"),
    ],
)
def test_policy_evaluation_check_names_the_mistake(mistake, message):
    with pytest.raises(ExerciseFailed, match=message):
        check_policy_evaluation(lambda P, pi, g: sweeps(P, pi, g, **mistake))


def test_policy_evaluation_check_catches_a_missing_gamma_and_a_wrong_shape():
    with pytest.raises(ExerciseFailed, match="gamma is missing"):
        check_policy_evaluation(lambda P, pi, g: sweeps(P, pi, 1.0))
    with pytest.raises(ExerciseFailed, match=r"shape \(3,\), got shape \(3, 1\)"):
        check_policy_evaluation(lambda P, pi, g: sweeps(P, pi, g)[:, None])


def test_value_iteration_check():
    assert "Correct" in check_value_iteration(lambda P, g: value_iteration(P, g).v)
    with pytest.raises(ExerciseFailed, match="bootstrap from 0 where terminated is true"):
        check_value_iteration(lambda P, g: sweeps(P, None, g, cut=False, use_max=True))
    with pytest.raises(ExerciseFailed, match="take the max over actions"):
        check_value_iteration(
            lambda P, g: sweeps(P, np.full((len(P), len(P[0])), 1 / len(P[0])), g)
        )
    with pytest.raises(ExerciseFailed, match="raised KeyError"):
        check_value_iteration(lambda P, g: P[99])


def test_sarsa_target_check():
    assert "Correct" in check_sarsa_target(lambda r, q, a, d, g: sarsa_target(r, q, a, d, g))
    with pytest.raises(ExerciseFailed, match="Q-learning's target: the max"):
        check_sarsa_target(lambda r, q, a, d, g: r if d else r + g * q.max())
    with pytest.raises(ExerciseFailed, match="not cut where terminated is true"):
        check_sarsa_target(lambda r, q, a, d, g: r + g * q[a])
    with pytest.raises(ExerciseFailed, match="gamma is missing"):
        check_sarsa_target(lambda r, q, a, d, g: r if d else r + q[a])


def test_discounted_returns_check():
    assert "Correct" in check_discounted_returns(discounted_returns)

    def forwards(rewards, gamma):
        g, out = 0.0, []
        for r in rewards:
            g = r + gamma * g
            out.append(g)
        return np.array(out)

    with pytest.raises(ExerciseFailed, match="accumulated forwards .* instead of backwards"):
        check_discounted_returns(forwards)
    with pytest.raises(ExerciseFailed, match="reverse order"):
        check_discounted_returns(lambda r, g: discounted_returns(r, g)[::-1])
    with pytest.raises(ExerciseFailed, match="gamma also multiplies the first reward"):
        check_discounted_returns(lambda r, g: g * discounted_returns(r, g))
    with pytest.raises(ExerciseFailed, match="one return per step"):
        check_discounted_returns(lambda r, g: discounted_returns(r, g)[:-1])


def test_the_cliff_explorer_shows_sarsa_keeping_off_the_edge_only_while_it_explores():
    from tutorial_lib.exercises.tabular import CliffExplorer

    explorer = CliffExplorer(epsilon=0.1, n_runs=10, episodes=200)
    exploring = dict(explorer.means)
    assert exploring["sarsa"] > exploring["q_learning"] + 10  # about -28 against -50
    assert "sarsa <b>" in explorer.summary.value
    explorer.epsilon.value = 0.0
    greedy = explorer.run()
    # no exploration: both end on a shortest path, 13 steps of -1 (a run still searching
    # early in the last 100 episodes costs a few steps more)
    assert -15.0 <= greedy["q_learning"] <= -13.0 and -15.0 <= greedy["sarsa"] <= -13.0
    with pytest.raises(ArgumentError, match="epsilon must be"):
        CliffExplorer(epsilon=0.5)
    with pytest.raises(ArgumentError, match="episodes must be an integer >= 100"):
        CliffExplorer(episodes=50)
