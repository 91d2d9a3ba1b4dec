"""Many DQN runs at once (Chapter 4 of the book: the many-seed studies).

:func:`train_dqn_batched` trains one agent per (config, seed) pair in a single
process: the agents' networks are stacked along a first axis (a weight tensor
of shape ``(agents, inputs, outputs)``, applied with one ``torch.baddbmm``),
and their CartPoles are the columns of one Gymnasium ``CartPoleVectorEnv``.
Each agent keeps its own random streams, memory, optimiser state and
counters, built exactly as :func:`tutorial_lib.dqn.train_dqn` builds them, so
agent ``(config, seed)`` takes the same actions and learns the same weights as
``train_dqn(env_id, config, seed)`` (up to float rounding in the batched
matrix products). The readable algorithm is in :mod:`tutorial_lib.dqn`; this
module is only the bookkeeping that runs it many times in parallel.

Configs trained together may differ only in their activations (that is what
the guide's study varies); everything else must be equal, because the agents
share one clock. Only one-step transitions (``n_step=1``) are supported.
"""

from __future__ import annotations

import dataclasses
import math
import time

import gymnasium as gym
import numpy as np
import torch
from gymnasium.utils import seeding
from torch import nn

from tutorial_lib._cartpoles import CartPoles
from tutorial_lib._progress import progress_bar
from tutorial_lib._validate import check_positive_int
from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn import (
    NUMPY_ACTIVATIONS,
    DQNConfig,
    ExplorationNoise,
    QNetwork,
    TrainResult,
    _greedy_check,
    _solved_levels,
    epsilon_at,
    make_network,
    seed_streams,
)

__all__ = ["StackedQNetwork", "train_dqn_batched"]

_ADAM_BETAS = (0.9, 0.999)  # torch's defaults, as train_dqn uses


_TORCH_ACTIVATIONS = {
    "tanh": torch.tanh,
    "relu": torch.relu,
    "sigmoid": torch.sigmoid,
    "elu": nn.functional.elu,
}


def _plan(names):
    """Runs ``[(kind, start, stop)]`` of agents sharing an activation, computed once.

    Agents are ordered config by config, so each config is one contiguous run and
    an activation is applied to a slice, never to scattered rows.
    """
    kinds = ["linear" if n is None else n for n in names]
    runs, start = [], 0
    for i in range(1, len(kinds) + 1):
        if i == len(kinds) or kinds[i] != kinds[start]:
            runs.append((kinds[start], start, i))
            start = i
    return runs


def _apply_torch(plan, x):
    parts = [
        x[a:b] if kind == "linear" else _TORCH_ACTIVATIONS[kind](x[a:b]) for kind, a, b in plan
    ]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


def _apply_numpy_inplace(plan, x):
    for kind, a, b in plan:
        if kind == "relu":
            np.maximum(x[a:b], 0.0, out=x[a:b])
        elif kind == "tanh":
            np.tanh(x[a:b], out=x[a:b])
        elif kind != "linear":
            x[a:b] = NUMPY_ACTIVATIONS[kind](x[a:b])
    return x


class StackedQNetwork:
    """Many :class:`~tutorial_lib.dqn.QNetwork` s of one shape as stacked tensors.

    Args:
        networks: list of QNetworks with equal layer sizes (activations may differ).
    """

    def __init__(self, networks):
        first = networks[0]
        self.n_agents = len(networks)
        self.activations = [net.activation for net in networks]
        self.output_activations = [net.output_activation for net in networks]
        self.weights, self.biases = [], []
        linears = [[m for m in net.layers if isinstance(m, nn.Linear)] for net in networks]
        for layer in range(len(first.hidden) + 1):
            # nn.Linear stores W as (out, in); stack W^T so that x @ W works per agent
            w = torch.stack([lin[layer].weight.detach().T for lin in linears]).contiguous()
            b = torch.stack([lin[layer].bias.detach().unsqueeze(0) for lin in linears])
            self.weights.append(w.requires_grad_(True))
            self.biases.append(b.contiguous().requires_grad_(True))
        self.template = first
        self._plans = [_plan(self.activations), _plan(self.output_activations)]

    def parameters(self):
        """All stacked tensors (weights and biases, layer by layer)."""
        return [t for pair in zip(self.weights, self.biases, strict=True) for t in pair]

    def __call__(self, x, params=None):
        """Q-values of shape ``(agents, batch, n_actions)`` for x ``(agents, batch, obs_dim)``."""
        params = self.parameters() if params is None else params
        n_layers = len(params) // 2
        for layer in range(n_layers):
            w, b = params[2 * layer], params[2 * layer + 1]
            x = torch.baddbmm(b, x, w)
            x = _apply_torch(self._plans[0 if layer < n_layers - 1 else 1], x)
        return x

    def numpy_views(self):
        """numpy views of the weights (they follow in-place updates) for fast acting."""
        return [p.detach().numpy() for p in self.parameters()]

    def act_numpy(self, obs, views):
        """Greedy actions for obs ``(agents, obs_dim)``, computed in numpy."""
        x = obs[:, None, :]
        n_layers = len(views) // 2
        for layer in range(n_layers):
            x = np.matmul(x, views[2 * layer])
            x += views[2 * layer + 1]
            _apply_numpy_inplace(self._plans[0 if layer < n_layers - 1 else 1], x)
        return x[:, 0, :].argmax(axis=1)

    def network(self, i, params=None):
        """Agent ``i`` as a plain QNetwork (a copy of its weights)."""
        params = self.parameters() if params is None else params
        t = self.template
        net = QNetwork(
            t.obs_dim, t.n_actions, t.hidden, self.activations[i], self.output_activations[i]
        )
        linears = [m for m in net.layers if isinstance(m, nn.Linear)]
        with torch.no_grad():
            for layer, lin in enumerate(linears):
                lin.weight.copy_(params[2 * layer][i].T)
                lin.bias.copy_(params[2 * layer + 1][i, 0])
        return net


def _check_compatible(configs):
    def strip(c):
        return dataclasses.replace(c, activation="tanh", output_activation=None, env_id=None)

    base = strip(configs[0])
    for c in configs[1:]:
        if strip(c) != base:
            raise ValueError(
                "configs trained together may differ only in activation and output_activation"
            )


def train_dqn_batched(env_id, configs, seeds, progress=False):
    """Train one DQN per (config, seed) on a CartPole, all at once.

    Args:
        env_id: ``"CartPole-v0"`` or ``"CartPole-v1"``.
        configs: a :class:`~tutorial_lib.dqn.DQNConfig` or a list of them that
            differ only in activations.
        seeds: list of integer seeds.
        progress: show a progress bar (of episodes, or steps for a step budget).

    Returns:
        list: ``results[c][s]``, the :class:`~tutorial_lib.dqn.TrainResult` of
        config ``c`` and seed ``s``, as :func:`~tutorial_lib.dqn.train_dqn`
        would return it, except that ``wall_time_s`` and
        ``solved_wall_time_s`` are times of the whole batched run.
    """
    if not (isinstance(env_id, str) and env_id.startswith("CartPole-v")):
        raise ValueError(f"env_id must be a CartPole id such as 'CartPole-v1', got {env_id!r}")
    spec = gym.spec(env_id)
    single = isinstance(configs, DQNConfig)
    configs = [configs] if single else list(configs)
    if not configs or not all(isinstance(c, DQNConfig) for c in configs):
        raise ValueError("configs must be a DQNConfig or a non-empty list of DQNConfig")
    _check_compatible(configs)
    if configs[0].n_step != 1:
        raise ValueError(
            f"n_step must be 1 for train_dqn_batched (it stores one-step transitions), "
            f"got {configs[0].n_step}; train n-step configs with tutorial_lib.dqn.train_dqn"
        )
    seeds = [check_positive_int("seeds", s, minimum=0) for s in seeds]
    if not seeds:
        raise ValueError("seeds must be a non-empty list of integers")
    agents = [(c, s) for c in configs for s in seeds]
    cfg = configs[0]
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        results = _run(env_id, spec, cfg, agents, progress)
    finally:
        torch.set_num_threads(threads)
    return [results[i * len(seeds) : (i + 1) * len(seeds)] for i in range(len(configs))]


def _run(env_id, spec, cfg, agents, progress):
    n = len(agents)
    obs_dim, n_actions, block = 4, 2, spec.max_episode_steps
    threshold, trigger = _solved_levels(cfg, spec)  # the same for every agent
    max_episodes = cfg.max_episodes or math.inf
    max_steps = cfg.max_steps or math.inf
    arange = np.arange(n)

    # Per-agent pieces, each made exactly as train_dqn makes them.
    online = StackedQNetwork([make_network(obs_dim, n_actions, c, s) for c, s in agents])
    params = online.parameters()
    views = online.numpy_views()  # acting in numpy: cheaper than torch for tiny batches
    use_target = cfg.target_update_every > 0
    target_params = [p.detach().clone() for p in params] if use_target else None
    adam_m = [torch.zeros_like(p) for p in params]
    adam_v = [torch.zeros_like(p) for p in params]
    streams = [seed_streams(s) for _, s in agents]
    noises = [ExplorationNoise(seq, n_actions, block) for seq, _ in streams]
    replay_rngs = [rng for _, rng in streams]
    env_rngs = [seeding.np_random(s)[0] for _, s in agents]  # = env.reset(seed=s)

    # one ring buffer per agent; row ``cap`` is scratch where idle agents write
    cap = cfg.buffer_capacity
    # A transition is one float32 row [obs, next_obs, reward, action, terminated]
    # (actions and 0/1 flags are exact in float32): one write per step, not five.
    buf = np.zeros((n, cap + 1, 2 * obs_dim + 3), dtype=np.float32)
    row = np.zeros((n, 2 * obs_dim + 3), dtype=np.float32)  # this step's transitions
    buf_ptr = np.zeros(n, dtype=np.int64)
    buf_size = np.zeros(n, dtype=np.int64)

    returns = [[] for _ in range(n)]
    lengths = [[] for _ in range(n)]
    epsilons = [[] for _ in range(n)]
    losses = [[] for _ in range(n)]
    solved_episode, solved_step = [None] * n, [None] * n
    solved_time, last_eval = [None] * n, [None] * n
    eval_time = [0.0] * n
    steps = np.zeros(n, dtype=np.int64)
    grad_steps = np.zeros(n, dtype=np.int64)
    alive = np.ones(n, dtype=bool)  # still training
    ep_return = np.zeros(n)
    ep_length = np.zeros(n, dtype=np.int64)
    coins = np.zeros((n, block))
    rand_actions = np.zeros((n, block), dtype=np.int64)

    venv = CartPoles(n, block)  # each agent's start state is set below
    obs = np.zeros((n, obs_dim), dtype=np.float32)
    eps_now = np.zeros(n)

    def start_episode(i):
        # CartPoleEnv.reset draws its start state so; the env's rng continues
        venv.state[:, i] = env_rngs[i].uniform(low=-0.05, high=0.05, size=(4,))
        venv.steps[i] = 0
        obs[i] = venv.state[:, i].astype(np.float32)
        noise = noises[i]
        noise.new_episode()
        coins[i], rand_actions[i] = noise.coins, noise.random_actions
        epsilons[i].append(epsilon_at(agents[i][0], len(returns[i]), int(steps[i])))
        eps_now[i] = epsilons[i][-1]  # the guide schedule: fixed for an episode
        ep_return[i], ep_length[i] = 0.0, 0

    def replay(mask):
        for _ in range(cfg.gradient_steps):
            _replay_once(mask)

    def _replay_once(mask):
        who = np.flatnonzero(mask)
        b = cfg.batch_size
        idx = np.zeros((n, b), dtype=np.int64)
        weight = np.zeros((n, b), dtype=np.float32)
        for i in who:
            k = int(min(buf_size[i], b))
            idx[i, :k] = replay_rngs[i].integers(0, buf_size[i], size=k)
            weight[i, :k] = 1.0
        rows = arange[:, None]
        sample = buf[rows, idx]
        o = torch.from_numpy(sample[..., :obs_dim])
        nxt = torch.from_numpy(sample[..., obs_dim : 2 * obs_dim])
        r = torch.from_numpy(sample[..., 2 * obs_dim])
        a = torch.from_numpy(sample[..., 2 * obs_dim + 1].astype(np.int64))
        term = torch.from_numpy(sample[..., 2 * obs_dim + 2] != 0)
        w = torch.from_numpy(weight)
        with torch.no_grad():
            next_q = online(nxt, target_params if use_target else params)
            if cfg.double_dqn:
                best = online(nxt).argmax(dim=-1, keepdim=True)
                next_q = next_q.gather(-1, best)
            targets = bellman_target(r, next_q, term, cfg.gamma)
        q = online(o).gather(-1, a.unsqueeze(-1)).squeeze(-1)
        if cfg.loss == "huber":
            err = nn.functional.smooth_l1_loss(q, targets, reduction="none")
        else:
            err = (q - targets) ** 2
        per_agent = (err * w).sum(dim=1) / w.sum(dim=1).clamp(min=1.0)
        for p in params:
            p.grad = None
        per_agent[torch.from_numpy(mask)].sum().backward()
        grads = [p.grad for p in params]
        if cfg.max_grad_norm is not None:
            # clip each agent's gradient norm, as clip_grad_norm_ does per network
            norms = torch.sqrt(sum(g.pow(2).sum(dim=(1, 2)) for g in grads))
            coef = (cfg.max_grad_norm / (norms + 1e-6)).clamp(max=1.0).view(n, 1, 1)
            grads = [g * coef for g in grads]
        grad_steps[mask] += 1
        _masked_adam(grads, mask)
        values = per_agent.detach().numpy()
        for i in who:
            losses[i].append(float(values[i]))
        if use_target:
            update = mask & (grad_steps % cfg.target_update_every == 0)
            if update.any():
                u = torch.from_numpy(update).view(n, 1, 1)
                with torch.no_grad():
                    for t, p in zip(target_params, params, strict=True):
                        t.copy_(torch.where(u, t.lerp(p, cfg.tau), t))

    def _masked_adam(grads, mask):
        # torch.optim.Adam's update, for the agents in mask only (the others keep
        # their weights and moments); each agent's step count and decayed lr.
        beta1, beta2 = _ADAM_BETAS
        t = torch.from_numpy(np.maximum(grad_steps, 1)).to(torch.float64)
        lr = cfg.lr / (1.0 + cfg.lr_decay * (t - 1))
        step_size = (lr / (1 - beta1**t)).to(torch.float32).view(n, 1, 1)
        bc2_sqrt = torch.sqrt(1 - beta2**t).to(torch.float32).view(n, 1, 1)
        m_mask = torch.from_numpy(mask).view(n, 1, 1)
        with torch.no_grad():
            for p, g, m, v in zip(params, grads, adam_m, adam_v, strict=True):
                m.copy_(torch.where(m_mask, m.lerp(g, 1 - beta1), m))
                v.copy_(torch.where(m_mask, v * beta2 + (1 - beta2) * g * g, v))
                denom = v.sqrt() / bc2_sqrt + cfg.adam_eps
                p.sub_(torch.where(m_mask, step_size * m / denom, torch.zeros_like(p)))

    def check_solved(i, episode):
        c = agents[i][0]
        if solved_episode[i] is not None or threshold is None:
            return
        if c.solved_by == "train_mean":
            window = returns[i][-c.solved_window :]
            ok = len(window) == c.solved_window and np.mean(window) >= threshold
        else:
            ok = False
            if returns[i][-1] >= trigger:
                last_eval[i], seconds = _greedy_check(
                    online.network(i), env_id, c, episode, threshold
                )
                eval_time[i] += seconds
                ok = last_eval[i].mean() >= threshold
        if ok:
            solved_episode[i], solved_step[i] = episode, int(steps[i])
            solved_time[i] = time.perf_counter() - start

    def record_episode(i):
        returns[i].append(float(ep_return[i]))
        lengths[i].append(int(ep_length[i]))

    def keeps_training(i):
        """After agent i's episode: the solved check, then whether it goes on."""
        check_solved(i, len(returns[i]) - 1)
        if solved_episode[i] is not None and agents[i][0].stop_when_solved:
            return False
        return len(returns[i]) < max_episodes and steps[i] < max_steps

    # Episode mode, epsilon fixed per episode, no step budget (the guide's recipe):
    # a faster loop, play_round.
    fast_rounds = (
        cfg.train_unit == "episode" and cfg.epsilon_schedule == "guide" and cfg.max_steps is None
    )
    width = buf.shape[2]
    round_rows = np.zeros((block, n, width), dtype=np.float32) if fast_rounds else None

    def play_round():
        """Episode mode: every alive agent plays one episode, then the round ends.

        Why a second loop: in episode mode the agents replay only between
        rounds, so nothing but the carts changes within a round. The steps'
        transitions go into a round-local array (one cheap slice per step) and
        into each agent's memory when the round ends; the general loop below
        writes into every agent's memory, and updates every counter, at every
        step, several times more numpy calls per step than this loop. The
        transitions, and so the runs, are the same.
        """
        nonlocal obs
        playing = alive.copy()
        ep_length[:] = 0
        for k in range(block):  # an episode is at most ``block`` steps
            greedy = online.act_numpy(obs, views)
            actions = np.where(coins[:, k] < eps_now, rand_actions[:, k], greedy)
            next_obs, reward, terminated, truncated = venv.step(actions)
            rows = round_rows[k]
            rows[:, :obs_dim], rows[:, obs_dim : 2 * obs_dim] = obs, next_obs
            rows[:, 2 * obs_dim], rows[:, 2 * obs_dim + 1] = reward, actions
            rows[:, 2 * obs_dim + 2] = terminated | (truncated & cfg.truncation_is_terminal)
            ep_length[:] += playing
            playing &= ~(terminated | truncated)
            obs = next_obs  # (idle agents' observations are not used)
            if not playing.any():
                break
        for i in np.flatnonzero(alive):
            length = int(ep_length[i])
            buf[i, (buf_ptr[i] + np.arange(length)) % cap] = round_rows[:length, i]
            buf_ptr[i] = (buf_ptr[i] + length) % cap
            buf_size[i] = min(buf_size[i] + length, cap)
            steps[i] += length
            ep_return[i] = float(round_rows[:length, i, 2 * obs_dim].sum(dtype=np.float64))

    episode_mode = cfg.train_unit == "episode"
    by_episode = cfg.max_episodes is not None
    linear = cfg.epsilon_schedule == "linear"
    start = time.perf_counter()
    with progress_bar(cfg.max_episodes if by_episode else cfg.max_steps, desc=f"DQN x{n}",
                      enabled=progress, unit="episode" if by_episode else "step") as bar:  # fmt: skip
        for i in range(n):
            start_episode(i)
        running = alive.copy()  # playing an episode now
        finished = np.zeros(n, dtype=bool)  # episode mode: finished this round
        while running.any():
            if fast_rounds:
                play_round()
                for i in np.flatnonzero(alive):
                    record_episode(i)
                finished[:] = alive
                running[:] = False
            else:
                # the general loop: one step of every agent at a time
                # ALGO: epsilon-greedy for every agent at once
                if linear:  # linear_epsilon, vectorised (same float arithmetic)
                    fraction = np.minimum(1.0, steps / cfg.exploration_steps)
                    eps_now = cfg.epsilon_start + fraction * (cfg.epsilon_end - cfg.epsilon_start)
                greedy = online.act_numpy(obs, views)
                t = np.minimum(ep_length, block - 1)
                explore = coins[arange, t] < eps_now
                actions = np.where(explore, rand_actions[arange, t], greedy)
                next_obs, reward, terminated, truncated = venv.step(actions)
                end_future = terminated | (truncated & cfg.truncation_is_terminal)
                # store the transitions of the agents that are playing
                slot = np.where(running, buf_ptr, cap)
                row[:, :obs_dim], row[:, obs_dim : 2 * obs_dim] = obs, next_obs
                row[:, 2 * obs_dim], row[:, 2 * obs_dim + 1], row[:, 2 * obs_dim + 2] = (
                    reward, actions, end_future
                )  # fmt: skip
                buf[arange, slot] = row
                buf_ptr += running  # (< cap before, so the modulo only wraps the end)
                buf_ptr %= cap
                np.minimum(buf_size + running, cap, out=buf_size)
                steps += running
                ep_return += reward * running
                ep_length += running
                np.copyto(obs, next_obs, where=running[:, None])
                done = (terminated | truncated) & running
                if not episode_mode:
                    train = (
                        running & (steps % cfg.train_every == 0) & (buf_size >= cfg.learning_starts)
                    )
                    if train.any():
                        replay(train)
                # a step budget that ends mid-episode: that episode is not counted
                if cfg.max_steps is not None:
                    cut = running & ~done & (steps >= max_steps)
                    alive[cut] = running[cut] = False
                if not by_episode:
                    bar.update(1)
                if not episode_mode:
                    for i in np.flatnonzero(done):
                        record_episode(i)
                        if keeps_training(i):
                            start_episode(i)
                        else:
                            alive[i] = running[i] = False
                    if by_episode and done.any():
                        bar.n = min(len(r) for r in returns)
                        bar.refresh()
                    continue
                # episode mode: agents wait for the round to end, then replay together
                for i in np.flatnonzero(done):
                    record_episode(i)
                finished |= done
                running &= ~done
                if running.any():
                    continue
            counts = np.array([len(r) for r in returns])
            train = finished & (counts % cfg.train_every == 0) & (buf_size >= cfg.learning_starts)
            if train.any():
                replay(train)
            for i in np.flatnonzero(finished):
                if keeps_training(i):
                    start_episode(i)
                else:
                    alive[i] = False
            finished[:] = False
            running = alive.copy()
            if by_episode:
                bar.update(1)

    wall = time.perf_counter() - start
    venv.close()
    results = []
    for i, (c, s) in enumerate(agents):
        results.append(
            TrainResult(
                returns=np.asarray(returns[i], dtype=float),
                lengths=np.asarray(lengths[i], dtype=int),
                epsilons=np.asarray(epsilons[i], dtype=float),
                losses=np.asarray(losses[i], dtype=float),
                solved_episode=solved_episode[i],
                solved_step=solved_step[i],
                wall_time_s=wall,
                solved_wall_time_s=solved_time[i],
                steps=int(steps[i]),
                network=online.network(i),
                config=c,
                seed=s,
                eval_returns=last_eval[i],
                eval_time_s=eval_time[i],
            )
        )
    return results
