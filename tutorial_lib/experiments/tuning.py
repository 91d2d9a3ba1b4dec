"""Tuning the DQN, the page's experiments: the shipped Optuna study, its plots, the held-out comparison, scaling.

The search takes longer than a page may (tens of minutes on two cores), so the study is shipped
in ``tutorial_lib/checkpoints/`` as the journal file Optuna wrote, together with the held-out
comparison and the scaling measurement; ``benchmarks/bench_tune.py`` regenerates all three (its
docstring has the commands). The page reads them, draws them with Optuna's own matplotlib
plots, and re-trains one held-out seed of the search's best configuration at build time to show
the shipped numbers come from this code.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

from tutorial_lib.dqn import TUNED, TUNED_RUN
from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.runs import held_out_means, load_shipped, tuned_runs

__all__ = [
    "HELDOUT_FILE",
    "SCALING_FILE",
    "STUDY_FILE",
    "STUDY_NAME",
    "compare_on_held_out",
    "complete_steps",
    "curse_numbers",
    "heldout_numbers",
    "items",
    "load_heldout",
    "load_scaling",
    "lenient_trial",
    "load_study",
    "objective_numbers",
    "pruning_numbers",
    "plot_heldout",
    "plot_history",
    "plot_importances",
    "plot_trial_noise",
    "rerun_numbers",
    "rerun_seed",
    "save_heldout",
    "scaling_numbers",
    "study_numbers",
]

#: The shipped study: Optuna's journal file of ``tutorial-lib tune --study cartpole-dqn``.
STUDY_FILE = CHECKPOINT_DIR / "tune_study.log"
#: Its name in that file.
STUDY_NAME = "cartpole-dqn"
#: The search's best configuration against ``TUNED`` on the report seeds.
HELDOUT_FILE = CHECKPOINT_DIR / "tune_heldout.npz"
#: Trials per hour for 1 and 2 workers (``benchmarks/bench_tune.py --scaling``).
SCALING_FILE = CHECKPOINT_DIR / "tune_scaling.json"

#: Greedy episodes each final network is scored on after training, from
#: :data:`~tutorial_lib.experiments.runs.HELD_OUT_EVAL_SEED`.
HELD_OUT_EPISODES = 100


def _tune():
    from tutorial_lib import tune  # needs Optuna, the `tune` extra

    return tune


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


def study_numbers(study):
    """Glued numbers of the study: its trials by state, the best value and its hyperparameters."""
    import optuna

    states = [t.state for t in study.trials]
    state = optuna.trial.TrialState
    best = study.best_trial
    numbers = {
        "tuning_trials": len(states),
        "tuning_complete": states.count(state.COMPLETE),
        "tuning_pruned": states.count(state.PRUNED),
        "tuning_failed": states.count(state.FAIL),
        "tuning_seeds": int(study.user_attrs["seeds"]),
        "tuning_max_steps": int(study.user_attrs["max_steps"]),
        "tuning_best_trial": best.number,
        "tuning_best_value": float(best.value),
        "tuning_search_hours": _search_hours(study),
        "tuning_first_tuning_seed": _tune().TUNING_SEED_START,
    }
    for name, value in best.params.items():
        numbers[f"tuning_best_{name}"] = float(value) if isinstance(value, float) else int(value)
    every = best.params["train_every"]
    numbers["tuning_best_train_every_text"] = (
        "every environment step" if every == 1 else f"every {every} environment steps"
    )
    return numbers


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
    """Optuna's optimisation history: each trial's value and the best so far."""
    import optuna.visualization.matplotlib as plots

    figure = _optuna_plot(plots.plot_optimization_history, study)
    axis = figure.axes[0]
    axis.set_ylabel("median steps to solve (lower is better)")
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


def pruning_numbers(study):
    """How many seeds the search trained against all of them; the trial the pruner spared."""
    n_seeds = int(study.user_attrs["seeds"])
    trained = sum(len(t.user_attrs.get("steps", [])) for t in study.trials)
    spared = lenient_trial(study)
    return {
        "tuning_seed_share": trained / (n_seeds * len(study.trials)),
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
    order = sorted(steps, key=lambda number: (np.median(steps[number]), number))
    budget = int(study.user_attrs["max_steps"])
    figure, axis = plt.subplots(figsize=(10, 3.8))
    for x, number in enumerate(order):
        axis.scatter(np.full(len(steps[number]), x), steps[number], s=14, color="C0")
        axis.hlines(np.median(steps[number]), x - 0.35, x + 0.35, color="k")
    held_out = _steps(data, "searched")
    x = len(order) + 1
    axis.scatter(np.full(len(held_out), x), held_out, s=14, color="C3")
    axis.hlines(np.median(held_out), x - 0.35, x + 0.35, color="C3")
    axis.axhline(budget, color="grey", ls=":", label=f"search budget ({budget:,} steps)")
    axis.set_xticks([*range(len(order)), x], [*map(str, order), "best,\nheld out"], fontsize=7)
    axis.set_xlabel("complete trials, best median first (number of the trial)")
    axis.set_ylabel("steps until solved")
    axis.set_title("Every seed of every complete trial; the winner again on the report seeds")
    axis.legend(loc="upper left")
    figure.tight_layout()
    return figure


# ---------------------------------------------------------------------------
# The search's best against TUNED on seeds no search used
# ---------------------------------------------------------------------------


def compare_on_held_out(best_params, seeds=None, jobs=2):
    """Train ``TUNED`` and the search's best config on each report seed; score both.

    Both train under :data:`~tutorial_lib.dqn.TUNED_RUN` (60 000 steps at most, solved when the
    greedy mean over 100 episodes reaches 475), and each final network is then scored on 100
    fresh greedy episodes no decision used.

    Args:
        best_params: the best trial's ``params``.
        seeds: the seeds (default :data:`tutorial_lib.tune.REPORT_SEEDS`).
        jobs: processes to train in.

    Returns:
        dict: ``seeds``, and for ``tuned`` and ``searched``: ``solved_step`` (-1 unsolved),
        ``wall_s`` and ``held_out`` arrays; ``params`` (the best params as JSON).
    """
    tune = _tune()
    seeds = list(tune.REPORT_SEEDS if seeds is None else seeds)
    searched = tune.config_from_params(best_params)
    data = {"seeds": np.array(seeds), "params": json.dumps(dict(best_params), sort_keys=True)}
    for name, config in (("tuned", TUNED), ("searched", searched)):
        runs = tuned_runs(seeds=seeds, jobs=jobs, config=config)
        data[f"{name}_solved_step"] = np.array([_solved_step(r) for r in runs])
        data[f"{name}_wall_s"] = np.array([r.wall_time_s for r in runs])
        data[f"{name}_held_out"] = held_out_means(runs, episodes=HELD_OUT_EPISODES)
    return data


def _solved_step(run):
    return run.solved_step if run.solved else -1


def save_heldout(data, path=HELDOUT_FILE):
    """Write :func:`compare_on_held_out`'s result."""
    np.savez(path, **data)


def load_heldout(path=HELDOUT_FILE):
    """Read :func:`save_heldout`'s file (a missing one names the command that writes it)."""
    with load_shipped(path, "bench_tune.py --heldout") as file:
        data = {key: file[key] for key in file.files}
    data["params"] = str(data["params"])
    return data


def _steps(data, name):
    """Steps to solve, an unsolved run counted at the budget."""
    steps = data[f"{name}_solved_step"].astype(float)
    return np.where(steps < 0, TUNED_RUN.max_steps, steps)


def heldout_numbers(data):
    """Glued numbers of the comparison: solved runs, median steps and held-out scores of each."""
    numbers = {"tuning_report_seeds": len(data["seeds"]),
               "tuning_report_first": int(data["seeds"][0]),
               "tuning_report_last": int(data["seeds"][-1])}  # fmt: skip
    for name in ("tuned", "searched"):
        solved = data[f"{name}_solved_step"] >= 0
        numbers[f"tuning_{name}_solved"] = int(solved.sum())
        numbers[f"tuning_{name}_median_steps"] = float(np.median(_steps(data, name)))
        numbers[f"tuning_{name}_median_s"] = float(np.median(data[f"{name}_wall_s"]))
        numbers[f"tuning_{name}_heldout_median"] = float(np.median(data[f"{name}_held_out"]))
        numbers[f"tuning_{name}_heldout_min"] = float(np.min(data[f"{name}_held_out"]))
    quicker = _steps(data, "searched") < _steps(data, "tuned")
    numbers["tuning_searched_quicker_seeds"] = int(quicker.sum())
    numbers["tuning_verdict"] = _verdict(numbers)
    return numbers


def _verdict(n):
    """One sentence: did the search beat the hand-tuned preset on the held-out seeds?"""
    fewer = n["tuning_searched_median_steps"] < n["tuning_tuned_median_steps"]
    solved = (n["tuning_searched_solved"] > n["tuning_tuned_solved"]) - (
        n["tuning_searched_solved"] < n["tuning_tuned_solved"]
    )
    if fewer and solved >= 0:
        return "the search's configuration beat the hand-tuned preset on these seeds"
    if not fewer and solved <= 0:
        return "the search did not beat the hand-tuned preset on these seeds"
    return "neither configuration beat the other on both counts"


def curse_numbers(study, data):
    """The best trial's value on its tuning seeds beside its median on the held-out seeds.

    ``tuning_curse_ratio`` is held-out median steps / tuning-seed median steps: above 1 when the
    best of many trials was partly luck on the seeds that chose it.
    ``tuning_heldout_over_budget`` counts the held-out seeds that took more steps than the
    search's budget per seed (the search would have counted them as failures).
    """
    steps = _steps(data, "searched")
    return {
        "tuning_curse_ratio": float(np.median(steps)) / float(study.best_value),
        "tuning_heldout_over_budget": int((steps > int(study.user_attrs["max_steps"])).sum()),
    }


def plot_heldout(data):
    """Steps to solve and held-out score of each report seed, the two configs side by side."""
    import matplotlib.pyplot as plt

    figure, (steps_axis, score_axis) = plt.subplots(1, 2, figsize=(10, 3.8))
    names = (("tuned", "TUNED (by hand)"), ("searched", "best of the search"))
    for x, (name, label) in enumerate(names):
        steps, scores = _steps(data, name), data[f"{name}_held_out"]
        jitter = np.linspace(-0.15, 0.15, len(steps))
        steps_axis.scatter(x + jitter, steps, s=18, label=label)
        steps_axis.hlines(np.median(steps), x - 0.3, x + 0.3, color="k")
        score_axis.scatter(x + jitter, scores, s=18)
        score_axis.hlines(np.median(scores), x - 0.3, x + 0.3, color="k")
    for axis in (steps_axis, score_axis):
        axis.set_xticks([0, 1], [label for _, label in names])
        axis.set_xlim(-0.6, 1.6)
    steps_axis.axhline(TUNED_RUN.max_steps, color="grey", ls=":", label="budget (unsolved)")
    steps_axis.set_ylabel("steps until solved")
    steps_axis.set_title(f"{len(data['seeds'])} held-out seeds (line: median)")
    score_axis.axhline(475, color="grey", ls="--", label="475")
    score_axis.set_ylabel("mean return, 100 fresh greedy episodes")
    score_axis.set_title("The final networks, scored afterwards")
    score_axis.legend(loc="lower right")
    figure.tight_layout()
    return figure


def rerun_seed(data, index=None):
    """Re-train the searched config on one report seed now, as the page does at build time.

    Args:
        data: the shipped comparison (:func:`load_heldout`).
        index: which report seed (``None``: the one the shipped run solved in the fewest
            steps, so that the page's build stays short).
    """
    config = _tune().config_from_params(json.loads(data["params"]))
    if index is None:
        solved = np.where(data["searched_solved_step"] > 0, data["searched_solved_step"], np.inf)
        index = int(np.argmin(solved))
    seed = int(data["seeds"][index])
    (run,) = tuned_runs(seeds=[seed], jobs=1, config=config)
    return {"seed": seed, "solved_step": _solved_step(run)}


def rerun_numbers(data, rerun):
    """Glued numbers of :func:`rerun_seed` beside the shipped run of the same seed."""
    shipped = int(data["searched_solved_step"][list(data["seeds"]).index(rerun["seed"])])
    return {
        "tuning_rerun_seed": rerun["seed"],
        "tuning_rerun_steps": rerun["solved_step"],
        "tuning_rerun_shipped_steps": shipped,
        "tuning_rerun_same": "the same number of steps"
        if rerun["solved_step"] == shipped
        else "a different number of steps (this machine's CPU kernels round differently)",
    }


# ---------------------------------------------------------------------------
# Scaling: trials per hour against workers
# ---------------------------------------------------------------------------


def load_scaling(path=SCALING_FILE):
    """The scaling measurement of ``benchmarks/bench_tune.py --scaling``."""
    return json.loads(Path(path).read_text())


def scaling_numbers(scaling):
    """Glued numbers: trials per hour with each worker count; the speed-ups of 2 and of the most."""
    rows = scaling["runs"]
    numbers = {f"tuning_per_hour_{r['workers']}": float(r["trials_per_hour"]) for r in rows}
    numbers["tuning_scaling_trials"] = int(rows[0]["trials"])
    numbers["tuning_scaling_cores"] = int(scaling["cores"])
    numbers["tuning_scaling_speedup"] = float(
        rows[-1]["trials_per_hour"] / rows[0]["trials_per_hour"]
    )
    numbers["tuning_scaling_speedup_2"] = float(
        rows[1]["trials_per_hour"] / rows[0]["trials_per_hour"]
    )
    numbers["tuning_scaling_max_workers"] = int(rows[-1]["workers"])
    numbers["tuning_per_hour_max"] = float(rows[-1]["trials_per_hour"])
    return numbers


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
    yield Item("page_time", numbers={"tuning_page_time": time.perf_counter() - t0})
