"""Chapter 4 benchmarks: how fast and how reliably the DQN of tutorial_lib.dqn learns.

Prints three measurements (nothing here is a unit test):

1. The tuned preset on CartPole-v1 over many seeds, one seed at a time with
   ``train_dqn`` on one torch thread: seeds solved (greedy mean of 100
   evaluation episodes >= 475) and the wall time to solved.
2. Side by side, in the same run: Stable-Baselines3's DQN with
   rl-baselines3-zoo's CartPole-v1 hyperparameters, timed the same way (its
   greedy policy is evaluated every 1 000 steps on 100 episodes; evaluation
   time is not counted). Needs the ``bench`` extra:
   ``pip install -c constraints.txt -e '.[bench]'`` (in a separate venv).
3. The guide's study (3 activation configs x 10 seeds x 2 000 episodes of
   CartPole-v0) with the batched trainer.

Usage: ``python benchmarks/bench_dqn.py [--seeds 20] [--first-seed 100] [--sb3-seeds 10]
[--sb3-first-seed 0] [--skip-tuned] [--skip-sb3] [--skip-study]``
"""

import argparse
import os
import platform
import time
import warnings

import numpy as np
import torch

from tutorial_lib.dqn import GUIDE, TUNED, evaluate, train_dqn
from tutorial_lib.dqn_batched import train_dqn_batched

warnings.filterwarnings("ignore", category=DeprecationWarning)

# rl-baselines3-zoo, hyperparams/dqn.yml, CartPole-v1
ZOO_CARTPOLE = dict(
    learning_rate=2.3e-3,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=10,
    train_freq=256,
    gradient_steps=128,
    exploration_fraction=0.16,
    exploration_final_eps=0.04,
    policy_kwargs=dict(net_arch=[256, 256]),
)
ZOO_TIMESTEPS = 50_000


def bench_tuned(n_seeds, first_seed):
    seeds = range(first_seed, first_seed + n_seeds)
    print(
        f"== tuned preset (tutorial_lib.dqn.TUNED), CartPole-v1, seeds {seeds.start}-"
        f"{seeds.stop - 1}, 1 thread"
    )
    times, steps, solved, cpu, bare = [], [], 0, [], []
    for seed in seeds:
        c0 = time.process_time()
        r = train_dqn("CartPole-v1", TUNED, seed=seed, progress=False)
        cpu.append(time.process_time() - c0)  # CPU seconds: less affected by a busy machine
        mean = float(r.eval_returns.mean()) if r.eval_returns is not None else float("nan")
        if r.solved:
            solved += 1
            times.append(r.solved_wall_time_s)
            bare.append(r.solved_wall_time_s - r.eval_time_s)  # without its solved checks
            steps.append(r.solved_step)
        print(
            f"seed {seed:2d}: solved={r.solved} steps={r.solved_step} "
            f"time={r.solved_wall_time_s if r.solved else r.wall_time_s:.1f}s cpu={cpu[-1]:.1f}s "
            f"greedy100={mean:.1f} checks={r.eval_time_s:.2f}s",
            flush=True,
        )
    print(
        f"TUNED: solved {solved}/{n_seeds}; median time to solved "
        f"{np.median(times) if times else float('nan'):.1f} s "
        f"(min {min(times, default=float('nan')):.1f}, max {max(times, default=float('nan')):.1f}); "
        f"median steps {np.median(steps) if steps else float('nan'):.0f}; "
        f"median CPU time per run {np.median(cpu):.1f} s; "
        f"median time to solved without the solved checks {np.median(bare) if bare else float('nan'):.1f} s"
    )
    return solved, times, bare


def bench_sb3(n_seeds, first_seed=0):
    try:
        from stable_baselines3 import DQN
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError:
        print(
            "== Stable-Baselines3 not installed (pip install '.[bench]' in a separate venv): skipped"
        )
        return None, [], []

    class SolvedCheck(BaseCallback):
        """Every 1000 steps: greedy mean of 100 episodes; stop at 475 (eval time excluded)."""

        def __init__(self, seed):
            super().__init__()
            self.seed, self.eval_time, self.solved_time, self.solved_step = seed, 0.0, None, None
            self.start = time.perf_counter()

        def _on_step(self):
            if self.num_timesteps % 1000:
                return True
            t0 = time.perf_counter()
            mean = evaluate(self.model.q_net, "CartPole-v1", 100, seed=10_000 + self.seed).mean()
            self.eval_time += time.perf_counter() - t0
            if mean >= 475:
                self.solved_time = time.perf_counter() - self.start - self.eval_time
                self.solved_step, self.mean = self.num_timesteps, mean
                return False
            return True

    print(
        f"== Stable-Baselines3 DQN, rl-zoo CartPole-v1 hyperparameters, seeds {first_seed}-"
        f"{first_seed + n_seeds - 1}, 1 thread"
    )
    times, solved, with_evals = [], 0, []
    for seed in range(first_seed, first_seed + n_seeds):
        model = DQN("MlpPolicy", "CartPole-v1", seed=seed, device="cpu", verbose=0, **ZOO_CARTPOLE)
        check = SolvedCheck(seed)
        t0, c0 = time.perf_counter(), time.process_time()
        model.learn(total_timesteps=ZOO_TIMESTEPS, callback=check)
        total = time.perf_counter() - t0 - check.eval_time
        cpu = time.process_time() - c0
        if check.solved_time is not None:
            solved += 1
            times.append(check.solved_time)
            with_evals.append(check.solved_time + check.eval_time)  # evals up to the solve
        print(
            f"seed {seed:2d}: solved={check.solved_time is not None} steps={check.solved_step} "
            f"time={check.solved_time if check.solved_time is not None else total:.1f}s "
            f"cpu={cpu:.1f}s (time leaves the evaluations out, cpu counts them)",
            flush=True,
        )
    print(
        f"SB3: solved {solved}/{n_seeds}; median time to solved "
        f"{np.median(times) if times else float('nan'):.1f} s (with its evaluations "
        f"{np.median(with_evals) if with_evals else float('nan'):.1f} s)"
    )
    return solved, times, with_evals


def bench_study():
    print("== the guide's study: 3 configs x 10 seeds x 2000 episodes of CartPole-v0, batched")
    configs = [
        GUIDE.replace(activation="relu", output_activation="relu"),
        GUIDE.replace(activation="relu"),
        GUIDE,
    ]
    t0, c0 = time.perf_counter(), time.process_time()
    results = train_dqn_batched("CartPole-v0", configs, list(range(10)))
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    steps = sum(r.steps for runs in results for r in runs)
    print(
        f"study: {elapsed:.1f} s wall ({cpu:.1f} s CPU) for 30 runs, {steps} environment steps in all"
    )
    return elapsed


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    # TUNED was chosen on seeds 0-19 (the ladder's); measure it on seeds it was not tuned on.
    parser.add_argument("--first-seed", type=int, default=100)
    # SB3's time to solve is bimodal (some seeds solve in 5 000 steps, others need 30 000):
    # three seeds are too few for its median.
    parser.add_argument("--sb3-seeds", type=int, default=10)
    parser.add_argument("--sb3-first-seed", type=int, default=0)
    parser.add_argument("--skip-tuned", action="store_true")
    parser.add_argument("--skip-sb3", action="store_true")
    parser.add_argument("--skip-study", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)  # the targets are for one core; the trainers set this too
    print(f"python {platform.python_version()}, torch {torch.__version__}, {os.cpu_count()} cpus, "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    times, bare = ([], []) if args.skip_tuned else bench_tuned(args.seeds, args.first_seed)[1:]
    if not args.skip_sb3:
        sb3_solved, sb3_times, sb3_with_evals = bench_sb3(args.sb3_seeds, args.sb3_first_seed)
        if times and sb3_times:
            # Ours counts its solved checks, SB3's leaves its evaluations out: the first
            # figure is the least favourable to us; the other two compare like with like.
            print(
                "speed-up, median time to solved: "
                f"{np.median(sb3_times) / np.median(times):.1f}x "
                "(ours with its solved checks, SB3 without its evaluations); "
                f"{np.median(sb3_times) / np.median(bare):.1f}x with neither; "
                f"{np.median(sb3_with_evals) / np.median(times):.1f}x with both"
            )
    if not args.skip_study:
        bench_study()
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
