"""Benchmark of tabular Q-learning on CartPole (the chapter 'Q-tables').

Trains the book's tuned recipe (``TUNED_CONFIG``) and M. Chan's widely copied
recipe (``CHAN_CONFIG``) on CartPole-v1 and CartPole-v0 for several seeds and
prints, per version and recipe: how many seeds solved within the episode
budget, the episodes to solved (mean of 100 consecutive episodes >= the
threshold) and the wall time to solved, median and range.

The tuned recipe was chosen on seeds 0-9; the default seeds here (100-109) were
not used for tuning.

Run: ``.venv/bin/python benchmarks/bench_tabular.py [--seeds 10] [--first-seed 100]``
"""

import argparse
import time
import warnings

import gymnasium as gym
import numpy as np

from tutorial_lib.qtable import CHAN_CONFIG, TUNED_CONFIG, train_q_learning

RECIPES = {"tuned": TUNED_CONFIG, "chan": CHAN_CONFIG}


def run(version, config, seeds, episodes):
    """Train once per seed; return a list of (solved_episode, wall_s, env_steps)."""
    rows = []
    for seed in seeds:
        # The env checker wrapper only validates; leave it out of timed training.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # v0 is deprecated upstream
            env = gym.make(f"CartPole-{version}", disable_env_checker=True)
        result = train_q_learning(env, config=config, episodes=episodes, seed=seed, progress=False)
        rows.append((result.solved_episode, result.wall_time_s, result.env_steps))
        env.close()
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=600)
    parser.add_argument("--recipes", nargs="+", default=list(RECIPES), choices=list(RECIPES))
    args = parser.parse_args()
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    print(f"seeds {seeds.start}-{seeds.stop - 1}, budget {args.episodes} episodes, one process")
    start = time.perf_counter()
    for version in ("v1", "v0"):
        for name in args.recipes:
            rows = run(version, RECIPES[name], seeds, args.episodes)
            solved = [r for r in rows if r[0] is not None]
            line = f"CartPole-{version} {name:5s}: solved {len(solved)}/{len(rows)} seeds"
            if solved:
                ep = np.array([r[0] for r in solved])
                wall = np.array([r[1] for r in solved])
                steps = np.array([r[2] for r in solved])
                line += (
                    f"; episodes to solved median {np.median(ep):.0f} (range {ep.min()}-{ep.max()})"
                    f"; wall time to solved median {np.median(wall):.2f} s "
                    f"(range {wall.min():.2f}-{wall.max():.2f}); env steps median {np.median(steps):.0f}"
                    f"; {np.sum(steps) / np.sum(wall):.0f} steps/s"
                )
            print(line, flush=True)
            print("    per seed (solved_episode, wall_s):", [(r[0], round(r[1], 2)) for r in rows])
    print(f"total benchmark time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
