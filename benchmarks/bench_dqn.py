"""The DQN's benchmarks: how fast and how reliably the DQN of tutorial_lib.dqn learns.

Prints three measurements (nothing here is a unit test):

1. The tuned preset on CartPole-v1 over many seeds, one seed at a time with
   ``train_dqn``, the process pinned to one CPU: seeds solved (greedy mean of 100
   evaluation episodes >= 475) and the wall time to solved. Twice: as shipped
   (a check after each training episode that reaches 475, or under the preset's own
   protocol, ``protocol_for(config)``; its time counted),
   and checked after every episode with the checks' time left out (the
   earliest solve the trainer can see).
2. Side by side, in the same run: Stable-Baselines3's DQN with
   rl-baselines3-zoo's CartPole-v1 hyperparameters (its greedy policy is
   evaluated on 100 episodes after each burst of training, every 256 steps,
   where its policy changes; evaluation time is not counted). Needs the
   ``bench`` extra: ``pip install -c constraints.txt -e '.[bench]'`` (in a
   separate venv). Two speed-ups are printed: TUNED as shipped against SB3
   (the least favourable to us), and like for like (both checked whenever
   their policy can have changed, no check counted). With ``--save``, every
   seed of both sides goes to ``tutorial_lib/checkpoints/cartpole_speed.json``,
   the comparison "Tuning the DQN" shows (``--preset PROMPT --first-seed 400
   --sb3-first-seed 400 --skip-study --save``).
3. The guide's study (3 activation configs x 10 seeds x 2 000 episodes of
   CartPole-v0), each run the reader's ``train_dqn``, two processes at a time
   (``benchmarks/bench_study.py`` runs the same and can save it for the book).

With ``--stability`` it measures instead whether the preset *stays* solved (the network a
run ends with, not the one a check stopped at), over held-out seeds, two processes at a time:

* after a fixed budget of ``--budget`` steps (50 000) with no early stop, is the final
  network solved (greedy mean of 100 fresh episodes >= 475)?
* trained on for ``--after`` more steps (50 000) after its first solve (the shipped
  protocol's greedy check), is it still solved at the end?

With ``--save`` it writes the runs (the figures and each run's greedy score along training,
recorded every 2 500 steps) to ``tutorial_lib/checkpoints/reliable_stability.npz``, the
book's figure of "Making DQN reliable": ``--stability --preset TUNED STABLE --first-seed 420
--save`` (``--update``: keep the file's runs of the presets not measured now).

Usage: ``python benchmarks/bench_dqn.py [--preset TUNED] [--seeds 20] [--first-seed 100]
[--sb3-seeds 20] [--sb3-first-seed 0] [--skip-tuned] [--skip-sb3] [--skip-study]``;
``python benchmarks/bench_dqn.py --stability [--seeds 20] [--first-seed 420] [--target-every 100]
[--preset TUNED STABLE] [--save]``
"""

import argparse
import json
import math
import os
import platform
import time
import warnings

import numpy as np
import torch

from tutorial_lib import dqn
from tutorial_lib.dqn import TUNED, TUNED_RUN, Steps, evaluate, protocol_for, train_dqn
from tutorial_lib.experiments import dqn as dqn_experiments
from tutorial_lib.experiments import stability
from tutorial_lib.experiments.runs import map_in_processes
from tutorial_lib.experiments.tuning_heldout import SPEED_FILE, solved_seconds, speed_ratio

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


def bench_tuned(n_seeds, first_seed, every_episode=False, config=TUNED, name="TUNED"):
    """A CartPole preset (TUNED) on each seed: whether it solved, after how many steps and
    seconds, and the seconds of its checks (a dict of lists, one entry per seed).

    As shipped, a solved check runs after each training episode that reaches
    475 (PROMPT: of at least 100 steps; ``protocol_for``), and its time counts.
    With ``every_episode``, a check runs after every episode and its time is left
    out: the earliest solve the trainer can see, timed as SB3 is below (checked
    each time its policy has changed).
    """
    seeds = range(first_seed, first_seed + n_seeds)
    shipped = protocol_for(config)
    run = shipped.replace(eval_trigger=-math.inf) if every_episode else shipped
    how = "checked after every episode, checks left out" if every_episode else "as shipped"
    print(
        f"== preset tutorial_lib.dqn.{name} {how}, CartPole-v1, seeds {seeds.start}-"
        f"{seeds.stop - 1}, one CPU"
    )
    cpu = []
    record = {"seeds": list(seeds), "solved": [], "steps": [], "seconds": [], "checks": []}
    for seed in seeds:
        c0 = time.process_time()
        r = train_dqn("CartPole-v1", config, seed=seed, run=run, progress=False)
        cpu.append(time.process_time() - c0)  # CPU seconds: less affected by a busy machine
        mean = float(r.eval_returns.mean()) if r.eval_returns is not None else float("nan")
        record["solved"].append(bool(r.solved))
        record["steps"].append(r.solved_step)
        record["seconds"].append(r.solved_wall_time_s if r.solved else r.wall_time_s)
        record["checks"].append(r.eval_time_s)
        print(
            f"seed {seed:2d}: solved={r.solved} steps={r.solved_step} "
            f"time={r.solved_wall_time_s if r.solved else r.wall_time_s:.1f}s cpu={cpu[-1]:.1f}s "
            f"greedy100={mean:.1f} checks={r.eval_time_s:.2f}s",
            flush=True,
        )
    times = solved_seconds(record)
    bare = solved_seconds(record, without_checks=True)
    steps = [s for s, ok in zip(record["steps"], record["solved"], strict=True) if ok]
    print(
        f"{name} {how}: solved {len(times)}/{n_seeds}; median time to solved "
        f"{np.median(times) if len(times) else float('nan'):.1f} s "
        f"(min {min(times, default=float('nan')):.1f}, max {max(times, default=float('nan')):.1f}, "
        f"mean {np.mean(times) if len(times) else float('nan'):.1f}); "
        f"median steps {np.median(steps) if steps else float('nan'):.0f}; "
        f"median CPU time per run {np.median(cpu):.1f} s; "
        f"median time to solved without the solved checks {np.median(bare) if len(bare) else float('nan'):.1f} s"
    )
    return record


def bench_sb3(n_seeds, first_seed=0):
    try:
        from stable_baselines3 import DQN
        from stable_baselines3.common.callbacks import BaseCallback
    except ImportError:
        print(
            "== Stable-Baselines3 not installed (pip install '.[bench]' in a separate venv): skipped"
        )
        return None

    class SolvedCheck(BaseCallback):
        """After each burst of training: greedy mean of 100 episodes; stop at 475.

        SB3 trains in bursts (128 gradient steps every 256 environment steps), so
        its policy only changes there: checking right after each burst finds the
        solve as early as possible. (A check every 1 000 steps, as before, found it
        up to three bursts late.) The checks' time is left out.
        """

        def __init__(self, seed):
            super().__init__()
            self.seed, self.eval_time, self.solved_time, self.solved_step = seed, 0.0, None, None
            self.start = time.perf_counter()

        def _on_rollout_start(self):
            # called when SB3 starts collecting again, i.e. just after a burst of training
            if self.solved_time is not None or self.num_timesteps <= self.model.learning_starts:
                return
            t0 = time.perf_counter()
            mean = evaluate(self.model.q_net, "CartPole-v1", 100, seed=10_000 + self.seed).mean()
            self.eval_time += time.perf_counter() - t0
            if mean >= 475:
                self.solved_time = time.perf_counter() - self.start - self.eval_time
                self.solved_step, self.mean = self.num_timesteps, mean

        def _on_step(self):
            return self.solved_time is None  # False stops the training

    print(
        f"== Stable-Baselines3 DQN, rl-zoo CartPole-v1 hyperparameters, seeds {first_seed}-"
        f"{first_seed + n_seeds - 1}, one CPU"
    )
    record = {"seeds": list(range(first_seed, first_seed + n_seeds)), "solved": [], "steps": [],
              "seconds": []}  # fmt: skip
    for seed in record["seeds"]:
        model = DQN("MlpPolicy", "CartPole-v1", seed=seed, device="cpu", verbose=0, **ZOO_CARTPOLE)
        check = SolvedCheck(seed)
        t0, c0 = time.perf_counter(), time.process_time()
        model.learn(total_timesteps=ZOO_TIMESTEPS, callback=check)
        total = time.perf_counter() - t0 - check.eval_time
        cpu = time.process_time() - c0
        record["solved"].append(check.solved_time is not None)
        record["steps"].append(check.solved_step)
        record["seconds"].append(check.solved_time if check.solved_time is not None else total)
        print(
            f"seed {seed:2d}: solved={check.solved_time is not None} steps={check.solved_step} "
            f"time={check.solved_time if check.solved_time is not None else total:.1f}s "
            f"cpu={cpu:.1f}s (time leaves the evaluations out, cpu counts them)",
            flush=True,
        )
    times = solved_seconds(record)
    print(
        f"SB3: solved {len(times)}/{n_seeds}; median time to solved "
        f"{np.median(times) if len(times) else float('nan'):.1f} s "
        f"(min {min(times, default=float('nan')):.1f}, max {max(times, default=float('nan')):.1f}, "
        f"mean {np.mean(times) if len(times) else float('nan'):.1f})"
    )
    return record


def bench_study():
    print("== the guide's study: 3 configs x 10 seeds x 2000 episodes of CartPole-v0, 2 processes")
    t0, c0 = time.perf_counter(), time.process_time()
    study = dqn_experiments.guide_study(2000, seeds=range(10), jobs=2)
    elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    steps = sum(r.steps for runs in study["runs"].values() for r in runs)
    print(
        f"study: {elapsed:.1f} s wall ({cpu:.1f} s CPU in this process) for 30 runs, "
        f"{steps} environment steps in all"
    )
    return elapsed


# Fresh episodes of the stability figures, far from every training and check seed.
STABILITY_EVAL_SEED = 2_000_000


#: The greedy score along each run that trains on after its first solve: recorded every this
#: many steps (a record changes nothing in training).
STABILITY_EVERY = 2_500
#: CartPole-v1's solved line for a greedy mean of 100 episodes.
STABILITY_THRESHOLD = 475.0


def stability_job(job):
    """One seed's two stability figures (the final greedy means of both runs) and the greedy
    score along the second run."""
    config, seed, budget, after, protocol = job
    eval_seed = STABILITY_EVAL_SEED + 1_000 * seed
    # 1. a fixed budget, no early stop, no greedy check (the training mean only records)
    fixed_run = TUNED_RUN.replace(max_steps=budget, solved_by="train_mean", stop_when_solved=False)
    fixed = train_dqn("CartPole-v1", config, seed=seed, run=fixed_run, progress=False)
    fixed_mean = float(evaluate(fixed.network, "CartPole-v1", 100, eval_seed).mean())
    # 2. the shipped protocol up to its first solve, then `after` more steps: the same run
    # (same seed, same process) as one that stops there, trained on
    first = train_dqn("CartPole-v1", config, seed=seed, run=protocol, progress=False)
    if not first.solved:
        return fixed_mean, None, float("nan"), np.zeros((0, 2))
    longer = protocol.replace(
        stop_when_solved=False, max_steps=first.solved_step + after, greedy_every=STABILITY_EVERY
    )
    on = train_dqn("CartPole-v1", config, seed=seed, run=longer, progress=False)
    assert on.solved_step == first.solved_step, "the longer run left the first one's path"
    on_mean = float(evaluate(on.network, "CartPole-v1", 100, eval_seed).mean())
    return fixed_mean, first.solved_step, on_mean, on.greedy_means


def bench_stability(config, n_seeds, first_seed, budget, after, jobs=2, name="TUNED"):
    """Print, per seed and in all, whether ``config``'s final networks are solved; return the
    arrays :func:`save_stability` stores."""
    seeds = list(range(first_seed, first_seed + n_seeds))
    print(f"== stability of {name}, CartPole-v1, seeds {seeds[0]}-{seeds[-1]}, {jobs} processes: "
          f"final greedy mean of 100 fresh episodes")  # fmt: skip
    start = time.perf_counter()
    protocol = protocol_for(getattr(dqn, name))  # the preset's, also with --target-every
    work = [(config, seed, budget, after, protocol) for seed in seeds]
    rows = list(map_in_processes(stability_job, work, jobs))
    for seed, (fixed, solved_step, on, _) in zip(seeds, rows, strict=True):
        first = "never solved" if solved_step is None else f"first solved at {solved_step} steps"
        print(f"  seed {seed}: after {budget} steps {fixed:6.1f}; {first}, "
              f"{after} steps later {on:6.1f}")  # fmt: skip
    longest = max((len(r[3]) for r in rows), default=0)
    curves = np.full((len(rows), longest, 2), np.nan)
    for i, r in enumerate(rows):
        curves[i, : len(r[3])] = r[3]
    runs = {
        "seeds": np.array(seeds),
        "fixed": np.array([r[0] for r in rows]),
        "first": np.array([np.nan if r[1] is None else r[1] for r in rows]),
        "after": np.array([r[2] for r in rows]),
        "curves": curves,
    }
    s = stability.summary(runs, STABILITY_THRESHOLD)  # the figures the book's page gives
    print(f"  the network after a fixed {budget}-step budget is solved on {s['fixed']}/"
          f"{s['seeds']} seeds")  # fmt: skip
    print(f"  solved by the shipped protocol on {s['solved']}/{s['seeds']}, median "
          f"{s['median_first']:.0f} steps; still solved {after} steps after the first solve on "
          f"{s['after']}/{s['seeds']}")  # fmt: skip
    print(f"  greedy records (every {STABILITY_EVERY} steps) at or above "
          f"{STABILITY_THRESHOLD:.0f} after the first solve: {s['share']:.2f} of them (mean over "
          f"seeds), lowest seed {s['lowest_share']:.2f}")  # fmt: skip
    print(f"  ({time.perf_counter() - start:.0f} s)")
    return {f"{name}/{key}": value for key, value in runs.items()}


def save_stability(arrays, budget, after, update=False):
    """Write the presets' stability runs to the book's shipped file; with ``update``, keep what
    it holds of the presets not measured now (it must be of the same budgets)."""
    meta = {
        "budget": budget,
        "after": after,
        "every": STABILITY_EVERY,
        "threshold": STABILITY_THRESHOLD,
    }
    path, kept = stability.STABILITY_FILE, {}
    if update and path.exists():
        with np.load(path) as old:
            if any(old[k].item() != v for k, v in meta.items()):
                raise SystemExit(f"{path} holds other budgets: re-run every preset")
            measured = {key.split("/")[0] for key in arrays}
            kept = {k: old[k] for k in old.files if "/" in k and k.split("/")[0] not in measured}
    arrays = kept | arrays
    np.savez_compressed(path, **arrays, **{k: np.array(v) for k, v in meta.items()})
    print(f"saved {path}: {sorted({key.split('/')[0] for key in arrays})}")


def ratios(sb3, ours):
    """SB3's time over ours, of the medians and of the means, each with a 90 % interval (a
    bootstrap over the seeds of both sides: :func:`~tutorial_lib.experiments.tuning.speed_ratio`)."""
    text = []
    for name, statistic in (("medians", np.median), ("means", np.mean)):
        ratio, low, high = speed_ratio(sb3, ours, statistic)
        text.append(f"{ratio:.2f}x of the {name} (90 % interval {low:.1f}-{high:.1f}x)")
    return "; ".join(text)


def save_speed(name, config, ours, every, sb3):
    """Write the comparison with SB3 (every seed of both sides) to the book's shipped file."""
    data = {
        "preset": name,
        "eval_trigger": protocol_for(config).eval_trigger,
        "date": time.strftime("%Y-%m-%d"),
        "machine": f"python {platform.python_version()}, torch {torch.__version__}, "
        f"{os.cpu_count()} cpus, one used",
        "ours": ours,
        "ours_every_episode": every,
        "sb3": sb3,
    }
    SPEED_FILE.write_text(json.dumps(data, indent=1) + "\n")
    print(f"saved {SPEED_FILE}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    # TUNED was chosen on seeds 0-19 (the ladder's); measure it on seeds it was not tuned on.
    parser.add_argument("--first-seed", type=int, default=100)
    # SB3's time to solve is bimodal (some seeds solve in 5 000 steps, others need 30 000),
    # so its median needs many seeds: as many as ours.
    parser.add_argument("--sb3-seeds", type=int, default=20)
    parser.add_argument("--sb3-first-seed", type=int, default=0)
    parser.add_argument("--skip-tuned", action="store_true")
    parser.add_argument("--skip-sb3", action="store_true")
    parser.add_argument("--skip-study", action="store_true")
    parser.add_argument("--stability", action="store_true",
                        help="measure whether the preset stays solved (see the docstring)")  # fmt: skip
    parser.add_argument("--budget", type=int, default=50_000, help="--stability's fixed budget")
    parser.add_argument("--after", type=int, default=50_000,
                        help="--stability's steps trained after the first solve")  # fmt: skip
    parser.add_argument("--target-every", type=int, default=None,
                        help="--stability: TUNED with its target copied every this many steps")  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2, help="--stability's processes")
    parser.add_argument("--preset", nargs="+", default=["TUNED"],
                        help="the presets of tutorial_lib.dqn to measure")  # fmt: skip
    parser.add_argument("--save", action="store_true",
                        help="write the runs to the book's shipped file (with --stability: "
                        "the stability runs; else both sides of the comparison with SB3)")  # fmt: skip
    parser.add_argument("--update", action="store_true",
                        help="with --save: keep the file's runs of the presets not measured")  # fmt: skip
    args = parser.parse_args()
    if args.stability:
        arrays = {}
        for name in args.preset:
            config = getattr(dqn, name)
            if args.target_every is not None:
                config = config.replace(target_update_every=Steps(args.target_every))
            arrays |= bench_stability(
                config, args.seeds, args.first_seed, args.budget, args.after, args.jobs, name
            )
        if args.save:
            save_stability(arrays, args.budget, args.after, args.update)
        return
    torch.set_num_threads(1)  # the targets are for one core; the trainers set this too
    print(f"python {platform.python_version()}, torch {torch.__version__}, {os.cpu_count()} cpus, "
          f"load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    # "On one core": pin this process to one CPU while ours and SB3's DQN train, so that
    # no thread pool (torch's, numpy's BLAS) can use the other one. (Linux only; elsewhere
    # the trainers' one torch thread is all there is.)
    pin = hasattr(os, "sched_setaffinity")
    if pin:
        cpus = os.sched_getaffinity(0)
        os.sched_setaffinity(0, {min(cpus)})
    ours = every = None
    if not args.skip_tuned:
        name = args.preset[0]
        config = getattr(dqn, name)
        ours = bench_tuned(args.seeds, args.first_seed, config=config, name=name)
        every = bench_tuned(args.seeds, args.first_seed, True, config, name)
    if not args.skip_sb3:
        sb3 = bench_sb3(args.sb3_seeds, args.sb3_first_seed)
        sb3_times = [] if sb3 is None else solved_seconds(sb3)
        times = [] if ours is None else solved_seconds(ours)
        if len(times) and len(sb3_times):
            oracle = solved_seconds(every, without_checks=True)
            # The first pair is the least favourable to us: our checks count (they decide
            # when our run stops), SB3's do not, and SB3 is checked more often. The second is
            # like for like: each is checked whenever its policy can have changed (after each
            # of our episodes, after each SB3 burst), and no check counts.
            print(f"speed-up, {name} as shipped (with its checks): {ratios(sb3_times, times)}")
            print(f"speed-up, like for like (no check counted): {ratios(sb3_times, oracle)}")
            if args.save:
                save_speed(name, config, ours, every, sb3)
    if pin:
        os.sched_setaffinity(0, cpus)  # the study's target is for the 2-core machine
    if not args.skip_study:
        bench_study()
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
