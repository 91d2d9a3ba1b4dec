"""The errors a user of the library can cause, each with a class of its own.

A function given an argument outside its allowed range raises :class:`ArgumentError`; a file
that is not a checkpoint of the kind asked for (or of another network, or damaged) raises
:class:`CheckpointError`. Both are ``ValueError`` subclasses, so ``except ValueError`` still
catches them. The ``tutorial-lib`` command turns exactly these (and its own usage errors) into
one-line messages; any other exception is a bug of the library and keeps its traceback.
"""


class TutorialLibError(Exception):
    """Base class of the errors a user can cause."""


class ArgumentError(TutorialLibError, ValueError):
    """An argument outside its allowed range; the message names the argument and the range."""


class CheckpointError(TutorialLibError, ValueError):
    """A file that is not a readable checkpoint of the kind asked for; the message says why."""
