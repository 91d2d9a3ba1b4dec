"""``tutorial-lib train swing``: a DQN that pumps the swing (the chapter *The pymunk swing*)."""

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


def add_parser(kinds):
    """Add ``swing`` to the agents of ``train``."""
    parser = kinds.add_parser(
        "swing",
        help="a DQN that pumps the swing (chapter 'The pymunk swing')",
        description=(
            f"Train the swing's DQN (the chapter 'The pymunk swing'). {METRICS} also holds "
            "the largest swing angle of every episode."
        ),
    )
    parser.add_argument(
        "--preset",
        default="SWING",
        choices=["SWING", "SWING_TUNED"],
        help="the recipe: SWING, on 20 s training episodes (default), or SWING_TUNED, the "
        "swing search's best, on 60 s episodes (about three times the training time)",
    )
    parser.add_argument(
        "--reward",
        default="amplitude_gain",
        choices=["amplitude_gain", "apex", "apex_theta2"],
        help="reward of the swing (default amplitude_gain)",
    )
    add_budget_options(parser)
    add_run_options(parser, "runs/swing")
    parser.set_defaults(run=run)


def run(args):
    """Train the swing's DQN; write its checkpoint, metrics (with the angles) and plot."""
    from tutorial_lib import swing
    from tutorial_lib.dqn import save_checkpoint

    config, episode_steps = swing.SWING_RECIPES[args.preset]
    protocol = with_budget(swing.SWING_RUN, args)
    out = train_out_dir(args)
    training = swing.train_swing_dqn(
        args.seed, config, protocol, progress=args.progress, reward=args.reward,
        episode_steps=episode_steps,
    )  # fmt: skip
    result = training.result
    save_checkpoint(checkpoint_path(out, DQN_CHECKPOINT), result.network, config, protocol)
    n = min(len(result.returns), len(training.max_angles_deg))
    columns = dqn_columns(result, n)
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
    report_dqn_run(f"DQN (reward {args.reward})", protocol.env_id, args.seed, result)
    if n:
        print(f"largest swing angle of a training episode: {training.max_angles_deg.max():.1f} deg")
    report_written(out, [DQN_CHECKPOINT, METRICS, LEARNING_CURVE])
