"""The ``tutorial-lib`` command: train the book's agents and evaluate them from a shell.

Not a chapter of the book: a thin layer over the chapters' functions, so that a run does not need
a notebook::

    tutorial-lib train tabular --episodes 600 --out qtable.npz      # Chapter 2
    tutorial-lib train dqn --recipe tuned --out cartpole.pt          # Chapter 4
    tutorial-lib train swing --max-steps 90000 --out swing.pt        # Chapter 5
    tutorial-lib evaluate cartpole.pt --episodes 100

``python -m tutorial_lib`` is the same command. Every subcommand has ``--help``. A bad argument
stops with one line saying what is wrong (exit status 2), never a traceback. The heavy modules
(torch, pymunk) are imported only by the subcommand that needs them, so ``--help`` answers quickly.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

PROG = "tutorial-lib"

# The format tag of a tabular checkpoint (.npz); DQN checkpoints carry their own.
TABULAR_FORMAT = "tutorial_lib.qtable/1"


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


# ---------------------------------------------------------------- train tabular (Chapter 2)


def train_tabular(args):
    """Train a Q-table on CartPole and save it as an ``.npz`` file."""
    import gymnasium as gym

    from tutorial_lib.qtable import (
        CHAN_CONFIG,
        TUNED_CONFIG,
        cartpole_discretizer,
        train_q_learning,
    )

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
        args.out,
        format=TABULAR_FORMAT,
        env_id=args.env,
        q_table=result.q_table,
        low=d.low,
        high=d.high,
        bins=np.asarray(d.bins),
    )
    tail = result.returns[-100:]
    solved = f"after {result.solved_episode} episodes" if result.solved else "not solved"
    print(
        f"tabular Q-learning on {args.env}, seed {args.seed}: {len(result.returns)} episodes, "
        f"mean return of the last {len(tail)} {tail.mean():.1f}, {solved}, "
        f"{result.wall_time_s:.1f} s"
    )
    print(f"saved {args.out}")


# ---------------------------------------------------------------- train dqn / swing (Ch. 4, 5)


def _budget(config, args):
    """The recipe with the command line's budget and environment, checked by DQNConfig."""
    changes = {}
    if args.max_steps is not None or args.max_episodes is not None:
        changes.update(max_steps=args.max_steps, max_episodes=args.max_episodes)
    if getattr(args, "env", None):
        changes["env_id"] = args.env
    return config.replace(**changes) if changes else config


def _report(kind, env_id, seed, result, out):
    tail = np.asarray(result.returns)[-100:]
    mean = f"{tail.mean():.1f}" if len(tail) else "n/a (no episode finished)"
    solved = f"solved at step {result.solved_step}" if result.solved else "not solved"
    stopped = " (stopped by Ctrl-C)" if result.interrupted else ""
    print(
        f"{kind} on {env_id}, seed {seed}: {result.steps} steps, {len(result.returns)} episodes, "
        f"mean return of the last {len(tail)} {mean}, {solved}, "
        f"{result.wall_time_s:.1f} s{stopped}"
    )
    print(f"saved {out}")


def train_dqn_command(args):
    """Train a DQN on CartPole (or another discrete-action env) and save a checkpoint."""
    from tutorial_lib.dqn import GUIDE, TUNED, save_checkpoint, train_dqn

    config = _budget({"tuned": TUNED, "guide": GUIDE}[args.recipe], args)
    result = train_dqn(config.env_id, config, seed=args.seed, progress=args.progress)
    save_checkpoint(args.out, result.network, config)
    _report("DQN", config.env_id, args.seed, result, args.out)


def train_swing_command(args):
    """Train the swing's DQN and save a checkpoint."""
    from tutorial_lib.dqn import save_checkpoint
    from tutorial_lib.swing import SWING, train_swing_dqn

    config = _budget(SWING, args)
    run = train_swing_dqn(args.seed, config, progress=args.progress, reward=args.reward)
    save_checkpoint(args.out, run.result.network, config)
    _report(f"DQN (reward {args.reward})", config.env_id, args.seed, run.result, args.out)
    if len(run.max_angles_deg):
        print(f"largest swing angle of a training episode: {run.max_angles_deg.max():.1f} deg")


# ---------------------------------------------------------------- evaluate


def _load(path):
    """Return ``("tabular", npz)`` or ``("dqn", (network, config))`` for a checkpoint file."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"checkpoint {str(path)!r} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            if "format" in data.files and str(data["format"]) == TABULAR_FORMAT:
                return "tabular", {k: data[k] for k in data.files}
    except ValueError:
        pass  # not an .npz: try a DQN checkpoint
    except OSError:
        pass
    from tutorial_lib.dqn import load_checkpoint

    try:
        return "dqn", load_checkpoint(path)
    except ValueError as error:
        raise UsageError(
            f"{path} is neither a Q-table (.npz from `train tabular`) nor a DQN checkpoint "
            f"(from `train dqn` / `train swing`)"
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


def evaluate_command(args):
    """Greedy returns of a saved agent over fresh episodes."""
    kind, loaded = _load(args.checkpoint)
    if kind == "tabular":
        import gymnasium as gym

        from tutorial_lib.qtable import Discretizer, evaluate_greedy

        env_id = args.env or str(loaded["env_id"])
        discretizer = Discretizer(loaded["low"], loaded["high"], loaded["bins"].tolist())
        _check_fits(env_id, discretizer.n_dims, loaded["q_table"].shape[1])
        env = gym.make(env_id)
        try:
            returns = evaluate_greedy(
                env, loaded["q_table"], discretizer, episodes=args.episodes, seed=args.seed
            )
        finally:
            env.close()
    else:
        from tutorial_lib.dqn import evaluate

        network, config = loaded
        env_id = args.env or config.env_id
        if env_id is None:
            raise UsageError("the checkpoint names no environment: pass --env")
        _check_fits(env_id, network.obs_dim, network.n_actions)
        returns = evaluate(network, env_id, args.episodes, args.seed)
    print(
        f"{kind} agent {args.checkpoint} on {env_id}, {args.episodes} greedy episodes "
        f"from seed {args.seed}: mean return {returns.mean():.1f} "
        f"(std {returns.std():.1f}, min {returns.min():.1f}, max {returns.max():.1f})"
    )


# ---------------------------------------------------------------- the parser


def build_parser():
    """The argument parser of ``tutorial-lib`` (with its subcommands)."""
    parser = Parser(
        prog=PROG,
        description="Train and evaluate the agents of 'Deep Q-Learning from CartPole to the Swing'.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    train = commands.add_parser(
        "train",
        help="train an agent and save it",
        description=("Train one of the book's agents and save it to a file that `evaluate` reads."),
    )
    kinds = train.add_subparsers(dest="kind", required=True, metavar="AGENT")

    def common(sub, default_out):
        sub.add_argument("--seed", type=seed_int, default=0, help="seed of the run (default 0)")
        sub.add_argument(
            "--out",
            type=Path,
            default=Path(default_out),
            help=f"file to save the agent to (default {default_out})",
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
    common(tabular, "qtable.npz")
    tabular.set_defaults(run=train_tabular)

    budget_help = "budget in environment steps (default: the recipe's)"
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
    dqn.add_argument("--max-steps", type=positive_int, default=None, help=budget_help)
    dqn.add_argument(
        "--max-episodes",
        type=positive_int,
        default=None,
        help="budget in episodes (default: the recipe's)",
    )
    common(dqn, "dqn.pt")
    dqn.set_defaults(run=train_dqn_command)

    swing = kinds.add_parser(
        "swing",
        help="a DQN that pumps the swing (Chapter 5)",
        description="Train the swing's DQN (Chapter 5).",
    )
    swing.add_argument(
        "--reward",
        default="amplitude_gain",
        choices=["amplitude_gain", "apex", "apex_theta2"],
        help="reward of the swing (default amplitude_gain)",
    )
    swing.add_argument("--max-steps", type=positive_int, default=None, help=budget_help)
    swing.add_argument(
        "--max-episodes",
        type=positive_int,
        default=None,
        help="budget in episodes (default: the recipe's)",
    )
    common(swing, "swing.pt")
    swing.set_defaults(run=train_swing_command)

    evaluate = commands.add_parser(
        "evaluate",
        help="greedy returns of a saved agent",
        description="Run a saved agent greedily and print its returns.",
    )
    evaluate.add_argument(
        "checkpoint", type=Path, metavar="CHECKPOINT", help="a file written by `train`"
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
    evaluate.set_defaults(run=evaluate_command)
    return parser


def main(argv=None):
    """Run ``tutorial-lib`` with ``argv`` (default ``sys.argv[1:]``).

    Args:
        argv: the arguments, without the program name.

    Returns:
        int: the exit status, 0 on success. Argument errors exit with status 2
        (``SystemExit``) after one line on stderr.
    """
    parser = build_parser()
    args = parser.parse_args(argv)  # exits with status 2 and a usage line on a bad argument
    import gymnasium  # after parsing, so that --help does not wait for it

    try:
        args.run(args)
    except (UsageError, ValueError, FileNotFoundError, gymnasium.error.Error) as error:
        # The library's errors name the argument and its allowed range: show only that line.
        parser.exit(2, f"{PROG}: error: {error}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
