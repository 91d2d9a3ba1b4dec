"""The swing's benchmark (the chapter 'The pymunk swing'): its speed, the pumping controller, and the DQN.

Prints the figures quoted in the chapter's closing note:

- environment steps per second on one core (the bare ``SwingEnv`` and the
  registered env with Gymnasium's wrappers), per CPU second and per wall
  second, target 20 000 (``--no-train`` stops after this and the controller);
- the largest angle the hand-written pumping controller reaches in 60 s;
- for each DQN seed (``--preset``, ``tutorial_lib.swing.SWING`` by default): training wall time,
  the wall time until a training episode first swung to 20 and 45 degrees,
  and the greedy policy's largest angle over evaluation episodes. With
  ``--jobs`` above 1 the seeds train side by side and share the cores, so
  their wall times are longer than one seed's alone.

Every final network is scored twice: on the five evaluation starts (reset seeds 1000 to
1004), which choose the network that is shipped, and on the twenty held-out starts of
``tutorial_lib.experiments.swing_dqn.HELD_OUT_SEEDS`` (20 000 to 20 019), by both measures
(the peak rope angle and the centre-of-mass amplitude), beside the controller on the same
starts. The chapter reports only the held-out scores.

``--save`` also writes the chapter's checkpoints and learning curves::

    python benchmarks/bench_swing.py --seeds 0 1 2 3 --save --jobs 2
    python benchmarks/bench_swing.py --preset SWING_TUNED --seeds 0 1 2 3 --save --jobs 2

``--preset`` is ``SWING`` (trained on 20 s episodes, the default) or ``SWING_TUNED`` (the swing
search's best, ``tutorial-lib tune --design swing``, trained on 60 s episodes); the second writes
``swing_tuned*`` files instead of ``swing_dqn*`` ones.

(``tutorial_lib/checkpoints/swing_dqn.pt``: the network of the seed with the best greedy
amplitude on the evaluation starts; ``swing_dqn_seed_<seed>.pt``: every seed's final
network; ``swing_dqn_runs.npz``: every seed's curves and scores). ``--rescore`` scores the
shipped per-seed networks on the held-out starts again and rewrites only those arrays of the
runs file (no training; about a minute)::

    python benchmarks/bench_swing.py --rescore [--preset SWING_TUNED]

The chapter reads these files, and ``tests/test_swing.py`` re-trains the first
episodes and re-scores the networks, within a stated band.
"""

import argparse
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import torch

from tutorial_lib.dqn import load_checkpoint, save_checkpoint
from tutorial_lib.experiments import CHECKPOINT_DIR
from tutorial_lib.experiments.swing_dqn import EVAL_SEEDS, HELD_OUT_SEEDS
from tutorial_lib.swing import (
    SWING_RECIPES,
    SWING_RUN,
    PumpingController,
    SwingEnv,
    evaluate_swing,
    greedy_policy,
    make_swing,
    train_swing_dqn,
)

#: The starts that choose the shipped network: every final network (and the controller) is
#: scored on 5 episodes from seed 1000, by the book's seeding rule (episode i from
#: reset(seed=1000 + i)), and the best one is shipped. The chapter reports none of these scores.
EVAL_EPISODES, EVAL_SEED = len(EVAL_SEEDS), EVAL_SEEDS.start
assert not set(EVAL_SEEDS) & set(HELD_OUT_SEEDS)  # the held-out starts chose nothing

#: The stem of the files ``--save`` writes for each recipe of ``SWING_RECIPES``.
STEMS = {"SWING": "swing_dqn", "SWING_TUNED": "swing_tuned"}


def held_out_arrays(policies):
    """Every policy and the controller on the held-out starts, as the runs file's arrays."""
    first, n = HELD_OUT_SEEDS[0], len(HELD_OUT_SEEDS)
    scores = [evaluate_swing(policy, n, first) for policy in policies]
    controller = evaluate_swing(PumpingController.for_env(make_swing()), n, first)
    return {
        "heldout_seeds": np.array(HELD_OUT_SEEDS),
        "heldout_rope_deg": np.array([s["peak_rope_deg"] for s in scores]),
        "heldout_com_deg": np.array([s["com_deg"] for s in scores]),
        "controller_heldout_rope_deg": controller["peak_rope_deg"],
        "controller_heldout_com_deg": controller["com_deg"],
    }


def rescore(stem):
    """Score the shipped per-seed networks on the held-out starts; rewrite only those arrays."""
    path = CHECKPOINT_DIR / f"{stem}_runs.npz"
    with np.load(path) as file:
        runs = {key: file[key] for key in file.files}
    networks = [
        load_checkpoint(CHECKPOINT_DIR / f"{stem}_seed_{int(seed)}.pt")[0] for seed in runs["seeds"]
    ]
    runs.update(held_out_arrays([greedy_policy(network) for network in networks]))
    np.savez_compressed(path, **runs)
    for seed, rope, com in zip(
        runs["seeds"], runs["heldout_rope_deg"], runs["heldout_com_deg"], strict=True
    ):
        print(f"seed {seed}: held-out peak rope angle {rope.mean():.1f}, com {com.mean():.1f} deg")
    print(f"rewrote the held-out arrays of {path}")


def steps_per_second(env, steps=50_000):
    """Random-action steps per second of wall time and per second of this process's CPU time.

    On a machine shared with other jobs the wall figure drops; the CPU figure
    is what one core gives this loop (it is what the target refers to).
    """
    actions = np.random.default_rng(0).integers(0, 5, steps).tolist()
    env.reset(seed=0)
    wall, cpu = time.perf_counter(), time.process_time()
    for t, a in enumerate(actions):
        if t % 1800 == 1799:
            env.reset()
        env.step(a)
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="*", default=[0, 1, 2])
    parser.add_argument("--preset", choices=STEMS, default="SWING", help="the recipe to train")
    parser.add_argument(
        "--episode-steps", type=int, help="steps of a training episode, instead of the preset's"
    )
    parser.add_argument("--save", action="store_true", help="write the checkpoint and curves")
    parser.add_argument("--jobs", type=int, default=1, help="seeds trained at the same time")
    parser.add_argument("--no-train", action="store_true", help="speed and controller only")
    parser.add_argument(
        "--rescore", action="store_true", help="re-score the shipped networks on held-out starts"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    (config, episode_steps), stem = SWING_RECIPES[args.preset], STEMS[args.preset]
    if args.episode_steps is not None:
        if args.save:
            parser.error("--episode-steps changes the recipe: its runs are not saved (no --save)")
        episode_steps = args.episode_steps
    if args.rescore:
        rescore(stem)
        return

    (bare, bare_cpu), (wrapped, wrapped_cpu) = (
        steps_per_second(SwingEnv()),
        steps_per_second(make_swing()),
    )
    print(
        f"env steps per CPU second (one core): bare SwingEnv {bare_cpu:,.0f}; "
        f"gymnasium.make {wrapped_cpu:,.0f}. Per wall second: {bare:,.0f}; {wrapped:,.0f}"
    )

    env = make_swing()
    controller = PumpingController.for_env(env)
    pump = evaluate_swing(controller, EVAL_EPISODES, EVAL_SEED)["peak_rope_deg"]
    print(
        f"pumping controller, largest angle in 60 s over {len(EVAL_SEEDS)} seeds: "
        f"{np.round(pump, 1).tolist()} (mean {pump.mean():.1f} deg)"
    )

    if args.no_train:
        return
    runs, best = [], None
    # One process per seed, a few at a time (each trains on one torch thread).
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=args.jobs, mp_context=context) as pool:
        jobs = len(args.seeds)
        trained = list(pool.map(_train, args.seeds, [config] * jobs, [episode_steps] * jobs))
    for seed, (run, greedy) in zip(args.seeds, trained, strict=True):
        t20, t45 = run.time_to_reach(20.0), run.time_to_reach(45.0)
        print(
            f"DQN seed {seed}: {run.result.steps} steps in {run.result.wall_time_s:.0f} s; "
            f"first episode at 20 deg after {_fmt(t20)}, at 45 deg after {_fmt(t45)}; "
            f"greedy largest angle {np.round(greedy, 1).tolist()} (mean {greedy.mean():.1f} deg, "
            f"{100 * greedy.mean() / pump.mean():.0f}% of the controller)"
        )
        runs.append((seed, run, greedy))
        if best is None or greedy.mean() > best[2].mean():
            best = (seed, run, greedy)

    held_out = held_out_arrays([greedy_policy(r.result.network) for _, r, _ in runs])
    ctrl_rope = held_out["controller_heldout_rope_deg"].mean()
    ctrl_com = held_out["controller_heldout_com_deg"].mean()
    print(f"controller, held-out starts: peak rope angle {ctrl_rope:.1f} deg, "
          f"centre-of-mass amplitude {ctrl_com:.1f} deg")  # fmt: skip
    rows = zip(args.seeds, held_out["heldout_rope_deg"], held_out["heldout_com_deg"], strict=True)
    for s, rope, com in rows:
        print(f"DQN seed {s}, held-out starts: peak rope angle {rope.mean():.1f} deg "
              f"({100 * rope.mean() / ctrl_rope:.0f}% of the controller; lowest start "
              f"{rope.min():.1f}), centre-of-mass amplitude {com.mean():.1f} deg "
              f"({100 * com.mean() / ctrl_com:.0f}%)")  # fmt: skip

    if args.save:
        seed, run, greedy = best
        save_checkpoint(CHECKPOINT_DIR / f"{stem}.pt", run.result.network, config, SWING_RUN)
        for s, r, _ in runs:
            path = CHECKPOINT_DIR / f"{stem}_seed_{s}.pt"
            save_checkpoint(path, r.result.network, config, SWING_RUN)
        np.savez_compressed(
            CHECKPOINT_DIR / f"{stem}_runs.npz",
            seeds=np.array([s for s, _, _ in runs]),
            max_angles_deg=np.array([r.max_angles_deg for _, r, _ in runs]),
            returns=np.array([r.result.returns for _, r, _ in runs]),
            episode_end_s=np.array([r.episode_end_s for _, r, _ in runs]),
            greedy_deg=np.array([g for _, _, g in runs]),
            eval_seeds=np.array(EVAL_SEEDS),
            controller_deg=pump,
            checkpoint_seed=seed,
            **held_out,
            info=json.dumps(
                {
                    "steps_per_s_bare": bare,
                    "steps_per_s_make": wrapped,
                    "steps_per_cpu_s_bare": bare_cpu,
                    "steps_per_cpu_s_make": wrapped_cpu,
                    "train_wall_s": [r.result.wall_time_s for _, r, _ in runs],
                    "time_to_20_s": [r.time_to_reach(20.0) for _, r, _ in runs],
                    "time_to_45_s": [r.time_to_reach(45.0) for _, r, _ in runs],
                    "episode_steps": episode_steps,
                }
            ),
        )
        print(
            f"saved {stem}.pt (seed {seed}), every seed's network and {stem}_runs.npz "
            f"in {CHECKPOINT_DIR}"
        )


def _train(seed, config, episode_steps):
    torch.set_num_threads(1)
    run = train_swing_dqn(seed, config, episode_steps=episode_steps)
    policy = greedy_policy(run.result.network)
    return run, evaluate_swing(policy, EVAL_EPISODES, EVAL_SEED)["peak_rope_deg"]


def _fmt(seconds):
    return "never" if seconds is None else f"{seconds:.0f} s"


if __name__ == "__main__":
    main()
