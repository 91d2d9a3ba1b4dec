"""``tutorial-lib train dqn``: a Deep Q-Network (the chapter *The Deep Q-Network*)."""

from tutorial_lib.cli.common import (
    DQN_CHECKPOINT,
    LEARNING_CURVE,
    METRICS,
    add_budget_options,
    add_run_options,
    checkpoint_path,
    dqn_columns,
    report_dqn_run,
    report_written,
    save_learning_curve,
    train_out_dir,
    with_budget,
    write_metrics,
)

RECIPES = ("tuned", "guide")


def add_parser(kinds):
    """Add ``dqn`` to the agents of ``train``."""
    parser = kinds.add_parser(
        "dqn",
        help="a Deep Q-Network on CartPole (chapter 'The Deep Q-Network')",
        description="Train a DQN (the chapter 'The Deep Q-Network').",
    )
    parser.add_argument(
        "--recipe",
        default="tuned",
        choices=RECIPES,
        help="the book's tuned recipe (for another --env, its preset: tutorial_lib.dqn.preset_for) "
        "or the 2020 guide's (default tuned)",
    )
    parser.add_argument(
        "--env",
        default=None,
        help="Gymnasium id with discrete actions (default: the recipe's CartPole)",
    )
    add_budget_options(parser)
    add_run_options(parser, "runs/dqn")
    parser.set_defaults(run=run)


def run(args):
    """Train a DQN on CartPole (or another discrete-action env); write checkpoint, metrics, plot."""
    import gymnasium as gym

    from tutorial_lib.dqn import (
        GUIDE,
        TUNED_RUN,
        preset_for,
        protocol_for,
        save_checkpoint,
        train_dqn,
    )

    # the tuned recipe is the environment's recommended preset (PROMPT on CartPole-v1), trained
    # under the protocol it is measured under (PROMPT_RUN; TUNED_RUN on other environments)
    config = preset_for(args.env or TUNED_RUN.env_id) if args.recipe == "tuned" else GUIDE
    protocol = with_budget(protocol_for(config), args)
    out = train_out_dir(args)
    result = train_dqn(
        protocol.env_id, config, seed=args.seed, run=protocol, progress=args.progress
    )
    save_checkpoint(checkpoint_path(out, DQN_CHECKPOINT), result.network, config, protocol)
    write_metrics(out / METRICS, dqn_columns(result, len(result.returns)))
    save_learning_curve(
        out / LEARNING_CURVE,
        result.returns,
        protocol.threshold(gym.spec(protocol.env_id)),
        f"DQN ({args.recipe}) on {protocol.env_id}, seed {args.seed}",
    )
    report_dqn_run("DQN", protocol.env_id, args.seed, result)
    report_written(out, [DQN_CHECKPOINT, METRICS, LEARNING_CURVE])
