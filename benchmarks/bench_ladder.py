"""The fixes ladder (the chapter 'Making DQN reliable'): how many steps each stage needs to solve CartPole-v1.

Trains every stage of ``tutorial_lib.experiments.reliable.ladder_configs`` (the start,
then one fix at a time up to TUNED, then TUNED with Double DQN added) on
every seed with the reader's ``train_dqn``, each run stopping when the greedy
check passes or at the budget. Prints one line per run and a summary per
stage; ``--save`` writes the results to ``tutorial_lib/checkpoints/dqn_ladder_runs.npz``,
the file the book's page reads (a unit test re-runs the quickest solve of the
start and of TUNED to check the file).

Usage: ``python benchmarks/bench_ladder.py [--seeds 20] [--budget 60000] [--jobs 2] [--save]``
"""

import argparse
import os
import platform
import time
import warnings

import torch

from tutorial_lib.dqn import TUNED_RUN
from tutorial_lib.experiments import reliable

warnings.filterwarnings("ignore", category=DeprecationWarning)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1")
    parser.add_argument("--budget", type=int, default=TUNED_RUN.max_steps)
    parser.add_argument("--jobs", type=int, default=2, help="processes (one core each)")
    parser.add_argument("--save", action="store_true", help=f"write {reliable.LADDER_FILE}")
    args = parser.parse_args()
    print(
        f"python {platform.python_version()}, torch {torch.__version__}, "
        f"{os.cpu_count()} cpus, load average {os.getloadavg()[0]:.2f}"
    )
    t0 = time.perf_counter()
    ladder = reliable.run_ladder(range(args.seeds), args.budget, jobs=args.jobs, report=print)
    print(f"== {time.perf_counter() - t0:.0f} s for {ladder['solved_step'].size} runs")
    for line in reliable.ladder_lines(ladder):
        print(line)
    if args.save:
        print("wrote", reliable.save_ladder(ladder))
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
