"""Where a study lives: a journal file by default, or a database with Optuna's heartbeat.

The part of tuning that opens storages and names their files: :func:`open_storage`,
:func:`default_storage_path` and :func:`check_study_name`. Every name is re-exported by
:mod:`tutorial_lib.tune`.

Optuna is an optional dependency (``pip install "tutorial_lib[tune]"``); the rest of the library
imports without it.
"""

from __future__ import annotations

import contextlib
import re
import warnings
from pathlib import Path

from tutorial_lib.errors import TutorialLibError

try:
    import optuna
except ImportError as error:  # pragma: no cover - the message is the point
    raise ImportError(
        "tutorial_lib.tune needs Optuna: pip install 'tutorial_lib[tune]' (or pip install optuna)"
    ) from error

__all__ = [
    "HEARTBEAT_GRACE_S",
    "HEARTBEAT_INTERVAL_S",
    "MAX_RETRY",
    "TuneError",
    "check_study_name",
    "default_storage_path",
    "open_storage",
    "shown",
]

# How long a database-backed worker may be silent before another worker marks its trial failed
# and queues it again (Optuna's heartbeat), and how often a trial whose worker died is tried
# again (on any storage).
HEARTBEAT_INTERVAL_S = 10
HEARTBEAT_GRACE_S = 30
MAX_RETRY = 1


class TuneError(TutorialLibError, ValueError):
    """A study or storage that cannot be used as asked (the message says what to change)."""


# A study's name becomes a file's name (runs/tune/<name>.log): it must not be a path. No '/',
# no name of '..' or starting with '.' (a hidden file), nothing a file system might refuse.
_STUDY_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}")


def check_study_name(study_name):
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
    return Path("runs") / "tune" / f"{check_study_name(study_name)}.log"


def shown(url):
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
        raise TuneError(f"cannot open the storage {shown(storage)}: {reason}") from None
