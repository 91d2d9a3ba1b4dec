"""Tests of tutorial_lib.replay: the replay buffer and the n-step queue in front of it."""

import numpy as np
import pytest
import torch

from tutorial_lib.errors import ArgumentError
from tutorial_lib.replay import NStepQueue, ReplayBuffer, sample_with_endings

# --- the replay buffer ---------------------------------------------------------


def test_replay_buffer_wraps_around_keeping_the_newest():
    buf = ReplayBuffer(capacity=5, obs_dim=2)
    for i in range(8):
        buf.add([i, -i], i % 2, float(i), [i + 1, -i - 1], i == 7)
    assert len(buf) == 5
    # slots 0..4 now hold transitions 5, 6, 7, 3, 4
    assert buf.rewards.tolist() == [5.0, 6.0, 7.0, 3.0, 4.0]
    assert buf.obs[:, 0].tolist() == [5, 6, 7, 3, 4]
    assert buf.next_obs[2].tolist() == [8, -8] and bool(buf.terminated[2])
    batch = buf.sample(200, np.random.default_rng(0))
    assert set(batch.rewards.tolist()) == {3.0, 4.0, 5.0, 6.0, 7.0}
    # every sampled transition is internally consistent
    assert torch.equal(batch.obs[:, 0], batch.rewards)
    assert torch.equal(batch.next_obs[:, 0], batch.rewards + 1)
    # get() reads slots in storage order
    assert buf.get(np.array([3, 0])).rewards.tolist() == [3.0, 5.0]


def test_replay_buffer_sample_is_seeded_and_typed():
    buf = ReplayBuffer(100, 4)
    rng = np.random.default_rng(3)
    for _ in range(100):
        buf.add(rng.random(4), int(rng.integers(2)), 1.0, rng.random(4), False)
    a = buf.sample(32, np.random.default_rng(9))
    b = buf.sample(32, np.random.default_rng(9))
    assert torch.equal(a.obs, b.obs) and torch.equal(a.actions, b.actions)
    assert a.obs.shape == (32, 4) and a.obs.dtype == torch.float32
    assert a.actions.dtype == torch.int64 and a.terminated.dtype == torch.bool


def test_replay_buffer_bad_input():
    buf = ReplayBuffer(10, 4)
    with pytest.raises(ArgumentError, match=r"obs and next_obs must have shape \(4,\)"):
        buf.add(np.zeros(3), 0, 1.0, np.zeros(4), False)
    with pytest.raises(ArgumentError, match="empty ReplayBuffer"):
        buf.sample(2, np.random.default_rng(0))
    buf.add(np.zeros(4), 0, 1.0, np.zeros(4), False)
    with pytest.raises(ArgumentError, match="batch_size must be an integer >= 1, got 0"):
        buf.sample(0, np.random.default_rng(0))
    with pytest.raises(ArgumentError, match="capacity must be an integer >= 1, got 0"):
        ReplayBuffer(0, 4)
    with pytest.raises(ArgumentError, match="obs_dim must be an integer >= 1, got 2.5"):
        ReplayBuffer(10, 2.5)


# --- the n-step queue ----------------------------------------------------------


def _memories(n=50, every=10):
    """A memory of ``n`` transitions, one in ``every`` an ending, and the memory of its endings."""
    memory, endings = ReplayBuffer(100, 2), ReplayBuffer(100, 2)
    for i in range(n):
        ended = i % every == every - 1
        memory.add([i, 0], 0, float(i), [i + 1, 0], ended)
        if ended:
            endings.add([i, 0], 0, float(i), [i + 1, 0], ended)
    return memory, endings


def test_sample_with_endings_puts_that_many_endings_at_the_end_of_the_batch():
    memory, endings = _memories()
    batch = sample_with_endings(memory, endings, 32, 8, np.random.default_rng(0))
    assert batch.obs.shape == (32, 2) and batch.terminated.dtype == torch.bool
    assert batch.terminated[-8:].all()
    assert set(batch.rewards[-8:].tolist()) <= {9.0, 19.0, 29.0, 39.0, 49.0}
    # the first 24 are uniform over the whole memory: 1 in 10 is an ending, not all
    assert batch.terminated[:24].sum() < 24
    other = sample_with_endings(memory, endings, 32, 8, np.random.default_rng(1))
    assert not torch.equal(other.rewards, batch.rewards)  # the rng decides


def test_sample_with_endings_without_endings_is_the_plain_sample():
    memory, endings = _memories()
    plain = memory.sample(32, np.random.default_rng(3))
    for n_endings, ends in ((0, endings), (8, ReplayBuffer(100, 2))):
        batch = sample_with_endings(memory, ends, 32, n_endings, np.random.default_rng(3))
        assert torch.equal(batch.rewards, plain.rewards)
        assert torch.equal(batch.obs, plain.obs)


def test_sample_with_endings_in_a_small_memory_keeps_one_transition_from_it():
    memory, endings = _memories(n=10)  # 10 transitions, one ending
    batch = sample_with_endings(memory, endings, 64, 63, np.random.default_rng(0))
    assert len(batch.rewards) == 10  # no more than the memory holds, like the plain sample
    assert batch.terminated[1:].all() and batch.rewards[1:].eq(9.0).all()


def test_sample_with_endings_bad_counts():
    memory, endings = _memories()
    rng = np.random.default_rng(0)
    with pytest.raises(ArgumentError, match=r"n_endings must be < batch_size \(32\), got 32"):
        sample_with_endings(memory, endings, 32, 32, rng)
    with pytest.raises(ArgumentError, match=r"n_endings must be an integer >= 0, got -1"):
        sample_with_endings(memory, endings, 32, -1, rng)


def test_n_step_queue_sums_n_discounted_rewards():
    queue = NStepQueue(3, gamma=0.5)
    out = [queue.push(t, t % 2, float(t + 1), t + 1, False) for t in range(4)]
    # nothing for two steps, then the transition of step t with rewards t+1, t+2, t+3
    assert out[0] == [] and out[1] == []
    assert out[2] == [(0, 0, 1 + 0.5 * 2 + 0.25 * 3, 3, False)]
    assert out[3] == [(1, 1, 2 + 0.5 * 3 + 0.25 * 4, 4, False)]
    assert [t for t, _, _ in queue.waiting] == [2, 3]


def test_n_step_queue_at_an_ending_and_at_a_time_limit():
    queue = NStepQueue(3, gamma=0.5)
    assert queue.push("a", 0, 1.0, "b", terminated=False) == []
    assert queue.push("b", 1, 2.0, "c", terminated=False) == []
    # terminated after 3 steps: the full one, then two shorter ones, all cut
    assert queue.push("c", 0, 4.0, "end", terminated=True) == [
        ("a", 0, 1 + 0.5 * 2 + 0.25 * 4, "end", True),
        ("b", 1, 2 + 0.5 * 4, "end", True),
        ("c", 0, 4.0, "end", True),
    ]
    # truncated: the complete transition comes out, the waiting ones are dropped
    for t in range(2):
        queue.push(t, 0, 1.0, t + 1, False)
    assert queue.push(2, 0, 1.0, 3, False, truncated=True) == [(0, 0, 1.75, 3, False)]
    assert len(queue.waiting) == 0
    assert queue.push(9, 1, 1.0, 10, False) == []  # a fresh episode starts empty
    # a truncation before n steps: nothing comes out, nothing is left waiting
    assert queue.push(10, 1, 1.0, 11, False, truncated=True) == [] and not queue.waiting
    # terminated and truncated on the same step: the ending wins, everything comes out
    queue.push("x", 0, 1.0, "y", False)
    assert queue.push("y", 1, 1.0, "z", True, truncated=True) == [
        ("x", 0, 1.5, "z", True),
        ("y", 1, 1.0, "z", True),
    ]
    # n = 1: each step comes out as it went in
    one = NStepQueue(1, gamma=0.9)
    assert one.push("s", 1, 2.5, "t", False) == [("s", 1, 2.5, "t", False)]
    assert one.push("t", 0, 1.0, "u", True) == [("t", 0, 1.0, "u", True)]
    with pytest.raises(ArgumentError, match=r"n must be an integer >= 1, got 0"):
        NStepQueue(0, gamma=0.9)
    with pytest.raises(ArgumentError, match=r"gamma must be in \[0.0, 1.0\], got 1.5"):
        NStepQueue(2, gamma=1.5)
