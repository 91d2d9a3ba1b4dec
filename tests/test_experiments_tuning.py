"""Tests of tutorial_lib.experiments.tuning: the shipped study, the held-out comparison, the plots."""

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import optuna
import pytest
from bands import median_band
from fakes import GLUE_ROLE, glued_names
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure

from tutorial_lib import tune
from tutorial_lib.dqn import PROMPT, PROMPT_RUN, QUICK, SEARCHED, TUNED_RUN
from tutorial_lib.experiments import runs, tuning

PAGE = Path(__file__).resolve().parents[1] / "book" / "08_tuning.md"


@pytest.fixture(scope="module")
def shipped():
    return tuning.load_study()


def small_study(n=12):
    """A real study of ``n`` trials drawn from the search space, with made-up values."""
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(n):
        trial = study.ask()
        config = tune.suggest_config(trial)
        study.tell(trial, 1_000 + 10 / config.lr)  # a value that depends on the learning rate
    return study


def heldout(tuned_steps, searched_steps, tuned_scores=None, searched_scores=None):
    n = len(tuned_steps)
    return {
        "seeds": np.arange(300, 300 + n),
        "params": json.dumps({"lr": 0.001}),
        "tuned_solved_step": np.array(tuned_steps),
        "searched_solved_step": np.array(searched_steps),
        "tuned_wall_s": np.full(n, 3.0),
        "searched_wall_s": np.full(n, 2.0),
        "tuned_held_out": np.array(tuned_scores or [500.0] * n),
        "searched_held_out": np.array(searched_scores or [490.0] * n),
    }


def test_the_shipped_study_is_this_search_space_and_protocol(shipped):
    assert shipped.user_attrs["search_space"] == tune.SEARCH_SPACE
    assert shipped.user_attrs["env_id"] == tune.ENV_ID
    n_seeds, budget = shipped.user_attrs["seeds"], shipped.user_attrs["max_steps"]
    assert (n_seeds, budget) == (3, 20_000)  # as in benchmarks/bench_tune.py's command
    assert len(shipped.trials) >= 40
    assert [t.number for t in shipped.trials] == list(range(len(shipped.trials)))
    complete = shipped.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) >= 20
    for trial in complete:
        steps = trial.user_attrs["steps"]
        assert len(steps) == n_seeds and all(0 < s <= budget for s in steps)
        assert trial.value == np.median(steps)
        tune.config_from_params(trial.params)  # every trial is a point of this space
    for trial in shipped.get_trials(states=(optuna.trial.TrialState.PRUNED,)):
        assert 1 <= len(trial.user_attrs["steps"]) < n_seeds  # stopped after a seed


def test_loading_the_shipped_study_leaves_its_file_alone_and_no_folder_behind(
    monkeypatch, tmp_path
):
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where load_study's copy goes
    before = tuning.STUDY_FILE.read_bytes()
    study = tuning.load_study()
    study.set_user_attr("touched", True)  # writes go to memory
    assert tuning.STUDY_FILE.read_bytes() == before
    assert list(tmp_path.iterdir()) == []  # the temporary copy is gone
    again = tuning.load_study()
    assert [t.params for t in again.trials] == [t.params for t in study.trials]
    assert [t.number for t in again.trials] == list(range(len(again.trials)))
    with pytest.raises(FileNotFoundError, match="bench_tune"):
        tuning.load_study(tuning.STUDY_FILE.with_name("missing.log"))


def test_study_numbers_are_the_best_trial(shipped):
    numbers = tuning.study_numbers(shipped)
    best = shipped.best_trial
    assert numbers["tuning_best_trial"] == best.number
    assert numbers["tuning_best_value"] == best.value
    assert numbers["tuning_best_lr"] == best.params["lr"]
    assert numbers["tuning_trials"] == len(shipped.trials)
    assert numbers["tuning_complete"] + numbers["tuning_pruned"] + numbers["tuning_failed"] <= len(
        shipped.trials
    )
    assert numbers["tuning_search_hours"] > 0
    assert all(isinstance(v, int | float | str) for v in numbers.values())


def test_the_shipped_comparison_is_of_the_studys_best_on_the_report_seeds(shipped):
    data = tuning.load_heldout()
    assert json.loads(data["params"]) == shipped.best_params
    assert list(data["seeds"]) == list(tune.REPORT_SEEDS)
    for name in ("tuned", "searched"):
        steps = data[f"{name}_solved_step"]
        assert len(steps) == 20
        assert np.all((steps == -1) | ((steps > 0) & (steps <= TUNED_RUN.max_steps)))
        assert np.all((data[f"{name}_held_out"] >= 0) & (data[f"{name}_held_out"] <= 500))
    # every solved run's network was scored afterwards on episodes no check had seen
    assert np.any(data["tuned_held_out"] >= 475)


def test_heldout_numbers_count_an_unsolved_run_at_the_budget():
    data = heldout([10_000, 20_000, -1], [5_000, -1, -1])
    numbers = tuning.heldout_numbers(data)
    assert numbers["tuning_tuned_solved"] == 2 and numbers["tuning_searched_solved"] == 1
    assert numbers["tuning_tuned_median_steps"] == 20_000
    assert numbers["tuning_searched_median_steps"] == TUNED_RUN.max_steps
    assert numbers["tuning_searched_quicker_seeds"] == 1
    assert (
        numbers["tuning_verdict"] == "the search did not beat the hand-tuned preset on these seeds"
    )
    assert (numbers["tuning_report_first"], numbers["tuning_report_last"]) == (300, 302)


def test_the_verdict_needs_both_fewer_steps_and_no_fewer_solves():
    better = tuning.heldout_numbers(heldout([10_000, 12_000, 14_000], [8_000, 9_000, 9_500]))
    assert better["tuning_verdict"] == (
        "the search's configuration beat the hand-tuned preset on these seeds"
    )
    mixed = tuning.heldout_numbers(heldout([30_000, 30_000, 30_000], [5_000, 6_000, -1]))
    assert mixed["tuning_verdict"] == "neither configuration beat the other on both counts"


def test_scaling_numbers_and_the_shipped_measurement():
    scaling = {
        "storage": "journal file",
        "cores": 2,
        "runs": [
            {"workers": 1, "trials": 12, "seconds": 60.0, "trials_per_hour": 720.0},
            {"workers": 2, "trials": 12, "seconds": 33.0, "trials_per_hour": 1309.0},
        ],
    }
    numbers = tuning.scaling_numbers(scaling)
    assert numbers["tuning_per_hour_1"] == 720.0 and numbers["tuning_per_hour_max"] == 1309.0
    assert numbers["tuning_scaling_speedup"] == pytest.approx(1309 / 720)
    measured = tuning.load_scaling()
    assert [r["workers"] for r in measured["runs"]][:2] == [1, 2]
    for row in measured["runs"]:
        assert row["trials_per_hour"] == pytest.approx(row["trials"] / row["seconds"] * 3600)
    with pytest.raises(FileNotFoundError, match=r"bench_tune\.py --scaling --save"):
        tuning.load_scaling(tuning.SCALING_FILE.with_name("missing.json"))


def test_optunas_plots_of_a_study():
    study = small_study()
    history = tuning.plot_history(study)
    assert isinstance(history, Figure)
    assert "median steps" in history.axes[0].get_ylabel()
    importances = tuning.plot_importances(study)
    labels = [t.get_text() for t in importances.axes[0].get_yticklabels()]
    assert set(labels) == {
        "lr", "width", "batch_size", "target_update_every", "exploration_steps", "n_step",
        "train_every",
    }  # fmt: skip
    assert labels[-1] == "lr"  # the value was made to depend on lr only: it comes out on top


def test_plot_heldout_draws_every_seed():
    figure = tuning.plot_heldout(heldout([10_000, -1], [5_000, 7_000]))
    steps_axis = figure.axes[0]
    dots = np.concatenate([c.get_offsets()[:, 1] for c in steps_axis.collections[::2]])
    assert sorted(dots) == [5_000, 7_000, 10_000, TUNED_RUN.max_steps]


def test_rerun_numbers_say_whether_the_rerun_matches():
    data = heldout([10_000, 9_000], [5_000, 7_000])
    same = tuning.rerun_numbers(data, {"seed": 300, "solved_step": 5_000})
    assert same["tuning_rerun_same"] == "the same number of steps"
    assert same["tuning_rerun_shipped_steps"] == 5_000
    other = tuning.rerun_numbers(data, {"seed": 301, "solved_step": 5_100})
    assert other["tuning_rerun_same"].startswith("a different number of steps")
    assert other["tuning_rerun_shipped_steps"] == 7_000


def test_the_page_reruns_the_report_seed_the_shipped_run_solved_quickest():
    data = tuning.load_heldout()
    rerun = tuning.rerun_seed(data)
    steps = data["searched_solved_step"]
    assert rerun["seed"] == int(data["seeds"][int(np.argmin(np.where(steps > 0, steps, np.inf)))])
    assert set(rerun) == {"seed", "solved_step"}


def test_items_give_every_number_the_page_quotes():
    items = list(tuning.items(quick=True))
    numbers = {name for item in items for name in item.numbers}
    numbers |= {"tuning_page_time"}
    quoted = glued_names("tuning")
    assert len(quoted) >= 25
    assert quoted <= numbers, quoted - numbers
    assert [item.name for item in items if item.figure is not None] == [
        "history", "noise", "heldout", "importances", "second_noise", "second_heldout",
        "step_cost", "third_history", "fourth_history", "fifth_history", "speed",
        "swing_history",
    ]  # fmt: skip


def test_the_page_quotes_at_most_about_twenty_five_glued_numbers_per_search():
    # six searches, what a step costs and the comparison with Stable-Baselines3, each told by
    # its own figures, about twenty numbers each: no wall of numbers
    quoted = GLUE_ROLE.findall(PAGE.read_text(encoding="utf-8"))
    assert 110 <= len(quoted) <= 160, len(quoted)


#: Report seeds of the search's best trained again, and the false-failure rate of the band.
RERUNS, RATE = 3, 1e-3


@pytest.mark.parametrize(
    "path, design",
    [(tuning.HELDOUT_FILE, "median"), (tuning.RELIABLE_HELDOUT_FILE, "reliable")],
    ids=["first search", "second search"],
)
def test_the_searchs_best_solves_the_report_seeds_again_where_the_shipped_runs_did(path, design):
    """Three report seeds of each search's best configuration, trained again, land where the
    shipped twenty did.

    On the machine that wrote the file the re-runs give its steps to the last bit; on another
    processor each is a fresh draw of the configuration (torch's kernels round differently,
    and a solve is found at the first greedy check that passes). So the median of the three
    is compared with the band in which the median of three fresh draws of the shipped runs'
    log-normal falls with probability 0.999 (``tests/bands.py``): **each case fails on one
    machine in 1 000** whose kernels differ from ours, if steps to solve are log-normal across
    seeds. The shipped configuration solved every report seed (checked), so the band is fitted
    to all of them.
    """
    data = tuning.load_heldout(path)
    assert data["design"] == design
    shipped = data["searched_solved_step"]
    assert (shipped > 0).all(), "the search's best no longer solves every report seed"
    low, high = median_band(shipped, RERUNS, RATE)
    config = tune.config_from_params(json.loads(data["params"]), design)
    reruns = runs.tuned_runs([int(s) for s in data["seeds"][:RERUNS]], jobs=2, config=config)
    steps = [r.solved_step if r.solved else math.inf for r in reruns]
    assert low <= np.median(steps) <= high, (steps, shipped.tolist(), (low, high))


def test_a_missing_held_out_file_names_the_command_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"bench_tune\.py --heldout --save"):
        tuning.load_heldout(tmp_path / "tune_heldout.npz")


# ---------------------------------------------------------------- what a trial's score is


def study_of(steps_by_trial, budget=20_000, seeds=3):
    """A study of complete trials with the given steps per seed, reported as the objective does."""
    study = optuna.create_study(direction="minimize")
    study.set_user_attr("max_steps", budget)
    study.set_user_attr("seeds", seeds)
    for steps in steps_by_trial:
        medians = {i: float(np.median(steps[: i + 1])) for i in range(len(steps))}
        study.add_trial(optuna.trial.create_trial(
            value=medians[len(steps) - 1], intermediate_values=medians,
            user_attrs={"steps": list(steps)},
        ))  # fmt: skip
    return study


def test_the_winner_depends_on_the_statistic():
    # trial 0 wins by the median, trial 1 by the mean and the worst seed (exercise 1's numbers)
    study = study_of([[2_715, 5_362, 2_866], [3_045, 3_617, 3_725], [20_000, 2_000, 20_000]])
    numbers = tuning.objective_numbers(study)
    assert study.best_trial.number == 0
    assert numbers["tuning_best_by_mean"] == 1 and numbers["tuning_best_by_worst"] == 1
    assert (
        numbers["tuning_noisy_trials"] == 1
    )  # trial 2: its slowest seed took 10 times its quickest
    assert numbers["tuning_failing_trials"] == 1


def test_the_shipped_study_picks_other_winners_under_the_mean_and_the_worst_seed(shipped):
    numbers = tuning.objective_numbers(shipped)
    steps = tuning.complete_steps(shipped)
    assert steps[numbers["tuning_best_by_mean"]].mean() == min(s.mean() for s in steps.values())
    assert steps[numbers["tuning_best_by_worst"]].max() == min(s.max() for s in steps.values())
    assert 0 < numbers["tuning_failing_trials"] < numbers["tuning_noisy_trials"] < len(steps)


def test_the_median_pruner_judges_the_trials_best_value_so_far():
    """The rule the page states (Optuna's pruners/_percentile.py), on exercise 3's numbers."""
    study = optuna.create_study(direction="minimize", pruner=tune.make_pruner())
    for first, second in [(3_000, 3_500), (4_000, 4_500), (5_000, 5_000), (6_000, 7_000),
                          (20_000, 20_000)]:  # fmt: skip
        study.add_trial(optuna.trial.create_trial(
            value=second, intermediate_values={0: first, 1: second}
        ))  # fmt: skip
    spared = study.ask()
    spared.report(2_500.0, 0)
    assert not spared.should_prune()
    spared.report(5_750.0, 1)  # worse than the median at step 1 (5 000), but its best is 2 500
    assert not spared.should_prune()
    pruned = study.ask()
    pruned.report(5_500.0, 0)  # its best, 5 500, is worse than the median at step 0 (5 000)
    assert pruned.should_prune()
    # a running trial does not enter the median: with the first still running, the same holds
    late = study.ask()
    late.report(4_900.0, 0)
    assert not late.should_prune()


def test_the_lenient_trial_of_the_shipped_study(shipped):
    spared = tuning.lenient_trial(shipped)
    trial = shipped.trials[spared["number"]]
    assert trial.state == optuna.trial.TrialState.COMPLETE
    assert spared["first"] == trial.intermediate_values[0] == trial.user_attrs["steps"][0]
    assert spared["value"] == trial.value > 2 * spared["first"]
    numbers = tuning.pruning_numbers(shipped)
    trained = sum(len(t.user_attrs["steps"]) for t in shipped.trials)
    assert numbers["tuning_seed_share"] == trained / (3 * len(shipped.trials))
    assert 1 / 3 < numbers["tuning_seed_share"] < 1


def test_plot_trial_noise_draws_every_seed_and_the_held_out_column():
    study = study_of([[2_715, 5_362, 2_866], [3_045, 3_617, 3_725]])
    data = heldout([10_000, 9_000], [5_000, -1])
    figure = tuning.plot_trial_noise(study, data)
    dots = np.concatenate([c.get_offsets()[:, 1] for c in figure.axes[0].collections
                           if isinstance(c, PathCollection)])  # fmt: skip
    assert sorted(dots) == sorted([2_715, 5_362, 2_866, 3_045, 3_617, 3_725, 5_000,
                                   TUNED_RUN.max_steps])  # fmt: skip
    labels = [t.get_text() for t in figure.axes[0].get_xticklabels()]
    assert labels == ["0", "1", "best,\nheld out"]


def test_the_curse_numbers_count_held_out_seeds_over_the_search_budget():
    study = study_of([[2_000, 3_000, 4_000]], budget=20_000)
    data = heldout([10_000, 9_000, 8_000], [6_000, 25_000, -1])
    numbers = tuning.curse_numbers(study, data)
    assert numbers["tuning_curse_ratio"] == 25_000 / 3_000
    assert numbers["tuning_heldout_over_budget"] == 2  # 25 000 and the unsolved one


# ---------------------------------------------------------------- the second search's helpers


def test_a_reliable_comparison_names_stable_and_orders_by_the_quantile():
    study = study_of([[2_000, 2_100, 2_200, 9_000], [3_000, 3_000, 3_100, 3_200]], seeds=4)
    study.set_user_attr("search_space", tune.RELIABLE_SEARCH_SPACE)
    assert tune.design_of(study) == "reliable"
    data = heldout([10_000, 9_000], [5_000, -1])
    data = {k.replace("tuned_", "stable_"): v for k, v in data.items()}
    data |= {"design": "reliable", "hand": "stable"}
    numbers = tuning.heldout_numbers(data, "tuning_second")
    assert (
        numbers["tuning_second_stable_solved"] == 2
        and numbers["tuning_second_searched_solved"] == 1
    )
    assert (
        numbers["tuning_second_verdict"]
        == "the search did not beat the hand-tuned preset on these seeds"
    )
    figure = tuning.plot_trial_noise(study, data)
    labels = [t.get_text() for t in figure.axes[0].get_xticklabels()]
    # by the median trial 0 (2 150) would come first; by the 75th percentile trial 1 (3 125)
    assert labels == ["1", "0", "best,\nheld out"]
    assert "75th percentile" in figure.axes[0].get_xlabel()
    labels = [t.get_text() for t in tuning.plot_heldout(data).axes[0].get_xticklabels()]
    assert labels == ["STABLE (by hand)", "best of the search"]


def test_the_first_searchs_file_loads_as_a_comparison_with_tuned():
    data = tuning.load_heldout()
    assert (data["design"], data["hand"]) == ("median", "tuned")


def test_halving_numbers_count_where_trials_stopped():
    study = optuna.create_study(direction="minimize")
    study.set_user_attr("seeds", 8)
    for steps, state in [([1] * 8, "COMPLETE"), ([1, 2], "PRUNED"), ([1, 2], "PRUNED"),
                         ([1, 2, 3], "PRUNED"), ([1] * 5, "PRUNED")]:  # fmt: skip
        study.add_trial(optuna.trial.create_trial(
            state=optuna.trial.TrialState[state], value=1.0 if state == "COMPLETE" else None,
            user_attrs={"steps": steps},
        ))  # fmt: skip
    numbers = tuning.halving_numbers(study)
    assert [numbers[f"tuning_second_stopped_at_{k}"] for k in (2, 3, 5)] == [2, 1, 1]
    assert numbers["tuning_second_seed_share"] == (8 + 2 + 2 + 3 + 5) / (8 * 5)


def test_staying_numbers_name_the_command_for_a_preset_not_measured():
    with pytest.raises(KeyError, match="--stability --preset GUIDE --update --save"):
        tuning.staying_numbers(("GUIDE",))


def test_the_page_says_searched_stays_solved_less_often_than_stable():
    numbers = tuning.staying_numbers()
    searched = (numbers["tuning_second_stays_searched_fixed"],
                numbers["tuning_second_stays_searched_after"])  # fmt: skip
    stable = (numbers["tuning_second_stays_stable_fixed"],
              numbers["tuning_second_stays_stable_after"])  # fmt: skip
    assert numbers["tuning_second_stays_seeds"] == 20
    # "but trained on after its first solve, on only ...": fewer than STABLE, and fewer than
    # the 18 of 20 that staying solved asks for
    assert searched[1] < stable[1] and searched[1] < 18
    assert searched[0] <= stable[0]


def test_the_shipped_second_study_is_its_design_and_started_from_stable():
    study = tuning.load_study(tuning.RELIABLE_STUDY_FILE, tuning.RELIABLE_STUDY_NAME)
    assert study.user_attrs["search_space"] == tune.RELIABLE_SEARCH_SPACE
    assert (study.user_attrs["seeds"], study.user_attrs["max_steps"]) == (8, 20_000)
    assert study.trials[0].params == tune.STABLE_PARAMS  # it started from the hand-tuned recipe
    assert [t.number for t in study.trials] == list(range(len(study.trials)))
    assert len(study.trials) >= 100
    state = optuna.trial.TrialState
    for trial in study.get_trials(states=(state.COMPLETE,)):
        steps = trial.user_attrs["steps"]
        assert len(steps) == 8 and all(0 < s <= 20_000 for s in steps)
        assert trial.value == tune.score(steps, "reliable")
    pruned = study.get_trials(states=(state.PRUNED,))
    assert {len(t.user_attrs["steps"]) for t in pruned} <= {2, 3, 5}  # the rungs
    assert len(pruned) > len(study.trials) / 3
    # the shipped comparison is of this study's best, against STABLE, on the report seeds
    data = tuning.load_heldout(tuning.RELIABLE_HELDOUT_FILE)
    assert json.loads(data["params"]) == study.best_params
    assert (data["design"], data["hand"]) == ("reliable", "stable")
    assert list(data["seeds"]) == list(tune.REPORT_SEEDS)
    assert tune.config_from_params(study.best_params, "reliable") == SEARCHED


def _check_a_seconds_study(study, design):
    """What every finished study of the third, fourth or fifth search holds: each complete trial's
    eight seeds' seconds and their score, pruned trials stopped at the halving's rungs."""
    state = optuna.trial.TrialState
    assert not study.get_trials(states=(state.RUNNING, state.WAITING))
    for trial in study.get_trials(states=(state.COMPLETE,)):
        seconds = trial.user_attrs["seconds"]
        assert len(seconds) == 8 and all(0 < s <= tune.FAILED_S for s in seconds)
        assert trial.value == tune.score(seconds, design)
    pruned = study.get_trials(states=(state.PRUNED,))
    assert {len(t.user_attrs["seconds"]) for t in pruned} <= {2, 3, 5}  # the rungs


def test_the_shipped_third_study_is_its_design_and_what_the_page_says_of_it_holds():
    study = tuning.load_study(tuning.FAST_STUDY_FILE, tuning.FAST_STUDY_NAME)
    assert tune.design_of(study) == "fast"
    assert (study.user_attrs["seeds"], study.user_attrs["max_steps"]) == (8, 20_000)
    first, second = study.trials[:2]
    assert (first.params, second.params) == (tune.STABLE_PARAMS, tune.SEARCHED_PARAMS)
    _check_a_seconds_study(study, "fast")
    # "its best is trial 1, SEARCHED itself", which kept every tuning seed solved
    assert study.best_trial.number == 1
    assert tune.config_from_params(study.best_params, "fast") == SEARCHED
    assert tune.FAILED_S not in second.user_attrs["seconds"]
    assert second.value < first.value
    # "each of the trials with cheaper steps had a seed that failed; none trained all eight"
    numbers = tuning.third_numbers(study)
    assert numbers["tuning_third_cheap"] > 0
    assert numbers["tuning_third_cheap_failed"] == numbers["tuning_third_cheap"]
    assert numbers["tuning_third_cheap_complete"] == 0
    assert 2 <= numbers["tuning_third_lasting_complete"] < numbers["tuning_third_complete"]
    # "yet trained 50 000 steps past its first solve, it was still solved on only ..."
    staying = tuning.staying_numbers()
    assert staying["tuning_second_stays_searched_after"] < staying["tuning_second_stays_seeds"]


def test_the_shipped_fourth_study_is_its_design_and_what_the_page_says_of_it_holds():
    study = tuning.load_study(tuning.LASTING_STUDY_FILE, tuning.LASTING_STUDY_NAME)
    assert tune.design_of(study) == "lasting"
    assert (study.user_attrs["seeds"], study.user_attrs["max_steps"]) == (8, 50_000)
    assert [t.params for t in study.trials[:3]] == [
        tune.STABLE_PARAMS,
        *tune.CHEAPER_SEARCHED_PARAMS,
    ]
    _check_a_seconds_study(study, "lasting")
    assert not study.get_trials(states=(optuna.trial.TrialState.FAIL,))  # none stopped
    # "the best is trial 78 ... It is the preset QUICK", a gradient step every 4 steps, which
    # kept every tuning seed solved
    best = study.best_trial
    assert best.number == 78 and best.params["train_every"] == 4
    assert tune.config_from_params(best.params, "lasting") == QUICK
    assert tune.FAILED_S not in best.user_attrs["seconds"]
    assert best.value < min(t.value for t in study.trials[:3])
    # "this time cheap steps paid, though not always"
    numbers = tuning.fourth_numbers(study)
    assert 0 < numbers["tuning_fourth_cheap_complete"] < numbers["tuning_fourth_cheap"]
    assert 0 < numbers["tuning_fourth_cheap_failed"] < numbers["tuning_fourth_cheap"]
    # "the third search's space holds QUICK's point too"
    assert tune.config_from_params(best.params, "fast") == QUICK
    # on the held-out seeds: "needs more steps than SEARCHED to solve"
    assert (
        numbers["tuning_fourth_stays_quick_first"] > numbers["tuning_fourth_stays_searched_first"]
    )
    # the fifth search starts from the two best trials with a gradient step every 2 steps
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    every_2 = sorted((t for t in complete if t.params["train_every"] == 2), key=lambda t: t.value)
    assert [t.number for t in every_2[:2]] == [66, 26]
    assert [t.params for t in every_2[:2]] == list(tune.PROMPT_FIRST_PARAMS)


def test_the_shipped_fifth_study_is_its_design_and_what_the_page_says_of_it_holds():
    study = tuning.load_study(tuning.PROMPT_STUDY_FILE, tuning.PROMPT_STUDY_NAME)
    assert tune.design_of(study) == "prompt"
    assert (study.user_attrs["seeds"], study.user_attrs["max_steps"]) == (8, 50_000)
    first = study.trials[:3]
    assert [t.params for t in first] == [tune.STABLE_PARAMS, *tune.PROMPT_FIRST_PARAMS]
    _check_a_seconds_study(study, "prompt")
    # "the one that was running when it was stopped, marked failed"
    numbers = tuning.fifth_numbers(study)
    assert numbers["tuning_fifth_failed"] == 1
    # "STABLE scored 60 s, the value of a failed seed"
    assert first[0].value == tune.FAILED_S
    # "the second of them is the best ... It is the preset PROMPT"; "no point the sampler drew
    # beat the points it was given"
    best = study.best_trial
    assert best.number == 2
    assert tune.config_from_params(best.params, "prompt") == PROMPT
    assert numbers["tuning_fifth_every_2_halved_value"] < numbers["tuning_fifth_every_2_value"]
    # "N trials failed every seed, and only M kept every seed, all of them with a gradient step
    # every 2 steps"
    state = optuna.trial.TrialState
    complete = study.get_trials(states=(state.COMPLETE,))
    kept = [t for t in complete if tune.FAILED_S not in t.user_attrs["seconds"]]
    assert len(kept) == numbers["tuning_fifth_lasting_complete"] >= 1
    assert {t.params["train_every"] for t in kept} == {2}
    assert numbers["tuning_fifth_all_failed"] > len(kept)
    # "the halving had little to cut": most of the seeds its trials had were trained
    assert numbers["tuning_fifth_seed_share"] > 0.8


def test_speed_ratio_is_the_ratio_of_the_statistics_with_a_bootstrap_interval():
    sb3, ours = [10.0, 20.0, 30.0, 40.0, 50.0], [1.0, 2.0, 3.0, 4.0, 5.0]
    assert tuning.speed_ratio(sb3, ours)[0] == pytest.approx(10.0)  # 30 / 3
    ratio, low, high = tuning.speed_ratio([10.0, 20.0, 60.0], [1.0, 2.0, 3.0], np.mean)
    assert ratio == pytest.approx(15.0)  # 30 / 2
    assert low < ratio < high
    # a side whose seeds all took the same time has nothing to resample: the interval is the
    # other side's spread only, and none at all when both are constant
    assert tuning.speed_ratio([8.0] * 4, [2.0] * 4) == (4.0, 4.0, 4.0)
    # the draws are seeded: the same figures each time
    assert tuning.speed_ratio(sb3, ours, seed=1) == tuning.speed_ratio(sb3, ours, seed=1)


def test_the_shipped_comparison_with_sb3_is_of_the_shipped_preset_on_held_out_seeds():
    data = tuning.load_speed()
    assert data["preset"] == "PROMPT" and data["eval_trigger"] == PROMPT_RUN.eval_trigger
    ours, every, sb3 = data["ours"], data["ours_every_episode"], data["sb3"]
    # held-out seeds: none of the tuning seeds (from 200) nor the report seeds (300-319)
    assert ours["seeds"] == every["seeds"] == sb3["seeds"] == list(range(400, 420))
    for side in (ours, every, sb3):
        assert {len(v) for v in side.values()} == {20}
        assert all(s > 0 for s in side["seconds"])
    for side in (ours, every):
        # the checks' seconds are part of the run's seconds
        assert all(0 <= c < s for c, s in zip(side["checks"], side["seconds"], strict=True))
    solved = np.array(ours["solved"]) & np.array(every["solved"])
    # checked after every episode, a run is solved no later than as shipped (the same training,
    # checked at more of its episodes)
    assert all(e <= o for e, o, k in zip(every["steps"], ours["steps"], solved, strict=True) if k)
    numbers = tuning.speed_numbers(data)
    assert numbers["tuning_speed_seeds"] == numbers["tuning_speed_sb3_seeds"] == 20
    assert numbers["tuning_speed_ratio"] == pytest.approx(
        numbers["tuning_speed_sb3_median_s"] / numbers["tuning_speed_median_s"]
    )
    assert numbers["tuning_speed_ratio_low"] < numbers["tuning_speed_ratio"]
    assert numbers["tuning_speed_ratio"] < numbers["tuning_speed_ratio_high"]
    # the verdict: "it solves every held-out seed, in fewer steps than STABLE ... and stays
    # solved on nearly every seed"; "STABLE kept all of them"
    assert numbers["tuning_speed_solved"] == numbers["tuning_speed_sb3_solved"] == 20
    stays = tuning.staying_numbers(("PROMPT", "STABLE"), "t")
    assert min(stays["t_stays_prompt_fixed"], stays["t_stays_prompt_after"]) >= 18
    assert stays["t_stays_stable_fixed"] == stays["t_stays_stable_after"] == stays["t_stays_seeds"]
    assert stays["t_stays_prompt_first"] < stays["t_stays_stable_first"]
    # "each side's seconds spread over a factor of five or more"
    for side in (ours, sb3):
        assert max(side["seconds"]) >= 5 * min(side["seconds"])
    fig = tuning.plot_speed(data)
    [ax] = fig.axes
    assert ax.get_xscale() == "log" and len(ax.get_yticks()) == 2


def test_the_shipped_swing_study_is_its_design_and_started_from_swing():
    from tutorial_lib.swing import SWING_TUNED

    study = tuning.load_study(tuning.SWING_STUDY_FILE, tuning.SWING_STUDY_NAME)
    assert tune.design_of(study) == "swing"
    assert study.direction == optuna.study.StudyDirection.MAXIMIZE
    assert (study.user_attrs["seeds"], study.user_attrs["max_steps"]) == (4, 120_000)
    assert study.user_attrs["env_id"] == "tutorial_lib/Swing-v0"
    assert study.trials[0].params == tune.SWING_PARAMS  # it started from the chapter's recipe
    state = optuna.trial.TrialState
    assert not study.get_trials(states=(state.RUNNING, state.WAITING))
    for trial in study.get_trials(states=(state.COMPLETE,)):
        amplitudes = trial.user_attrs["amplitudes"]
        assert len(amplitudes) == 4 and all(0 < a <= 180 for a in amplitudes)  # an arccos
        assert trial.value == tune.score(amplitudes, "swing")
    pruned = study.get_trials(states=(state.PRUNED,))
    assert {len(t.user_attrs["amplitudes"]) for t in pruned} <= {2, 3}  # the rungs
    assert study.best_value > study.trials[0].value  # the search found better than SWING
    assert tune.config_from_params(study.best_params, "swing") == SWING_TUNED
    numbers = tuning.swing_search_numbers(study)
    assert numbers["tuning_swing_first_value"] == study.trials[0].value
    assert 0 < numbers["tuning_swing_seed_share"] < 1  # halving stopped some trials early
