"""When to try the solved check: a preset's seconds to solved for several check triggers.

A preset's protocol (``protocol_for(config)``: ``TUNED_RUN`` for most) tries its greedy check
(a mean of 475 over 100 fresh greedy episodes) after each training episode whose return
reaches the trigger, 475 in ``TUNED_RUN``. A lower trigger finds a solve sooner (a greedy
policy that balances still drops some of its epsilon-greedy training episodes early) and costs
more checks, so the best trigger is the one with the fewest seconds to solved, checks counted.

Each seed trains once per trigger (the checks play on their own environment, so the training
is the same and only the solve's step and the checks' seconds differ), the triggers in turn,
reversed on every other seed, so that they share the machine's mood; two processes at a time.
Printed per trigger: seeds solved, the median seconds to solved (checks counted), the median
steps, the median seconds of the checks, and the median over seeds of each run's seconds over
the same seed's at the first trigger.

Run it on tuning seeds, never on the held-out seeds the book reports: the default is 40 fresh
ones, 220-259 (the CartPole searches drew theirs from 200 on, eight per trial, and 200-219
were measured for this before).

Usage: ``python benchmarks/bench_trigger.py [--preset PROMPT] [--seeds 40] [--first-seed 220]
[--triggers 475 300 200 100 50 0] [--jobs 2]``
"""

import argparse
import os
import time

import numpy as np

from tutorial_lib import dqn
from tutorial_lib.dqn import protocol_for, train_dqn
from tutorial_lib.experiments.runs import map_in_processes


def seed_job(job):
    """One seed trained once per trigger: ``(solved, step, seconds, check seconds)`` each."""
    config, seed, triggers = job
    order = triggers if seed % 2 == 0 else triggers[::-1]
    rows = {}
    for trigger in order:
        run = protocol_for(config).replace(eval_trigger=trigger)
        r = train_dqn("CartPole-v1", config, seed, run, progress=False)
        seconds = r.solved_wall_time_s if r.solved else r.wall_time_s
        rows[trigger] = (r.solved, r.solved_step, seconds, r.eval_time_s)
    return [rows[trigger] for trigger in triggers]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="PROMPT")
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--first-seed", type=int, default=220)
    parser.add_argument("--triggers", type=float, nargs="+", default=[475, 300, 200, 100, 50, 0])
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(f"== {args.preset}, CartPole-v1, seeds {seeds.start}-{seeds.stop - 1}, {args.jobs} "
          f"processes, load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    start = time.perf_counter()
    config = getattr(dqn, args.preset)
    runs = list(map_in_processes(seed_job, [(config, s, args.triggers) for s in seeds], args.jobs))
    runs = np.array(runs, dtype=float)  # (seed, trigger, field); a step of None is nan
    print(f"{'trigger':>8} {'solved':>7} {'median s':>9} {'median steps':>13} "
          f"{'checks s':>9} {'s / first trigger':>18}")  # fmt: skip
    for i, trigger in enumerate(args.triggers):
        solved, steps, seconds, checks = runs[:, i].T
        paired = np.median(seconds / runs[:, 0, 2])
        print(f"{trigger:8g} {int(solved.sum()):>3}/{len(seeds):<3} {np.median(seconds):9.2f} "
              f"{np.nanmedian(steps):13.0f} {np.median(checks):9.2f} {paired:18.3f}")  # fmt: skip
    best = args.triggers[int(np.argmin(np.median(runs[:, :, 2], axis=0)))]
    print(f"the lowest median seconds to solved: trigger {best:g}")
    print(f"({time.perf_counter() - start:.0f} s, load average {os.getloadavg()[0]:.2f})")


if __name__ == "__main__":
    main()
