"""Tuning the DQN, the page's experiments: the shipped Optuna studies, their plots, the held-out comparisons, scaling.

A search takes longer than a page may (tens of minutes on two cores), so each of the page's two
studies is shipped in ``tutorial_lib/checkpoints/`` as the journal file Optuna wrote, together
with its held-out comparison (:mod:`tutorial_lib.experiments.tuning_heldout`, whose names this
module re-exports) and the scaling measurement; ``benchmarks/bench_tune.py`` regenerates them
(its docstring has the commands). The page reads them, draws them with Optuna's own matplotlib
plots, and re-trains one held-out seed of a search's best configuration at build time to show
the shipped numbers come from this code.
"""

from __future__ import annotations

import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.tuning_heldout import (  # re-exported: the page reads them here
    HELD_OUT_EPISODES,
    HELDOUT_FILE,
    RELIABLE_HELDOUT_FILE,
    SPEED_FILE,
    _steps,
    _tune,
    compare_on_held_out,
    heldout_numbers,
    load_heldout,
    load_speed,
    plot_heldout,
    plot_speed,
    rerun_numbers,
    rerun_seed,
    save_heldout,
    solved_seconds,
    speed_numbers,
    speed_ratio,
    staying_numbers,
    swing_heldout_numbers,
)
from tutorial_lib.experiments.tuning_steps import (  # re-exported: the page reads them here
    SCALING_FILE,
    STEP_TIMES_FILE,
    load_scaling,
    load_step_times,
    plot_step_cost,
    scaling_numbers,
    step_numbers,
)

__all__ = [
    "FAST_STUDY_FILE",
    "FAST_STUDY_NAME",
    "HELDOUT_FILE",
    "HISTORY_LABELS",
    "HELD_OUT_EPISODES",
    "LASTING_STUDY_FILE",
    "LASTING_STUDY_NAME",
    "PROMPT_STUDY_FILE",
    "PROMPT_STUDY_NAME",
    "RELIABLE_HELDOUT_FILE",
    "RELIABLE_STUDY_FILE",
    "RELIABLE_STUDY_NAME",
    "SCALING_FILE",
    "SPEED_FILE",
    "STEP_TIMES_FILE",
    "STUDY_FILE",
    "STUDY_NAME",
    "SWING_STUDY_FILE",
    "SWING_STUDY_NAME",
    "compare_on_held_out",
    "complete_steps",
    "curse_numbers",
    "fifth_numbers",
    "fourth_numbers",
    "halving_numbers",
    "heldout_numbers",
    "items",
    "lenient_trial",
    "load_heldout",
    "load_scaling",
    "load_speed",
    "load_step_times",
    "load_study",
    "objective_numbers",
    "plot_heldout",
    "plot_history",
    "plot_importances",
    "plot_speed",
    "plot_step_cost",
    "plot_trial_noise",
    "pruning_numbers",
    "rerun_numbers",
    "rerun_seed",
    "save_heldout",
    "scaling_numbers",
    "seed_share",
    "solved_seconds",
    "speed_numbers",
    "speed_ratio",
    "staying_numbers",
    "step_numbers",
    "study_numbers",
    "swing_heldout_numbers",
    "swing_search_numbers",
    "third_numbers",
]

#: The shipped study: Optuna's journal file of ``tutorial-lib tune --study cartpole-dqn``.
STUDY_FILE = CHECKPOINT_DIR / "tune_study.log"
#: Its name in that file.
STUDY_NAME = "cartpole-dqn"
#: The second search: ``tutorial-lib tune --design reliable --study cartpole-dqn-reliable``.
RELIABLE_STUDY_FILE = CHECKPOINT_DIR / "tune_reliable_study.log"
#: Its name in that file.
RELIABLE_STUDY_NAME = "cartpole-dqn-reliable"
#: The third search: ``tutorial-lib tune --design fast --study cartpole-dqn-fast``. Its best
#: trial is the second search's winner, so it has no held-out comparison of its own.
FAST_STUDY_FILE = CHECKPOINT_DIR / "tune_fast_study.log"
#: Its name in that file.
FAST_STUDY_NAME = "cartpole-dqn-fast"
#: The fourth search: ``tutorial-lib tune --design lasting --study cartpole-dqn-lasting``.
LASTING_STUDY_FILE = CHECKPOINT_DIR / "tune_lasting_study.log"
#: Its name in that file.
LASTING_STUDY_NAME = "cartpole-dqn-lasting"
#: The fifth search: ``tutorial-lib tune --design prompt --study cartpole-dqn-prompt``.
PROMPT_STUDY_FILE = CHECKPOINT_DIR / "tune_prompt_study.log"
#: Its name in that file.
PROMPT_STUDY_NAME = "cartpole-dqn-prompt"
#: The swing's search: ``tutorial-lib tune --design swing --study swing-dqn``.
SWING_STUDY_FILE = CHECKPOINT_DIR / "tune_swing_study.log"
#: Its name in that file.
SWING_STUDY_NAME = "swing-dqn"
#: The value axis of a study's history plot, by the study's design.
HISTORY_LABELS = {
    "median": "median steps to solve (lower is better)",
    "reliable": "75th percentile of steps to solve (lower is better)",
    "swing": "lower quartile of amplitudes, degrees (higher is better)",
    "fast": "75th percentile, seconds to a lasting solve",
    "lasting": "75th percentile, seconds to a lasting solve",
    "prompt": "75th percentile, seconds to a prompt, lasting solve",
}


def load_study(path=STUDY_FILE, name=STUDY_NAME):
    """The shipped Optuna study, held in memory (its journal file is read, never written).

    The journal is read from a temporary copy (Optuna locks a journal it opens, and the
    library's folder may not be writable), copied into an in-memory storage, and the copy
    removed.
    """
    import optuna

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no study file {path}: see benchmarks/bench_tune.py")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    memory = optuna.storages.InMemoryStorage()
    with tempfile.TemporaryDirectory(prefix="tutorial-study-") as folder:
        copy = Path(folder) / path.name
        shutil.copyfile(path, copy)
        journal = _tune().open_storage(copy)
        optuna.copy_study(from_study_name=name, from_storage=journal, to_storage=memory)
    return optuna.load_study(study_name=name, storage=memory)


def study_numbers(study, prefix="tuning"):
    """Glued numbers of the study: its trials by state, the best value and its hyperparameters
    (named ``<prefix>_...``)."""
    import optuna

    states = [t.state for t in study.trials]
    state = optuna.trial.TrialState
    best = study.best_trial
    numbers = {
        "trials": len(states),
        "complete": states.count(state.COMPLETE),
        "pruned": states.count(state.PRUNED),
        "failed": states.count(state.FAIL),
        "seeds": int(study.user_attrs["seeds"]),
        "max_steps": int(study.user_attrs["max_steps"]),
        "best_trial": best.number,
        "best_value": float(best.value),
        "search_hours": _search_hours(study),
        "first_tuning_seed": _tune().TUNING_SEED_START,
    }
    for name, value in best.params.items():
        numbers[f"best_{name}"] = float(value) if isinstance(value, float) else int(value)
    every = best.params["train_every"]
    numbers["best_train_every_text"] = (
        "every environment step" if every == 1 else f"every {every} environment steps"
    )
    return {f"{prefix}_{name}": value for name, value in numbers.items()}


def _search_hours(study):
    starts = [t.datetime_start for t in study.trials if t.datetime_start]
    ends = [t.datetime_complete for t in study.trials if t.datetime_complete]
    return (max(ends) - min(starts)).total_seconds() / 3600 if ends else 0.0


def _optuna_plot(function, study, **kwargs):
    """Call an ``optuna.visualization.matplotlib`` plot; return its figure."""
    import optuna

    with warnings.catch_warnings():  # Optuna marks its matplotlib plots "experimental"
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        axes = function(study, **kwargs)
    axes = np.atleast_1d(axes)
    figure = axes.flat[0].figure
    figure.set_size_inches(8, 4)
    return figure


def plot_history(study):
    """Optuna's optimisation history: each trial's value and the best so far (the value named
    by the study's design, :data:`HISTORY_LABELS`)."""
    import optuna.visualization.matplotlib as plots

    figure = _optuna_plot(plots.plot_optimization_history, study)
    axis = figure.axes[0]
    axis.set_ylabel(HISTORY_LABELS[_tune().design_of(study)])
    axis.set_title("Each finished trial, and the best so far")
    return figure


def plot_importances(study):
    """Optuna's hyperparameter importances (PED-ANOVA over the finished trials).

    PED-ANOVA asks how much each hyperparameter's values differ between the best quarter of
    the complete trials and all of them.
    """
    import optuna
    import optuna.visualization.matplotlib as plots

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        evaluator = optuna.importance.PedAnovaImportanceEvaluator(target_quantile=0.25)
    figure = _optuna_plot(plots.plot_param_importances, study, evaluator=evaluator)
    figure.axes[0].set_title("", loc="left")  # Optuna's own title
    figure.axes[0].set_title("What sets the best quarter of the trials apart")
    return figure


# ---------------------------------------------------------------------------
# What a trial's score is: the statistic, the noise, the pruner
# ---------------------------------------------------------------------------


def complete_steps(study):
    """``{trial number: steps to solve on each tuning seed}`` of the trials that ran every seed."""
    import optuna

    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    return {t.number: np.array(t.user_attrs["steps"], dtype=float) for t in complete}


def objective_numbers(study):
    """Which trial wins under the median (the objective), the mean and the worst seed; the noise.

    ``tuning_noisy_trials`` counts the complete trials whose slowest seed took at least twice the
    steps of their quickest; ``tuning_failing_trials`` those with a seed unsolved within the
    budget (counted at the budget).
    """
    steps = complete_steps(study)
    budget = int(study.user_attrs["max_steps"])

    def winner(statistic):
        return min(steps, key=lambda number: (statistic(steps[number]), number))

    return {
        "tuning_best_by_mean": winner(np.mean),
        "tuning_best_by_worst": winner(np.max),
        "tuning_noisy_trials": sum(bool(s.max() >= 2 * s.min()) for s in steps.values()),
        "tuning_failing_trials": sum(bool((s >= budget).any()) for s in steps.values()),
    }


def lenient_trial(study):
    """The complete trial the median pruner spared most clearly because it judges the best value.

    Optuna's ``MedianPruner`` compares a trial's *best* intermediate value so far with the
    median of the completed trials' values at the same step. Among the complete trials that
    started once the pruner was active (5 complete trials before them), this is the one whose
    final value rose furthest above its best intermediate value.

    Returns:
        dict: ``number``, ``first`` (its value after the first seed, the best it reported) and
        ``value`` (its final median).
    """
    import optuna

    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    ends = sorted(t.datetime_complete for t in complete)
    active_from = ends[4] if len(ends) >= 5 else None
    candidates = [t for t in complete if active_from and t.datetime_start > active_from]
    if not candidates:
        raise ValueError("no complete trial started after the pruner's 5 startup trials")
    chosen = max(candidates, key=lambda t: t.value - min(t.intermediate_values.values()))
    return {
        "number": chosen.number,
        "first": float(min(chosen.intermediate_values.values())),
        "value": float(chosen.value),
    }


def seed_share(study):
    """The seeds the search trained, as a share of every trial's seeds (1: nothing pruned)."""
    name = _tune().values_name(_tune().design_of(study))
    trained = sum(len(t.user_attrs.get(name, [])) for t in study.trials)
    return trained / (int(study.user_attrs["seeds"]) * len(study.trials))


def halving_numbers(study, prefix="tuning_second"):
    """Successive halving, counted: the share of seeds trained, and the trials stopped after 2,
    3 and 5 seeds (``<prefix>_stopped_at_<k>``)."""
    import optuna

    pruned = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.PRUNED,))
    name = _tune().values_name(_tune().design_of(study))
    stopped = [len(t.user_attrs.get(name, [])) for t in pruned]
    numbers = {f"{prefix}_seed_share": seed_share(study)}
    for k in (2, 3, 5):
        numbers[f"{prefix}_stopped_at_{k}"] = stopped.count(k)
    return numbers


def third_numbers(study, prefix="tuning_third", first=("stable", "searched")):
    """The third search's glued numbers (``tuning_third_...``): :func:`study_numbers` and
    :func:`halving_numbers`; the values of its first trials, named by ``first`` (``STABLE`` and
    ``SEARCHED``); the trials that drew a gradient step every 2 or 4 environment steps
    (``cheap``), how many of them had a seed that failed and how many trained every seed; and
    the complete trials whose every seed solved and stayed solved."""
    import optuna

    numbers = study_numbers(study, prefix) | halving_numbers(study, prefix)
    for name, trial in zip(first, study.trials, strict=False):
        numbers[f"{prefix}_{name}_value"] = float(trial.value)
    state = optuna.trial.TrialState
    ran = study.get_trials(deepcopy=False, states=(state.COMPLETE, state.PRUNED))
    failed = {t.number: _tune().FAILED_S in t.user_attrs["seconds"] for t in ran}
    cheap = [t for t in ran if t.params["train_every"] > 1]
    numbers[f"{prefix}_cheap"] = len(cheap)
    numbers[f"{prefix}_cheap_failed"] = sum(failed[t.number] for t in cheap)
    numbers[f"{prefix}_cheap_complete"] = sum(t.state == state.COMPLETE for t in cheap)
    complete = [t for t in ran if t.state == state.COMPLETE]
    numbers[f"{prefix}_lasting_complete"] = sum(not failed[t.number] for t in complete)
    return numbers


def fourth_numbers(study):
    """The fourth search's glued numbers (``tuning_fourth_...``), as :func:`third_numbers` (its
    first trials: ``STABLE`` and the two cheaper ``SEARCHED``, ``cheaper`` and ``cheaper_4``
    with 4 endings per batch), and how its best, ``QUICK``, and ``SEARCHED`` stay solved on
    held-out seeds (:func:`staying_numbers`)."""
    numbers = third_numbers(study, "tuning_fourth", first=("stable", "cheaper", "cheaper_4"))
    return numbers | staying_numbers(("QUICK", "SEARCHED"), "tuning_fourth")


def fifth_numbers(study):
    """The fifth search's glued numbers (``tuning_fifth_...``), as :func:`third_numbers` (its
    first trials: ``STABLE`` and the fourth search's two best with a gradient step every 2
    steps, ``every_2`` and ``every_2_halved``), its trials that failed every seed, and how its
    best, ``PROMPT``, and ``QUICK`` stay solved on held-out seeds (:func:`staying_numbers`)."""
    numbers = third_numbers(study, "tuning_fifth", first=("stable", "every_2", "every_2_halved"))
    ran = [t for t in study.trials if t.state.name in ("COMPLETE", "PRUNED")]
    failed = [set(t.user_attrs["seconds"]) == {_tune().FAILED_S} for t in ran]
    numbers["tuning_fifth_all_failed"] = sum(failed)
    return numbers | staying_numbers(("PROMPT", "QUICK"), "tuning_fifth")


def swing_search_numbers(study):
    """The swing search's glued numbers (``tuning_swing_...``): :func:`study_numbers`, the
    share of the seeds its trials had that it trained, and the value of its first trial
    (``SWING`` on 60 s episodes), the lower quartile of centre-of-mass amplitudes in degrees."""
    return study_numbers(study, "tuning_swing") | {
        "tuning_swing_seed_share": seed_share(study),
        "tuning_swing_first_value": float(study.trials[0].value),
    }


def pruning_numbers(study):
    """How many seeds the search trained against all of them; the trial the pruner spared."""
    spared = lenient_trial(study)
    return {
        "tuning_seed_share": seed_share(study),
        "tuning_lenient_trial": spared["number"],
        "tuning_lenient_first": spared["first"],
        "tuning_lenient_value": spared["value"],
    }


def plot_trial_noise(study, data):
    """Each complete trial's seeds (dots) and median (bar), best first; the winner's held-out seeds.

    The rightmost column is the best trial's configuration trained again on the report seeds:
    where its median lands against the median that chose it is the winner's curse.
    """
    import matplotlib.pyplot as plt

    steps = complete_steps(study)
    design = _tune().design_of(study)
    score = {number: _tune().score(steps[number], design) for number in steps}
    order = sorted(steps, key=lambda number: (score[number], number))
    budget = int(study.user_attrs["max_steps"])
    figure, axis = plt.subplots(figsize=(10, 3.8))
    for x, number in enumerate(order):
        axis.scatter(np.full(len(steps[number]), x), steps[number], s=14, color="C0")
        axis.hlines(score[number], x - 0.35, x + 0.35, color="k")
    held_out = _steps(data, "searched")
    x = len(order) + 1
    axis.scatter(np.full(len(held_out), x), held_out, s=14, color="C3")
    axis.hlines(_tune().score(held_out, design), x - 0.35, x + 0.35, color="C3")
    axis.axhline(budget, color="grey", ls=":", label=f"search budget ({budget:,} steps)")
    axis.set_xticks([*range(len(order)), x], [*map(str, order), "best,\nheld out"], fontsize=7)
    statistic = "median" if design == "median" else "75th percentile"
    axis.set_xlabel(f"complete trials, best {statistic} first (number of the trial)")
    axis.set_ylabel("steps until solved")
    axis.set_title("Every seed of every complete trial; the winner again on the report seeds")
    axis.legend(loc="upper left")
    figure.tight_layout()
    return figure


def curse_numbers(study, data, prefix="tuning"):
    """The best trial's value on its tuning seeds beside the same statistic on the held-out seeds.

    ``<prefix>_curse_ratio`` is the held-out score / the tuning-seed score, each the study's
    statistic (the median, or the 75th percentile of the second search): above 1 when the best
    of many trials was partly luck on the seeds that chose it.
    ``<prefix>_heldout_over_budget`` counts the held-out seeds that took more steps than the
    search's budget per seed (the search would have counted them as failures).
    """
    steps = _steps(data, "searched")
    held_out = _tune().score(steps, _tune().design_of(study))  # the statistic that chose it
    return {
        f"{prefix}_curse_ratio": held_out / float(study.best_value),
        f"{prefix}_heldout_over_budget": int((steps > int(study.user_attrs["max_steps"])).sum()),
    }


# ---------------------------------------------------------------------------
# Scaling: trials per hour against workers
# ---------------------------------------------------------------------------


def items(quick=False):
    """Yield the chapter's figures and numbers, in page order, as Item objects."""
    t0 = time.perf_counter()
    study = load_study()
    data = load_heldout()
    yield Item("study", numbers=study_numbers(study))
    yield Item("history", figure=plot_history(study))
    yield Item("noise", figure=plot_trial_noise(study, data), numbers=objective_numbers(study))
    yield Item("pruning", numbers=pruning_numbers(study))
    yield Item(
        "heldout",
        figure=plot_heldout(data),
        numbers=heldout_numbers(data) | curse_numbers(study, data),
    )
    yield Item("rerun", numbers=rerun_numbers(data, rerun_seed(data)))  # a few seconds
    yield Item("importances", figure=plot_importances(study))
    yield Item("scaling", numbers=scaling_numbers(load_scaling()))
    second = load_study(RELIABLE_STUDY_FILE, RELIABLE_STUDY_NAME)
    second_data = load_heldout(RELIABLE_HELDOUT_FILE)
    yield Item(
        "second_noise",
        figure=plot_trial_noise(second, second_data),
        numbers=study_numbers(second, "tuning_second") | halving_numbers(second),
    )
    yield Item(
        "second_heldout",
        figure=plot_heldout(second_data),
        numbers=heldout_numbers(second_data, "tuning_second")
        | curse_numbers(second, second_data, "tuning_second")
        | staying_numbers(),
    )
    times = load_step_times()
    yield Item("step_cost", figure=plot_step_cost(times), numbers=step_numbers(times))
    third = load_study(FAST_STUDY_FILE, FAST_STUDY_NAME)
    yield Item("third_history", figure=plot_history(third), numbers=third_numbers(third))
    fourth = load_study(LASTING_STUDY_FILE, LASTING_STUDY_NAME)
    yield Item("fourth_history", figure=plot_history(fourth), numbers=fourth_numbers(fourth))
    fifth = load_study(PROMPT_STUDY_FILE, PROMPT_STUDY_NAME)
    yield Item("fifth_history", figure=plot_history(fifth), numbers=fifth_numbers(fifth))
    speed = load_speed()
    yield Item("speed", figure=plot_speed(speed), numbers=speed_numbers(speed))
    swing = load_study(SWING_STUDY_FILE, SWING_STUDY_NAME)
    yield Item(
        "swing_history",
        figure=plot_history(swing),
        numbers=swing_search_numbers(swing) | swing_heldout_numbers(),
    )
    yield Item("page_time", numbers={"tuning_page_time": time.perf_counter() - t0})
