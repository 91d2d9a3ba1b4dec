"""Check functions for the lab notebooks, one module per chapter.

Each check runs the student's answer on concrete cases and raises
:class:`ExerciseFailed` with what was expected and what came back, or returns a
short message saying it passed. A check given an answer that is still the
lab's stub (``None``, or a function that raises ``NotImplementedError``) raises
:class:`NotAnswered`, which says "not answered yet" and shows no traceback.
"""

import functools
import io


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


def figure_image(figure):
    """``figure`` (a matplotlib ``Figure``) as an ``IPython.display.Image`` of its PNG.

    The explorers draw into an ``ipywidgets.Output`` and display this: a PNG shows as an
    image in JupyterLab, in Jupyter Notebook 7 and in the built book alike, whatever the
    user imported or chose as matplotlib's backend. Displaying the ``Figure`` itself
    relies on IPython's figure formatter, which only importing pyplot registers; without
    it the output is the text ``<Figure size 600x300 with 1 Axes>``.
    """
    from IPython.display import Image

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", bbox_inches="tight")
    return Image(data=buffer.getvalue(), format="png")


class LabWidget:
    """What the labs' widgets share: a widget shows as its ``widget`` (an ipywidgets box), and
    draws its figures as PNG images in its ``output`` (an ``ipywidgets.Output``; see
    :func:`figure_image`)."""

    def show_figure(self, figure):
        """Replace what ``self.output`` shows with ``figure``, as an image."""
        from IPython.display import display

        self.output.clear_output(wait=True)
        with self.output:
            display(figure_image(figure))

    def _ipython_display_(self):
        from IPython.display import display

        display(self.widget)


class Passed(str):
    """The message a check returns when an answer is right. The check has printed it, so a
    notebook does not show it a second time as the cell's value."""

    def _ipython_display_(self):
        pass  # IPython calls this instead of showing the repr: the print was enough


def passed(name):
    """The message a check returns when an answer is right (printed as well)."""
    message = Passed(f"Correct: {name} passes every check.")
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
