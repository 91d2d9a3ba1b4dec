"""Tuning the DQN: the worker processes of :func:`tutorial_lib.tune.tune`.

:mod:`tutorial_lib.tune_search` holds the search and :mod:`tutorial_lib.tune` the command's
side; this module holds the processes that run the search and what keeps them honest:

- :func:`start_workers`: start the worker processes with Ctrl-C ignored (the command handles
  it), and :func:`run_worker`, the body of one worker: load the study, run trials, stop cleanly
  on SIGTERM;
- :func:`interrupt_workers`: after Ctrl-C, stop each worker once, and kill one that does not;
  :func:`sigterm_as_ctrl_c`: a SIGTERM to the command does the same, the way to stop a search
  started in the background, where Ctrl-C is ignored;
- :func:`worker_tag` and :func:`worker_alive`: the tag a worker puts on its trial, and whether
  the process it names still runs;
- :func:`recover_dead_trials`: fail, and queue once more, the running trials whose worker is
  gone, so that no trial stays "running" for ever;
- :func:`lost_workers`: a line for each worker that ended badly.

A journal file (the default storage) has no heartbeat: a worker killed with ``kill -9`` cannot
say it has gone, so the command looks for itself. A database storage also has Optuna's heartbeat,
which watches the workers of every machine.

Like :mod:`tutorial_lib.tune`, it needs Optuna (the ``tune`` extra).
"""

from __future__ import annotations

import contextlib
import datetime
import os
import signal
import socket
import threading
import time
import warnings
from pathlib import Path

from tutorial_lib import tune_search

# Optuna as tune_storage imports it: without the `tune` extra, its error says what to install.
from tutorial_lib.tune_storage import MAX_RETRY, open_storage, optuna

__all__ = [
    "LOST_TRIAL_GRACE_S",
    "interrupt_workers",
    "lost_workers",
    "recover_dead_trials",
    "run_worker",
    "sigterm_as_ctrl_c",
    "start_workers",
    "worker_alive",
    "worker_tag",
]

#: Seconds after which a running trial that no worker has tagged counts as lost. A live worker
#: tags its trial within a second of creating it; this is longer than the 30 s for which a lock
#: left by a writer killed mid-write holds every writer of the journal up, so that a live worker
#: held up by such a lock is not taken for a dead one.
LOST_TRIAL_GRACE_S = 60


# ---------------------------------------------------------------------------
# Starting and stopping the workers
# ---------------------------------------------------------------------------


def start_workers(processes):
    """Start the worker processes with Ctrl-C ignored: it is the command's to handle.

    A terminal sends Ctrl-C to every process of the command at once; the command then stops
    each worker once (:func:`interrupt_workers`), so no signal lands in the middle of another's
    clean-up.
    """
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # inherited by the new processes
    try:
        for process in processes:
            process.start()
    finally:
        # As it was: a command started with Ctrl-C ignored (a background job) keeps ignoring it.
        signal.signal(signal.SIGINT, previous)


def run_worker(study_name, storage_spec, n_trials, n_seeds, max_steps, design="median"):
    """One worker: load the study and run ``n_trials`` trials of it (in a process of its own)."""
    import threading

    import torch
    from tqdm import tqdm

    torch.set_num_threads(1)
    # tqdm's default lock is a multiprocessing semaphore, which a killed worker would leave
    # behind (and Python would warn about it); this worker draws no bar, a thread lock will do.
    tqdm.set_lock(threading.RLock())
    # (not even Optuna's warning with a traceback when Ctrl-C fails a trial)
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    storage = open_storage(storage_spec)
    study = optuna.load_study(
        study_name=study_name,
        storage=storage,
        sampler=tune_search.make_sampler(),
        pruner=tune_search.make_pruner(design),
    )
    seeds = tune_search.tuning_seeds(n_seeds)
    tag = worker_tag()

    def tagged_objective(trial):
        with _stoppable():  # a SIGTERM from here on stops this trial, which Optuna marks failed
            # Draw every hyperparameter before the trial is tagged as this worker's: a trial
            # queued again after its worker died then repeats the whole point, not part of it.
            # (objective's own draw gets the same values back.) A worker killed before the tag
            # leaves an untagged trial, which recover_dead_trials fails after a grace period.
            tune_search.suggest(trial, design)
            trial.set_user_attr("worker", tag)
            return tune_search.objective(trial, seeds, max_steps, design)

    # A worker ignores Ctrl-C (see start_workers); the command passes it on once, as SIGTERM.
    # Optuna then marks the running trial failed, and the worker ends quietly.
    signal.signal(signal.SIGTERM, _stop_worker)
    try:
        study.optimize(tagged_objective, n_trials=n_trials)
    except KeyboardInterrupt:
        pass
    except Exception:
        if not _STOP_REQUESTED:
            raise  # a real error; one caused by the interruption itself is not


_STOP_REQUESTED = False
_IN_OBJECTIVE = False


def _stop_worker(signum, frame):
    """SIGTERM in a worker: stop the running trial as Ctrl-C would (once).

    Only inside the objective, where Optuna catches the interruption and marks the trial
    failed. Between trials (Optuna creating the next one, or telling the last one's value), an
    interruption would leave a trial "running" that no worker runs; there it is only noted, and
    the next trial stops as it starts (:func:`_stoppable`).
    """
    global _STOP_REQUESTED
    signal.signal(signum, signal.SIG_IGN)
    _STOP_REQUESTED = True
    if _IN_OBJECTIVE:
        raise KeyboardInterrupt


@contextlib.contextmanager
def _stoppable():
    """The objective's body: a SIGTERM now, or one noted before it began, stops the trial."""
    global _IN_OBJECTIVE
    _IN_OBJECTIVE = True  # first, so that a SIGTERM from here on raises at once
    try:
        if _STOP_REQUESTED:
            raise KeyboardInterrupt
        yield
    finally:
        _IN_OBJECTIVE = False


@contextlib.contextmanager
def sigterm_as_ctrl_c():
    """While the command watches its workers, a SIGTERM to it stops the search as Ctrl-C does.

    A shell starts a background job (``tutorial-lib tune ... &`` in a script) with Ctrl-C
    ignored, and its processes keep ignoring it; ``kill <pid of the command>`` is then the way to
    stop the search cleanly. The handler is set in the main thread only (Python allows no
    other), and a second SIGTERM during the clean-up is ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        signal.signal(signum, signal.SIG_IGN)  # once: the clean-up is not interrupted again
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def interrupt_workers(processes, grace_s=30):
    """Stop every worker after Ctrl-C (or a SIGTERM to the command): SIGTERM once each, then
    wait.

    Each worker's Optuna marks its running trial failed before the worker ends. A worker that
    has not ended after ``grace_s`` seconds is killed; its trial is then marked failed by
    :func:`recover_dead_trials`.
    """
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + grace_s
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join()


def lost_workers(processes):
    """A line for each worker that ended badly."""
    lines = []
    for i, process in enumerate(processes, start=1):
        code = process.exitcode
        if code:
            how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"
            lines.append(f"worker {i} (pid {process.pid}) stopped early: {how}")
    return lines


# ---------------------------------------------------------------------------
# Which worker runs a trial, and whether it still runs
# ---------------------------------------------------------------------------


def _proc_stat(pid):
    """The fields of ``/proc/<pid>/stat`` from field 3 on, or None if it cannot be read.

    Field 2, the command's name, is in parentheses and may itself hold spaces and ')': the
    fields after the last ')' are fields 3, 4, ... So field 3 (the state) is ``[0]`` and
    field 22 (the start time, in clock ticks since the machine booted) is ``[19]``.
    """
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return None


def worker_tag():
    """This process's tag, ``host:pid:start``: what a worker writes on the trial it runs.

    The start time tells this process from a later one given the same pid once this one has
    ended. Where there is no ``/proc`` to read it from (macOS, Windows), the tag is
    ``host:pid`` and the pid alone must identify the process.
    """
    host, pid = socket.gethostname(), os.getpid()
    fields = _proc_stat(pid)
    return f"{host}:{pid}" if fields is None else f"{host}:{pid}:{fields[19]}"


def worker_alive(tag):
    """Whether the worker a tag names still runs (one on another machine counts as alive).

    Args:
        tag: ``host:pid:start`` (:func:`worker_tag`), or ``host:pid`` as tags were written
            before the start time was part of them (and are written where there is no
            ``/proc``): the pid alone then says.
    """
    host, *numbers = str(tag).split(":")
    if host != socket.gethostname() or len(numbers) not in (1, 2):
        return True  # another machine's worker: only the database's heartbeat can watch it
    if not all(number.isdigit() for number in numbers):
        return True  # not a tag of ours: nothing to judge it by
    pid = int(numbers[0])
    start = numbers[1] if len(numbers) == 2 else None  # None: an old tag, the pid alone says
    try:
        os.kill(pid, 0)  # signal 0 is no signal: it only asks whether the pid exists
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # it exists, but belongs to another user
    fields = _proc_stat(pid)
    if fields is None:
        return True  # no /proc to ask: the pid alone must do
    if fields[0] == "Z":
        return False  # a zombie: it has ended, and only its exit status waits for its parent
    return start is None or fields[19] == start  # another start time: a new process, same pid


def _started_s_ago(trial):
    # Optuna gives datetime_start in this machine's local time, without a time zone.
    return (datetime.datetime.now() - trial.datetime_start).total_seconds()


def _is_lost(trial, trials, heartbeat):
    """Whether the running ``trial`` has lost its worker (``trials``: the study's, by number)."""
    tag = trial.user_attrs.get("worker")
    history = trial.system_attrs.get("retry_history", [])
    repeated = trials.get(history[-1]) if history else None
    if repeated is not None and tag == repeated.user_attrs.get("worker"):
        # A queued-again trial carries the tag of the trial it repeats (Optuna copies the user
        # attributes): until its new worker tags it, that tag names the dead worker.
        tag = None
    if tag is not None:
        return not worker_alive(tag)
    if heartbeat:
        # A database's heartbeat watches it. (A database keeps each writer's local time, with
        # no time zone: there, a trial's age would mean nothing across machines.)
        return False
    # Optuna creates the trial before the worker can tag it: a worker killed in between leaves
    # a trial no tag leads to. Only its age tells. (Machines that share one journal file must
    # agree on the time to within the grace period.)
    return _started_s_ago(trial) > LOST_TRIAL_GRACE_S


def recover_dead_trials(study, storage):
    """Mark failed, and queue once more, the running trials whose worker on this machine is gone.

    A worker killed mid-trial (``kill -9``, a crash) cannot say so itself; its trial would stay
    "running" for ever. A running trial is lost when

    - the worker process its tag names (``host:pid:start``) no longer runs on this machine, or
    - no worker has tagged it yet (its worker was killed while drawing its hyperparameters) and
      it started more than ``LOST_TRIAL_GRACE_S`` (60) seconds ago; on a storage with Optuna's
      heartbeat, the heartbeat watches such a trial instead.

    A database storage's heartbeat also watches the workers of other machines; a journal file
    has only this.

    Returns:
        list[int]: the numbers of the trials marked failed.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retry = optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRY)
    heartbeat = getattr(storage, "get_heartbeat_interval", lambda: None)() is not None
    study_id = storage.get_study_id_from_name(study.study_name)
    trials = {trial.number: trial for trial in study.get_trials(deepcopy=False)}
    failed = []
    for trial in trials.values():
        if trial.state != optuna.trial.TrialState.RUNNING or not _is_lost(trial, trials, heartbeat):
            continue
        trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
        with contextlib.suppress(optuna.exceptions.UpdateFinishedTrialError):
            if storage.set_trial_state_values(trial_id, state=optuna.trial.TrialState.FAIL):
                failed.append(trial.number)
                retry(study, storage.get_trial(trial_id))
    return failed
