"""The rerun of the guide's study (the chapter 'The Deep Q-Network'): 3 activation configs x 10 seeds x 2 000 episodes.

Trains every configuration of ``tutorial_lib.experiments.dqn.study_configs`` on every
seed with the reader's ``train_dqn`` (``dqn.study_run``), ``--jobs`` runs at a
time in separate processes, and prints the page's summary per configuration and
the wall time of the whole study. ``--save`` writes the runs to
``tutorial_lib/checkpoints/dqn_guide_study.npz``, the file the book's page reads (the page
re-runs one seed of each configuration at build time and shows it beside the
shipped run).

Usage: ``python benchmarks/bench_study.py [--seeds 10] [--episodes 2000] [--jobs 2] [--save]``
"""

import argparse
import os
import platform
import time
import warnings

import torch

from tutorial_lib.experiments import dqn

warnings.filterwarnings("ignore", category=DeprecationWarning)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="seeds 0 .. N-1")
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--jobs", type=int, default=2, help="processes (one core each)")
    parser.add_argument("--save", action="store_true", help=f"write {dqn.STUDY_FILE}")
    args = parser.parse_args()
    print(
        f"python {platform.python_version()}, torch {torch.__version__}, "
        f"{os.cpu_count()} cpus, load average {os.getloadavg()[0]:.2f}"
    )
    t0 = time.perf_counter()
    study = dqn.guide_study(args.episodes, seeds=range(args.seeds), jobs=args.jobs)
    runs = [r for config_runs in study["runs"].values() for r in config_runs]
    print(
        f"study: {time.perf_counter() - t0:.1f} s wall for {len(runs)} runs "
        f"({sum(r.wall_s for r in runs):.1f} s of training in all, "
        f"{sum(r.steps for r in runs)} environment steps)"
    )
    for name, config_runs in study["runs"].items():
        print(f"{name:28s} {dqn.study_summary(config_runs)}")
    if args.save:
        print("wrote", dqn.save_study(study))
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
