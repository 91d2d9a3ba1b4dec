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

With ``--cuts`` it times, in the same run, each way of doing a part both ways, before and
after, on the same network and batches, the two interleaved so that they share the machine's
mood: the plain PyTorch defaults against what ``train_dqn`` does (fused Adam, acting under
``inference_mode``, the targets of a whole batch in one forward pass), and candidate cuts
that ``train_dqn`` does not make, with what each would save per environment step.

With ``--levers`` it times ``train_dqn`` itself per environment step for the preset with other
widths and gradient-step periods: the recipe's levers, which cost steps as well as seconds.

``--save`` writes what was measured as the preset's entry of ``step_times.json``.

Usage: ``python benchmarks/bench_step.py [--preset TUNED] [--steps 20000] [--warm 5000]
[--compile] [--cuts] [--levers] [--save]``
"""

import argparse
import copy
import dataclasses
import json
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
    Batch,
    Steps,
    dqn_targets,
    greedy_action,
    guide_replay_targets,
    make_network,
    replay_step,
    train_dqn,
)
from tutorial_lib.experiments.tuning_steps import STEP_TIMES_FILE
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


def timed_loop(config, steps, warm, seed=0, plain=False):
    """``train_dqn``'s loop, part by part, for ``steps`` environment steps after ``warm``
    steps of random actions filled the memory. Returns the :class:`Timer`.

    With ``plain``, PyTorch's defaults where ``train_dqn`` departs from them (as CleanRL's
    ``dqn.py`` is written): Adam's for-loop step, and the greedy forward pass tracked by
    autograd."""
    env = gym.make("CartPole-v1")
    network = make_network(4, 2, config, seed)
    target_network = copy.deepcopy(network)
    optimizer = torch.optim.Adam(network.parameters(), lr=config.lr, fused=not plain)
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
            elif plain:
                action = int(network(torch.as_tensor(obs)).argmax())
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


def paired(before, after, calls=2000, rounds=7):
    """Median microseconds per call of ``before()`` and of ``after()``, over ``rounds`` rounds
    of ``calls`` calls each, the two taking turns within every round."""
    times = {before: [], after: []}
    for f in (before, after):
        for _ in range(calls // 10):
            f()  # warm up: allocations, caches
    for _ in range(rounds):
        for f in (before, after):
            start = time.perf_counter()
            for _ in range(calls):
                f()
            times[f].append(1e6 * (time.perf_counter() - start) / calls)
    return float(np.median(times[before])), float(np.median(times[after]))


def cut_pairs(config, seed=0):
    """The pairs that ``--cuts`` times: ``(part, before, after, in train_dqn?, calls per
    environment step, before(), after(), calls per round)``, on one network, its gradients and
    a full memory. (The guide's targets, a forward pass per transition, take 200 calls a round;
    the others 2 000.)"""
    rng = np.random.default_rng(seed)
    memory, endings = ReplayBuffer(50_000, 4), ReplayBuffer(50_000, 4)
    for i in range(20_000):
        obs, next_obs = rng.normal(size=4), rng.normal(size=4)
        memory.add(obs, int(rng.integers(2)), 1.0, next_obs, i % 50 == 0)
        if i % 50 == 0:
            endings.add(obs, int(rng.integers(2)), 1.0, next_obs, True)
    network = make_network(4, 2, config, seed)
    target_network = copy.deepcopy(network)
    batch = memory.sample(config.batch_size, rng)
    loss = nn.functional.smooth_l1_loss(network(batch.obs).max(1).values, batch.rewards)
    loss.backward()  # gradients in place, for the clipping and the optimisers
    params = list(network.parameters())
    plain_adam = torch.optim.Adam(params, lr=1e-9)  # a tiny rate: the weights barely move
    fused_adam = torch.optim.Adam(params, lr=1e-9, fused=True)
    obs = torch.as_tensor(rng.normal(size=4), dtype=torch.float32)
    per_update = 1 / config.train_every.n
    gamma_n = config.gamma**config.n_step

    def act_tracked():
        return int(network(obs).argmax())

    def act_no_grad():
        with torch.no_grad():
            return int(network(obs).argmax())

    n_endings = config.endings_per_batch

    def endings_in_one():
        rows = rng.integers(0, len(memory), size=config.batch_size - n_endings)
        ends = rng.integers(0, len(endings), size=n_endings)
        fields = [f.name for f in dataclasses.fields(Batch)]
        return Batch(**{
            f: torch.from_numpy(np.concatenate([getattr(memory, f)[rows], getattr(endings, f)[ends]]))
            for f in fields
        })  # fmt: skip

    pairs = [
        ("Adam step", "for-loop (default)", "fused=True", True, per_update,
         plain_adam.step, fused_adam.step, 2000),
        ("greedy action", "autograd tracking", "inference_mode", True, 1.0,
         act_tracked, lambda: greedy_action(network, obs), 2000),
        ("greedy action", "no_grad", "inference_mode", True, 1.0,
         act_no_grad, lambda: greedy_action(network, obs), 2000),
        ("targets", "one transition at a time", "one forward pass", True, per_update,
         lambda: guide_replay_targets(target_network, batch, gamma_n),
         lambda: dqn_targets(batch, target_network, gamma_n), 200),
        ("clip_grad_norm_", "parameters()", "a stored list", False, per_update,
         lambda: nn.utils.clip_grad_norm_(network.parameters(), 10.0),
         lambda: nn.utils.clip_grad_norm_(params, 10.0), 2000),
        ("clip_grad_norm_", "foreach=None", "foreach=True", False, per_update,
         lambda: nn.utils.clip_grad_norm_(params, 10.0),
         lambda: nn.utils.clip_grad_norm_(params, 10.0, foreach=True), 2000),
    ]  # fmt: skip
    if n_endings:  # the preset's batches hold endings: two ways of putting them in
        pairs.append((
            f"batch with {n_endings} endings", "two samples, torch.cat", "one np.concatenate",
            False, per_update,
            lambda: sample_with_endings(memory, endings, config.batch_size, n_endings, rng),
            endings_in_one, 2000,
        ))  # fmt: skip
    return pairs


def before_after(config, steps, warm):
    """``--cuts``: the loop part by part with PyTorch's defaults (before) and as ``train_dqn``
    runs it (after), microseconds per environment step; printed, and returned as two dicts."""
    timers = {"before": timed_loop(config, steps, warm, plain=True),
              "after": timed_loop(config, steps, warm)}  # fmt: skip
    parts = {key: {name: 1e6 * seconds / steps for name, seconds in timer.total.items()}
             for key, timer in timers.items()}  # fmt: skip
    print(f"\n{'part, us per env step':40s} {'before: defaults':>17s} {'after: train_dqn':>17s}")
    for name in parts["after"]:
        print(f"{name:40s} {parts['before'][name]:17.1f} {parts['after'][name]:17.1f}")
    sums = [sum(parts[key].values()) for key in ("before", "after")]
    print(f"{'sum of the parts':40s} {sums[0]:17.1f} {sums[1]:17.1f}")
    return parts


def cuts(config, step_us):
    """``--cuts``: each pair's microseconds per call and what it saves per environment step
    (and as a share of ``step_us``); printed, and returned as a list of dicts."""
    print(f"\n{'part':24s} {'before':26s} {'after':18s} {'us before':>9s} {'us after':>8s} "
          f"{'saves us/step':>13s} {'share':>6s}  in train_dqn")  # fmt: skip
    rows = []
    for part, before, after, used, per_step, f_before, f_after, calls in cut_pairs(config):
        t_before, t_after = paired(f_before, f_after, calls=calls)
        saved = (t_before - t_after) * per_step
        print(f"{part:24s} {before:26s} {after:18s} {t_before:9.1f} {t_after:8.1f} "
              f"{saved:13.1f} {saved / step_us:6.1%}  {'yes' if used else 'no'}")  # fmt: skip
        rows.append({"part": part, "before": before, "after": after, "us_before": t_before,
                     "us_after": t_after, "saves_us_per_step": saved,
                     "in_train_dqn": used})  # fmt: skip
    return rows


LEVERS = [((64, 64), 4), ((128, 128), 4), ((256, 256), 4), ((64, 64), 1), ((128, 128), 1),
          ((256, 256), 1)]  # fmt: skip


def levers(config, steps):
    """``--levers``: ``train_dqn``'s microseconds per environment step for other widths and
    gradient-step periods of the preset (its batch size and everything else kept)."""
    print(f"\n{'hidden':12s} {'gradient step every':>20s} {'us per env step':>16s}")
    rows = []
    for hidden, every in LEVERS:
        us = 1e6 * whole_loop(config.replace(hidden=hidden, train_every=Steps(every)), steps)
        print(f"{str(hidden):12s} {every:20d} {us:16.1f}")
        rows.append({"hidden": list(hidden), "train_every": every, "us_per_step": us})
    return rows


def save(preset, measured, path=STEP_TIMES_FILE):
    """Write ``measured`` as ``preset``'s entry of the shipped file, keeping the others."""
    shipped = json.loads(path.read_text()) if path.exists() else {"presets": {}}
    shipped.update(script="benchmarks/bench_step.py", date=time.strftime("%Y-%m-%d"),
                   python=platform.python_version(), torch=torch.__version__,
                   cpus=os.cpu_count())  # fmt: skip
    shipped["presets"][preset] = measured
    path.write_text(json.dumps(shipped, indent=1) + "\n")
    print(f"saved {preset} in {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="TUNED")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--warm", type=int, default=5_000)
    parser.add_argument("--compile", action="store_true")
    parser.add_argument("--cuts", action="store_true")
    parser.add_argument("--levers", action="store_true")
    parser.add_argument("--save", action="store_true", help=f"write {STEP_TIMES_FILE.name}")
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
    measured = {"train_every": config.train_every.n, "steps": args.steps,
                "train_dqn_us_per_step": whole}  # fmt: skip
    if args.compile:
        times = compiled_update(config)
        for name, (per_update, first) in times.items():
            print(f"replay_step, {name:9s}: {1e6 * per_update:7.1f} us per update "
                  f"(first two updates: {first:.2f} s)")  # fmt: skip
        measured["compile"] = {name: {"us_per_update": 1e6 * per_update, "first_two_s": first}
                               for name, (per_update, first) in times.items()}  # fmt: skip
    if args.cuts:
        measured["parts"] = before_after(config, args.steps, args.warm)
        measured["cuts"] = cuts(config, whole)
    if args.levers:
        measured["levers"] = levers(config, args.warm + args.steps)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    if args.save:
        save(args.preset, measured)


if __name__ == "__main__":
    main()
