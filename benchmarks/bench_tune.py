"""The measurements of the chapter 'Tuning the DQN': the search's best against TUNED on held-out seeds, and scaling.

The chapter reads three shipped files from ``tutorial_lib/checkpoints/``. To make them again::

    # 1. the study itself (about 40 minutes on two cores)
    tutorial-lib tune --study cartpole-dqn --trials 60 --workers 2 --seeds 3 \\
        --max-steps 20000 --storage tutorial_lib/checkpoints/tune_study.log
    # 2. its best configuration against TUNED on the 20 report seeds (a few minutes)
    python benchmarks/bench_tune.py --heldout --save
    # 3. trials per hour with 1, 2 and 4 workers (a few minutes)
    python benchmarks/bench_tune.py --scaling --save

The chapter's second search (``--design reliable``: STABLE's wider space, the 75th percentile of
8 seeds, successive halving over seeds), and its best against STABLE::

    tutorial-lib tune --study cartpole-dqn-reliable --design reliable --trials 120 --workers 2 \\
        --seeds 8 --max-steps 20000 --storage tutorial_lib/checkpoints/tune_reliable_study.log
    python benchmarks/bench_tune.py --heldout --design reliable --save

The third (``--design fast``: the second's space and halving, each seed's seconds to a first
solve whose network is still solved at the end of a fixed 20 000-step budget), stopped by
SIGTERM to its workers after 31 trials. Its best is the second search's winner, whose
comparison with STABLE above is shipped, so it has no file of its own::

    tutorial-lib tune --study cartpole-dqn-fast --design fast --trials 80 --workers 2 \\
        --seeds 8 --storage tutorial_lib/checkpoints/tune_fast_study.log

Without ``--save`` the figures are printed and nothing is written. Remove the study file first to
start a new search (running step 1 again adds 60 trials to the shipped one).
"""

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

import optuna

from tutorial_lib import tune
from tutorial_lib.experiments import tuning


def heldout(save, jobs, design):
    if design == "median":
        path, name, out = tuning.STUDY_FILE, tuning.STUDY_NAME, tuning.HELDOUT_FILE
    else:
        path, name = tuning.RELIABLE_STUDY_FILE, tuning.RELIABLE_STUDY_NAME
        out = tuning.RELIABLE_HELDOUT_FILE
    study = tuning.load_study(path, name)
    print(f"study {name}: {len(study.trials)} trials, best: {study.best_params}")
    start = time.perf_counter()
    data = tuning.compare_on_held_out(study.best_params, jobs=jobs, design=design)
    print(f"trained {2 * len(data['seeds'])} runs in {time.perf_counter() - start:.0f} s")
    for key, value in tuning.heldout_numbers(data).items():
        print(f"  {key} = {value}")
    print(f"  searched, seconds per seed: {[round(float(s), 1) for s in data['searched_wall_s']]}")
    print(f"  searched, steps per seed: {data['searched_solved_step'].tolist()}")
    if save:
        tuning.save_heldout(data, out)
        print(f"wrote {out}")


def fixed_params(n_trials, seed=0):
    """``n_trials`` points of the search space drawn at random: the same work for every run."""
    draw = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=seed))
    points = []
    for _ in range(n_trials):
        trial = draw.ask()
        tune.suggest_config(trial)  # draws the trial's params
        points.append(trial.params)
    return points


def scaling(save, workers_list, n_trials, max_steps):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    params = fixed_params(n_trials)
    runs = []
    for workers in workers_list:
        folder = Path(tempfile.mkdtemp(prefix="bench-tune-"))
        storage = tune.open_storage(folder / "scaling.log")
        study = tune.create_study("scaling", storage, n_seeds=1, max_steps=max_steps)
        for point in params:
            study.enqueue_trial(point)
        summary = tune.tune(
            "scaling",
            n_trials,
            workers=workers,
            seeds=1,
            storage=folder / "scaling.log",
            max_steps=max_steps,
            progress=False,
        )
        per_hour = n_trials / summary.wall_time_s * 3600
        runs.append(
            {
                "workers": workers,
                "trials": n_trials,
                "seconds": summary.wall_time_s,
                "trials_per_hour": per_hour,
            }
        )
        print(f"{workers} workers: {n_trials} trials in {summary.wall_time_s:.1f} s, "
              f"{per_hour:.0f} trials per hour")  # fmt: skip
    result = {
        "storage": "journal file",
        "cores": os.cpu_count(),
        "machine": platform.machine(),
        "max_steps": max_steps,
        "runs": runs,
    }
    if save:
        tuning.SCALING_FILE.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {tuning.SCALING_FILE}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--heldout", action="store_true", help="best of the study against TUNED")
    parser.add_argument("--design", choices=tune.DESIGNS, default="median",
                        help="which search --heldout judges (reliable: against STABLE)")  # fmt: skip
    parser.add_argument("--scaling", action="store_true", help="trials per hour against workers")
    parser.add_argument("--save", action="store_true", help="write the shipped files")
    parser.add_argument("--jobs", type=int, default=2, help="processes for --heldout")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--trials", type=int, default=12, help="trials per --scaling run")
    parser.add_argument("--max-steps", type=int, default=5_000, help="budget per --scaling trial")
    args = parser.parse_args()
    if not (args.heldout or args.scaling):
        parser.error("say --heldout, --scaling or both")
    if args.heldout:
        heldout(args.save, args.jobs, args.design)
    if args.scaling:
        scaling(args.save, args.workers, args.trials, args.max_steps)


if __name__ == "__main__":
    main()
