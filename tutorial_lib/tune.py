"""Chapter 7, Tuning the DQN: a hyperparameter search with Optuna, on one machine or many.

The search is Optuna's, not a loop of our own. The library's part is small:

- :func:`suggest_config`: the search space, a :class:`~tutorial_lib.dqn.DQNConfig` drawn from an
  Optuna trial;
- :func:`objective`: one trial trains the DQN on CartPole-v1 for several seeds in turn, tells
  Optuna the median so far after each seed (so that the pruner can stop a hopeless trial), and
  returns the median number of environment steps to solve, an unsolved seed counting at its
  budget;
- :func:`open_storage`, :func:`create_study` and :func:`tune`: where the study lives (a journal
  file by default, or any database URL Optuna's RDB storage accepts), and ``workers`` processes
  that share it. ``tutorial-lib tune`` is :func:`tune` from a terminal.

The worker processes themselves are :mod:`tutorial_lib.tune_workers`'s: how they start with
Ctrl-C ignored, what one runs, how Ctrl-C stops them, and how the trial of a worker that died
(:func:`recover_dead_trials`, re-exported here) is marked failed and queued again.

The value is counted in steps, not seconds, because seconds depend on the machine and on what
else it runs (two workers on two cores share the memory bus); steps do not. The seeds a search
tunes on (:func:`tuning_seeds`, from 200) are never the seeds a result is reported on
(:data:`REPORT_SEEDS`, 300 to 319).

Optuna is an optional dependency (``pip install "tutorial_lib[tune]"``); the rest of the library
imports without it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import multiprocessing
import re
import time
import warnings
from pathlib import Path

import numpy as np

from tutorial_lib._progress import progress_bar
from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import TUNED, TUNED_RUN, LinearEpsilon, Steps, train_dqn

try:
    import optuna
except ImportError as error:  # pragma: no cover - the message is the point
    raise ImportError(
        "tutorial_lib.tune needs Optuna: pip install 'tutorial_lib[tune]' (or pip install optuna)"
    ) from error

from tutorial_lib.tune_workers import (
    MAX_RETRY,
    interrupt_workers,
    lost_workers,
    recover_dead_trials,
    run_worker,
    start_workers,
)

__all__ = [
    "DEFAULT_MAX_STEPS",
    "ENV_ID",
    "REPORT_SEEDS",
    "SEARCH_SPACE",
    "TUNING_SEED_START",
    "TuneError",
    "TuneSummary",
    "best_summary",
    "config_from_params",
    "create_study",
    "default_storage_path",
    "make_pruner",
    "make_sampler",
    "objective",
    "open_storage",
    "recover_dead_trials",
    "steps_to_solve",
    "suggest_config",
    "tune",
    "tuning_seeds",
]

#: The environment every trial trains on.
ENV_ID = "CartPole-v1"

#: The name of the search space below; a study remembers it, and a study made with another
#: space (or other seeds or budget) refuses to be continued with this one.
SEARCH_SPACE = "cartpole-dqn/2"

#: Tuning seeds are ``200, 201, ...`` (:func:`tuning_seeds`): never the seeds a result is
#: reported on.
TUNING_SEED_START = 200

#: The 20 seeds on which a tuned configuration is reported: no search ever trains on them.
REPORT_SEEDS = range(300, 320)

#: The step budget of each seed of a trial, unless told otherwise.
DEFAULT_MAX_STEPS = 30_000

# How long a database-backed worker may be silent before another worker marks its trial failed
# and queues it again (Optuna's heartbeat; MAX_RETRY, from tune_workers, says how often).
HEARTBEAT_INTERVAL_S = 10
HEARTBEAT_GRACE_S = 30


class TuneError(ValueError):
    """A study or storage that cannot be used as asked (the message says what to change)."""


def tuning_seeds(n_seeds):
    """The seeds a trial trains on: ``n_seeds`` of them from :data:`TUNING_SEED_START`."""
    n_seeds = check_positive_int("seeds", n_seeds)
    if n_seeds > len(range(TUNING_SEED_START, REPORT_SEEDS.start)):
        raise ValueError(
            f"seeds must be at most {REPORT_SEEDS.start - TUNING_SEED_START} "
            f"(tuning seeds stop below the report seeds, {REPORT_SEEDS.start}), got {n_seeds}"
        )
    return range(TUNING_SEED_START, TUNING_SEED_START + n_seeds)


# ---------------------------------------------------------------------------
# The search: what a trial tries, and how it is scored
# ---------------------------------------------------------------------------


def suggest_config(trial):
    """The search space: a :class:`~tutorial_lib.dqn.DQNConfig` drawn by an Optuna trial.

    Seven hyperparameters are searched, the ones Chapter 5's ladder showed to matter; the rest
    (Huber loss, ReLU, gradient clipping at 10, a 50 000-transition memory, learning from step
    500, epsilon down to 0.02) stay as in :data:`~tutorial_lib.dqn.TUNED`.

    - ``lr``, the learning rate, on a log scale: it matters by factors, not by amounts.
    - ``width``, the units of each of the two hidden layers.
    - ``batch_size``, the transitions in one gradient step.
    - ``target_update_every``, environment steps between target-network syncs, on a log
      scale.
    - ``exploration_steps``, the environment steps over which epsilon falls from 1.
    - ``n_step``, the rewards summed before bootstrapping.
    - ``train_every``, environment steps per gradient step.

    Args:
        trial: an ``optuna.Trial`` (or ``optuna.trial.FixedTrial`` to rebuild a config).

    Returns:
        DQNConfig: the configuration to train.
    """
    width = trial.suggest_categorical("width", [32, 64, 128, 256])
    target_every = trial.suggest_int("target_update_every", 10, 10_000, log=True)
    exploration = trial.suggest_int("exploration_steps", 500, 10_000, step=500)
    return TUNED.replace(
        lr=trial.suggest_float("lr", 1e-4, 3e-2, log=True),
        hidden=(width, width),
        batch_size=trial.suggest_categorical("batch_size", [32, 64, 128, 256]),
        target_update_every=Steps(target_every),
        epsilon=LinearEpsilon(start=1.0, end=TUNED.epsilon.end, steps=exploration),
        n_step=trial.suggest_categorical("n_step", [1, 2, 3, 5]),
        train_every=Steps(trial.suggest_categorical("train_every", [1, 2, 4, 8])),
    )


def config_from_params(params):
    """The :class:`~tutorial_lib.dqn.DQNConfig` of a trial's ``params`` (e.g. ``study.best_params``)."""
    try:
        return suggest_config(optuna.trial.FixedTrial(dict(params)))
    except ValueError as error:
        raise ValueError(f"params do not fit the search space {SEARCH_SPACE}: {error}") from None


def steps_to_solve(config, seed, max_steps=DEFAULT_MAX_STEPS):
    """Train ``config`` on CartPole-v1 under Chapter 5's rule; the steps it took to solve.

    Solved is :data:`~tutorial_lib.dqn.TUNED_RUN`'s rule: the greedy policy's mean over 100
    fresh episodes reaches 475. A run that does not solve within ``max_steps`` counts as
    ``max_steps``: an unsolved seed is the worst score, not a missing one.
    """
    run = TUNED_RUN.replace(max_steps=check_positive_int("max_steps", max_steps))
    result = train_dqn(ENV_ID, config, seed, run=run, progress=False)
    if result.interrupted:
        raise KeyboardInterrupt  # a run stopped by Ctrl-C is not a result
    return result.solved_step if result.solved else max_steps


def objective(trial, seeds, max_steps=DEFAULT_MAX_STEPS):
    """One trial: train the drawn config on each seed in turn; the median steps to solve.

    After each seed the median so far is reported to Optuna, and the trial stops early
    (``optuna.TrialPruned``) if the pruner finds it worse than the trials before it at the same
    point. Each seed's steps are kept in the trial's ``steps`` attribute.

    Args:
        trial: the ``optuna.Trial``.
        seeds: the seeds to train, in order (:func:`tuning_seeds`).
        max_steps: the step budget of each seed.

    Returns:
        float: the median steps to solve over ``seeds`` (lower is better).
    """
    config = suggest_config(trial)
    steps = []
    for i, seed in enumerate(seeds):
        steps.append(steps_to_solve(config, seed, max_steps))
        trial.set_user_attr("steps", steps)
        trial.report(float(np.median(steps)), step=i)
        if trial.should_prune():
            raise optuna.TrialPruned()
    return float(np.median(steps))


def make_sampler(seed=None):
    """The sampler: TPE, after 8 trials drawn at random.

    ``constant_liar`` lets workers running side by side avoid drawing the same point.
    """
    return optuna.samplers.TPESampler(n_startup_trials=8, constant_liar=True, seed=seed)


def make_pruner():
    """The pruner: stop a trial whose median after a seed is worse than the median trial's.

    It prunes nothing before 5 trials have finished.
    """
    return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0)


# ---------------------------------------------------------------------------
# Where the study lives
# ---------------------------------------------------------------------------


# A study's name becomes a file's name (runs/tune/<name>.log): it must not be a path. No '/',
# no name of '..' or starting with '.' (a hidden file), nothing a file system might refuse.
_STUDY_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}")


def _check_study_name(study_name):
    """``study_name``, if it is a name and not a path; :class:`TuneError` if not."""
    if not isinstance(study_name, str) or _STUDY_NAME.fullmatch(study_name) is None:
        raise TuneError(
            "study_name may hold only letters (a-z, A-Z), digits, '-', '_' and '.', must not "
            f"start with '.' and is at most 100 characters long; got {study_name!r}"
        )
    return study_name


def default_storage_path(study_name):
    """``runs/tune/<study_name>.log``: the journal file a study lives in unless told otherwise.

    Raises:
        TuneError: ``study_name`` is not a name (letters, digits, '-', '_' and '.', not starting
            with '.', at most 100 characters) but, e.g., a path.
    """
    return Path("runs") / "tune" / f"{_check_study_name(study_name)}.log"


def _shown(url):
    """A storage URL with its password hidden, for messages."""
    with contextlib.suppress(Exception):
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    return url


def open_storage(storage):
    """An Optuna storage from a journal-file path or a database URL.

    Args:
        storage: a path (a journal file, created if missing, as are its folders) or a URL with
            ``://`` that Optuna's RDB storage accepts, e.g.
            ``postgresql+psycopg://user:password@host/db`` or ``sqlite:///study.db``. A
            database storage gets Optuna's heartbeat: a worker silent for
            30 s has its trial marked failed and queued once more.

    Returns:
        optuna.storages.BaseStorage: the storage.

    Raises:
        TuneError: the URL cannot be parsed, its driver is missing, or the database cannot be
            reached (the message names the URL, password hidden).
    """
    storage = str(storage)
    if "://" not in storage:
        path = Path(storage)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            # An absolute path: Optuna's lock is a symbolic link to the file, and a relative
            # target would make a lock left by a killed worker impossible to clear.
            return optuna.storages.JournalStorage(
                optuna.storages.journal.JournalFileBackend(str(path.resolve()))
            )
        except OSError as error:
            raise TuneError(f"cannot use the journal file {path}: {error.strerror}") from None
    try:
        with warnings.catch_warnings():  # the heartbeat is an "experimental" Optuna feature
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(
                storage,
                heartbeat_interval=HEARTBEAT_INTERVAL_S,
                grace_period=HEARTBEAT_GRACE_S,
                heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                    max_retry=MAX_RETRY
                ),
            )
    except Exception as error:  # sqlalchemy's errors, a missing driver: all say the same thing
        reason = " ".join(str(error).split("\n")[0].split())
        raise TuneError(f"cannot open the storage {_shown(storage)}: {reason}") from None


def _protocol(seeds, max_steps):
    return {
        "search_space": SEARCH_SPACE,
        "env_id": ENV_ID,
        "seeds": len(seeds),
        "max_steps": int(max_steps),
    }


def create_study(study_name, storage, n_seeds=3, max_steps=DEFAULT_MAX_STEPS):
    """Create the study ``study_name`` in ``storage``, or load it to continue it.

    A study remembers its search space, seeds and budget; continuing it with others would mix
    values that cannot be compared, so that is refused.

    Args:
        study_name: the study's name: letters, digits, '-', '_' and '.', not starting with
            '.', at most 100 characters.
        storage: a storage from :func:`open_storage`.
        n_seeds: seeds per trial.
        max_steps: step budget of each seed.

    Returns:
        optuna.Study: the study, minimising the median steps to solve.

    Raises:
        TuneError: the name is not a name (e.g. a path), or the study exists with another search
            space, seeds or budget.
    """
    _check_study_name(study_name)
    protocol = _protocol(tuning_seeds(n_seeds), check_positive_int("max_steps", max_steps))
    study = optuna.create_study(
        study_name=study_name,
        storage=storage,
        direction="minimize",
        sampler=make_sampler(),
        pruner=make_pruner(),
        load_if_exists=True,
    )
    stored = {key: study.user_attrs.get(key) for key in protocol}
    if all(value is None for value in stored.values()) and not study.trials:
        for key, value in protocol.items():
            study.set_user_attr(key, value)
        return study
    if study.direction != optuna.study.StudyDirection.MINIMIZE or stored != protocol:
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
    max_steps=DEFAULT_MAX_STEPS,
    progress=True,
):
    """Run ``trials`` more trials of the study ``study_name``, in ``workers`` processes.

    The workers share the study through its storage, so the same call on other machines (with a
    database ``storage``) joins the same search. Calling it again continues the study. Ctrl-C
    stops every worker; their trials are marked failed and everything already in the study
    stays.

    Args:
        study_name: the study's name, as :func:`create_study` takes it (checked before anything
            is written).
        trials: trials to add (split among the workers).
        workers: worker processes (each trains on one core).
        seeds: seeds per trial (:func:`tuning_seeds`).
        storage: a journal-file path or a database URL (:func:`open_storage`); ``None``:
            :func:`default_storage_path`.
        max_steps: step budget of each seed.
        progress: show a progress bar of finished trials.

    Optuna's own log is set to warnings only.

    Returns:
        TuneSummary: the study and what this run did.
    """
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the bar and the summary say it all
    _check_study_name(study_name)  # before anything is written
    trials = check_positive_int("trials", trials)
    workers = check_positive_int("workers", workers)
    if workers > trials:
        raise ValueError(f"workers must be at most trials ({trials}), got {workers}")
    spec = str(default_storage_path(study_name) if storage is None else storage)
    opened = open_storage(spec)
    study = create_study(study_name, opened, seeds, max_steps)
    recovered = recover_dead_trials(study, opened)
    shares = [trials // workers + (i < trials % workers) for i in range(workers)]
    start, before = time.perf_counter(), _finished(study)

    context = multiprocessing.get_context("spawn")  # a forked torch can hang on its threads
    processes = [
        context.Process(
            target=run_worker, args=(study_name, spec, share, seeds, max_steps), daemon=True
        )
        for share in shares
    ]
    with warnings.catch_warnings(), progress_bar(trials, "trials", progress, "trial") as bar:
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
        storage=_shown(spec),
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
    steps = best.user_attrs.get("steps", [])
    params = ", ".join(f"{k}={_fmt(v)}" for k, v in sorted(best.params.items()))
    return (
        f"best: trial {best.number}, median {best.value:,.0f} steps to solve "
        f"(seeds: {', '.join(f'{s:,}' for s in steps)})\n  {params}"
    )


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.3g}" if not math.isnan(value) else "nan"
    return str(value)
