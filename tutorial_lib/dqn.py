"""The Deep Q-Network (the chapters "The Deep Q-Network" and "Making DQN reliable").

This module is the algorithm, read top to bottom in the spirit of CleanRL's ``dqn.py``:
the maths of one replay (:func:`dqn_targets`, :func:`replay_step`) and the training loop
(:func:`train_dqn`). Its pieces live in small modules beside it, and every name a reader
or a student needs is importable from here:

- :mod:`tutorial_lib.dqn_config` -- the hyperparameters (:class:`DQNConfig`) and a run's
  protocol (:class:`RunConfig`, :data:`DEFAULT_RUN`), with the periods :class:`Steps` and
  :class:`Episodes` and the epsilon schedules :class:`LinearEpsilon` and
  :class:`GuideEpsilon`;
- :mod:`tutorial_lib.dqn_presets` -- the recipes: :data:`GUIDE` and :data:`TUNED` (with their
  protocols :data:`GUIDE_RUN` and :data:`TUNED_RUN`), :data:`STABLE`, :data:`SEARCHED`,
  :data:`QUICK`, :data:`PROMPT` (with :data:`PROMPT_RUN`), :data:`GENERAL`, :data:`ACROBOT`,
  :data:`MOUNTAINCAR`, and :data:`PRESETS` with :func:`preset_for`, the recommended recipe of
  an environment, and :func:`protocol_for`, the protocol a recipe is measured under;
- :mod:`tutorial_lib.dqn_network` -- the network (:class:`QNetwork`), acting greedily,
  and checkpoints;
- :mod:`tutorial_lib.replay` -- the memory (:class:`ReplayBuffer`, fed through
  :class:`NStepQueue`);
- :mod:`tutorial_lib.dqn_run` -- the greedy evaluation (:func:`evaluate`) and the loop's
  bookkeeping (budget, solved check, progress bar, the :class:`TrainResult`).

Comments marked ``ALGO`` are the algorithm; the rest is bookkeeping.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from tutorial_lib import dqn_run
from tutorial_lib._validate import check_positive_int
from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn_config import (
    DEFAULT_RUN,
    DQNConfig,
    Episodes,
    GuideEpsilon,
    LinearEpsilon,
    RunConfig,
    Steps,
    check_configs,
)
from tutorial_lib.dqn_network import (
    ACTIVATIONS,
    QNetwork,
    check_fits,
    greedy_action,
    greedy_policy,
    load_checkpoint,
    make_network,
    save_checkpoint,
)
from tutorial_lib.dqn_presets import (
    ACROBOT,
    GENERAL,
    GUIDE,
    GUIDE_RUN,
    MOUNTAINCAR,
    PRESETS,
    PROMPT,
    PROMPT_RUN,
    PROTOCOLS,
    QUICK,
    SEARCHED,
    STABLE,
    TUNED,
    TUNED_RUN,
    preset_for,
    protocol_for,
)
from tutorial_lib.dqn_run import TrainResult, evaluate
from tutorial_lib.replay import Batch, NStepQueue, ReplayBuffer, sample_with_endings
from tutorial_lib.schedules import linear_schedule, log10_schedule

__all__ = [
    "ACROBOT",
    "ACTIVATIONS",
    "DEFAULT_RUN",
    "GENERAL",
    "GUIDE",
    "GUIDE_RUN",
    "MOUNTAINCAR",
    "PRESETS",
    "PROMPT",
    "PROMPT_RUN",
    "PROTOCOLS",
    "QUICK",
    "SEARCHED",
    "STABLE",
    "TUNED",
    "TUNED_RUN",
    "Batch",
    "DQNConfig",
    "Episodes",
    "GuideEpsilon",
    "LinearEpsilon",
    "NStepQueue",
    "QNetwork",
    "ReplayBuffer",
    "RunConfig",
    "Steps",
    "TrainResult",
    "check_fits",
    "dqn_targets",
    "epsilon_at",
    "evaluate",
    "greedy_action",
    "greedy_policy",
    "guide_epsilon",
    "guide_replay_targets",
    "linear_epsilon",
    "load_checkpoint",
    "make_network",
    "preset_for",
    "protocol_for",
    "replay_step",
    "save_checkpoint",
    "train_dqn",
]


# ---------------------------------------------------------------------------
# Exploration
# ---------------------------------------------------------------------------


def guide_epsilon(episode, start=1.0, end=0.01, decay=0.995):
    """The guide's epsilon for episode ``episode`` (0-based): 1.0, 0.70, 0.53, ...

    It is the tabular agent's :func:`~tutorial_lib.schedules.log10_schedule`,
    ``max(end, min(start, 1 - log10((episode + 1) * decay)))``, with the guide's
    decay of 0.995: at the floor from episode 9 on.
    """
    return log10_schedule(episode, start, end, decay)


def linear_epsilon(step, start=1.0, end=0.05, duration=10_000):
    """Epsilon falling linearly from ``start`` to ``end`` over ``duration`` steps, then flat."""
    return linear_schedule(step, start, end, duration)


def epsilon_at(config, episode, step):
    """Epsilon of ``config``'s schedule at ``episode`` (0-based) and global ``step``."""
    return config.epsilon(episode, step)


# ---------------------------------------------------------------------------
# One replay: the targets and the gradient step (the guide's Figure 6)
# ---------------------------------------------------------------------------


def guide_replay_targets(network, batch, gamma):
    """The guide's replay targets, one transition at a time (slow, for comparison).

    Two forward passes per transition, as the guide's Figure 6 does: this is
    the reference that :func:`dqn_targets` must reproduce.
    """
    targets = []
    with torch.no_grad():
        for i in range(len(batch.rewards)):
            reward = float(batch.rewards[i])
            if batch.terminated[i]:
                targets.append(reward)
            else:
                next_q = network(batch.next_obs[i : i + 1])[0]
                targets.append(reward + gamma * float(next_q.max()))
    return torch.tensor(targets, dtype=torch.float32)


def dqn_targets(batch, target_network, gamma, online_network=None):
    """The Bellman targets of a whole batch in one forward pass.

    Args:
        batch: a :class:`~tutorial_lib.replay.Batch`.
        target_network: network giving the next-state values (the online
            network itself when there is no target network).
        gamma: discount of the bootstrap: the discount factor, or its
            ``n``-th power for ``n``-step transitions.
        online_network: if given, Double DQN: this network picks the next
            action and ``target_network`` values it.

    Returns:
        torch.Tensor: targets of shape ``(batch,)``, no gradient.
    """
    with torch.no_grad():
        next_q = target_network(batch.next_obs)
        if online_network is not None:
            best = online_network(batch.next_obs).argmax(dim=1, keepdim=True)
            # one column left: bellman_target's max over it is that value
            next_q = next_q.gather(1, best)
        return bellman_target(batch.rewards, next_q, batch.terminated, gamma)


def replay_step(network, target_network, optimizer, batch, config):
    """One gradient step of ``network`` towards the Bellman targets of ``batch``.

    Args:
        network: the online :class:`~tutorial_lib.dqn_network.QNetwork` (updated in place).
        target_network: network for the targets (``network`` itself if none).
        optimizer: the torch optimiser over ``network``'s parameters.
        batch: a :class:`~tutorial_lib.replay.Batch`.
        config: the :class:`~tutorial_lib.dqn_config.DQNConfig` (gamma, n_step, loss,
            Double DQN, clipping).

    Returns:
        float: the loss before the step.
    """
    online = network if config.double_dqn else None
    # ALGO: an n-step transition already holds n discounted rewards: bootstrap with gamma**n
    targets = dqn_targets(batch, target_network, config.gamma**config.n_step, online)
    q_taken = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
    if config.loss == "huber":
        loss = nn.functional.smooth_l1_loss(q_taken, targets)
    else:
        loss = nn.functional.mse_loss(q_taken, targets)
    optimizer.zero_grad()
    loss.backward()
    if config.max_grad_norm is not None:
        nn.utils.clip_grad_norm_(network.parameters(), config.max_grad_norm)
    optimizer.step()
    return loss.item()


# ---------------------------------------------------------------------------
# Training
# ---------------------------------------------------------------------------


def train_dqn(env_id_or_env, config, seed, run=None, progress=True, callback=None):
    """Train a DQN on an environment and return its learning curve and network.

    Ctrl-C stops training cleanly: the result holds everything learnt so far,
    with ``interrupted=True``.

    Args:
        env_id_or_env: a Gymnasium id (made and closed here) or an env instance
            with a ``Discrete`` action space and a flat ``Box`` observation. A
            greedy solved check plays its episodes on a fresh env made from the
            id, or on the instance itself (which then also changes the
            training episodes that follow).
        config: a :class:`~tutorial_lib.dqn_config.DQNConfig`, e.g. :data:`GUIDE`,
            :data:`TUNED` (CartPole), or the recommended preset of another environment,
            ``preset_for(env_id)`` (:data:`ACROBOT` for Acrobot-v1, else :data:`GENERAL`;
            :func:`~tutorial_lib.dqn_presets.preset_for`).
        seed: integer seed of everything random in the run.
        run: a :class:`~tutorial_lib.dqn_config.RunConfig` (budget and solved rule), e.g.
            :data:`TUNED_RUN`; ``None`` for :data:`~tutorial_lib.dqn_config.DEFAULT_RUN`,
            any environment's default: 50 000 steps, no early stop.
        progress: show a tqdm progress bar.
        callback: called as ``callback(episode, returns)`` after each episode
            (``returns``: list of returns so far); returning True stops training.

    Returns:
        TrainResult: returns, lengths, epsilons, losses, when it was solved,
        wall time and the network as training stopped; ``stopped_by`` says why
        (``"solved"``: the network is the solved one; ``"budget"``: the last one).
    """
    run = check_configs(config, run)
    seed = check_positive_int("seed", seed, minimum=0)
    env, owned, obs_dim, n_actions = dqn_run.open_training_env(env_id_or_env, run)
    eval_env = env_id_or_env if isinstance(env_id_or_env, str) else env
    log = dqn_run.TrainLog(run, dqn_run.SolvedCheck(run, env.spec, eval_env))

    # ALGO: the pieces of a DQN: network, target network, optimiser, memory
    network = make_network(obs_dim, n_actions, config, seed)
    has_target = config.target_update_every is not None
    target_network = copy.deepcopy(network) if has_target else network
    optimizer = torch.optim.Adam(network.parameters(), lr=config.lr, fused=True)
    # (the guide's Keras-style decay; lr_decay = 0 keeps the rate constant)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda k: 1.0 / (1.0 + config.lr_decay * k)
    )
    buffer = ReplayBuffer(config.buffer_capacity, obs_dim)
    endings = ReplayBuffer(config.buffer_capacity, obs_dim)  # only where episodes ended
    n_step_queue = NStepQueue(config.n_step, config.gamma)
    explore_rng, replay_rng = dqn_run.random_streams(seed)

    step = 0
    with dqn_run.training(log, progress, env if owned else None) as bar:
        obs, _ = env.reset(seed=seed)
        while log.has_budget(step):
            episode = len(log.returns)
            episode_return, episode_length, done = 0.0, 0, False
            start_epsilon = config.epsilon(episode, step)
            while not done and step < log.max_steps:
                # ALGO: epsilon-greedy action
                if explore_rng.random() < config.epsilon(episode, step):
                    action = int(explore_rng.integers(n_actions))
                else:
                    action = greedy_action(network, obs)
                next_obs, reward, terminated, truncated, _ = env.step(action)
                step += 1
                episode_return += float(reward)
                episode_length += 1
                done = terminated or truncated
                # ALGO: the target stops bootstrapping only where the episode really ended;
                # a time limit is not an ending
                terminal = terminated or (truncated and config.truncation_is_terminal)
                # ALGO: into memory as n-step transitions (n = 1: this step as it is)
                for transition in n_step_queue.push(
                    obs, action, reward, next_obs, terminal, truncated
                ):
                    buffer.add(*transition)
                    if transition[-1]:  # the episode really ended there
                        endings.add(*transition)
                obs = next_obs

                # ALGO: learn every train_every (4 steps; the guide: after every episode)
                ready = len(buffer) >= config.learning_starts
                if ready and config.train_every.due(step, episode, episode_ended=done):
                    # ALGO: sample a batch of remembered transitions (endings_per_batch of
                    # them endings; 0: all uniformly from the memory)
                    batch = sample_with_endings(
                        buffer, endings, config.batch_size, config.endings_per_batch, replay_rng
                    )
                    # ALGO: one gradient step on the loss towards the Bellman targets
                    loss = replay_step(network, target_network, optimizer, batch, config)
                    log.losses.append(loss)
                    scheduler.step()
                # ALGO: every target_update_every steps, copy the online network into the target
                if has_target and config.target_update_every.due(step):
                    target_network.load_state_dict(network.state_dict())
                if log.bar_unit == "step":
                    bar.update(1)
            if not done:
                break  # the step budget ended mid-episode: not a finished episode
            log.end_episode(episode_return, episode_length, start_epsilon, step, network)
            if log.bar_unit == "episode":
                bar.update(1)
            if (callback is not None and callback(episode, log.returns)) or log.stop():
                break
            obs, _ = env.reset()
    return log.result(network, config, seed, step)
