"""The ``tutorial-lib`` command: train the book's agents, evaluate them, redraw the book's figures.

Not a chapter of the book: a thin layer over the library, one small module per subcommand
(:mod:`~tutorial_lib.cli.train_tabular`, :mod:`~tutorial_lib.cli.train_dqn`,
:mod:`~tutorial_lib.cli.train_swing`, :mod:`~tutorial_lib.cli.evaluate`,
:mod:`~tutorial_lib.cli.figures`, :mod:`~tutorial_lib.cli.tune`), so that a run does not
need a notebook::

    tutorial-lib train tabular --episodes 600 --out runs/tabular
    tutorial-lib train dqn --recipe tuned --out runs/dqn
    tutorial-lib train swing --max-steps 90000 --out runs/swing
    tutorial-lib evaluate runs/dqn --episodes 100 --gif cartpole.gif
    tutorial-lib figures --chapter 2 --out figures/
    tutorial-lib tune --study demo --trials 8 --workers 2 --seeds 2   # needs Optuna

``train`` shows a progress bar and writes three files into its ``--out`` folder (created if
missing): the agent (``checkpoint.npz`` for a Q-table, ``checkpoint.pt`` for a DQN, each in
the format of the library module that trained it), the metrics with one row per finished
training episode (``metrics.csv``: ``episode``, ``return``, ``length``, ``epsilon`` at the
start of the episode, plus ``alpha`` for the Q-table and ``max_angle_deg`` and
``wall_time_s`` for the swing) and ``learning_curve.png`` (the returns, their 100-episode
running mean and the solved threshold); a folder that already holds a run (any of these
files) is not overwritten unless ``--force`` is given. ``evaluate`` reads such a folder (or
the checkpoint file itself) and can save one greedy episode as an animated GIF. ``figures``
redraws every figure of the book (or of one chapter) with the functions the pages call
(:mod:`tutorial_lib.experiments`) and prints the numbers the pages quote.

``python -m tutorial_lib`` is the same command. Every subcommand has ``--help``. An error
the user causes (a bad argument, a missing or damaged checkpoint, an agent that does not fit
the environment, a folder that cannot be written, an unknown environment) stops with one line
saying what is wrong (exit status 2): the library raises those as
:class:`~tutorial_lib.errors.TutorialLibError`. Any other exception is a bug and shows its
traceback. The heavy modules (torch, pymunk) are imported only by the subcommand that needs
them, so ``--help`` answers quickly.
"""

import sys

from tutorial_lib.cli import evaluate, figures, train_dqn, train_swing, train_tabular, tune
from tutorial_lib.cli.common import (
    DQN_CHECKPOINT,
    LEARNING_CURVE,
    METRICS,
    PROG,
    TABULAR_CHECKPOINT,
    Parser,
    UsageError,
    remove_if_empty,
)

__all__ = ["PROG", "UsageError", "build_parser", "main"]


def build_parser():
    """The argument parser of ``tutorial-lib`` (with its subcommands)."""
    parser = Parser(
        prog=PROG,
        description=(
            "Train and evaluate the agents of 'Deep Q-Learning from CartPole to the Swing', "
            "and redraw its figures."
        ),
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    train = commands.add_parser(
        "train",
        help="train an agent; write its checkpoint, metrics and learning curve",
        description=(
            "Train one of the book's agents with a progress bar. The --out folder (created if "
            f"missing) receives the agent ({TABULAR_CHECKPOINT} or {DQN_CHECKPOINT}, which "
            f"`evaluate` reads), {METRICS} (one row per training episode) and {LEARNING_CURVE}. "
            "A folder that already holds a run is refused unless --force is given."
        ),
    )
    kinds = train.add_subparsers(dest="kind", required=True, metavar="AGENT")
    for module in (train_tabular, train_dqn, train_swing):
        module.add_parser(kinds)
    for module in (evaluate, figures, tune):
        module.add_parser(commands)
    return parser


def main(argv=None):
    """Run ``tutorial-lib`` with ``argv`` (default ``sys.argv[1:]``).

    Args:
        argv: the arguments, without the program name.

    Returns:
        int: the exit status, 0 on success. Argument errors exit with status 2
        (``SystemExit``) after one line on stderr; Ctrl-C outside training
        exits with status 130.
    """
    parser = build_parser()
    args = parser.parse_args(argv)  # exits with status 2 and a usage line on a bad argument
    from gymnasium import error as gym_error  # after parsing, so that --help does not wait for it

    from tutorial_lib.errors import TutorialLibError

    # What Gymnasium raises for an environment id the user got wrong (any other Gymnasium
    # error, such as stepping an env that needs a reset, is a bug of ours).
    bad_env = (
        gym_error.UnregisteredEnv,
        gym_error.DeprecatedEnv,
        gym_error.DependencyNotInstalled,
        gym_error.MissingArgument,
    )
    args.created = []  # output folders made by the command, removed again if it fails
    try:
        status = args.run(args) or 0
    except (UsageError, TutorialLibError, *bad_env) as error:
        remove_if_empty(args.created)
        # these name what is wrong and what is allowed: show only that, on one line
        message = " ".join(str(error).split())
        parser.exit(2, f"{PROG}: error: {message}\n")
    except KeyboardInterrupt:
        remove_if_empty(args.created)
        parser.exit(130, f"{PROG}: interrupted\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
