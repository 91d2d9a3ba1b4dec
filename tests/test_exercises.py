"""Tests of what every lab check shares (tutorial_lib.exercises): the stub is 'not answered yet'."""

import inspect

import pytest

from tutorial_lib import exercises
from tutorial_lib.exercises import (
    ExerciseFailed,
    NotAnswered,
    bellman,
    dqn,
    dqn_study,
    exercise,
    gym_setup,
    qtable,
    swing,
    tabular,
)

CHECKS = [
    function
    for module in (gym_setup, qtable, bellman, tabular, dqn, dqn_study, swing)
    for name, function in inspect.getmembers(module, inspect.isfunction)
    if name.startswith("check_") and function.__module__ == module.__name__
]


def test_every_lab_check_is_found():
    assert len(CHECKS) == 20


@pytest.mark.parametrize("check", CHECKS, ids=lambda check: check.__name__)
def test_every_check_says_not_answered_yet_for_the_stubs_placeholder(check):
    with pytest.raises(
        NotAnswered, match="is not answered yet: write your answer in the cell above"
    ):
        check(None)


def test_a_stub_raising_not_implemented_is_not_answered_yet_even_when_the_check_wraps_it():
    @exercise("my_answer")
    def wraps_errors(answer):
        try:
            answer()
        except Exception as error:
            raise ExerciseFailed(f"my_answer raised {error!r}") from error

    def stub():
        raise NotImplementedError()

    with pytest.raises(NotAnswered, match="my_answer is not answered yet") as info:
        wraps_errors(stub)
    assert info.value.__cause__ is None  # no chained traceback of the stub

    with pytest.raises(ExerciseFailed, match="raised ValueError") as info:
        wraps_errors(lambda: int("x"))
    assert not isinstance(info.value, NotAnswered)


def test_a_failed_check_shows_its_message_alone_in_a_notebook():
    failure = NotAnswered("x is not answered yet")
    assert failure._render_traceback_() == ["NotAnswered: x is not answered yet"]
    assert isinstance(failure, AssertionError)  # nbgrader and pytest count it as a failure
    assert exercises.passed("x") == "Correct: x passes every check."
