"""Check functions for the lab notebooks, one module per chapter.

Each check runs the student's answer on concrete cases and raises
:class:`ExerciseFailed` with what was expected and what came back, or returns a
short message saying it passed.
"""


class ExerciseFailed(AssertionError):
    """A lab exercise's answer is wrong; the message says how."""


def passed(name):
    """The message a check returns when an answer is right."""
    message = f"Correct: {name} passes every check."
    print(message)
    return message
