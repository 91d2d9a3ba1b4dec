"""Where a DQN step's time goes, on CartPole-v1, one CPU.

Times each part of ``train_dqn``'s loop for a preset (``--preset``, default ``TUNED``), once
its memory holds ``--warm`` transitions, over ``--steps`` environment steps:

- per environment step: choosing the action (epsilon and a greedy forward pass), the
  environment's step, the n-step queue and the memories;
- per update (every ``train_every`` steps): sampling a batch, the targets (the target
  network's forward pass), the online forward pass and the loss, ``backward``, gradient
  clipping, Adam's step and the learning-rate schedule;
- per target copy (every ``target_update_every`` steps): ``load_state_dict``.

Each part is printed in microseconds per call and per environment step (its calls spread over
the steps), and their sum beside the time per step of the whole ``train_dqn`` loop, a fixed
budget with no greedy check (what the parts leave out: the episode log and the progress bar).
With ``--compile`` it also times the update with the network wrapped in ``torch.compile``
(the compile time printed apart) against the same update without.

Usage: ``python benchmarks/bench_step.py [--preset TUNED] [--steps 20000] [--warm 5000]
[--compile]``
"""

import argparse
import copy
import os
import platform
import time
from collections import defaultdict

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from tutorial_lib import dqn
from tutorial_lib.dqn import (
    TUNED_RUN,
    dqn_targets,
    greedy_action,
    make_network,
    replay_step,
    train_dqn,
)
from tutorial_lib.replay import NStepQueue, ReplayBuffer, sample_with_endings


class Timer:
    """Sums the wall time of named parts: ``with timer("part"): ...``."""

    def __init__(self):
        self.total = defaultdict(float)
        self.calls = defaultdict(int)
        self._name = None

    def __call__(self, name):
        self._name = name
        return self

    def __enter__(self):
        self._start = time.perf_counter()

    def __exit__(self, *exc):
        self.total[self._name] += time.perf_counter() - self._start
        self.calls[self._name] += 1


def timed_loop(config, steps, warm, seed=0):
    """``train_dqn``'s loop, part by part, for ``steps`` environment steps after ``warm``
    steps of random actions filled the memory. Returns the :class:`Timer`."""
    env = gym.make("CartPole-v1")
    network = make_network(4, 2, config, seed)
    target_network = copy.deepcopy(network)
    optimizer = torch.optim.Adam(network.parameters(), lr=config.lr, fused=True)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda k: 1.0)
    buffer = ReplayBuffer(config.buffer_capacity, 4)
    endings = ReplayBuffer(config.buffer_capacity, 4)
    queue = NStepQueue(config.n_step, config.gamma)
    rng = np.random.default_rng(seed)
    gamma_n = config.gamma**config.n_step
    timer = Timer()
    obs, _ = env.reset(seed=seed)
    for step in range(1, warm + steps + 1):
        measured = step > warm
        t = timer if measured else Timer()
        with t("act: epsilon and greedy forward"):
            if step <= warm or rng.random() < 0.1:
                action = int(rng.integers(2))
            else:
                action = greedy_action(network, obs)
        with t("env.step"):
            next_obs, reward, terminated, truncated, _ = env.step(action)
        with t("n-step queue and memories"):
            for transition in queue.push(obs, action, reward, next_obs, terminated, truncated):
                buffer.add(*transition)
                if transition[-1]:
                    endings.add(*transition)
        obs = next_obs
        if terminated or truncated:
            with t("env.reset"):
                obs, _ = env.reset()
        if not measured or step % config.train_every.n != 0:
            continue
        with t("update: sample a batch"):
            batch = sample_with_endings(
                buffer, endings, config.batch_size, config.endings_per_batch, rng
            )
        with t("update: targets (target net forward)"):
            targets = dqn_targets(batch, target_network, gamma_n)
        with t("update: online forward and loss"):
            q_taken = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
            loss = nn.functional.smooth_l1_loss(q_taken, targets)
        with t("update: zero_grad and backward"):
            optimizer.zero_grad()
            loss.backward()
        with t("update: clip_grad_norm_"):
            nn.utils.clip_grad_norm_(network.parameters(), config.max_grad_norm)
        with t("update: Adam step"):
            optimizer.step()
        with t("update: loss.item and schedule"):
            loss.item()
            scheduler.step()
        if step % config.target_update_every.n == 0:
            with t("target copy (load_state_dict)"):
                target_network.load_state_dict(network.state_dict())
    env.close()
    return timer


def whole_loop(config, steps, seed=0):
    """Seconds per environment step of ``train_dqn`` itself: a fixed budget, no check."""
    run = TUNED_RUN.replace(max_steps=steps, solved_by="train_mean", stop_when_solved=False)
    result = train_dqn("CartPole-v1", config, seed=seed, run=run, progress=False)
    return result.wall_time_s / result.steps


def compiled_update(config, updates=2000, seed=0):
    """Seconds per update (``replay_step``) with the plain network and with it wrapped in
    ``torch.compile``, on the same batches; and the compile time (the first update)."""
    rng = np.random.default_rng(seed)
    buffer = ReplayBuffer(10_000, 4)
    for _ in range(10_000):
        buffer.add(rng.normal(size=4), int(rng.integers(2)), 1.0, rng.normal(size=4), False)
    batches = [buffer.sample(config.batch_size, rng) for _ in range(updates)]
    out = {}
    for name in ("plain", "compiled"):
        network = make_network(4, 2, config, seed)
        target_network = copy.deepcopy(network)
        optimizer = torch.optim.Adam(network.parameters(), lr=config.lr, fused=True)
        if name == "compiled":
            network, target_network = torch.compile(network), torch.compile(target_network)
        start = time.perf_counter()
        replay_step(network, target_network, optimizer, batches[0], config)
        replay_step(network, target_network, optimizer, batches[1], config)
        first = time.perf_counter() - start
        start = time.perf_counter()
        for batch in batches[2:]:
            replay_step(network, target_network, optimizer, batch, config)
        out[name] = ((time.perf_counter() - start) / (updates - 2), first)
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="TUNED")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--warm", type=int, default=5_000)
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if hasattr(os, "sched_setaffinity"):  # one CPU, as the speed targets are
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    config = getattr(dqn, args.preset)
    print(f"python {platform.python_version()}, torch {torch.__version__}, "
          f"load average {os.getloadavg()[0]:.2f}; {args.preset}: a gradient step every "
          f"{config.train_every.n} steps, target copied every "
          f"{config.target_update_every.n}")  # fmt: skip
    timer = timed_loop(config, args.steps, args.warm)
    print(f"{'part':40s} {'us per call':>12s} {'calls':>7s} {'us per env step':>16s}")
    total = 0.0
    for name, seconds in timer.total.items():
        per_step = 1e6 * seconds / args.steps
        total += per_step
        print(f"{name:40s} {1e6 * seconds / timer.calls[name]:12.1f} "
              f"{timer.calls[name]:7d} {per_step:16.1f}")  # fmt: skip
    whole = 1e6 * whole_loop(config, args.warm + args.steps)
    print(f"{'sum of the parts':40s} {'':12s} {'':7s} {total:16.1f}")
    print(f"{'train_dqn, a fixed budget, no check':40s} {'':12s} {'':7s} {whole:16.1f}")
    if args.compile:
        times = compiled_update(config)
        for name, (per_update, first) in times.items():
            print(f"replay_step, {name:9s}: {1e6 * per_update:7.1f} us per update "
                  f"(first two updates: {first:.2f} s)")  # fmt: skip
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
