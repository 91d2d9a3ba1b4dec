"""``tutorial-lib train tabular``: a Q-table on CartPole (the chapter *Q-tables*)."""

from tutorial_lib.cli.common import (
    LEARNING_CURVE,
    METRICS,
    TABULAR_CHECKPOINT,
    add_run_options,
    checkpoint_path,
    positive_int,
    report_written,
    save_learning_curve,
    train_out_dir,
    write_metrics,
)

RECIPES = ("tuned", "chan")


def add_parser(kinds):
    """Add ``tabular`` to the agents of ``train``."""
    parser = kinds.add_parser(
        "tabular",
        help="a Q-table on CartPole (chapter 'Q-tables')",
        description="Tabular Q-learning on CartPole (the chapter 'Q-tables').",
    )
    parser.add_argument(
        "--env",
        default="CartPole-v1",
        choices=["CartPole-v0", "CartPole-v1"],
        help="environment (default CartPole-v1)",
    )
    parser.add_argument(
        "--recipe",
        default="tuned",
        choices=RECIPES,
        help="hyperparameters: the book's tuned ones or M. Chan's (default tuned)",
    )
    parser.add_argument(
        "--episodes",
        type=positive_int,
        default=600,
        help="most training episodes (default 600; stops early when solved)",
    )
    add_run_options(parser, "runs/tabular")
    parser.set_defaults(run=run)


def run(args):
    """Train a Q-table on CartPole; write its checkpoint, metrics and learning curve."""
    import gymnasium as gym

    from tutorial_lib.qtable import CHAN_CONFIG, TUNED_CONFIG, save_checkpoint, train_q_learning

    out = train_out_dir(args)
    config = {"tuned": TUNED_CONFIG, "chan": CHAN_CONFIG}[args.recipe]
    env = gym.make(args.env)
    try:
        result = train_q_learning(
            env, config=config, episodes=args.episodes, seed=args.seed, progress=args.progress
        )
    finally:
        env.close()
    path = checkpoint_path(out, TABULAR_CHECKPOINT)
    save_checkpoint(path, result.q_table, result.discretizer, args.env)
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
    report_written(out, [TABULAR_CHECKPOINT, METRICS, LEARNING_CURVE])
