"""Check functions of the lab of the chapter "The Deep Q-Network".

Each ``check_*`` runs the student's answer on concrete cases and raises
:class:`~tutorial_lib.exercises.ExerciseFailed` saying what was expected and
what came back. Besides the replay targets and the network, four checks cover the
DQN's moving parts: the loss with a target network
(:func:`check_dqn_loss`), the target sync (:func:`check_sync_target`), the Double
DQN target (:func:`check_double_dqn_targets`) and n-step returns
(:func:`check_n_step_transitions`). Each compares a wrong answer with the usual
mistakes to name the one it made, for example "your target uses the online
network for the next state". The seed study's checks and the training widget are in
:mod:`tutorial_lib.exercises.dqn_study`, and re-exported here.
"""

from __future__ import annotations

import numpy as np
import torch

from tutorial_lib.bellman import bellman_target
from tutorial_lib.dqn import (
    Batch,
    NStepQueue,
    QNetwork,
    dqn_targets,
)
from tutorial_lib.exercises import ExerciseFailed, exercise, passed
from tutorial_lib.exercises.dqn_study import (  # re-exported: the lab imports them from here
    TARGET_EVERY,
    TrainingWidget,
    check_one_change,
    check_seed_study,
)

__all__ = [
    "TARGET_EVERY",
    "TrainingWidget",
    "check_double_dqn_targets",
    "check_dqn_loss",
    "check_guide_network",
    "check_n_step_transitions",
    "check_one_change",
    "check_replay_targets",
    "check_seed_study",
    "check_sync_target",
    "example_batch",
    "example_networks",
]


@exercise("replay_targets")
def check_replay_targets(replay_targets):
    """Check ``replay_targets(rewards, next_q, terminated, gamma)`` on fixed batches.

    The function gets torch tensors (``rewards`` and ``terminated`` of shape
    ``(B,)``, ``next_q`` of shape ``(B, n_actions)``) and must return the
    Bellman targets of shape ``(B,)`` in one vectorised computation.
    """
    g = torch.Generator().manual_seed(0)
    cases = [
        (torch.tensor([1.0, 1.0, 0.5]), torch.tensor([[1.0, 3.0], [2.0, -1.0], [0.0, 0.0]]),
         torch.tensor([False, True, False]), 0.9),
        (torch.ones(64), torch.randn(64, 2, generator=g), torch.rand(64, generator=g) < 0.2, 1.0),
        (torch.zeros(8), torch.randn(8, 5, generator=g), torch.zeros(8, dtype=torch.bool), 0.0),
    ]  # fmt: skip
    for rewards, next_q, terminated, gamma in cases:
        expected = bellman_target(rewards, next_q, terminated, gamma)
        got = replay_targets(rewards.clone(), next_q.clone(), terminated.clone(), gamma)
        if not torch.is_tensor(got):
            got = torch.as_tensor(np.asarray(got), dtype=torch.float32)
        if tuple(got.shape) != tuple(expected.shape):
            raise ExerciseFailed(
                f"expected targets of shape {tuple(expected.shape)} (one per transition), "
                f"got shape {tuple(got.shape)}"
            )
        wrong = ~torch.isclose(got.float(), expected, atol=1e-5)
        if wrong.any():
            i = int(wrong.nonzero()[0])
            hint = (
                "a terminated transition's target is its reward alone"
                if terminated[i]
                else "the target is reward + gamma * (largest next Q-value)"
            )
            raise ExerciseFailed(
                f"transition {i} (reward {float(rewards[i])}, next Q {next_q[i].tolist()}, "
                f"terminated {bool(terminated[i])}, gamma {gamma}): expected "
                f"{float(expected[i]):.4f}, got {float(got[i]):.4f}; {hint}"
            )
    return passed("replay targets")


@exercise("network")
def check_guide_network(network):
    """Check a torch module is the guide's network: 4 -> 24 tanh -> 48 tanh -> 2 linear."""
    if not isinstance(network, torch.nn.Module):
        raise ExerciseFailed(f"expected a torch.nn.Module, got {type(network).__name__}")
    linears = [m for m in network.modules() if isinstance(m, torch.nn.Linear)]
    shapes = [(m.in_features, m.out_features) for m in linears]
    if shapes != [(4, 24), (24, 48), (48, 2)]:
        raise ExerciseFailed(
            f"expected Linear layers (in, out) = [(4, 24), (24, 48), (48, 2)], got {shapes}"
        )
    x = torch.linspace(-3, 3, 40).reshape(10, 4)
    with torch.no_grad():
        out = network(x)
    if tuple(out.shape) != (10, 2):
        raise ExerciseFailed(
            f"expected output shape (10, 2) for 10 observations, got {tuple(out.shape)}"
        )
    kinds = [type(m).__name__ for m in network.modules() if type(m).__name__ in _ACTIVATION_NAMES]
    if kinds != ["Tanh", "Tanh"]:
        raise ExerciseFailed(
            f"expected a Tanh after each hidden layer and nothing after the output, "
            f"got activations {kinds}"
        )
    if _output_clamped(network, linears):
        raise ExerciseFailed("expected a linear output layer: Q-values must be able to go negative")
    return passed("the guide's network")


_ACTIVATION_NAMES = {"Tanh", "ReLU", "Sigmoid", "ELU", "LeakyReLU", "Softplus", "GELU"}


def _output_clamped(network, linears):
    """True if the network's output cannot be negative (a ReLU/Sigmoid on the output)."""
    with torch.no_grad():
        last = linears[-1]
        saved = last.bias.clone()
        last.bias.fill_(-100.0)
        out = network(torch.zeros(1, 4))
        last.bias.copy_(saved)
    return bool((out >= -1e-6).all())


# ---------------------------------------------------------------------------
# The DQN's moving parts: the loss with a target network, the sync, Double DQN, n-step
# ---------------------------------------------------------------------------


def example_networks(n_actions=3, seed=0):
    """An online network and a target network with different weights (4 inputs, 16-16 tanh)."""
    networks = []
    for s in (seed, seed + 1):
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(s)
            networks.append(QNetwork(4, n_actions, hidden=(16, 16)))
    return networks[0], networks[1]


def example_batch(size=32, n_actions=3, seed=0):
    """A :class:`~tutorial_lib.dqn.Batch` of random transitions, about one in four terminated."""
    g = torch.Generator().manual_seed(seed)
    return Batch(
        obs=torch.randn(size, 4, generator=g),
        actions=torch.randint(0, n_actions, (size,), generator=g),
        rewards=torch.randn(size, generator=g),
        next_obs=torch.randn(size, 4, generator=g),
        terminated=torch.rand(size, generator=g) < 0.25,
    )


def _reference_loss(network, target_network, batch, gamma):
    targets = dqn_targets(batch, target_network, gamma)
    q_taken = network(batch.obs).gather(1, batch.actions.unsqueeze(1)).squeeze(1)
    return torch.nn.functional.mse_loss(q_taken, targets)


def _loss_mistakes(network, target_network, batch, gamma):
    """The losses of the usual mistakes, each with what to tell the student."""
    with torch.no_grad():
        q = network(batch.obs)
        q_taken = q.gather(1, batch.actions.unsqueeze(1)).squeeze(1)
        done = batch.terminated.float()
        next_target = target_network(batch.next_obs).max(dim=1).values
        next_online = network(batch.next_obs).max(dim=1).values
        good = batch.rewards + gamma * (1 - done) * next_target
    return [
        (((q_taken - (batch.rewards + gamma * (1 - done) * next_online)) ** 2).mean(),
         "your target uses the online network for the next state: the next-state values "
         "come from target_network, which stays fixed between syncs"),
        (((q_taken - (batch.rewards + gamma * next_target)) ** 2).mean(),
         "a terminated transition's target is its reward alone: multiply the bootstrap by "
         "(1 - terminated)"),
        (((q.max(dim=1).values - good) ** 2).mean(),
         "you used the largest Q-value of each state; the loss compares the Q-value of the "
         "action taken (network(batch.obs).gather(1, batch.actions.unsqueeze(1))) with the target"),
        (((q_taken - good) ** 2).sum(),
         "the loss is the mean over the batch, not the sum"),
        ((q_taken - good).abs().mean(),
         "the loss is the mean of the SQUARED differences"),
    ]  # fmt: skip


def _gradients(network):
    return [None if p.grad is None else p.grad.clone() for p in network.parameters()]


@exercise("dqn_loss")
def check_dqn_loss(dqn_loss, gamma=0.9):
    """Check ``dqn_loss(network, target_network, batch, gamma)``: the loss of one replay step.

    The loss is the mean squared difference between the online network's Q-value of the
    action taken and the Bellman target ``r + gamma * max_a' Q_target(s', a')`` (the reward
    alone where terminated), the target computed without gradient. Checked on a fixed batch
    for its value and for its gradients (none may reach the target network).
    """
    network, target_network = example_networks()
    batch = example_batch()
    expected = _reference_loss(network, target_network, batch, gamma)
    got = dqn_loss(network, target_network, batch, gamma)
    if not torch.is_tensor(got) or got.grad_fn is None:
        raise ExerciseFailed(
            f"expected the loss as a torch tensor that can be backpropagated, got {got!r}: "
            "return the tensor itself, not loss.item(), and compute the Q-values with gradient"
        )
    if got.numel() != 1:
        raise ExerciseFailed(f"expected one number (a 0-d tensor), got shape {tuple(got.shape)}")
    if not torch.isclose(got.detach(), expected.detach(), rtol=1e-4, atol=1e-6):
        for value, hint in _loss_mistakes(network, target_network, batch, gamma):
            if torch.isclose(got.detach(), value, rtol=1e-4, atol=1e-6):
                raise ExerciseFailed(
                    f"expected the loss {float(expected.detach()):.5f}, got {float(got.detach()):.5f}: {hint}"
                )
        raise ExerciseFailed(
            f"expected the loss {float(expected.detach()):.5f}, got {float(got.detach()):.5f}: the loss is "
            "mean((Q(s, a) - (r + gamma * (1 - terminated) * max Q_target(s')))**2)"
        )
    network.zero_grad()
    target_network.zero_grad()
    got.backward()
    if any(g is not None and bool(g.abs().sum() > 0) for g in _gradients(target_network)):
        raise ExerciseFailed(
            "the target network received gradients: compute the target under torch.no_grad() "
            "(the target is a fixed label, not something to learn)"
        )
    got_grads = _gradients(network)
    network.zero_grad()
    expected.backward()
    for mine, ref in zip(got_grads, _gradients(network), strict=True):
        if mine is None or not torch.allclose(mine, ref, rtol=1e-4, atol=1e-6):
            raise ExerciseFailed(
                "the loss has the right value but the wrong gradient: the gradient must flow "
                "only through Q(s, a) of the online network, never through the target"
            )
    return passed(
        f"dqn_loss (expected {float(expected.detach()):.5f}, got {float(got.detach()):.5f})"
    )


@exercise("sync_target")
def check_sync_target(sync_target):
    """Check ``sync_target(network, target_network)`` copies the online weights into the target.

    After the call ``target_network`` must hold the same values as ``network``, ``network``
    must be unchanged, and the two must not share tensors (the target has to stay fixed
    while the online network learns).
    """
    network, target_network = example_networks()
    online_before = {k: v.clone() for k, v in network.state_dict().items()}
    target_before = {k: v.clone() for k, v in target_network.state_dict().items()}
    sync_target(network, target_network)
    online_after, target_after = network.state_dict(), target_network.state_dict()
    if any(not torch.equal(online_after[k], online_before[k]) for k in online_before):
        if all(torch.equal(online_after[k], target_before[k]) for k in online_before):
            raise ExerciseFailed(
                "you copied the target network into the online network: the copy goes from "
                "network to target_network"
            )
        raise ExerciseFailed("the online network changed: the sync must only write the target")
    if all(torch.equal(target_after[k], target_before[k]) for k in target_before):
        raise ExerciseFailed(
            "target_network is unchanged: writing target_network = network inside the function "
            "only renames a local variable; copy the weights, for example with "
            "target_network.load_state_dict(network.state_dict())"
        )
    for k in online_before:
        if not torch.equal(target_after[k], online_before[k]):
            raise ExerciseFailed(
                f"expected target_network's {k} to equal network's after the sync, "
                f"got a largest difference of {float((target_after[k] - online_before[k]).abs().max()):.4g}"
            )
    with torch.no_grad():
        for p in network.parameters():
            p.add_(1.0)  # one "training step" of the online network
    if any(
        torch.equal(target_network.state_dict()[k], network.state_dict()[k]) for k in online_before
    ):
        raise ExerciseFailed(
            "target_network shares its tensors with network, so it follows every update and "
            "is no fixed target: copy the values (load_state_dict copies them)"
        )
    return passed("sync_target")


def _double_dqn_mistakes(rewards, next_obs, terminated, gamma, network, target_network):
    with torch.no_grad():
        online, target = network(next_obs), target_network(next_obs)
        not_done = 1 - terminated.float()
        picked_by_target = target.argmax(dim=1, keepdim=True)
        picked_by_online = online.argmax(dim=1, keepdim=True)
        right = target.gather(1, picked_by_online).squeeze(1)
    return [
        (rewards + gamma * not_done * target.max(dim=1).values,
         "you took the target network's own max, which is plain DQN: in Double DQN the online "
         "network picks the next action (argmax) and the target network gives its value"),
        (rewards + gamma * not_done * online.gather(1, picked_by_target).squeeze(1),
         "the roles are swapped: the online network (network) picks the next action, "
         "target_network gives its value"),
        (rewards + gamma * not_done * online.max(dim=1).values,
         "your target uses the online network for the next state's value: the online network "
         "only picks the action, target_network values it"),
        (rewards + gamma * right,
         "a terminated transition's target is its reward alone: multiply the bootstrap by "
         "(1 - terminated)"),
    ]  # fmt: skip


@exercise("double_dqn_targets")
def check_double_dqn_targets(double_dqn_targets, gamma=0.9):
    """Check ``double_dqn_targets(rewards, next_obs, terminated, gamma, network, target_network)``.

    The Double DQN target of each transition: the online ``network`` picks the next action,
    ``a* = argmax_a Q(s', a)``, and ``target_network`` values it,
    ``r + gamma * Q_target(s', a*)`` (the reward alone where terminated), shape ``(B,)``,
    without gradient.
    """
    network, target_network = example_networks()
    batch = example_batch(size=64)
    expected = dqn_targets(batch, target_network, gamma, online_network=network)
    args = (batch.rewards, batch.next_obs, batch.terminated, gamma, network, target_network)
    got = double_dqn_targets(*args)
    if not torch.is_tensor(got):
        raise ExerciseFailed(f"expected a torch tensor of targets, got {type(got).__name__}")
    if tuple(got.shape) != tuple(expected.shape):
        raise ExerciseFailed(
            f"expected targets of shape {tuple(expected.shape)} (one per transition), "
            f"got shape {tuple(got.shape)}"
        )
    wrong = ~torch.isclose(got.detach().float(), expected, atol=1e-5)
    if wrong.any():
        i = int(wrong.nonzero()[0])
        hint = "the target is r + gamma * target_network(s')[argmax_a network(s')[a]]"
        for value, mistake in _double_dqn_mistakes(*args):
            if torch.allclose(got.detach().float(), value, atol=1e-5):
                hint = mistake
                break
        raise ExerciseFailed(
            f"transition {i} (reward {float(batch.rewards[i]):.3f}, terminated "
            f"{bool(batch.terminated[i])}): expected {float(expected[i]):.4f}, "
            f"got {float(got[i]):.4f}; {hint}"
        )
    if got.requires_grad:
        raise ExerciseFailed(
            "the targets carry a gradient: compute them under torch.no_grad(), they are labels"
        )
    return passed("double_dqn_targets")


def _episode(length, end, rewards_start=1.0):
    """One episode of steps ``(obs, action, reward, next_obs, terminated, truncated)``."""
    steps = []
    for t in range(length):
        last = t == length - 1
        steps.append((t, t % 2, rewards_start + t, t + 1, last and end == "terminated",
                      last and end == "truncated"))  # fmt: skip
    return steps


def _n_step_reference(steps, n, gamma):
    queue, out = NStepQueue(n, gamma), []
    for step in steps:
        out.extend(queue.push(*step))
    return out


def _n_step_hint(steps, n, gamma, got, expected):
    """Say which part of the n-step transitions is wrong (got and expected differ)."""
    end = "terminated" if steps[-1][4] else "truncated" if steps[-1][5] else "running"
    if len(got) != len(expected):
        if end == "terminated" and len(got) < len(expected):
            return ("at a real ending (terminated) the transitions still waiting come out too, "
                    "each with the rewards it has and terminated=True")  # fmt: skip
        if end == "truncated" and len(got) > len(expected):
            return ("at a time-limit truncation the transitions still waiting are dropped: they "
                    "would need a bootstrap of gamma**k with k < n")  # fmt: skip
        return (f"expected {len(expected)} transitions, got {len(got)}: none in the first n - 1 "
                "steps, then one per step")  # fmt: skip
    for mine, ref in zip(got, expected, strict=True):
        if tuple(mine[:2]) != tuple(ref[:2]):
            return "an n-step transition keeps the obs and the action of its FIRST step"
        if not np.isclose(mine[2], ref[2]):
            rewards = [s[2] for s in steps if s[0] >= ref[0]][:n]
            if np.isclose(mine[2], sum(rewards[: len(rewards)])):
                return (
                    "the rewards inside an n-step return are discounted: r_t + gamma r_(t+1) + ..."
                )
            return (f"the n-step return of the step with obs {ref[0]} is {ref[2]:.4f}, got "
                    f"{mine[2]:.4f}: sum gamma**k * r_(t+k) for k = 0 .. n - 1 (the first "
                    "reward is not discounted)")  # fmt: skip
        if mine[3] != ref[3]:
            return (f"the next_obs of the step with obs {ref[0]} is {ref[3]} (the observation "
                    f"after its last reward), got {mine[3]}")  # fmt: skip
        if bool(mine[4]) != bool(ref[4]):
            return "terminated is True only for the transitions that reach the real ending"
    return "the transitions are in the wrong order: oldest first"


def _same_transition(got, expected):
    obs, action, n_step_return, next_obs, terminated = got  # a TypeError if not 5 items
    return (obs, action, next_obs, bool(terminated)) == (
        expected[0],
        expected[1],
        expected[3],
        expected[4],
    ) and bool(np.isclose(n_step_return, expected[2]))


@exercise("n_step_transitions")
def check_n_step_transitions(n_step_transitions):
    """Check ``n_step_transitions(steps, n, gamma)`` against :class:`~tutorial_lib.dqn.NStepQueue`.

    ``steps`` is one episode's list of ``(obs, action, reward, next_obs, terminated,
    truncated)``; the answer is the list of ``n``-step transitions
    ``(obs, action, n_step_return, next_obs, terminated)``, oldest first, as the queue gives
    them: none in the first ``n - 1`` steps, then one per step; at a real ending the waiting
    ones with their shorter returns and ``terminated=True``; at a truncation, the waiting
    ones dropped.
    """
    cases = [(_episode(7, "terminated"), 3, 0.9), (_episode(6, "truncated"), 3, 0.9),
             (_episode(2, "terminated"), 3, 0.5), (_episode(4, "terminated"), 1, 0.9),
             (_episode(5, "truncated"), 2, 1.0)]  # fmt: skip
    for steps, n, gamma in cases:
        expected = _n_step_reference(steps, n, gamma)
        got = n_step_transitions(list(steps), n, gamma)
        try:
            got = [tuple(t) for t in got]
            same = len(got) == len(expected) and all(
                _same_transition(a, b) for a, b in zip(got, expected, strict=True)
            )
        except (TypeError, ValueError):
            raise ExerciseFailed(
                f"expected a list of (obs, action, n_step_return, next_obs, terminated), got {got!r}"
            ) from None
        if not same:
            end = "terminated" if steps[-1][4] else "truncated"
            raise ExerciseFailed(
                f"for an episode of {len(steps)} steps ending {end}, n={n}, gamma={gamma}: "
                f"expected {[(t[0], t[1], round(t[2], 4), t[3], t[4]) for t in expected]}, "
                f"got {got}; {_n_step_hint(steps, n, gamma, got, expected)}"
            )
    return passed("n_step_transitions")
