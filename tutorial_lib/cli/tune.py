"""``tutorial-lib tune``: search the DQN's hyperparameters with Optuna (the chapter *Tuning the DQN*)."""

import sys

from tutorial_lib.cli.common import PROG, UsageError, positive_int


def add_parser(commands):
    """Add ``tune`` to the subcommands."""
    parser = commands.add_parser(
        "tune",
        help="search the DQN's hyperparameters with Optuna (needs tutorial_lib[tune])",
        description=(
            "Add --trials trials to the Optuna study --study, run by --workers processes that "
            "share it through its storage. Each trial trains the DQN on CartPole-v1 for --seeds "
            "seeds (200, 201, ...) in turn; its value is the median steps to solve (--design "
            "reliable: a wider space, the 75th percentile, successive halving over seeds), an "
            "unsolved seed counting as --max-steps. --design swing searches the swing's DQN "
            "instead: each seed trains on the swing, and the value is the lower quartile of the "
            "seeds' centre-of-mass amplitudes, maximised. --design fast keeps reliable's space "
            "and halving but scores each seed in seconds to its first solve, if the network it "
            "ends a fixed budget with is still solved. Run again, it continues the study. With a database "
            "--storage, the same command on other machines joins the same study. Ctrl-C, or "
            "kill PID (SIGTERM) for a search started in the background, which ignores Ctrl-C, "
            "stops every worker: their running trials are marked failed, and the study keeps "
            "every trial that finished."
        ),
    )
    parser.add_argument("--study", required=True, metavar="NAME", help="the study's name")
    parser.add_argument(
        "--trials", type=positive_int, default=20, metavar="N", help="trials to add (default 20)"
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        metavar="W",
        help="worker processes, each on one core (default 1)",
    )
    parser.add_argument(
        "--seeds", type=positive_int, default=3, metavar="K", help="seeds per trial (default 3)"
    )
    parser.add_argument(
        "--storage",
        default=None,
        metavar="URL",
        help="a journal file path, or a database URL such as "
        "postgresql+psycopg://user:password@host/db (default runs/tune/NAME.log)",
    )
    parser.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        metavar="S",
        help="step budget of each seed (default 30000; 120000 with --design swing, 20000 "
        "with --design fast, 50000 with --design lasting, 50000 with --design prompt)",
    )
    parser.add_argument(
        "--design",
        choices=("median", "reliable", "swing", "fast", "lasting", "prompt"),
        default="median",
        help="the search: median (the median over seeds, the median stopping rule), reliable "
        "(STABLE's wider space, the 75th percentile, successive halving), swing (the swing's "
        "DQN, the lower quartile of the amplitudes, successive halving), fast (reliable's "
        "space and halving, the 75th percentile of the seconds to a solve that lasts) or "
        "lasting (fast's score over a longer budget, in a space of cheaper steps) or prompt "
        "(lasting's, a first solve after 6000 steps failing too, an update every 1 or 2 "
        "steps; default median)",
    )
    parser.set_defaults(run=run)


def run(args):
    """Search the DQN's hyperparameters with Optuna; print the best trial."""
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
        design=args.design,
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
