"""Tuning the DQN: a hyperparameter search with Optuna, on one machine or many.

The search is Optuna's, not a loop of our own. The library's part is small, in four modules
whose names this one re-exports:

- :mod:`tutorial_lib.tune_search`: the search space (:func:`suggest_config`, a
  :class:`~tutorial_lib.dqn.DQNConfig` drawn from an Optuna trial), one trial
  (:func:`objective`: the DQN trained on CartPole-v1 for several seeds in turn, the median so
  far told to Optuna after each seed so that the pruner can stop a hopeless trial, the median
  number of environment steps to solve returned, an unsolved seed counting at its budget), the
  sampler and pruner;
- :mod:`tutorial_lib.tune_storage`: where a study lives (:func:`open_storage`: a journal file
  by default, or any database URL Optuna's RDB storage accepts);
- six designs of the search (:data:`DESIGNS`): ``"median"``, the one above, ``"reliable"``,
  the chapter's second search (:func:`suggest_reliable_config`, a space around
  :data:`~tutorial_lib.dqn.STABLE` that starts from it, the 75th percentile of the seeds'
  steps, successive halving over seeds), and ``"swing"``, the swing's DQN
  (:mod:`tutorial_lib.tune_swing`: a space around :data:`~tutorial_lib.swing.SWING`, a seed's
  centre-of-mass amplitude, the lower quartile over seeds, maximised), and ``"fast"``, the
  third (:mod:`tutorial_lib.tune_fast`: the second's space and halving, a seed's seconds to its
  first solve if it is still solved at the end of a fixed budget), and ``"lasting"``, the
  fourth (the third's score over a budget of 50 000 steps, in a space of cheaper steps:
  :func:`suggest_lasting_config`), and ``"prompt"``, the fifth (the fourth's, a first solve
  after 6 000 steps failing too, a gradient step every 1 or 2 steps:
  :func:`suggest_prompt_config`);
- this module: :func:`create_study` and :func:`tune`, ``workers`` processes that share the
  study (``tutorial-lib tune`` is :func:`tune` from a terminal);
- :mod:`tutorial_lib.tune_workers`: the worker processes: how they start with Ctrl-C ignored,
  what one runs, how Ctrl-C stops them, and how the trial of a worker that died
  (:func:`recover_dead_trials`) is marked failed and queued again.

The first two designs count steps, not seconds, because seconds depend on the machine and on
what else it runs (two workers on two cores share the memory bus); steps do not. The third,
fourth and fifth count seconds, because a recipe's speed in seconds is what they search for. The
seeds a search tunes on (:func:`tuning_seeds`, from 200) are never the seeds a result is reported on
(:data:`REPORT_SEEDS`, 300 to 319).

Optuna is an optional dependency (``pip install "tutorial_lib[tune]"``); the rest of the library
imports without it.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import time
import warnings

from tutorial_lib._progress import progress_bar
from tutorial_lib._validate import check_positive_int
from tutorial_lib.errors import ArgumentError
from tutorial_lib.tune_fast import (  # re-exported: the third search's seed value
    FAILED_S,
    FAST_MAX_STEPS,
    FAST_SEARCH_SPACE,
    LASTING_MAX_STEPS,
    LASTING_SEARCH_SPACE,
    PROMPT_SEARCH_SPACE,
    PROMPT_SOLVE_STEPS,
    seconds_to_stay_solved,
)
from tutorial_lib.tune_search import (  # re-exported: the search is part of this module's API
    CHEAPER_SEARCHED_PARAMS,
    DEFAULT_MAX_STEPS,
    DESIGNS,
    ENV_ID,
    FIRST_TRIALS,
    PROMPT_FIRST_PARAMS,
    RELIABLE_QUANTILE,
    RELIABLE_SEARCH_SPACE,
    REPORT_SEEDS,
    SEARCH_SPACE,
    SEARCHED_PARAMS,
    SECONDS_DESIGNS,
    STABLE_PARAMS,
    TUNING_SEED_START,
    check_design,
    config_from_params,
    default_max_steps,
    design_of,
    direction_of,
    env_of,
    make_pruner,
    make_sampler,
    objective,
    score,
    search_space,
    seed_value,
    steps_to_solve,
    suggest,
    suggest_config,
    suggest_lasting_config,
    suggest_prompt_config,
    suggest_reliable_config,
    tuning_seeds,
    values_name,
)
from tutorial_lib.tune_storage import (  # re-exported: where a study lives
    TuneError,
    check_study_name,
    default_storage_path,
    open_storage,
    optuna,  # as tune_storage imports it: without the `tune` extra, it says what to install
    shown,
)
from tutorial_lib.tune_swing import (  # re-exported: the swing's search
    SWING_PARAMS,
    SWING_QUANTILE,
    SWING_SEARCH_SPACE,
    TUNING_STARTS,
    suggest_swing_config,
    swing_amplitude,
)
from tutorial_lib.tune_workers import (
    interrupt_workers,
    lost_workers,
    recover_dead_trials,
    run_worker,
    sigterm_as_ctrl_c,
    start_workers,
)

__all__ = [
    "CHEAPER_SEARCHED_PARAMS",
    "DEFAULT_MAX_STEPS",
    "DESIGNS",
    "ENV_ID",
    "FAILED_S",
    "FAST_MAX_STEPS",
    "FAST_SEARCH_SPACE",
    "FIRST_TRIALS",
    "LASTING_MAX_STEPS",
    "LASTING_SEARCH_SPACE",
    "PROMPT_FIRST_PARAMS",
    "PROMPT_SEARCH_SPACE",
    "PROMPT_SOLVE_STEPS",
    "RELIABLE_QUANTILE",
    "RELIABLE_SEARCH_SPACE",
    "REPORT_SEEDS",
    "SEARCH_SPACE",
    "SEARCHED_PARAMS",
    "SECONDS_DESIGNS",
    "STABLE_PARAMS",
    "SWING_PARAMS",
    "SWING_QUANTILE",
    "SWING_SEARCH_SPACE",
    "TUNING_SEED_START",
    "TUNING_STARTS",
    "TuneError",
    "TuneSummary",
    "best_summary",
    "config_from_params",
    "create_study",
    "default_max_steps",
    "default_storage_path",
    "design_of",
    "direction_of",
    "env_of",
    "make_pruner",
    "make_sampler",
    "objective",
    "open_storage",
    "recover_dead_trials",
    "score",
    "search_space",
    "seconds_to_stay_solved",
    "seed_value",
    "steps_to_solve",
    "suggest",
    "suggest_config",
    "suggest_lasting_config",
    "suggest_prompt_config",
    "suggest_reliable_config",
    "suggest_swing_config",
    "swing_amplitude",
    "tune",
    "tuning_seeds",
    "values_name",
]


def _protocol(seeds, max_steps, design):
    return {
        "search_space": search_space(design),
        "env_id": env_of(design),
        "seeds": len(seeds),
        "max_steps": int(max_steps),
    }


def create_study(study_name, storage, n_seeds=3, max_steps=None, design="median"):
    """Create the study ``study_name`` in ``storage``, or load it to continue it.

    A study remembers its search space, seeds and budget; continuing it with others would mix
    values that cannot be compared, so that is refused. A new study first tries the trials of
    :data:`FIRST_TRIALS`: a ``"reliable"`` study the hand-tuned recipe,
    :data:`STABLE_PARAMS`; a ``"fast"`` study it and then the second search's winner,
    :data:`SEARCHED_PARAMS`; a ``"lasting"`` study it and then two cheaper versions of the
    winner, :data:`CHEAPER_SEARCHED_PARAMS`; a ``"prompt"`` study it and then the fourth
    search's two best with a gradient step every 2 steps, :data:`PROMPT_FIRST_PARAMS`; a
    ``"swing"`` study the swing's preset, :data:`SWING_PARAMS`.

    Args:
        study_name: the study's name: letters, digits, '-', '_' and '.', not starting with
            '.', at most 100 characters.
        storage: a storage from :func:`open_storage`.
        n_seeds: seeds per trial.
        max_steps: step budget of each seed; ``None``: :func:`default_max_steps` of ``design``.
        design: ``"median"``, ``"reliable"``, ``"swing"``, ``"fast"``, ``"lasting"`` or
            ``"prompt"`` (:data:`DESIGNS`): the search space, score and pruner.

    Returns:
        optuna.Study: the study, minimising the score of the steps to solve (on the swing:
        maximising the score of the amplitudes).

    Raises:
        TuneError: the name is not a name (e.g. a path), or the study exists with another search
            space, seeds or budget.
    """
    check_study_name(study_name)
    check_design(design)
    max_steps = default_max_steps(design) if max_steps is None else max_steps
    protocol = _protocol(tuning_seeds(n_seeds), check_positive_int("max_steps", max_steps), design)
    study = optuna.create_study(
        study_name=study_name,
        storage=storage,
        direction=direction_of(design),
        sampler=make_sampler(),
        pruner=make_pruner(design),
        load_if_exists=True,
    )
    stored = {key: study.user_attrs.get(key) for key in protocol}
    if all(value is None for value in stored.values()) and not study.trials:
        for key, value in protocol.items():
            study.set_user_attr(key, value)
        for params in FIRST_TRIALS[design]:
            study.enqueue_trial(params)
        return study
    if study.direction.name.lower() != direction_of(design) or stored != protocol:
        raise TuneError(
            f"study {study_name!r} exists with {_describe(stored)}; this run asks for "
            f"{_describe(protocol)}. Use the study's settings, or a new --study name"
        )
    return study


def _describe(protocol):
    return (
        f"search space {protocol['search_space']}, --seeds {protocol['seeds']}, "
        f"--max-steps {protocol['max_steps']}"
    )


@dataclasses.dataclass
class TuneSummary:
    """What :func:`tune` did.

    Attributes:
        study: the ``optuna.Study`` (all its trials, this run's and earlier ones).
        storage: where it lives (a journal path or the URL, password hidden).
        new_trials: trials this run finished (complete, pruned or failed).
        wall_time_s: seconds this run took.
        lost_workers: one line per worker that stopped early (e.g. killed).
        recovered: numbers of the trials marked failed and queued again because their worker
            died.
    """

    study: object
    storage: str
    new_trials: int
    wall_time_s: float
    lost_workers: list
    recovered: list

    def counts(self):
        """Trials of the study by state: ``{"COMPLETE": n, "PRUNED": n, ...}``."""
        counts = {}
        for trial in self.study.get_trials(deepcopy=False):
            counts[trial.state.name] = counts.get(trial.state.name, 0) + 1
        return counts


def _finished(study):
    return sum(trial.state.is_finished() for trial in study.get_trials(deepcopy=False))


def tune(
    study_name,
    trials,
    workers=1,
    seeds=3,
    storage=None,
    max_steps=None,
    progress=True,
    design="median",
):
    """Run ``trials`` more trials of the study ``study_name``, in ``workers`` processes.

    The workers share the study through its storage, so the same call on other machines (with a
    database ``storage``) joins the same search. Calling it again continues the study. Ctrl-C
    (or a SIGTERM to this process: the way to stop a search started in the background, which
    ignores Ctrl-C) stops every worker; their trials are marked failed and everything already
    in the study stays.

    Args:
        study_name: the study's name, as :func:`create_study` takes it (checked before anything
            is written).
        trials: trials to add (split among the workers).
        workers: worker processes (each trains on one core).
        seeds: seeds per trial (:func:`tuning_seeds`).
        storage: a journal-file path or a database URL (:func:`open_storage`); ``None``:
            :func:`default_storage_path`.
        max_steps: step budget of each seed; ``None``: :func:`default_max_steps` of ``design``
            (30 000 on CartPole, 120 000 on the swing, 20 000 for ``"fast"``, 50 000 for
            ``"lasting"`` and ``"prompt"``).
        progress: show a progress bar of finished trials.
        design: ``"median"`` (the default), ``"reliable"``, ``"swing"``, ``"fast"``,
            ``"lasting"`` or ``"prompt"``: the search space, score and pruner (:data:`DESIGNS`).

    Optuna's own log is set to warnings only.

    Returns:
        TuneSummary: the study and what this run did.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the bar and the summary say it all
    check_study_name(study_name)  # before anything is written
    check_design(design)
    max_steps = default_max_steps(design) if max_steps is None else max_steps
    trials = check_positive_int("trials", trials)
    workers = check_positive_int("workers", workers)
    if workers > trials:
        raise ArgumentError(f"workers must be at most trials ({trials}), got {workers}")
    spec = str(default_storage_path(study_name) if storage is None else storage)
    opened = open_storage(spec)
    study = create_study(study_name, opened, seeds, max_steps, design)
    recovered = recover_dead_trials(study, opened)
    shares = [trials // workers + (i < trials % workers) for i in range(workers)]
    start, before = time.perf_counter(), _finished(study)

    context = multiprocessing.get_context("spawn")  # a forked torch can hang on its threads
    processes = [
        context.Process(
            target=run_worker,
            args=(study_name, spec, share, seeds, max_steps, design),
            daemon=True,
        )
        for share in shares
    ]
    with (
        warnings.catch_warnings(),
        sigterm_as_ctrl_c(),  # kill PID stops a search started in the background, too
        progress_bar(trials, "trials", progress, "trial") as bar,
    ):
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        start_workers(processes)
        try:
            while any(process.is_alive() for process in processes):
                time.sleep(0.5)
                bar.update(min(trials, _finished(study) - before) - bar.n)
                # a dead worker's trial is queued again while the others can still run it
                recovered += recover_dead_trials(study, opened)
        except KeyboardInterrupt:
            interrupt_workers(processes)
            recover_dead_trials(study, opened)
            raise
        recovered += recover_dead_trials(study, opened)
        bar.update(min(trials, _finished(study) - before) - bar.n)
    return TuneSummary(
        study=study,
        storage=shown(spec),
        new_trials=_finished(study) - before,
        wall_time_s=time.perf_counter() - start,
        lost_workers=lost_workers(processes),
        recovered=recovered,
    )


def best_summary(study):
    """Two lines on the study's best trial: its value and its hyperparameters."""
    try:
        best = study.best_trial
    except ValueError:
        return "no trial has finished yet"
    params = ", ".join(f"{k}={_fmt(v)}" for k, v in sorted(best.params.items()))
    if design_of(study) == "swing":
        amplitudes = best.user_attrs.get("amplitudes", [])
        return (
            f"best: trial {best.number}, {SWING_QUANTILE:.0%} quantile {best.value:.1f} degrees "
            f"of centre-of-mass amplitude (seeds: {', '.join(f'{a:.1f}' for a in amplitudes)})"
            f"\n  {params}"
        )
    if design_of(study) in SECONDS_DESIGNS:
        seconds = best.user_attrs.get("seconds", [])
        return (
            f"best: trial {best.number}, {RELIABLE_QUANTILE:.0%} quantile {best.value:.2f} s to "
            f"a solve that lasts (seeds: {', '.join(f'{s:.2f}' for s in seconds)})\n  {params}"
        )
    steps = best.user_attrs.get("steps", [])
    measure = "median" if design_of(study) == "median" else f"{RELIABLE_QUANTILE:.0%} quantile"
    return (
        f"best: trial {best.number}, {measure} {best.value:,.0f} steps to solve "
        f"(seeds: {', '.join(f'{s:,}' for s in steps)})\n  {params}"
    )


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.3g}" if not math.isnan(value) else "nan"
    return str(value)
