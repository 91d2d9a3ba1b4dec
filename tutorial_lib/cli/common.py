"""What the ``tutorial-lib`` subcommands share: argument types, the output folder, the files.

A ``train`` run writes three files into its ``--out`` folder: the agent's checkpoint
(:data:`TABULAR_CHECKPOINT` or :data:`DQN_CHECKPOINT`, in the format of the library module
that trained it), :data:`METRICS` and :data:`LEARNING_CURVE`.
"""

import argparse
import csv
import tempfile
from pathlib import Path

import numpy as np

PROG = "tutorial-lib"

# The files `train` writes into its --out folder.
TABULAR_CHECKPOINT = "checkpoint.npz"
DQN_CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
LEARNING_CURVE = "learning_curve.png"
RUN_FILES = (TABULAR_CHECKPOINT, DQN_CHECKPOINT, METRICS, LEARNING_CURVE)


class UsageError(Exception):
    """A bad use of the command found after parsing (e.g. a folder that cannot be written)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (argparse prints the whole usage first)."""

    def error(self, message):
        self.exit(2, f"{PROG}: error: {message} (see {self.prog} --help)\n")


# ---------------------------------------------------------------- argument types


def positive_int(text):
    """An argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def seed_int(text):
    """An argparse type: an integer seed >= 0."""
    return _int_at_least(text, 0)


def _int_at_least(text, minimum):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer >= {minimum}, got {text!r}"
        ) from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {value}")
    return value


def add_run_options(parser, default_out):
    """The options every ``train`` agent has: ``--seed``, ``--out``, ``--force``, ``--no-progress``."""
    parser.add_argument("--seed", type=seed_int, default=0, help="seed of the run (default 0)")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(default_out),
        metavar="DIR",
        help=f"folder to write the checkpoint, metrics and plot into (default {default_out}); "
        "it must not hold an earlier run, unless --force",
    )
    parser.add_argument(
        "--force", action="store_true", help="overwrite an earlier run in the --out folder"
    )
    parser.add_argument(
        "--no-progress", dest="progress", action="store_false", help="do not show a progress bar"
    )


def add_budget_options(parser):
    """The DQN trainers' budgets (checked again by ``RunConfig``)."""
    parser.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        help="budget in environment steps (default: the recipe's)",
    )
    parser.add_argument(
        "--max-episodes",
        type=positive_int,
        default=None,
        help="budget in episodes (default: the recipe's)",
    )


def with_budget(run, args):
    """The recipe's run protocol with the command line's budget and env, checked by RunConfig."""
    changes = {}
    if args.max_steps is not None or args.max_episodes is not None:
        changes.update(max_steps=args.max_steps, max_episodes=args.max_episodes)
    if getattr(args, "env", None):
        changes["env_id"] = args.env
    return run.replace(**changes) if changes else run


# ---------------------------------------------------------------- output files


def prepare_out_dir(path, created=None):
    """Create the folder ``path`` if needed and check that a file can be written in it.

    Checked before any training starts, so a long run never ends in a folder it cannot write.

    Args:
        path: the folder.
        created: if given, a list to which the folders made here are added (deepest first),
            so that they can be removed again if the command fails.

    Raises:
        UsageError: ``path`` is a file, or the folder cannot be created or written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"the output folder {path} is a file, not a folder")
    new = [folder for folder in (path, *path.parents) if not folder.exists()]
    try:
        path.mkdir(parents=True, exist_ok=True)
        if created is not None:
            created.extend(new)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        reason = error.strerror or str(error)
        raise UsageError(f"cannot write into the output folder {path}: {reason}") from None
    return path


def earlier_run_files(folder):
    """The files of a ``train`` run (:data:`RUN_FILES`) that ``folder`` already holds."""
    return [name for name in RUN_FILES if (Path(folder) / name).exists()]


def train_out_dir(args):
    """The ``--out`` folder, checked before training; it may hold an earlier run only with --force.

    Raises:
        UsageError: ``--out`` names a file, holds an earlier run (without ``--force``), or
            cannot be written.
    """
    if args.out.suffix in (".npz", ".pt"):
        raise UsageError(
            f"--out names a folder (it receives the checkpoint, {METRICS} and {LEARNING_CURVE}), "
            f"not a file: got {args.out}"
        )
    earlier = earlier_run_files(args.out)
    if earlier and not args.force:
        raise UsageError(
            f"the output folder {args.out} already holds an earlier run ({', '.join(earlier)}): "
            "pass --force to overwrite it, or choose another --out"
        )
    return prepare_out_dir(args.out, args.created)


def checkpoint_path(out, name):
    """The path of the checkpoint ``name`` in ``out``, with an earlier run's other checkpoint gone.

    After ``--force`` the folder holds one run: a Q-table run over a DQN run (or the reverse)
    must not leave two checkpoints, which ``evaluate`` would refuse to choose between.
    """
    other = DQN_CHECKPOINT if name == TABULAR_CHECKPOINT else TABULAR_CHECKPOINT
    (out / other).unlink(missing_ok=True)
    return out / name


def remove_if_empty(folders):
    """Remove the folders (deepest first) a failed command created, while they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def report_written(out, names):
    print(f"wrote {', '.join(str(out / name) for name in names)}")


def write_metrics(path, columns):
    """Write ``columns`` (a dict: column name -> one value per episode) as a CSV file.

    Raises:
        ValueError: if the columns do not all have the same length.
    """
    lengths = {name: len(values) for name, values in columns.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"metrics columns must have one value per episode, got lengths {lengths}")
    with open(path, "w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(list(columns))
        for row in zip(*columns.values(), strict=True):
            writer.writerow([_csv_value(value) for value in row])


def _csv_value(value):
    if isinstance(value, (int, np.integer)):
        return int(value)
    return format(float(value), ".10g")


def save_learning_curve(path, returns, threshold, title, window=100, angles_deg=None):
    """Draw :func:`tutorial_lib.experiments.plots.plot_learning_curve` into the PNG file ``path``."""
    import matplotlib

    matplotlib.use("Agg")  # files only, no window
    import matplotlib.pyplot as plt

    from tutorial_lib.experiments.plots import plot_learning_curve

    fig = plot_learning_curve(
        returns, threshold=threshold, window=window, title=title, angles_deg=angles_deg
    )
    try:
        fig.savefig(path, dpi=100)
    finally:
        plt.close(fig)


def report_dqn_run(kind, env_id, seed, result):
    """The one-line summary of a DQN run (``train dqn``, ``train swing``)."""
    tail = np.asarray(result.returns)[-100:]
    mean = f"{tail.mean():.1f}" if len(tail) else "n/a (no episode finished)"
    solved = f"solved at step {result.solved_step}" if result.solved else "not solved"
    # which network the checkpoint holds: the one as training stopped
    stopped = {
        "interrupted": " (stopped by Ctrl-C)",
        "solved": " (stopped at the solve: the network saved is the solved one)",
        "callback": " (stopped early)",
    }.get(result.stopped_by, "")
    print(
        f"{kind} on {env_id}, seed {seed}: {result.steps} steps, {len(result.returns)} episodes, "
        f"mean return of the last {len(tail)} {mean}, {solved}, "
        f"{result.wall_time_s:.1f} s{stopped}"
    )


def dqn_columns(result, n):
    """The metrics columns every DQN run has, for its first ``n`` finished episodes."""
    return {
        "episode": range(1, n + 1),
        "return": result.returns[:n],
        "length": result.lengths[:n],
        "epsilon": result.epsilons[:n],  # (it has one more entry if the budget cut an episode)
    }
