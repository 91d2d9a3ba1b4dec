"""Tests of tutorial_lib.qtable ("Q-tables")."""

import contextlib
import io
import math

import gymnasium as gym
import numpy as np
import pytest

from tutorial_lib.gym_setup import make_cartpole
from tutorial_lib.qtable import (
    CHAN_CONFIG,
    Discretizer,
    TabularConfig,
    cartpole_discretizer,
    epsilon_greedy,
    evaluate_greedy,
    exponential_schedule,
    greedy_policy,
    linear_schedule,
    log10_schedule,
    solved_at,
    train_q_learning,
)


def test_discretizer_index_clips_and_numbers_in_c_order():
    d = Discretizer(low=[-1.0, 0.0], high=[1.0, 3.0], bins=[4, 3])
    assert d.n_states == 12
    assert d.bin_indices([-0.99, 0.5]).tolist() == [0, 0]
    assert d.bin_indices([0.1, 2.9]).tolist() == [2, 2]
    assert d.index([0.1, 2.9]) == 2 * 3 + 2
    # Out of range: clipped to the edge bins.
    assert d.bin_indices([-50.0, 99.0]).tolist() == [0, 2]
    assert d.index([50.0, -99.0]) == 3 * 3 + 0


def test_discretizer_index_matches_numpy_digitize_on_random_points():
    rng = np.random.default_rng(0)
    d = Discretizer(low=[-2.0, -1.0, 0.5], high=[2.0, 1.0, 1.5], bins=[5, 1, 7])
    for obs in rng.uniform(-3, 3, size=(500, 3)):
        expected = [
            int(np.clip(np.digitize(o, e[1:-1]), 0, b - 1))
            for o, e, b in zip(obs, d.edges, d.bins, strict=True)
        ]
        assert d.bin_indices(obs).tolist() == expected
        assert d.index(obs) == np.ravel_multi_index(expected, d.bins)


def test_discretizer_centres_round_trip():
    d = Discretizer(low=[0.0, -1.0], high=[4.0, 1.0], bins=[4, 2])
    np.testing.assert_allclose(d.centres(d.index([2.2, -0.3])), [2.5, -0.5])
    for row in range(d.n_states):
        assert d.index(d.centres(row)) == row
        assert d.unravel(row) == tuple(np.unravel_index(row, d.bins))


def test_discretizer_validates_arguments():
    with pytest.raises(ValueError, match=r"bins\[1\] must be an integer >= 1, got 0"):
        Discretizer([0, 0], [1, 1], [3, 0])
    with pytest.raises(ValueError, match=r"low\[0\] must be finite and < high\[0\]"):
        Discretizer([1.0], [1.0], [2])
    with pytest.raises(ValueError, match="same length"):
        Discretizer([0, 0], [1, 1], [2])
    d = Discretizer([0, 0], [1, 1], [2, 2])
    with pytest.raises(ValueError, match=r"observation must have shape \(2,\), got shape \(3,\)"):
        d.index([0.1, 0.2, 0.3])
    with pytest.raises(ValueError, match=r"index must be in \[0, 3\]"):
        d.centres(4)


def test_cartpole_discretizer_ranges():
    d = cartpole_discretizer((1, 1, 6, 3))
    assert d.n_states == 18
    assert d.high[2] == pytest.approx(12 * math.pi / 180)
    # The pole leaning right and falling right is the last cell.
    assert d.index([0.0, 0.0, 0.2, 1.0]) == 17
    assert d.index([0.0, 0.0, -0.2, -1.0]) == 0


def test_epsilon_greedy_greedy_and_random_ties():
    rng = np.random.default_rng(0)
    assert {epsilon_greedy([0.0, 3.0, 1.0], 0.0, rng) for _ in range(50)} == {1}
    picks = [epsilon_greedy([2.0, 2.0, -1.0], 0.0, rng) for _ in range(2000)]
    counts = np.bincount(picks, minlength=3)
    assert counts[2] == 0
    assert 900 < counts[0] < 1100  # tied actions chosen about half the time each


def test_epsilon_greedy_explores_at_rate_epsilon():
    rng = np.random.default_rng(1)
    picks = np.array([epsilon_greedy([5.0, 0.0], 0.3, rng) for _ in range(10_000)])
    # Action 1 only by exploring: epsilon / 2 of the time = 0.15.
    assert abs(np.mean(picks == 1) - 0.15) < 0.015


def test_epsilon_greedy_is_reproducible_and_validates():
    a = [epsilon_greedy([0.0, 0.0], 0.5, np.random.default_rng(7)) for _ in range(5)]
    b = [epsilon_greedy([0.0, 0.0], 0.5, np.random.default_rng(7)) for _ in range(5)]
    assert a == b
    with pytest.raises(ValueError, match=r"epsilon must be in \[0.0, 1.0\], got 1.5"):
        epsilon_greedy([0.0, 1.0], 1.5, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        epsilon_greedy([0.0, 1.0], 0.1, 42)
    with pytest.raises(ValueError, match="q_values must be a non-empty 1-D array"):
        epsilon_greedy(np.zeros((2, 2)), 0.1, np.random.default_rng(0))


def test_guide_schedule_values_and_floor_at_episode_9():
    eps = [log10_schedule(e, 1.0, 0.01, 0.995) for e in range(12)]
    np.testing.assert_allclose(
        eps[:9], [1.0, 0.70, 0.53, 0.40, 0.30, 0.22, 0.16, 0.099, 0.048], atol=0.006
    )
    assert eps[8] > 0.01 and eps[9] == 0.01 and eps[11] == 0.01


def test_chan_schedule_is_log10_with_decay_one_over_25():
    assert log10_schedule(24, 1.0, 0.01, 1 / 25) == 1.0
    assert log10_schedule(249, 1.0, 0.01, 1 / 25) == 0.01
    assert CHAN_CONFIG.alpha(0) == 0.5 and CHAN_CONFIG.alpha(400) == 0.1
    assert CHAN_CONFIG.epsilon(99) == pytest.approx(1 - math.log10(4))


def test_exponential_and_linear_schedules():
    assert exponential_schedule(0, 1.0, 0.05, 0.9) == 1.0
    assert exponential_schedule(2, 1.0, 0.05, 0.9) == pytest.approx(0.81)
    assert exponential_schedule(1000, 1.0, 0.05, 0.9) == 0.05
    assert linear_schedule(0, 1.0, 0.1, 10) == 1.0
    assert linear_schedule(5, 1.0, 0.1, 10) == pytest.approx(0.55)
    assert linear_schedule(10, 1.0, 0.01, 10) == 0.01  # exactly the floor, no rounding error
    assert linear_schedule(50, 1.0, 0.1, 10) == 0.1
    with pytest.raises(ValueError, match=r"floor must be in \[0.0, 0.5\], got 0.7"):
        linear_schedule(0, 0.5, 0.7, 10)
    with pytest.raises(ValueError, match=r"decay must be in \(0.0, 1.0\]"):
        exponential_schedule(0, 1.0, 0.1, 1.5)
    with pytest.raises(ValueError, match="episode must be an integer >= 0"):
        log10_schedule(-1)


def test_solved_at_counts_the_window():
    returns = [10.0] * 50 + [500.0] * 200
    # Windows ending at 150 are the first made only of 500s; mean >= 475 already at 145:
    # (5 * 10 + 95 * 500) / 100 = 475.5.
    assert solved_at(returns, 475) == 145
    assert solved_at([500.0] * 99, 475) is None
    assert solved_at([100.0] * 300, 475) is None


@pytest.fixture(scope="module")
def trained_v0_and_bar():
    """One training run for the module's tests, with the text its progress bar drew."""
    env = make_cartpole("v0")
    stderr = io.StringIO()  # the terminal's bar: tqdm writes to stderr
    with contextlib.redirect_stderr(stderr):
        result = train_q_learning(env, episodes=400, seed=0)
    return env, result, stderr.getvalue()


@pytest.fixture(scope="module")
def trained_v0(trained_v0_and_bar):
    env, result, _ = trained_v0_and_bar
    return env, result


def test_a_run_that_solved_ends_its_progress_bar_as_done_and_says_why(trained_v0_and_bar):
    # tests/test_progress.py has the notebook's bar
    _, result, bar_text = trained_v0_and_bar
    n = result.solved_episode
    assert n is not None and n < 400
    last_line = bar_text.split("\r")[-1]
    assert "100%" in last_line and f"{n}/{n}" in last_line
    assert f"solved at episode {n}" in last_line


def test_training_solves_cartpole_v0(trained_v0):
    env, result = trained_v0
    assert result.solved
    assert result.reward_threshold == 195.0
    assert 100 <= result.solved_episode <= 400
    # The recorded solve point agrees with the returns, and training stopped there.
    assert solved_at(result.returns, 195.0) == result.solved_episode == len(result.returns)
    assert result.env_steps == result.lengths.sum()
    assert result.q_table.shape == (result.discretizer.n_states, 2)
    assert result.epsilons[0] == 1.0 and np.all(np.diff(result.epsilons) <= 0)
    # The greedy table is good: every evaluation episode lasts the full 200 steps.
    returns = evaluate_greedy(env, result.q_table, result.discretizer, episodes=10, seed=123)
    assert returns.mean() >= 195


def test_training_is_reproducible(trained_v0):
    env, result = trained_v0
    again = train_q_learning(env, episodes=30, seed=0, progress=False)
    np.testing.assert_array_equal(again.returns, result.returns[:30])


def test_training_validates_env_and_discretizer():
    env = make_cartpole("v1")
    with pytest.raises(ValueError, match=r"the discretizer expects \(2,\)"):
        train_q_learning(env, Discretizer([0, 0], [1, 1], [2, 2]), episodes=1, progress=False)
    cont = gym.make("MountainCarContinuous-v0", disable_env_checker=True)
    with pytest.raises(ValueError, match="env.action_space must be gymnasium.spaces.Discrete"):
        train_q_learning(cont, episodes=1, progress=False)
    with pytest.raises(ValueError, match=r"gamma must be in \[0.0, 1.0\]"):
        train_q_learning(env, config=TabularConfig(gamma=1.2), episodes=1, progress=False)


def test_greedy_policy_reads_the_table():
    d = Discretizer([0.0], [1.0], [2])
    policy = greedy_policy(np.array([[1.0, 0.0], [0.0, 1.0]]), d)
    assert policy([0.2]) == 0 and policy([0.8]) == 1
    with pytest.raises(ValueError, match=r"q_table must have shape \(2, n_actions\)"):
        greedy_policy(np.zeros((3, 2)), d)


def test_training_rejects_a_zero_learning_rate():
    env = make_cartpole("v1")
    bad = TabularConfig(alpha_floor=0.0)
    with pytest.raises(ValueError, match=r"config.alpha_floor must be in \(0.0, 1.0\]"):
        train_q_learning(env, config=bad, episodes=1, progress=False)


def test_training_loop_matches_the_pure_functions():
    # A slow loop written with epsilon_greedy, bellman_target and q_update must
    # reproduce the fast inlined loop exactly: same returns, same table.
    from tutorial_lib.bellman import bellman_target, q_update

    env = make_cartpole("v1")
    fast = train_q_learning(env, episodes=40, seed=3, progress=False)
    disc = cartpole_discretizer(TabularConfig().bins)
    q = np.zeros((disc.n_states, 2))
    rng = np.random.default_rng(3)
    returns = []
    for episode in range(40):
        obs, _ = env.reset(seed=3 if episode == 0 else None)
        eps, alpha = TabularConfig().epsilon(episode), TabularConfig().alpha(episode)
        done, total = False, 0.0
        while not done:
            s = disc.index(obs)
            a = epsilon_greedy(q[s], eps, rng)
            obs, r, terminated, truncated, _ = env.step(a)
            target = bellman_target(r, q[disc.index(obs)], terminated, 0.99)
            q[s, a] = q_update(q[s, a], target, alpha)
            total += r
            done = terminated or truncated
        returns.append(total)
    np.testing.assert_array_equal(fast.returns, returns)
    np.testing.assert_allclose(fast.q_table, q, rtol=1e-12, atol=1e-12)


def test_checkpoint_round_trip_and_the_files_it_refuses(tmp_path):
    """save_checkpoint / load_checkpoint keep the table, its discretiser and its env; every
    file that is not such a checkpoint is a CheckpointError saying why, and check_fits names
    both shapes when the agent does not fit an env."""
    from tutorial_lib.errors import ArgumentError, CheckpointError
    from tutorial_lib.qtable import CHECKPOINT_FORMAT, check_fits, load_checkpoint, save_checkpoint

    disc = cartpole_discretizer(TabularConfig().bins)
    q = np.random.default_rng(0).normal(size=(disc.n_states, 2))
    path = tmp_path / "q.npz"
    save_checkpoint(path, q, disc, "CartPole-v1")
    loaded, loaded_disc, env_id = load_checkpoint(path)
    np.testing.assert_array_equal(loaded, q)
    assert loaded_disc.bins == disc.bins and env_id == "CartPole-v1"
    np.testing.assert_array_equal(loaded_disc.low, disc.low)
    np.testing.assert_array_equal(loaded_disc.high, disc.high)
    with pytest.raises(ArgumentError, match=rf"q_table must have shape \({disc.n_states}, "):
        save_checkpoint(tmp_path / "bad.npz", q[:-1], disc, "CartPole-v1")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.npz")

    def refused(name, data=None, raw=None):
        """The message of the CheckpointError that loading such a file raises."""
        bad = tmp_path / name
        if raw is not None:
            bad.write_bytes(raw)
        else:
            np.savez(bad, **data)
        with pytest.raises(CheckpointError) as caught:
            load_checkpoint(bad)
        assert isinstance(caught.value, ValueError)  # `except ValueError` still catches it
        assert str(caught.value).startswith(str(bad))
        return str(caught.value)

    parts = dict(np.load(path))
    # damaged: a copy cut in half, or not an .npz at all
    assert "is not a readable Q-table checkpoint" in refused("cut.npz", raw=path.read_bytes()[:500])
    assert "is not a readable Q-table checkpoint" in refused("text.npz", raw=b"a Q-table?")
    # another format, or no format at all
    message = refused("other.npz", {**parts, "format": "tutorial_lib.qtable/0"})
    assert f"not a Q-table checkpoint of format {CHECKPOINT_FORMAT!r}" in message
    assert "(found " in message and "tutorial_lib.qtable/0" in message
    assert "found None" in refused("no_format.npz", {"q_table": q})
    # a part missing
    for key in ("env_id", "q_table", "low", "high", "bins"):
        others = {k: v for k, v in parts.items() if k != key}
        assert refused(f"no_{key}.npz", others).endswith(f"is a Q-table checkpoint without {key}")
    # a table that does not fit its discretiser, a discretiser that cannot be
    assert refused("misfit.npz", {**parts, "q_table": q[:7]}).endswith(
        f"its Q-table has shape (7, 2), but its discretizer has {disc.n_states} states"
    )
    assert "holds a bad discretiser: bins[0]" in refused(
        "bad_bins.npz", {**parts, "bins": np.array([0, 1, 6, 12])}
    )

    # check_fits: the table fits CartPole, not Acrobot (6 observations, 3 actions)
    check_fits(gym.make("CartPole-v1"), q, disc)
    with pytest.raises(ArgumentError) as caught:
        check_fits(gym.make("Acrobot-v1"), q, disc)
    assert str(caught.value) == (
        "the Q-table takes observations of shape (4,) and has 2 actions, but Acrobot-v1 has "
        "observations of shape (6,) and action space Discrete(3)"
    )
