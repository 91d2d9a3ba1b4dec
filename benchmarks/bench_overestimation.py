"""Overestimation on CartPole-v1 (the chapter 'Making DQN reliable'): predicted start values against returns.

Trains ``TUNED`` and ``TUNED`` with Double DQN targets for a fixed budget on every seed
(no early stop), then scores each final network on 20 start states with
``tutorial_lib.dqn_fixes.start_state_values``: its predicted ``max_a Q(s0, a)`` and the
discounted return its greedy policy obtains. The budget was chosen on seeds 0 and 1; the
shipped seeds (300-303) were used by no decision. ``--save`` writes
``tutorial_lib/checkpoints/reliable_overestimation.npz``, the file the book's page reads. Its
tests check its seeds, budget, shapes and ceiling; no test re-runs a seed against it yet: four
seeds cannot give a band that a re-run on other CPU kernels misses less than once in 1 000
(Double DQN's seed 300 re-trained with ATEN_CPU_CAPABILITY=default overestimated by 14.3,
against -1.1 to -2.4 for the four shipped seeds).

Usage: ``python benchmarks/bench_overestimation.py [--first-seed 300] [--seeds 4] [--budget 20000] [--jobs 2] [--save]``
"""

import argparse
import os
import platform
import time
import warnings

import torch

from tutorial_lib.experiments import reliable

warnings.filterwarnings("ignore", category=DeprecationWarning)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first-seed", type=int, default=reliable.OVERESTIMATION_SEEDS[0])
    parser.add_argument("--seeds", type=int, default=len(reliable.OVERESTIMATION_SEEDS))
    parser.add_argument("--budget", type=int, default=reliable.OVERESTIMATION_BUDGET)
    parser.add_argument("--jobs", type=int, default=2, help="processes (one core each)")
    parser.add_argument("--save", action="store_true", help=f"write {reliable.OVERESTIMATION_FILE}")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"python {platform.python_version()}, torch {torch.__version__}, "
        f"{os.cpu_count()} cpus, load average {os.getloadavg()[0]:.2f}"
    )
    t0 = time.perf_counter()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    data = reliable.run_overestimation(seeds, args.budget, jobs=args.jobs)
    print(f"== {time.perf_counter() - t0:.0f} s")
    for k, name in enumerate(data["variants"]):
        for j, seed in enumerate(data["seeds"]):
            predicted, obtained = data["predicted"][k, j], data["obtained"][k, j]
            print(
                f"{name:10s} seed {seed}: predicted {predicted.mean():6.1f}, "
                f"obtained {obtained.mean():6.1f}, overestimate {(predicted - obtained).mean():+6.1f}"
            )
    print(reliable.overestimation_numbers(data))
    if args.save:
        print("wrote", reliable.save_overestimation(data))
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
