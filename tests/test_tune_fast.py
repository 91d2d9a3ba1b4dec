"""Tests of the third CartPole search (``--design fast``): real Optuna, tiny real trainings."""

import numpy as np
import optuna
import pytest

from tutorial_lib import tune
from tutorial_lib.dqn import SEARCHED, STABLE, TUNED, TUNED_RUN, evaluate, train_dqn
from tutorial_lib.errors import ArgumentError
from tutorial_lib.tune_fast import FAILED_S, FINAL_EVAL_SEED, seconds_to_stay_solved


def test_the_fast_design_is_the_second_space_scored_in_seconds():
    assert tune.suggest(optuna.trial.FixedTrial(tune.STABLE_PARAMS), "fast") == STABLE
    assert tune.config_from_params(tune.SEARCHED_PARAMS, "fast") == SEARCHED
    assert tune.search_space("fast") == "cartpole-dqn-fast/1"
    assert tune.direction_of("fast") == "minimize" and tune.env_of("fast") == "CartPole-v1"
    assert tune.default_max_steps("fast") == 20_000
    assert tune.values_name("fast") == "seconds"
    # the 75th percentile, as the second search's: one slow seed in four raises it
    assert tune.score([1.0, 1.0, 1.0, 9.0], "fast") == pytest.approx(3.0)
    assert tune.score([1.0, 2.0, 3.0, 4.0, 5.0], "fast") == 4.0


def test_a_seed_that_never_solves_counts_as_failed(one_torch_thread):
    assert seconds_to_stay_solved(TUNED, seed=0, max_steps=300) == FAILED_S == 60.0


def test_a_seed_is_worth_its_seconds_only_if_its_last_network_is_still_solved(one_torch_thread):
    # A low solved line (a greedy mean of 30) makes a first solve likely within a short budget;
    # the value must be what the same run, done by hand, says: seconds to the first solve if
    # the network at the end of the budget still reaches the line, else FAILED_S.
    value = seconds_to_stay_solved(TUNED, seed=1, max_steps=3_000, threshold=30.0)
    run = TUNED_RUN.replace(max_steps=3_000, stop_when_solved=False, solved_threshold=30.0)
    result = train_dqn("CartPole-v1", TUNED, 1, run=run, progress=False)
    assert result.steps == 3_000  # trained on past its first solve, to the end of the budget
    final = evaluate(result.network, "CartPole-v1", 100, FINAL_EVAL_SEED + 1_000, stop_below=30)
    if result.solved and final.mean() >= 30:
        assert 0 < value < FAILED_S
    else:
        assert value == FAILED_S


def test_a_fast_study_tries_stable_then_searched_and_keeps_each_seeds_seconds(tmp_path):
    storage = tune.open_storage(tmp_path / "f.log")
    study = tune.create_study("f", storage, n_seeds=2, max_steps=300, design="fast")
    assert study.direction == optuna.study.StudyDirection.MINIMIZE
    assert study.user_attrs["search_space"] == "cartpole-dqn-fast/1"
    study.optimize(
        lambda t: tune.objective(t, tune.tuning_seeds(2), max_steps=300, design="fast"),
        n_trials=2,
    )
    first, second = study.trials
    assert first.params == tune.STABLE_PARAMS and second.params == tune.SEARCHED_PARAMS
    # 300 steps solve nothing: every seed counts as FAILED_S, and so does the trial
    assert first.user_attrs["seconds"] == [FAILED_S, FAILED_S]
    assert first.value == pytest.approx(np.quantile([FAILED_S] * 2, 0.75))
    assert tune.design_of(study) == "fast"
    assert "s to a solve that lasts" in tune.best_summary(study)
    with pytest.raises(tune.TuneError, match="cartpole-dqn-fast/1.*cartpole-dqn-reliable/1"):
        tune.create_study("f", storage, n_seeds=2, max_steps=300, design="reliable")


# ------------------------------------------------------------- the fourth search: "lasting"


def test_the_lasting_design_is_the_fast_score_over_50k_steps_in_a_space_of_cheaper_steps():
    assert tune.search_space("lasting") == "cartpole-dqn-lasting/1"
    assert tune.direction_of("lasting") == "minimize" and tune.env_of("lasting") == "CartPole-v1"
    assert tune.default_max_steps("lasting") == tune.LASTING_MAX_STEPS == 50_000
    assert tune.values_name("lasting") == "seconds"
    assert tune.score([1.0, 1.0, 1.0, 9.0], "lasting") == pytest.approx(3.0)
    assert isinstance(tune.make_pruner("lasting"), optuna.pruners.SuccessiveHalvingPruner)
    # the space: the second's, with only the cheaper widths and batches and a sooner decay
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    drawn = [tune.suggest(study.ask(), "lasting") for _ in range(200)]
    assert {c.hidden for c in drawn} == {(64, 64), (128, 128)}
    assert {c.batch_size for c in drawn} == {32, 64}
    assert {c.lr_decay for c in drawn} == {0.0, 1 / 2_000, 1 / 5_000, 1 / 15_000}
    # everything else is drawn as in the second search's space
    assert {c.train_every.n for c in drawn} == {1, 2, 4}
    assert {c.endings_per_batch for c in drawn} == {0, 4, 8}


def test_the_cheaper_versions_of_searched_differ_from_it_only_in_cost_decay_and_endings():
    cheaper, fewer_endings = (
        tune.config_from_params(p, "lasting") for p in tune.CHEAPER_SEARCHED_PARAMS
    )
    assert cheaper == SEARCHED.replace(hidden=(128, 128), batch_size=64, lr_decay=1 / 5_000)
    assert fewer_endings == cheaper.replace(endings_per_batch=4)
    # SEARCHED's own width does not fit the cheaper space
    with pytest.raises(ArgumentError, match="cartpole-dqn-lasting/1"):
        tune.config_from_params(tune.SEARCHED_PARAMS, "lasting")


def test_a_lasting_study_tries_stable_then_the_cheaper_searched_and_scores_seconds(tmp_path):
    storage = tune.open_storage(tmp_path / "l.log")
    study = tune.create_study("l", storage, n_seeds=2, max_steps=300, design="lasting")
    assert study.user_attrs["search_space"] == "cartpole-dqn-lasting/1"
    assert study.user_attrs["max_steps"] == 300
    study.optimize(
        lambda t: tune.objective(t, tune.tuning_seeds(2), max_steps=300, design="lasting"),
        n_trials=3,
    )
    assert [t.params for t in study.trials] == [
        tune.STABLE_PARAMS,
        *tune.CHEAPER_SEARCHED_PARAMS,
    ]
    assert study.trials[1].user_attrs["seconds"] == [FAILED_S, FAILED_S]  # 300 steps solve nothing
    assert tune.design_of(study) == "lasting"
    assert "s to a solve that lasts" in tune.best_summary(study)
    with pytest.raises(tune.TuneError, match="cartpole-dqn-lasting/1.*cartpole-dqn-fast/1"):
        tune.create_study("l", storage, n_seeds=2, max_steps=300, design="fast")


# ------------------------------------------------------------- the fifth search: "prompt"


def test_the_prompt_design_is_the_lasting_one_with_updates_every_one_or_two_steps():
    assert tune.search_space("prompt") == "cartpole-dqn-prompt/1"
    assert tune.direction_of("prompt") == "minimize" and tune.env_of("prompt") == "CartPole-v1"
    assert tune.default_max_steps("prompt") == tune.LASTING_MAX_STEPS
    assert tune.PROMPT_SOLVE_STEPS == 6_000
    assert tune.values_name("prompt") == "seconds" and "prompt" in tune.SECONDS_DESIGNS
    assert tune.score([1.0, 1.0, 1.0, 9.0], "prompt") == pytest.approx(3.0)
    assert isinstance(tune.make_pruner("prompt"), optuna.pruners.SuccessiveHalvingPruner)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    drawn = [tune.suggest(study.ask(), "prompt") for _ in range(200)]
    assert {c.train_every.n for c in drawn} == {1, 2}
    # the rest of the space is the fourth search's
    assert {c.hidden for c in drawn} == {(64, 64), (128, 128)}
    assert {c.batch_size for c in drawn} == {32, 64}
    assert {c.lr_decay for c in drawn} == {0.0, 1 / 2_000, 1 / 5_000, 1 / 15_000}
    # the fourth search's best, a gradient step every 4 steps, is outside it
    quick = {**tune.PROMPT_FIRST_PARAMS[0], "train_every": 4}
    assert tune.config_from_params(quick, "lasting").train_every.n == 4
    with pytest.raises(ArgumentError, match="cartpole-dqn-prompt/1"):
        tune.config_from_params(quick, "prompt")


def test_a_first_solve_after_solve_within_fails_the_seed(one_torch_thread):
    # A low solved line (a greedy mean of 30) makes a first solve likely within a short budget;
    # the same run by hand says when it came.
    run = TUNED_RUN.replace(max_steps=3_000, stop_when_solved=False, solved_threshold=30.0)
    result = train_dqn("CartPole-v1", TUNED, 1, run=run, progress=False)
    assert result.solved  # this seed solves a line of 30 within 3 000 steps
    final = evaluate(result.network, "CartPole-v1", 100, FINAL_EVAL_SEED + 1_000, stop_below=30)
    assert final.mean() >= 30  # and is still solved at the end: its value is its seconds
    in_time = seconds_to_stay_solved(TUNED, 1, 3_000, 30.0, solve_within=result.solved_step)
    assert 0 < in_time < FAILED_S
    # one step less: the same solve comes too late
    late = seconds_to_stay_solved(TUNED, 1, 3_000, 30.0, solve_within=result.solved_step - 1)
    assert late == FAILED_S


def test_a_prompt_study_tries_stable_then_the_fourth_searchs_best_every_2_steps(tmp_path):
    storage = tune.open_storage(tmp_path / "p.log")
    study = tune.create_study("p", storage, n_seeds=2, max_steps=300, design="prompt")
    assert study.user_attrs["search_space"] == "cartpole-dqn-prompt/1"
    study.optimize(
        lambda t: tune.objective(t, tune.tuning_seeds(2), max_steps=300, design="prompt"),
        n_trials=3,
    )
    assert [t.params for t in study.trials] == [tune.STABLE_PARAMS, *tune.PROMPT_FIRST_PARAMS]
    assert all(t.user_attrs["seconds"] == [FAILED_S, FAILED_S] for t in study.trials)
    assert tune.design_of(study) == "prompt"
    assert "s to a solve that lasts" in tune.best_summary(study)
    with pytest.raises(tune.TuneError, match="cartpole-dqn-prompt/1.*cartpole-dqn-lasting/1"):
        tune.create_study("p", storage, n_seeds=2, max_steps=300, design="lasting")
