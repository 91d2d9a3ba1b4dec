"""DQN beyond CartPole: our presets against Stable-Baselines3 on Acrobot, MountainCar and LunarLander.

For each environment, on held-out seeds (no preset was chosen on them), one run per seed of
each agent, all with the same step budget (rl-baselines3-zoo's for that environment), each process on one
torch thread, two processes at a time:

* ours: ``train_dqn(env_id, preset_for(env_id), seed, run)`` with a greedy check (100 fresh
  episodes) after each training episode whose return reaches the environment's threshold,
  stopping at the first check that passes (``preset_for(env_id)``: :data:`ACROBOT` on
  Acrobot-v1, :data:`MOUNTAINCAR` on MountainCar-v0, :data:`GENERAL` on LunarLander-v3);
  with ``--agents ... general``, also :data:`GENERAL` itself, to see what the environment's
  own preset changes;
* SB3's DQN with rl-baselines3-zoo's hyperparameters for the environment (hyperparams/dqn.yml),
  checked by the same rule (the same greedy evaluation, after each training episode that
  reaches the threshold).

A seed is solved when a check passes: the greedy mean of 100 fresh episodes reaches the
threshold (Acrobot -100, MountainCar -110, LunarLander 200). Printed per environment: seeds
solved, median steps and median seconds to solved (the checks' time left out on both sides),
and the solved networks re-scored on 100 other fresh episodes.

Needs the ``bench`` extra (``pip install -c constraints.txt -e '.[bench]'``: stable-baselines3
and gymnasium's Box2D for LunarLander).

Usage: ``python benchmarks/bench_transfer.py [--envs Acrobot-v1 ...] [--seeds 10]
[--first-seed 500] [--jobs 2] [--agents ours general sb3] [--save [--update]]`` (``--update``: keep what the
shipped file holds of the environments and agents this run does not measure).
"""

import argparse
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from tutorial_lib.dqn import GENERAL, RunConfig, evaluate, preset_for, train_dqn
from tutorial_lib.experiments.runs import map_in_processes

warnings.filterwarnings("ignore", category=DeprecationWarning)

#: rl-baselines3-zoo's DQN hyperparameters (hyperparams/dqn.yml) for Acrobot-v1, which are
#: also its LunarLander-v3's, as SB3's ``DQN`` takes them.
ZOO_ACROBOT_LUNARLANDER = dict(
    learning_rate=6.3e-4, batch_size=128, buffer_size=50_000, learning_starts=0,
    gamma=0.99, target_update_interval=250, train_freq=4, gradient_steps=-1,
    exploration_fraction=0.12, exploration_final_eps=0.1,
    policy_kwargs=dict(net_arch=[256, 256]),
)  # fmt: skip

#: Per environment: the solved threshold, the step budget and rl-baselines3-zoo's DQN
#: hyperparameters, as SB3's ``DQN`` takes them.
ENVIRONMENTS = {
    "Acrobot-v1": dict(
        threshold=-100.0,
        budget=100_000,
        zoo=ZOO_ACROBOT_LUNARLANDER,
    ),
    "MountainCar-v0": dict(
        threshold=-110.0,
        budget=120_000,
        zoo=dict(
            learning_rate=4e-3, batch_size=128, buffer_size=10_000, learning_starts=1000,
            gamma=0.98, target_update_interval=600, train_freq=16, gradient_steps=8,
            exploration_fraction=0.2, exploration_final_eps=0.07,
            policy_kwargs=dict(net_arch=[256, 256]),
        ),
    ),
    "LunarLander-v3": dict(
        threshold=200.0,
        budget=100_000,
        zoo=ZOO_ACROBOT_LUNARLANDER,
    ),
}  # fmt: skip

#: What ``--save`` writes: per environment and agent, each seed's result; our learning curves.
SHIPPED = Path(__file__).resolve().parents[1] / "tutorial_lib/checkpoints/transfer_runs.npz"

# The checks' episodes start from 10 000 + episode (as train_dqn's); the re-scoring's far away.
RESCORE_SEED = 3_000_000


#: Our agents: the environment's preset, and GENERAL (the same on LunarLander-v3).
OURS = {"ours": preset_for, "general": lambda env_id: GENERAL}


def ours(job):
    """One seed of one of our :data:`OURS`: (solved, steps, seconds without checks,
    re-scored mean, the training returns and lengths)."""
    env_id, seed, agent = job
    torch.set_num_threads(1)
    spec = ENVIRONMENTS[env_id]
    run = RunConfig(
        env_id=env_id, max_episodes=None, max_steps=spec["budget"],
        solved_threshold=spec["threshold"], solved_by="greedy_eval", eval_episodes=100,
        stop_when_solved=True,
    )  # fmt: skip
    r = train_dqn(env_id, OURS[agent](env_id), seed=seed, run=run, progress=False)
    curve = (r.returns, r.lengths)
    if not r.solved:
        return False, None, r.wall_time_s - r.eval_time_s, float("nan"), curve
    mean = float(evaluate(r.network, env_id, 100, RESCORE_SEED + 1_000 * seed).mean())
    return True, r.solved_step, r.solved_wall_time_s - r.eval_time_s, mean, curve


class OneObservation(torch.nn.Module):
    """SB3's Q-network, taking one observation as our QNetwork does (it wants a batch)."""

    def __init__(self, q_net):
        super().__init__()
        self.q_net = q_net

    def forward(self, obs):
        return self.q_net(obs.unsqueeze(0)).squeeze(0) if obs.dim() == 1 else self.q_net(obs)


def sb3(job):
    """One seed of SB3's DQN with rl-zoo's settings, checked by the same rule as ours."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    env_id, seed, _ = job
    torch.set_num_threads(1)
    spec = ENVIRONMENTS[env_id]

    class SolvedCheck(BaseCallback):
        """After each training episode that reaches the threshold: the greedy check."""

        def __init__(self):
            super().__init__()
            self.episode, self.eval_time, self.solved_time, self.solved_step = 0, 0.0, None, None

        def _on_training_start(self):
            self.start = time.perf_counter()  # as train_dqn's clock: the model is made

        def _on_step(self):
            for info in self.locals["infos"]:
                if "episode" not in info:
                    continue
                self.episode += 1
                if info["episode"]["r"] < spec["threshold"]:
                    continue
                t0 = time.perf_counter()
                returns = evaluate(q_net, env_id, 100, seed=10_000 + self.episode)
                self.eval_time += time.perf_counter() - t0
                if returns.mean() >= spec["threshold"]:
                    self.solved_time = time.perf_counter() - self.start - self.eval_time
                    self.solved_step = self.num_timesteps
                    return False  # stops the training
            return True

    model = DQN("MlpPolicy", env_id, seed=seed, device="cpu", verbose=0, **spec["zoo"])
    q_net = OneObservation(model.q_net)
    check = SolvedCheck()
    model.learn(total_timesteps=spec["budget"], callback=check)
    if check.solved_time is None:
        seconds = time.perf_counter() - check.start - check.eval_time
        return False, None, seconds, float("nan"), None
    mean = float(evaluate(q_net, env_id, 100, RESCORE_SEED + 1_000 * seed).mean())
    return True, check.solved_step, check.solved_time, mean, None


def keep(shipped, env_id, agent, rows):
    """Put one agent's rows on one environment in the arrays ``--save`` writes (replacing
    what ``shipped`` held of them)."""
    key = f"{env_id}/{agent}"
    for name in [name for name in shipped if name.startswith(f"{key}/")]:
        del shipped[name]
    shipped[f"{key}/solved"] = np.array([r[0] for r in rows])
    shipped[f"{key}/steps"] = np.array([-1 if r[1] is None else r[1] for r in rows])
    shipped[f"{key}/seconds"] = np.array([r[2] for r in rows])
    shipped[f"{key}/rescored"] = np.array([r[3] for r in rows])
    for i, r in enumerate(rows):
        if r[4] is not None:  # our training returns and episode lengths, per seed
            shipped[f"{key}/returns/{i}"], shipped[f"{key}/lengths/{i}"] = r[4]


def report(name, env_id, seeds, rows):
    """Print one agent's rows on one environment and its summary line."""
    for seed, (solved, steps, seconds, mean, _) in zip(seeds, rows, strict=True):
        what = (
            f"solved at {steps} steps, {seconds:.1f} s"
            if solved
            else f"not solved ({seconds:.0f} s)"
        )
        print(f"  {name} seed {seed}: {what}; re-scored greedy mean {mean:.1f}", flush=True)
    solved = [r for r in rows if r[0]]
    steps = np.median([r[1] for r in solved]) if solved else float("nan")
    seconds = np.median([r[2] for r in solved]) if solved else float("nan")
    rescored = np.median([r[3] for r in solved]) if solved else float("nan")
    print(f"{env_id} {name}: solved {len(solved)}/{len(rows)}; median steps to solved {steps:.0f}; "
          f"median seconds to solved {seconds:.1f}; median re-scored mean {rescored:.1f}",
          flush=True)  # fmt: skip
    return len(solved), seconds


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=list(ENVIRONMENTS), choices=list(ENVIRONMENTS))
    parser.add_argument("--seeds", type=int, default=10)
    # the presets were chosen on seeds 0-5: measure them on seeds no choice used
    parser.add_argument("--first-seed", type=int, default=500)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--agents", nargs="+", default=["ours", "sb3"], choices=[*OURS, "sb3"],
                        help="ours: the environment's preset; general: GENERAL; sb3: SB3's DQN")  # fmt: skip
    parser.add_argument("--save", action="store_true", help=f"write {SHIPPED} for the book")
    parser.add_argument("--update", action="store_true",
                        help=f"with --save: replace only what this run measured in {SHIPPED}")  # fmt: skip
    args = parser.parse_args()
    print(f"python {platform.python_version()}, torch {torch.__version__}, {os.cpu_count()} cpus, "
          f"{args.jobs} processes of one torch thread each, load average {os.getloadavg()[0]:.2f}")  # fmt: skip
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    table, shipped = [], {"seeds": np.array(seeds)}
    if args.update:
        with np.load(SHIPPED) as old:
            if list(old["seeds"]) != seeds:
                parser.error(f"--update: {SHIPPED} holds seeds {list(old['seeds'])}, not {seeds}")
            shipped = dict(old)
    for env_id in args.envs:
        spec = ENVIRONMENTS[env_id]
        print(f"== {env_id}: budget {spec['budget']} steps, solved at a greedy mean of "
              f"{spec['threshold']:g} over 100 fresh episodes, seeds {seeds[0]}-{seeds[-1]}")  # fmt: skip
        start, results = time.perf_counter(), {}
        for agent in args.agents:
            jobs = [(env_id, seed, agent) for seed in seeds]
            rows = list(map_in_processes(sb3 if agent == "sb3" else ours, jobs, args.jobs))
            results[agent] = report(agent, env_id, seeds, rows)
            keep(shipped, env_id, agent, rows)
        table.append((env_id, results))
        print(f"  ({time.perf_counter() - start:.0f} s)")
    print(
        "\n| environment | "
        + " | ".join(f"{a}: solved | {a}: median s" for a in args.agents)
        + " |"
    )
    print("|---|" + "---|---|" * len(args.agents))
    for env_id, results in table:
        cells = [f"{n}/{args.seeds} | {s:.1f}" for n, s in results.values()]
        print(f"| {env_id} | " + " | ".join(cells) + " |")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    if args.save:
        np.savez_compressed(SHIPPED, **shipped)
        print(f"wrote {SHIPPED}")


if __name__ == "__main__":
    main()
