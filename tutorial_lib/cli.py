"""The ``tutorial-lib`` command: train the book's agents, evaluate them, redraw the book's figures.

Not a chapter of the book: a thin layer over the chapters' functions, so that a run does not need
a notebook::

    tutorial-lib train tabular --episodes 600 --out runs/tabular     # Chapter 2
    tutorial-lib train dqn --recipe tuned --out runs/dqn              # Chapter 4
    tutorial-lib train swing --max-steps 90000 --out runs/swing       # Chapter 6
    tutorial-lib evaluate runs/dqn --episodes 100 --gif cartpole.gif
    tutorial-lib figures --chapter 2 --out figures/
    tutorial-lib tune --study demo --trials 8 --workers 2 --seeds 2   # Chapter 7 (needs Optuna)

``train`` shows a progress bar and writes three files into its ``--out`` folder (created if
missing): the agent (``checkpoint.npz`` for a Q-table, ``checkpoint.pt`` for a DQN), the
metrics with one row per finished training episode (``metrics.csv``: ``episode``, ``return``,
``length``, ``epsilon`` at the start of the episode, plus ``alpha`` for the Q-table and
``max_angle_deg`` and ``wall_time_s`` for the swing) and ``learning_curve.png`` (the returns,
their 100-episode running mean and the solved threshold); a folder that already holds a run (any
of these files) is not overwritten unless ``--force`` is given. ``evaluate`` reads such a folder
(or the checkpoint file itself) and can save one greedy episode as an animated GIF. ``figures``
redraws every figure of the book (or of one chapter) with the functions the pages call
(:mod:`tutorial_lib.experiments`) and prints the numbers the pages quote.

``python -m tutorial_lib`` is the same command. Every subcommand has ``--help``. A bad argument
(an unknown recipe, a missing or corrupt checkpoint, a folder that cannot be written, a count
below 1) stops with one line saying what is wrong (exit status 2), never a traceback. The heavy
modules (torch, pymunk) are imported only by the subcommand that needs them, so ``--help``
answers quickly.
"""

import argparse
import csv
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tutorial_lib.experiments import CHAPTERS

PROG = "tutorial-lib"

# The format tag of a tabular checkpoint (.npz); DQN checkpoints carry their own.
TABULAR_FORMAT = "tutorial_lib.qtable/1"
TABULAR_KEYS = ("format", "env_id", "q_table", "low", "high", "bins")

# The files `train` writes into its --out folder.
TABULAR_CHECKPOINT = "checkpoint.npz"
DQN_CHECKPOINT = "checkpoint.pt"
METRICS = "metrics.csv"
LEARNING_CURVE = "learning_curve.png"
RUN_FILES = (TABULAR_CHECKPOINT, DQN_CHECKPOINT, METRICS, LEARNING_CURVE)

# An evaluation GIF keeps at most this many frames (one every few steps), so that a 60 s swing
# episode stays a small file that is written in seconds.
GIF_MAX_FRAMES = 300


class UsageError(Exception):
    """A bad argument found after parsing (e.g. a checkpoint that is not one)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (argparse prints the whole usage first)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


# ---------------------------------------------------------------- argument types


def positive_int(text):
    """An argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def seed_int(text):
    """An argparse type: an integer seed >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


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
    """Draw :func:`tutorial_lib.experiments.common.plot_learning_curve` into the PNG file ``path``."""
    import matplotlib

    matplotlib.use("Agg")  # files only, no window
    import matplotlib.pyplot as plt

    from tutorial_lib.experiments.common import plot_learning_curve

    fig = plot_learning_curve(
        returns, threshold=threshold, window=window, title=title, angles_deg=angles_deg
    )
    try:
        fig.savefig(path, dpi=100)
    finally:
        plt.close(fig)


def earlier_run_files(folder):
    """The files of a ``train`` run (:data:`RUN_FILES`) that ``folder`` already holds."""
    return [name for name in RUN_FILES if (Path(folder) / name).exists()]


def _train_out_dir(args):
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


def _replace_checkpoint(out, name):
    """The path of the checkpoint ``name`` in ``out``, with an earlier run's other checkpoint gone.

    After ``--force`` the folder holds one run: a Q-table run over a DQN run (or the reverse)
    must not leave two checkpoints, which ``evaluate`` would refuse to choose between.
    """
    other = DQN_CHECKPOINT if name == TABULAR_CHECKPOINT else TABULAR_CHECKPOINT
    (out / other).unlink(missing_ok=True)
    return out / name


def _remove_if_empty(folders):
    """Remove the folders (deepest first) a failed command created, while they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def _report_written(out, names):
    print(f"wrote {', '.join(str(out / name) for name in names)}")


# ---------------------------------------------------------------- train tabular (Chapter 2)


def train_tabular(args):
    """Train a Q-table on CartPole; write its checkpoint, metrics and learning curve."""
    import gymnasium as gym

    from tutorial_lib.qtable import (
        CHAN_CONFIG,
        TUNED_CONFIG,
        cartpole_discretizer,
        train_q_learning,
    )

    out = _train_out_dir(args)
    config = {"tuned": TUNED_CONFIG, "chan": CHAN_CONFIG}[args.recipe]
    env = gym.make(args.env)
    try:
        result = train_q_learning(
            env,
            cartpole_discretizer(config.bins),
            config=config,
            episodes=args.episodes,
            seed=args.seed,
            progress=args.progress,
        )
    finally:
        env.close()
    d = result.discretizer
    np.savez(
        _replace_checkpoint(out, TABULAR_CHECKPOINT),
        format=TABULAR_FORMAT,
        env_id=args.env,
        q_table=result.q_table,
        low=d.low,
        high=d.high,
        bins=np.asarray(d.bins),
    )
    n = len(result.returns)
    write_metrics(
        out / METRICS,
        {
            "episode": range(1, n + 1),
            "return": result.returns,
            "length": result.lengths,
            "epsilon": result.epsilons[:n],
            "alpha": result.alphas[:n],
        },
    )
    save_learning_curve(
        out / LEARNING_CURVE,
        result.returns,
        result.reward_threshold,
        f"tabular Q-learning ({args.recipe}) on {args.env}, seed {args.seed}",
    )
    tail = result.returns[-100:]
    solved = f"after {result.solved_episode} episodes" if result.solved else "not solved"
    print(
        f"tabular Q-learning on {args.env}, seed {args.seed}: {n} episodes, "
        f"mean return of the last {len(tail)} {tail.mean():.1f}, {solved}, "
        f"{result.wall_time_s:.1f} s"
    )
    _report_written(out, [TABULAR_CHECKPOINT, METRICS, LEARNING_CURVE])


# ---------------------------------------------------------------- train dqn / swing (Ch. 4, 5)


def _budget(run, args):
    """The recipe's run protocol with the command line's budget and env, checked by RunConfig."""
    changes = {}
    if args.max_steps is not None or args.max_episodes is not None:
        changes.update(max_steps=args.max_steps, max_episodes=args.max_episodes)
    if getattr(args, "env", None):
        changes["env_id"] = args.env
    return run.replace(**changes) if changes else run


def _report(kind, env_id, seed, result):
    tail = np.asarray(result.returns)[-100:]
    mean = f"{tail.mean():.1f}" if len(tail) else "n/a (no episode finished)"
    solved = f"solved at step {result.solved_step}" if result.solved else "not solved"
    stopped = " (stopped by Ctrl-C)" if result.interrupted else ""
    print(
        f"{kind} on {env_id}, seed {seed}: {result.steps} steps, {len(result.returns)} episodes, "
        f"mean return of the last {len(tail)} {mean}, {solved}, "
        f"{result.wall_time_s:.1f} s{stopped}"
    )


def _dqn_columns(result, n):
    """The metrics columns every DQN run has, for its first ``n`` finished episodes."""
    return {
        "episode": range(1, n + 1),
        "return": result.returns[:n],
        "length": result.lengths[:n],
        "epsilon": result.epsilons[:n],  # (it has one more entry if the budget cut an episode)
    }


def train_dqn_command(args):
    """Train a DQN on CartPole (or another discrete-action env); write checkpoint, metrics, plot."""
    import gymnasium as gym

    from tutorial_lib.dqn import GUIDE, GUIDE_RUN, TUNED, TUNED_RUN, save_checkpoint, train_dqn

    config, run = {"tuned": (TUNED, TUNED_RUN), "guide": (GUIDE, GUIDE_RUN)}[args.recipe]
    run = _budget(run, args)
    out = _train_out_dir(args)
    result = train_dqn(run.env_id, config, seed=args.seed, run=run, progress=args.progress)
    save_checkpoint(_replace_checkpoint(out, DQN_CHECKPOINT), result.network, config, run)
    write_metrics(out / METRICS, _dqn_columns(result, len(result.returns)))
    threshold = run.solved_threshold
    if threshold is None:
        threshold = gym.spec(run.env_id).reward_threshold
    save_learning_curve(
        out / LEARNING_CURVE,
        result.returns,
        threshold,
        f"DQN ({args.recipe}) on {run.env_id}, seed {args.seed}",
    )
    _report("DQN", run.env_id, args.seed, result)
    _report_written(out, [DQN_CHECKPOINT, METRICS, LEARNING_CURVE])


def train_swing_command(args):
    """Train the swing's DQN; write its checkpoint, metrics (with the angles) and plot."""
    from tutorial_lib.dqn import save_checkpoint
    from tutorial_lib.swing import SWING, SWING_RUN, train_swing_dqn

    run = _budget(SWING_RUN, args)
    out = _train_out_dir(args)
    training = train_swing_dqn(args.seed, SWING, run, progress=args.progress, reward=args.reward)
    result = training.result
    save_checkpoint(_replace_checkpoint(out, DQN_CHECKPOINT), result.network, SWING, run)
    n = min(len(result.returns), len(training.max_angles_deg))
    columns = _dqn_columns(result, n)
    columns["max_angle_deg"] = training.max_angles_deg[:n]
    columns["wall_time_s"] = training.episode_end_s[:n]
    write_metrics(out / METRICS, columns)
    save_learning_curve(
        out / LEARNING_CURVE,
        result.returns[:n],
        None,  # the swing has no "solved" return
        f"DQN on the swing (reward {args.reward}), seed {args.seed}",
        window=10,  # a swing run has tens of episodes (60 s each), not hundreds
        angles_deg=training.max_angles_deg[:n],
    )
    _report(f"DQN (reward {args.reward})", run.env_id, args.seed, result)
    if n:
        print(f"largest swing angle of a training episode: {training.max_angles_deg.max():.1f} deg")
    _report_written(out, [DQN_CHECKPOINT, METRICS, LEARNING_CURVE])


# ---------------------------------------------------------------- evaluate


def find_checkpoint(path):
    """The checkpoint file ``path`` names: the file itself, or the one in a ``train`` folder.

    Raises:
        UsageError: nothing is there, or the folder holds no checkpoint (or two).
    """
    path = Path(path)
    if path.is_dir():
        found = [path / name for name in (TABULAR_CHECKPOINT, DQN_CHECKPOINT)]
        found = [file for file in found if file.is_file()]
        if not found:
            raise UsageError(
                f"the folder {path} holds no {TABULAR_CHECKPOINT} or {DQN_CHECKPOINT} "
                "(the folders written by `tutorial-lib train --out` do)"
            )
        if len(found) > 1:
            raise UsageError(f"the folder {path} holds two checkpoints: name one of them")
        return found[0]
    if not path.is_file():
        raise UsageError(f"checkpoint {str(path)!r} does not exist")
    return path


def _load(path):
    """``("tabular", arrays)`` or ``("dqn", (network, config, run))`` for a checkpoint file."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if "format" in data.files and str(data["format"]) == TABULAR_FORMAT:
                missing = [key for key in TABULAR_KEYS if key not in data.files]
                if missing:
                    raise UsageError(f"{path} is a Q-table file without {', '.join(missing)}")
                return "tabular", {key: data[key] for key in TABULAR_KEYS}
    except UsageError:
        raise
    except Exception:  # not a readable .npz: try a DQN checkpoint
        pass
    from tutorial_lib.dqn import load_checkpoint

    try:
        return "dqn", load_checkpoint(path)
    except ValueError as error:
        if error.__cause__ is None:
            # torch read the file, but it is no checkpoint of this version (e.g. an older
            # format): the library's message says so, and to train again
            raise UsageError(str(error)) from None
        raise UsageError(
            f"{path} is neither a Q-table (checkpoint.npz from `train tabular`) nor a DQN "
            f"checkpoint (checkpoint.pt from `train dqn` / `train swing`), or it is damaged"
        ) from error


def _check_fits(env_id, obs_dim, n_actions):
    """Raise UsageError unless ``env_id`` has ``obs_dim`` observations and ``n_actions`` actions."""
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        env_obs = env.observation_space.shape
        env_actions = getattr(env.action_space, "n", None)
    finally:
        env.close()
    if env_obs != (obs_dim,) or env_actions != n_actions:
        raise UsageError(
            f"the agent takes {obs_dim} observations and chooses among {n_actions} actions, "
            f"but {env_id} has observations of shape {env_obs} and action space "
            f"{'of ' + str(env_actions) + ' actions' if env_actions else 'that is not discrete'}"
        )


def _check_gif_path(path, created):
    """Raise UsageError unless ``path`` ends in ``.gif`` and its folder can be written."""
    if path.suffix.lower() != ".gif":
        raise UsageError(f"--gif must name a .gif file, got {path}")
    if path.is_dir():
        raise UsageError(f"--gif names a folder, not a file: {path}")
    prepare_out_dir(path.parent, created)


def _make_render_env(env_id):
    """``env_id`` made to render RGB frames without a screen."""
    import gymnasium as gym

    import tutorial_lib
    from tutorial_lib.gym_setup import make_cartpole
    from tutorial_lib.swing import make_swing

    if env_id in ("CartPole-v0", "CartPole-v1"):
        return make_cartpole(env_id.removeprefix("CartPole-"), render_mode="rgb_array")
    if env_id == tutorial_lib.SWING_ENV_ID:
        return make_swing(render_mode="rgb_array")
    return gym.make(env_id, render_mode="rgb_array")


def save_episode_gif(env_id, policy, seed, path):
    """Run one episode of ``policy`` on ``env_id`` from ``reset(seed=seed)``; save it as a GIF.

    One frame every few steps is kept, so that the GIF has about :data:`GIF_MAX_FRAMES`
    frames at most; it plays in real time.

    Returns:
        tuple: ``(episode return, number of frames, largest swing angle in degrees or None)``.
    """
    from tutorial_lib.gym_setup import run_episode, save_gif
    from tutorial_lib.swing import SwingEnv, run_swing_episode

    env = _make_render_env(env_id)
    try:
        max_steps = env.spec.max_episode_steps if env.spec is not None else None
        every = max(1, math.ceil((max_steps or GIF_MAX_FRAMES) / GIF_MAX_FRAMES))
        fps = env.metadata.get("render_fps") or 30
        if isinstance(env.unwrapped, SwingEnv):
            episode = run_swing_episode(
                env, policy, seed=seed, record_frames=True, frame_every=every
            )
            frames, total, angle = episode.frames, episode.total_reward, episode.max_amplitude_deg
        else:
            episode = run_episode(env, policy, seed=seed, record_frames=True)
            frames, total, angle = episode.frames[::every], episode.total_reward, None
    finally:
        env.close()
    save_gif(frames, path, fps=fps / every)
    return total, len(frames), angle


def evaluate_command(args):
    """Greedy returns of a saved agent over fresh episodes (and, on request, a GIF of one)."""
    if args.gif is not None:
        _check_gif_path(args.gif, args.created)
    checkpoint = find_checkpoint(args.checkpoint)
    kind, loaded = _load(checkpoint)
    angles = None
    if kind == "tabular":
        import gymnasium as gym

        from tutorial_lib.qtable import Discretizer, evaluate_greedy, greedy_policy

        env_id = args.env or str(loaded["env_id"])
        q_table = loaded["q_table"]
        discretizer = Discretizer(loaded["low"], loaded["high"], loaded["bins"].tolist())
        if q_table.ndim != 2 or q_table.shape[0] != discretizer.n_states:
            raise UsageError(
                f"{checkpoint}: its Q-table has shape {q_table.shape}, but its discretizer has "
                f"{discretizer.n_states} states"
            )
        _check_fits(env_id, discretizer.n_dims, q_table.shape[1])
        env = gym.make(env_id)
        try:
            returns = evaluate_greedy(
                env, q_table, discretizer, episodes=args.episodes, seed=args.seed
            )
        finally:
            env.close()
        policy = greedy_policy(q_table, discretizer)
    else:
        import tutorial_lib
        from tutorial_lib.dqn import evaluate, greedy_policy
        from tutorial_lib.swing import make_swing, run_swing_episode

        network, _, run = loaded
        env_id = args.env or run.env_id
        if env_id is None:
            raise UsageError("the checkpoint names no environment: pass --env")
        _check_fits(env_id, network.obs_dim, network.n_actions)
        policy = greedy_policy(network)
        if env_id == tutorial_lib.SWING_ENV_ID:
            # The same episodes as dqn.evaluate (reset(seed=seed + i)), with their angles.
            env = make_swing()
            try:
                episodes = [
                    run_swing_episode(env, policy, seed=args.seed + i) for i in range(args.episodes)
                ]
            finally:
                env.close()
            returns = np.array([episode.total_reward for episode in episodes])
            angles = np.array([episode.max_amplitude_deg for episode in episodes])
        else:
            returns = evaluate(network, env_id, args.episodes, args.seed)
    print(
        f"{kind} agent {checkpoint} on {env_id}, {args.episodes} greedy episodes "
        f"from seed {args.seed}: mean return {returns.mean():.1f} "
        f"(std {returns.std():.1f}, min {returns.min():.1f}, max {returns.max():.1f})"
    )
    if angles is not None:
        print(
            f"largest swing angle of an episode: mean {angles.mean():.1f} deg "
            f"(min {angles.min():.1f}, max {angles.max():.1f})"
        )
    if args.gif is not None:
        total, frames, angle = save_episode_gif(env_id, policy, args.seed, args.gif)
        reached = f", largest swing angle {angle:.1f} deg" if angle is not None else ""
        print(
            f"wrote {args.gif}: one greedy episode from seed {args.seed}, return {total:.1f}"
            f"{reached}, {frames} frames"
        )


# ---------------------------------------------------------------- figures


def _files_of(folder, chapter):
    """``{name: modification time}`` of the files of ``chapter`` in ``folder``."""
    return {path.name: path.stat().st_mtime_ns for path in folder.glob(f"ch{chapter}_*")}


def figures_command(args):
    """Redraw the book's figures (all chapters or one) and print the numbers the pages quote."""
    from tutorial_lib.experiments import save_items

    out = prepare_out_dir(args.out, args.created)
    chapters = [args.chapter] if args.chapter is not None else sorted(CHAPTERS)
    budgets = "quick budgets, not the book's numbers" if args.quick else "the book's budgets"
    n_files = n_numbers = 0
    start = time.perf_counter()
    for chapter in chapters:
        print(f"== Chapter {chapter} ({budgets})", flush=True)
        before = _files_of(out, chapter)
        chapter_start = time.perf_counter()
        try:
            numbers = save_items(chapter, out, quick=args.quick, report=print)
        except ModuleNotFoundError as error:
            raise UsageError(f"the figures of chapter {chapter} cannot be made: {error}") from None
        after = _files_of(out, chapter)
        written = sorted(name for name, mtime in after.items() if before.get(name) != mtime)
        n_files += len(written)
        n_numbers += len(numbers)
        print(
            f"chapter {chapter}: {len(written)} files and {len(numbers)} numbers "
            f"in {time.perf_counter() - chapter_start:.1f} s",
            flush=True,
        )
    print(
        f"done: {n_files} files in {out}, {n_numbers} numbers in {out / 'numbers.json'} "
        f"({len(chapters)} chapter{'s' if len(chapters) > 1 else ''}, "
        f"{time.perf_counter() - start:.1f} s)"
    )


def tune_command(args):
    """Search the DQN's hyperparameters with Optuna (Chapter 7); print the best trial."""
    try:
        from tutorial_lib import tune
    except ImportError as error:
        raise UsageError(str(error)) from None

    summary = tune.tune(
        args.study,
        args.trials,
        workers=args.workers,
        seeds=args.seeds,
        storage=args.storage,
        max_steps=args.max_steps,
    )
    counts = ", ".join(f"{n} {state.lower()}" for state, n in sorted(summary.counts().items()))
    print(
        f"study {args.study!r} in {summary.storage}: {len(summary.study.trials)} trials "
        f"({counts}); this run finished {summary.new_trials} in {summary.wall_time_s:.1f} s"
    )
    print(tune.best_summary(summary.study))
    for number in summary.recovered:
        print(f"trial {number} lost its worker: marked failed and queued again", file=sys.stderr)
    for line in summary.lost_workers:
        print(f"{PROG}: {line}; run the same command again to add trials", file=sys.stderr)
    return 1 if summary.lost_workers else 0


# ---------------------------------------------------------------- the parser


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

    def common(sub, default_out):
        sub.add_argument("--seed", type=seed_int, default=0, help="seed of the run (default 0)")
        sub.add_argument(
            "--out",
            type=Path,
            default=Path(default_out),
            metavar="DIR",
            help=f"folder to write the checkpoint, metrics and plot into (default {default_out}); "
            "it must not hold an earlier run, unless --force",
        )
        sub.add_argument(
            "--force",
            action="store_true",
            help="overwrite an earlier run in the --out folder",
        )
        sub.add_argument(
            "--no-progress",
            dest="progress",
            action="store_false",
            help="do not show a progress bar",
        )

    tabular = kinds.add_parser(
        "tabular",
        help="a Q-table on CartPole (Chapter 2)",
        description="Tabular Q-learning on CartPole (Chapter 2).",
    )
    tabular.add_argument(
        "--env",
        default="CartPole-v1",
        choices=["CartPole-v0", "CartPole-v1"],
        help="environment (default CartPole-v1)",
    )
    tabular.add_argument(
        "--recipe",
        default="tuned",
        choices=["tuned", "chan"],
        help="hyperparameters: the book's tuned ones or M. Chan's (default tuned)",
    )
    tabular.add_argument(
        "--episodes",
        type=positive_int,
        default=600,
        help="most training episodes (default 600; stops early when solved)",
    )
    common(tabular, "runs/tabular")
    tabular.set_defaults(run=train_tabular)

    def budget(sub):
        """The DQN trainers' budgets (checked again by RunConfig)."""
        sub.add_argument(
            "--max-steps",
            type=positive_int,
            default=None,
            help="budget in environment steps (default: the recipe's)",
        )
        sub.add_argument(
            "--max-episodes",
            type=positive_int,
            default=None,
            help="budget in episodes (default: the recipe's)",
        )

    dqn = kinds.add_parser(
        "dqn",
        help="a Deep Q-Network on CartPole (Chapter 4)",
        description="Train a DQN (Chapter 4).",
    )
    dqn.add_argument(
        "--recipe",
        default="tuned",
        choices=["tuned", "guide"],
        help="the book's tuned recipe or the 2020 guide's (default tuned)",
    )
    dqn.add_argument(
        "--env",
        default=None,
        help="Gymnasium id with discrete actions (default: the recipe's CartPole)",
    )
    budget(dqn)
    common(dqn, "runs/dqn")
    dqn.set_defaults(run=train_dqn_command)

    swing = kinds.add_parser(
        "swing",
        help="a DQN that pumps the swing (Chapter 6)",
        description=(
            f"Train the swing's DQN (Chapter 6). {METRICS} also holds the largest swing angle "
            "of every episode."
        ),
    )
    swing.add_argument(
        "--reward",
        default="amplitude_gain",
        choices=["amplitude_gain", "apex", "apex_theta2"],
        help="reward of the swing (default amplitude_gain)",
    )
    budget(swing)
    common(swing, "runs/swing")
    swing.set_defaults(run=train_swing_command)

    evaluate = commands.add_parser(
        "evaluate",
        help="greedy returns of a saved agent (and a GIF of one episode)",
        description=(
            "Run a saved agent greedily and print its returns; with --gif, also save one "
            "greedy episode as an animated GIF."
        ),
    )
    evaluate.add_argument(
        "checkpoint",
        type=Path,
        metavar="CHECKPOINT",
        help="a folder written by `train` (or the checkpoint file in it)",
    )
    evaluate.add_argument(
        "--episodes", type=positive_int, default=20, help="number of episodes (default 20)"
    )
    evaluate.add_argument(
        "--seed", type=seed_int, default=0, help="seed of the first episode (default 0)"
    )
    evaluate.add_argument(
        "--env", default=None, help="environment (default: the one the agent was trained on)"
    )
    evaluate.add_argument(
        "--gif",
        type=Path,
        default=None,
        metavar="PATH",
        help=(
            "also save the greedy episode from --seed as an animated GIF "
            f"(about {GIF_MAX_FRAMES} frames at most)"
        ),
    )
    evaluate.set_defaults(run=evaluate_command)

    figures = commands.add_parser(
        "figures",
        help="redraw the book's figures and print the numbers it quotes",
        description=(
            "Run the functions the book's pages call (tutorial_lib.experiments) and save every "
            "figure as chN_<name>.png, every animation as chN_<name>.gif, and the numbers the "
            "pages quote in numbers.json. With the book's budgets some chapters take minutes."
        ),
    )
    figures.add_argument(
        "--chapter",
        type=int,
        choices=sorted(CHAPTERS),
        default=None,
        help="only this chapter (default: all of them)",
    )
    figures.add_argument(
        "--out",
        type=Path,
        default=Path("figures"),
        metavar="DIR",
        help="folder to write into (default figures)",
    )
    figures.add_argument(
        "--quick",
        action="store_true",
        help="tiny budgets (as TUTORIAL_QUICK_BUILD=1), to check that everything runs; "
        "the numbers are not the book's",
    )
    figures.set_defaults(run=figures_command)

    search = commands.add_parser(
        "tune",
        help="search the DQN's hyperparameters with Optuna (needs tutorial_lib[tune])",
        description=(
            "Add --trials trials to the Optuna study --study, run by --workers processes that "
            "share it through its storage. Each trial trains the DQN on CartPole-v1 for --seeds "
            "seeds (200, 201, ...) in turn; its value is the median steps to solve, an unsolved "
            "seed counting as --max-steps. Run again, it continues the study. With a database "
            "--storage, the same command on other machines joins the same study."
        ),
    )
    search.add_argument("--study", required=True, metavar="NAME", help="the study's name")
    search.add_argument(
        "--trials", type=positive_int, default=20, metavar="N", help="trials to add (default 20)"
    )
    search.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        metavar="W",
        help="worker processes, each on one core (default 1)",
    )
    search.add_argument(
        "--seeds", type=positive_int, default=3, metavar="K", help="seeds per trial (default 3)"
    )
    search.add_argument(
        "--storage",
        default=None,
        metavar="URL",
        help="a journal file path, or a database URL such as "
        "postgresql+psycopg://user:password@host/db (default runs/tune/NAME.log)",
    )
    search.add_argument(
        "--max-steps",
        type=positive_int,
        default=30_000,
        metavar="S",
        help="step budget of each seed (default 30000)",
    )
    search.set_defaults(run=tune_command)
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
    import gymnasium  # after parsing, so that --help does not wait for it

    args.created = []  # output folders made by the command, removed again if it fails
    try:
        status = args.run(args) or 0
    except (UsageError, ValueError, OSError, gymnasium.error.Error) as error:
        _remove_if_empty(args.created)
        # The library's errors name the argument and its allowed range: show only that line.
        message = " ".join(str(error).split())  # one line, whatever the message
        parser.exit(2, f"{PROG}: error: {message}\n")
    except KeyboardInterrupt:
        _remove_if_empty(args.created)
        parser.exit(130, f"{PROG}: interrupted\n")
    return status


if __name__ == "__main__":
    sys.exit(main())
