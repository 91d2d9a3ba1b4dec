"""``quiz`` and ``choice``: multiple-choice questions that work on the static page.

A chapter's "Check yourself" section asks its questions with these two directives::

    ````{quiz} Which target does Q-learning use after a non-terminal step?
    ```{choice} $R_{t+1} + \\gamma \\max_a Q(S_{t+1}, a)$
    :correct:

    Right: Q-learning bootstraps from the best action in the next state.
    ```

    ```{choice} $R_{t+1} + \\gamma Q(S_{t+1}, A_{t+1})$
    Not quite: that is SARSA's target.
    ```
    ````

The question is the quiz's argument; each choice's argument is its answer and its body says why
the answer is right or wrong. The page shows the choices in an order shuffled by the question's
text (the same order in every build), so the right answer is not always where it was written. A quiz needs at least two choices, exactly one of them marked
``:correct:``, and every choice needs its explanation: anything else stops the build with the
question's text in the message.

In HTML a choice is a button. A small script (``quiz_static/quiz.js``, no library, nothing
fetched) marks the clicked choice right or wrong, shows its explanation and says "Correct." or
"Not quite: try another answer." under the question. Other builders (LaTeX) print the choices and
their explanations as plain blocks.

The extension also ships ``solution_links.js`` for the exercises' solutions (sphinx-exercise in
sphinx-togglebutton's dropdowns): a click on the link to the exercise in a solution's title
follows the link instead of reaching the dropdown's handler, which throws on it.
"""

import random
import shutil
import zlib
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util.docutils import SphinxDirective

STATIC = Path(__file__).parent / "quiz_static"
FILES = ("quiz.js", "quiz.css", "solution_links.js")


class quiz(nodes.container):  # noqa: N801 (docutils names nodes in lower case)
    """One question with its choices."""


class quiz_choice(nodes.container):  # noqa: N801
    """One answer of a question; ``node["correct"]`` says whether it is the right one."""


class quiz_feedback(nodes.container):  # noqa: N801
    """Why a choice is right or wrong; hidden until the choice is clicked."""


class QuizDirective(SphinxDirective):
    required_arguments = 1
    final_argument_whitespace = True
    has_content = True

    def run(self):
        question = self.arguments[0]
        node = quiz(classes=["quiz"])
        self.set_source_info(node)
        text, messages = self.state.inline_text(question, self.lineno)
        node += nodes.paragraph("", "", *text, classes=["quiz-question"])
        node += messages
        self.state.nested_parse(self.content, self.content_offset, node)
        choices = list(node.findall(quiz_choice))
        right = [choice for choice in choices if choice["correct"]]
        if len(choices) < 2 or len(right) != 1:
            raise self.error(
                f"quiz {question!r} has {len(choices)} choices, {len(right)} of them marked "
                ":correct:; a quiz needs at least 2 choices and exactly 1 correct one"
            )
        shuffle_choices(node, question)
        node += nodes.paragraph("", "", classes=["quiz-verdict"])
        return [node]


def shuffle_choices(node, question):
    """Reorder ``node``'s choices by a shuffle seeded with ``question`` (stable across builds)."""
    places = [i for i, child in enumerate(node.children) if isinstance(child, quiz_choice)]
    choices = [node.children[i] for i in places]
    random.Random(zlib.crc32(question.encode())).shuffle(choices)
    for i, choice in zip(places, choices, strict=True):
        node.children[i] = choice


class ChoiceDirective(SphinxDirective):
    required_arguments = 1
    final_argument_whitespace = True
    has_content = True
    option_spec = {"correct": directives.flag}

    def run(self):
        answer = self.arguments[0]
        if not self.content:
            raise self.error(f"choice {answer!r} needs a body that says why it is right or wrong")
        node = quiz_choice(classes=["quiz-choice"], correct="correct" in self.options)
        self.set_source_info(node)
        text, messages = self.state.inline_text(answer, self.lineno)
        node += nodes.paragraph("", "", *text, classes=["quiz-answer"])
        node += messages
        feedback = quiz_feedback(classes=["quiz-feedback"])
        self.state.nested_parse(self.content, self.content_offset, feedback)
        node += feedback
        return [node]


def _visit_quiz(self, node):
    self.body.append(self.starttag(node, "div", role="group"))


def _visit_choice(self, node):
    attributes = {"role": "button", "tabindex": "0", "data-correct": str(node["correct"]).lower()}
    self.body.append(self.starttag(node, "div", **attributes))


def _visit_feedback(self, node):
    self.body.append(self.starttag(node, "div", hidden="hidden"))


def _depart_div(self, node):
    self.body.append("</div>\n")


def _copy_static(app, exception):
    if exception is None and app.builder.format == "html":
        target = Path(app.outdir) / "_static"
        target.mkdir(parents=True, exist_ok=True)
        for name in FILES:
            shutil.copy(STATIC / name, target / name)


def setup(app):
    # Other builders fall back to their container visitors (the nodes subclass nodes.container).
    app.add_node(quiz, html=(_visit_quiz, _depart_div))
    app.add_node(quiz_choice, html=(_visit_choice, _depart_div))
    app.add_node(quiz_feedback, html=(_visit_feedback, _depart_div))
    app.add_directive("quiz", QuizDirective)
    app.add_directive("choice", ChoiceDirective)
    app.add_js_file("quiz.js")
    app.add_js_file("solution_links.js")
    app.add_css_file("quiz.css")
    app.connect("build-finished", _copy_static)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
