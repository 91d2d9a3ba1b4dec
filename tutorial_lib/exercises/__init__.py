"""Check functions for the lab notebooks, one module per chapter.

Each check runs the student's answer on concrete cases and raises
:class:`ExerciseFailed` with what was expected and what came back, or returns a
short message saying it passed. A check given an answer that is still the
lab's stub (``None``, or a function that raises ``NotImplementedError``) raises
:class:`NotAnswered`, which says "not answered yet" and shows no traceback.
"""

import functools


class ExerciseFailed(AssertionError):
    """A lab exercise's answer is wrong; the message says how.

    In a notebook the message is shown alone: the traceback would only point into the
    check's own code, which is not where the mistake is.
    """

    def _render_traceback_(self):
        # IPython (and so Jupyter and nbgrader) shows these lines instead of a traceback.
        return [f"{type(self).__name__}: {self}"]


class NotAnswered(ExerciseFailed):
    """The answer is still the lab's stub."""


def passed(name):
    """The message a check returns when an answer is right."""
    message = f"Correct: {name} passes every check."
    print(message)
    return message


def _not_answered(name):
    return NotAnswered(
        f"{name} is not answered yet: write your answer in the cell above, run it, "
        "then run this check again"
    )


def exercise(name):
    """Decorate a check whose first argument is the student's answer called ``name``.

    An answer of ``None``, or one that raises ``NotImplementedError`` while it is checked,
    is reported as :class:`NotAnswered` instead of as a wrong answer.
    """

    def decorate(check):
        @functools.wraps(check)
        def checked(answer, *args, **kwargs):
            if answer is None:
                raise _not_answered(name)
            try:
                return check(answer, *args, **kwargs)
            except NotImplementedError:
                raise _not_answered(name) from None
            except ExerciseFailed as failure:
                if isinstance(failure.__cause__, NotImplementedError):
                    raise _not_answered(name) from None
                raise

        return checked

    return decorate
