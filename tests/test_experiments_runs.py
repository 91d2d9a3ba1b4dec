"""Tests of tutorial_lib.experiments.runs: training runs in worker processes, held-out scores."""

import math

import numpy as np
import pytest
from fakes import fake_run

from tutorial_lib.dqn import TUNED, TUNED_RUN, make_network, train_dqn
from tutorial_lib.experiments import runs


def test_tuned_runs_are_train_dqn_runs_in_any_number_of_processes():
    one = runs.tuned_runs(budget=700, seeds=[3, 4], jobs=1)
    two = runs.tuned_runs(budget=700, seeds=[3, 4], jobs=2)
    run = TUNED_RUN.replace(max_steps=700)
    direct = train_dqn("CartPole-v1", TUNED, seed=4, run=run, progress=False)
    assert [r.seed for r in one] == [r.seed for r in two] == [3, 4]
    for a, b in zip(one, two, strict=True):
        assert a.steps == b.steps == 700 and a.config == TUNED and a.run == run
        np.testing.assert_array_equal(a.returns, b.returns)
        np.testing.assert_array_equal(a.losses, b.losses)
    np.testing.assert_array_equal(one[1].losses, direct.losses)
    assert not np.array_equal(one[0].returns, one[1].returns)
    # a check after every episode: the same training, and the checks ran
    every = runs.tuned_runs(budget=700, seeds=[3], jobs=1, eval_trigger=-math.inf)[0]
    assert every.run.eval_trigger == -math.inf and one[0].run.eval_trigger is None
    np.testing.assert_array_equal(every.losses, one[0].losses)
    assert every.eval_time_s > 0.0 and one[0].eval_time_s == 0.0
    with pytest.raises(ValueError, match="jobs must be an integer >= 1"):
        runs.tuned_runs(budget=700, seeds=[3], jobs=0)
    with pytest.raises(ValueError, match="seeds"):
        runs.tuned_runs(budget=700, seeds=[-1])


def test_held_out_means_score_fresh_episodes_no_check_used():
    net = make_network(obs_dim=4, n_actions=2, config=TUNED, seed=0)
    run = fake_run([500.0], solved_step=1000, eval_mean=480.0, seed=100)
    run.network = net
    (score,) = runs.held_out_means([run], episodes=7)
    from tutorial_lib.dqn import evaluate as dqn_evaluate

    expected = dqn_evaluate(net, "CartPole-v1", 7, seed=runs.HELD_OUT_EVAL_SEED).mean()
    assert score == expected
    # far from every check's seeds: 10 000 + episode, and a 60 000-step run has < 7 500 episodes
    assert runs.HELD_OUT_EVAL_SEED > 10_000 + TUNED_RUN.max_steps // 8 + 100
    from tutorial_lib.experiments.reliable import TUNED_SEEDS

    assert list(TUNED_SEEDS) == list(range(100, 110))  # none of the tuning seeds 0-19


def test_load_shipped_names_the_script_that_writes_a_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"python benchmarks/bench_x.py --save"):
        runs.load_shipped(tmp_path / "missing.npz", "bench_x.py")
    np.savez(tmp_path / "here.npz", a=np.arange(3))
    with runs.load_shipped(tmp_path / "here.npz", "bench_x.py") as data:
        assert data["a"].tolist() == [0, 1, 2]
