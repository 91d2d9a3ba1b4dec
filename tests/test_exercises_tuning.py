"""Tests of the tuning lab's checks (tutorial_lib.exercises.tuning): each passes the reference
answer, says "not answered yet" for a stub, and names the usual mistake of a wrong answer."""

import numpy as np
import optuna
import pytest

from tutorial_lib import tune
from tutorial_lib.errors import ArgumentError
from tutorial_lib.exercises import ExerciseFailed, NotAnswered
from tutorial_lib.exercises.tuning import (
    REPORT_SEEDS,
    TUNING_SEEDS,
    WinnersCurseExplorer,
    check_expected_error,
    check_heldout_errors,
    check_objective,
    check_score_with_failures,
    check_study,
    walk_error,
)
from tutorial_lib.prediction import random_walk_episode, rms_errors

optuna.logging.set_verbosity(optuna.logging.WARNING)


def objective_on(seeds, statistic=np.mean):
    def objective(trial):
        method = trial.suggest_categorical("method", ["td", "mc"])
        alpha = trial.suggest_float("alpha", 0.01, 1.0, log=True)
        return float(statistic([walk_error(method, alpha, s) for s in seeds]))

    return objective


reference_objective = objective_on(TUNING_SEEDS)


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    journal = tmp_path_factory.mktemp("lab") / "walk.log"
    study = optuna.create_study(
        study_name="walk", storage=tune.open_storage(journal), direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=0),
    )  # fmt: skip
    study.optimize(reference_objective, n_trials=30)
    return study, journal


def test_walk_error_is_one_training_run_of_the_random_walk():
    rng = np.random.default_rng(7)
    episodes = [random_walk_episode(rng) for _ in range(50)]
    assert walk_error("td", 0.1, 7) == rms_errors("td", 0.1, episodes)[-1]
    assert walk_error("td", 0.1, 7) != walk_error("td", 0.1, 8)  # another seed, another score
    assert walk_error("mc", 0.1, 7, episodes=3) != walk_error("mc", 0.1, 7)
    with pytest.raises(ArgumentError, match="method"):
        walk_error("sarsa", 0.1, 0)
    with pytest.raises(ArgumentError, match="alpha"):
        walk_error("td", 0.0, 0)
    with pytest.raises(ArgumentError, match="seed"):
        walk_error("td", 0.1, -1)


def test_the_lab_seeds_are_the_chapters_and_apart():
    assert TUNING_SEEDS[0] == tune.TUNING_SEED_START and list(REPORT_SEEDS) == list(
        tune.REPORT_SEEDS
    )
    assert not set(TUNING_SEEDS) & set(REPORT_SEEDS)


def test_check_objective_passes_the_reference_and_says_not_answered_for_a_stub():
    assert "Correct" in check_objective(reference_objective)

    def stub(trial):
        raise NotImplementedError()

    with pytest.raises(NotAnswered, match="objective is not answered yet"):
        check_objective(stub)


@pytest.mark.parametrize(
    "objective, message",
    [
        (objective_on(REPORT_SEEDS), "held-out seeds .REPORT_SEEDS. were used"),
        (objective_on(TUNING_SEEDS[:1]), "only one seed was used"),
        (objective_on(TUNING_SEEDS, np.min), "the best seed was returned"),
        (objective_on(TUNING_SEEDS, np.median), "the median was returned"),
        (objective_on(TUNING_SEEDS, np.sum), "summed"),
    ],
)
def test_check_objective_names_the_mistake(objective, message):
    with pytest.raises(ExerciseFailed, match=message):
        check_objective(objective)


def test_check_objective_names_the_hyperparameters_it_needs():
    def other_names(trial):
        return walk_error("td", trial.suggest_float("step_size", 0.01, 1.0), 200)

    with pytest.raises(ExerciseFailed, match="named 'method'"):
        check_objective(other_names)
    with pytest.raises(ExerciseFailed, match="must return a number"):
        check_objective(lambda trial: [trial.suggest_float("alpha", 0.01, 1.0)])


def test_check_study_passes_the_reference_search(searched):
    study, journal = searched
    assert "Correct" in check_study(study, journal)
    with pytest.raises(NotAnswered, match="study is not answered yet"):
        check_study(None, journal)


def test_check_study_names_a_maximising_study_a_short_one_and_a_missing_journal(tmp_path):
    journal = tmp_path / "walk.log"
    up = optuna.create_study(study_name="up", storage=tune.open_storage(journal),
                             direction="maximize")  # fmt: skip
    with pytest.raises(ExerciseFailed, match="must minimise"):
        check_study(up, journal)
    short = optuna.create_study(study_name="short", storage=tune.open_storage(journal))
    short.optimize(reference_objective, n_trials=3)
    with pytest.raises(ExerciseFailed, match="3 complete trials; run at least 30"):
        check_study(short, journal)
    in_memory = optuna.create_study(study_name="memory")
    in_memory.optimize(reference_objective, n_trials=30)
    with pytest.raises(ExerciseFailed, match="holds no study 'memory'"):
        check_study(in_memory, journal)
    with pytest.raises(ExerciseFailed, match="no journal file"):
        check_study(in_memory, tmp_path / "missing.log")


def test_check_study_names_a_search_on_the_held_out_seeds(tmp_path):
    journal = tmp_path / "walk.log"
    study = optuna.create_study(study_name="walk", storage=tune.open_storage(journal),
                                sampler=optuna.samplers.TPESampler(seed=0))  # fmt: skip
    study.optimize(objective_on(REPORT_SEEDS), n_trials=30)
    with pytest.raises(ExerciseFailed, match="held-out seeds .REPORT_SEEDS. were used"):
        check_study(study, journal)


def test_check_heldout_errors(searched):
    study, _ = searched
    best = study.best_params
    right = [walk_error(best["method"], best["alpha"], s) for s in REPORT_SEEDS]
    assert "Correct" in check_heldout_errors(right, study)
    tuning = [walk_error(best["method"], best["alpha"], s) for s in TUNING_SEEDS]
    with pytest.raises(ExerciseFailed, match="errors on the tuning seeds, the seeds that chose"):
        check_heldout_errors(tuning, study)
    with pytest.raises(ExerciseFailed, match="one error per held-out seed"):
        check_heldout_errors(right[:5], study)
    other = next(t for t in study.trials if t.number != study.best_trial.number)
    wrong = [walk_error(other.params["method"], other.params["alpha"], s) for s in REPORT_SEEDS]
    with pytest.raises(ExerciseFailed, match=f"trial {other.number}'s errors, not the winner's"):
        check_heldout_errors(wrong, study)
    with pytest.raises(NotAnswered):
        check_heldout_errors(None, study)


def test_check_expected_error_names_the_winners_own_score(searched):
    study, _ = searched
    best = study.best_params
    errors = [walk_error(best["method"], best["alpha"], s) for s in REPORT_SEEDS]
    assert "Correct" in check_expected_error(float(np.mean(errors)), study, errors)
    with pytest.raises(ExerciseFailed, match="the best trial's own score, study.best_value"):
        check_expected_error(study.best_value, study, errors)
    with pytest.raises(ExerciseFailed, match="the best held-out seed"):
        check_expected_error(min(errors), study, errors)
    with pytest.raises(ExerciseFailed, match="must be a number"):
        check_expected_error("0.05", study, errors)
    with pytest.raises(NotAnswered):
        check_expected_error(None, study, errors)


def score_with_failures(steps, budget):
    return float(np.median([budget if s is None else min(s, budget) for s in steps]))


def test_check_score_with_failures():
    assert "Correct" in check_score_with_failures(score_with_failures)
    assert score_with_failures([2459, None, None], 20000) == 20000  # the lab's example

    def dropped(steps, budget):
        return float(np.median([s for s in steps if s is not None] or [budget]))

    with pytest.raises(ExerciseFailed, match="the failures were left out"):
        check_score_with_failures(dropped)

    def mean(steps, budget):
        return float(np.mean([budget if s is None else s for s in steps]))

    with pytest.raises(ExerciseFailed, match="the mean was taken"):
        check_score_with_failures(mean)
    with pytest.raises(ExerciseFailed, match="raised TypeError"):
        check_score_with_failures(lambda steps, budget: float(np.median(steps)))

    def stub(steps, budget):
        raise NotImplementedError()

    with pytest.raises(NotAnswered, match="score_with_failures is not answered yet"):
        check_score_with_failures(stub)


def test_the_winners_curse_explorer_shows_the_curse_growing_with_trials_shrinking_with_seeds():
    explorer = WinnersCurseExplorer(trials=40, seeds=3, searches=500)
    assert explorer.gap < 0  # the winner's own score is lower (better) than its true one
    assert "better than it is" in explorer.summary.value
    gap = {}
    for trials, seeds in ((4, 3), (100, 3), (100, 20)):
        explorer.trials.value, explorer.seeds.value = trials, seeds
        gap[trials, seeds] = explorer.run()
    assert gap[100, 3] < gap[4, 3] < 0  # more trials, more luck in the winner
    assert gap[100, 3] < gap[100, 20] < 0  # more seeds, less noise to be lucky with
    # all configurations equal: the winner looks 2.16 sd better (the best of 40 normal draws)
    same = WinnersCurseExplorer(trials=40, seeds=1, spread=0.0, searches=2000)
    measured, true = same.simulate(40, 1)
    assert np.all(true == 0) and measured.mean() == pytest.approx(-2.16, abs=0.05)
    with pytest.raises(ArgumentError, match="trials"):
        WinnersCurseExplorer(trials=1)
    with pytest.raises(ArgumentError, match="seeds"):
        WinnersCurseExplorer(seeds=21)
