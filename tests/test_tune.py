"""tutorial_lib.tune and ``tutorial-lib tune``: the search space, the objective, storages, workers.

The command is run as the user runs it (separate processes), on a journal file and on a real
PostgreSQL server (``tests/postgres.py``), with budgets of a few hundred steps.
"""

import multiprocessing
import os
import signal
import socket
import subprocess
import sys
import time
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np
import optuna
import pytest
from postgres import postgres_server

from tutorial_lib import tune, tune_workers
from tutorial_lib.dqn import STABLE, TUNED, LinearEpsilon, Steps

ROOT = Path(__file__).resolve().parents[1]
COMMAND = [sys.executable, "-m", "tutorial_lib", "tune"]
TINY = ["--seeds", "1", "--max-steps", "300"]


def run_tune(*args, cwd, timeout=240, **kwargs):
    return subprocess.run(
        [*COMMAND, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, **kwargs
    )


def load(study, storage):
    return optuna.load_study(study_name=study, storage=tune.open_storage(storage))


def retried_from(trial):
    """The number of the trial that ``trial`` retries, or None."""
    return trial.system_attrs.get("failed_trial")


def workers_of(trials):
    return {t.user_attrs.get("worker") for t in trials}


def pid_of(tag):
    """The pid in a worker's tag, ``host:pid:start`` (or ``host:pid``)."""
    return int(tag.split(":")[1])


def start_time(pid):
    """When the process ``pid`` started: field 22 of ``/proc/<pid>/stat``."""
    return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[19]


HAS_PROC = Path("/proc/self/stat").exists()


# ---------------------------------------------------------------- the search itself


def test_suggest_config_maps_params_onto_the_tuned_preset():
    params = {
        "width": 64,
        "lr": 1e-3,
        "batch_size": 128,
        "target_update_every": 100,
        "exploration_steps": 2_000,
        "n_step": 1,
        "train_every": 2,
    }
    config = tune.config_from_params(params)
    assert config.hidden == (64, 64)
    assert (config.lr, config.batch_size, config.target_update_every) == (1e-3, 128, Steps(100))
    assert config.epsilon == LinearEpsilon(start=1.0, end=TUNED.epsilon.end, steps=2_000)
    assert (config.n_step, config.train_every) == (1, Steps(2))
    # everything not searched is the tuned preset's
    searched = TUNED.replace(
        target_update_every=Steps(100),
        epsilon=LinearEpsilon(start=1.0, end=TUNED.epsilon.end, steps=2_000),
        n_step=1,
        train_every=Steps(2),
    )
    assert config.replace(**{f: getattr(TUNED, f) for f in ("hidden", "lr", "batch_size")}) == (
        searched
    )
    with pytest.raises(ValueError, match="search space"):
        tune.config_from_params({**params, "width": 33})
    with pytest.raises(ValueError, match="search space"):
        tune.config_from_params({k: v for k, v in params.items() if k != "lr"})


def test_tuning_seeds_never_reach_the_report_seeds():
    assert list(tune.tuning_seeds(3)) == [200, 201, 202]
    biggest = tune.tuning_seeds(tune.REPORT_SEEDS.start - tune.TUNING_SEED_START)
    assert set(biggest).isdisjoint(tune.REPORT_SEEDS)
    with pytest.raises(ValueError, match="seeds must be at most 100"):
        tune.tuning_seeds(101)
    with pytest.raises(ValueError, match="seeds"):
        tune.tuning_seeds(0)


def test_objective_counts_an_unsolved_seed_at_its_budget():
    study = optuna.create_study(direction="minimize")
    study.optimize(lambda t: tune.objective(t, tune.tuning_seeds(2), max_steps=200), n_trials=1)
    trial = study.trials[0]
    assert trial.state == optuna.trial.TrialState.COMPLETE
    # 200 steps are far too few to solve CartPole: both seeds count as the budget
    assert trial.user_attrs["steps"] == [200, 200]
    assert trial.value == 200.0
    assert trial.intermediate_values == {0: 200.0, 1: 200.0}


def test_objective_reports_after_each_seed_so_the_pruner_can_stop_it():
    # a pruner that prunes any trial whose value so far is above 1 step
    study = optuna.create_study(pruner=optuna.pruners.ThresholdPruner(upper=1.0))
    study.optimize(lambda t: tune.objective(t, tune.tuning_seeds(3), max_steps=150), n_trials=1)
    trial = study.trials[0]
    assert trial.state == optuna.trial.TrialState.PRUNED
    assert trial.user_attrs["steps"] == [150]  # stopped after the first of three seeds


# ---------------------------------------------------------------- the second search ("reliable")


def test_the_reliable_space_holds_stable_and_maps_its_four_new_numbers():
    assert tune.config_from_params(tune.STABLE_PARAMS, "reliable") == STABLE
    params = {**tune.STABLE_PARAMS, "lr_halved_after": 0, "epsilon_end": 0.02,
              "learning_starts": 100, "endings_per_batch": 0, "train_every": 4}  # fmt: skip
    config = tune.config_from_params(params, "reliable")
    assert config.lr_decay == 0.0  # 0: a constant rate
    assert config.epsilon == LinearEpsilon(start=1.0, end=0.02, steps=3_000)
    assert (config.learning_starts, config.endings_per_batch) == (100, 0)
    assert config.train_every == Steps(4)
    assert config.buffer_capacity == STABLE.buffer_capacity  # not searched: STABLE's
    halved = tune.config_from_params({**params, "lr_halved_after": 5_000}, "reliable")
    assert 1 / (1 + halved.lr_decay * 5_000) == pytest.approx(0.5)
    with pytest.raises(ValueError, match="search space cartpole-dqn-reliable/1"):
        tune.config_from_params({**params, "train_every": 8}, "reliable")  # not in this space
    first_space = {k: v for k, v in tune.STABLE_PARAMS.items() if k != "endings_per_batch"}
    with pytest.raises(ValueError, match="search space cartpole-dqn-reliable/1"):
        tune.config_from_params(first_space, "reliable")  # a number of the space is missing


def test_the_reliable_score_is_the_75th_percentile():
    steps = [1_000, 2_000, 3_000, 20_000]  # one slow seed in four
    assert tune.score(steps) == 2_500.0  # the median does not see it
    assert tune.score(steps, "reliable") == 3_000 + 0.25 * 17_000  # the quantile does
    assert tune.score([7], "reliable") == 7.0
    with pytest.raises(
        ValueError,
        match="design must be one of median, reliable, swing, fast, lasting, prompt; got 'mean'",
    ):
        tune.score(steps, "mean")
    with pytest.raises(ValueError, match="design must be one of"):
        tune.make_pruner("quantile")


def _report(study, values):
    """A trial reporting ``values`` at steps 0, 1, ...; whether the pruner stops it after each."""
    trial = study.ask()
    stops = []
    for step, value in enumerate(values):
        trial.report(value, step=step)
        stops.append(trial.should_prune())
    return stops


def test_successive_halving_keeps_the_better_half_at_two_three_and_five_seeds():
    study = optuna.create_study(direction="minimize", pruner=tune.make_pruner("reliable"))
    # the first trial has no rival at any rung: it goes on
    assert _report(study, [5, 5, 5, 5, 5, 5]) == [False] * 6
    # a better one goes on, and a worse one is stopped at the first rung (step 1, two seeds)
    assert _report(study, [4, 4, 4, 4, 4, 4]) == [False] * 6
    assert _report(study, [1, 9]) == [False, True]
    # better at the first rung, worse than the half at the second (step 2, three seeds)
    assert _report(study, [3, 3, 9]) == [False, False, True]
    # steps 3 and 5 are no rungs: a bad value there stops nothing until the rung at step 4
    assert _report(study, [1, 1, 1, 50, 1, 50]) == [False, False, False, False, False, False]
    assert _report(study, [1, 1, 1, 1, 50]) == [False, False, False, False, True]


def test_a_reliable_study_starts_from_stable_and_refuses_the_first_design(tmp_path):
    storage = tune.open_storage(tmp_path / "r.log")
    study = tune.create_study("r", storage, n_seeds=2, max_steps=300, design="reliable")
    assert study.user_attrs["search_space"] == tune.RELIABLE_SEARCH_SPACE
    assert tune.design_of(study) == "reliable"
    assert tune.design_of(optuna.create_study()) == "median"  # a study that remembers no space
    study.optimize(
        lambda t: tune.objective(t, tune.tuning_seeds(2), max_steps=300, design="reliable"),
        n_trials=1,
    )
    first = study.trials[0]
    assert first.params == tune.STABLE_PARAMS  # the hand-tuned recipe is trial 0
    assert first.user_attrs["steps"] == [300, 300]  # far too few steps: both at the budget
    assert first.value == 300.0
    with pytest.raises(
        tune.TuneError, match="search space cartpole-dqn-reliable/1.*cartpole-dqn/2"
    ):
        tune.create_study("r", storage, n_seeds=2, max_steps=300)
    with pytest.raises(ValueError, match="design must be one of"):
        tune.create_study("x", storage, design="quick")
    assert (
        len(tune.create_study("r", storage, 2, 300, "reliable").trials) == 1
    )  # not enqueued twice


def test_every_design_names_its_first_trials_and_each_is_a_point_of_its_space():
    assert set(tune.FIRST_TRIALS) == set(tune.DESIGNS)
    for design, first in tune.FIRST_TRIALS.items():
        # each is a point the design's space can draw (config_from_params refuses any other)
        configs = [tune.config_from_params(params, design) for params in first]
        if design in ("reliable", *tune.SECONDS_DESIGNS):  # the CartPole searches start at STABLE
            assert configs[0] == STABLE
    assert tune.FIRST_TRIALS["median"] == ()


def test_the_command_offers_the_designs_and_budgets_the_engine_has():
    """``tutorial-lib tune`` parses without Optuna, so its --design choices and --max-steps
    defaults are written there again: they must stay the engine's."""
    from tutorial_lib.cli import build_parser

    commands = next(a for a in build_parser()._actions if a.dest == "command")
    command = commands.choices["tune"]
    options = {a.dest: a for a in command._actions}
    assert tuple(options["design"].choices) == tune.DESIGNS
    budgets = options["max_steps"].help
    assert f"default {tune.default_max_steps('median')};" in budgets
    others = [
        d for d in tune.DESIGNS if tune.default_max_steps(d) != tune.default_max_steps("median")
    ]
    assert others == ["swing", "fast", "lasting", "prompt"]
    for design in others:
        assert f"{tune.default_max_steps(design)} with --design {design}" in budgets


def test_steps_to_solve_checks_its_budget():
    with pytest.raises(ValueError, match="max_steps"):
        tune.steps_to_solve(TUNED, seed=0, max_steps=0)


# ---------------------------------------------------------------- studies and storages


def test_a_study_refuses_other_settings_and_keeps_its_trials(tmp_path):
    storage = tune.open_storage(tmp_path / "s.log")
    study = tune.create_study("s", storage, n_seeds=2, max_steps=1_000)
    study.enqueue_trial({"lr": 1e-3})
    study.ask()
    with pytest.raises(tune.TuneError, match="--seeds 2, --max-steps 1000.*--seeds 3"):
        tune.create_study("s", storage, n_seeds=3, max_steps=1_000)
    with pytest.raises(tune.TuneError, match="--max-steps 500"):
        tune.create_study("s", storage, n_seeds=2, max_steps=500)
    again = tune.create_study("s", tune.open_storage(tmp_path / "s.log"), 2, 1_000)
    assert len(again.trials) == 1
    assert again.user_attrs["search_space"] == tune.SEARCH_SPACE


def test_a_dead_workers_trial_is_failed_and_queued_again(tmp_path):
    storage = tune.open_storage(tmp_path / "s.log")
    study = tune.create_study("s", storage, n_seeds=1, max_steps=300)
    process = multiprocessing.get_context("spawn").Process(target=int)
    process.start()
    process.join()  # a process that has ended: its pid is free
    dead = study.ask({"lr": optuna.distributions.FloatDistribution(1e-4, 3e-2, log=True)})
    dead.set_user_attr("worker", f"{socket.gethostname()}:{process.pid}")
    alive = study.ask()
    alive.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
    elsewhere = study.ask()
    elsewhere.set_user_attr("worker", "another-machine:1")

    assert tune.recover_dead_trials(study, storage) == [dead.number]
    states = {t.number: t.state for t in study.get_trials()}
    assert states[dead.number] == optuna.trial.TrialState.FAIL
    assert states[alive.number] == states[elsewhere.number] == optuna.trial.TrialState.RUNNING
    (retry,) = study.get_trials(states=(optuna.trial.TrialState.WAITING,))
    assert retried_from(retry) == dead.number
    assert retry.params == study.trials[dead.number].params
    assert tune.recover_dead_trials(study, storage) == []  # once only

    # A worker takes the queued trial up. Until it tags the trial as its own, the trial carries
    # the dead worker's tag (Optuna copies it from the trial it repeats): not a reason to fail it.
    taken = study.ask()
    assert taken.number == retry.number
    assert taken.user_attrs["worker"] == study.trials[dead.number].user_attrs["worker"]
    assert tune.recover_dead_trials(study, storage) == []
    assert study.trials[taken.number].state == optuna.trial.TrialState.RUNNING


def test_a_trial_no_worker_tagged_is_failed_after_a_grace_period_and_run_again(tmp_path):
    # Optuna creates a worker's trial before the worker can tag it (after drawing every
    # hyperparameter): a worker killed in between leaves a running trial no tag leads to.
    journal = tmp_path / "s.log"
    study = tune.create_study("s", tune.open_storage(journal), n_seeds=1, max_steps=300)
    lr = optuna.distributions.FloatDistribution(1e-4, 3e-2, log=True)
    killed = optuna.trial.create_trial(
        state=optuna.trial.TrialState.RUNNING, params={"lr": 1e-3}, distributions={"lr": lr}
    )  # killed after drawing lr, started longer ago than the grace period
    killed.datetime_start = datetime.now() - timedelta(seconds=tune_workers.LOST_TRIAL_GRACE_S + 5)
    study.add_trial(killed)
    drawing = study.ask()  # created just now: its worker may still be drawing

    summary = tune.tune("s", 1, storage=journal, seeds=1, max_steps=300, progress=False)
    assert summary.recovered == [0]
    trials = load("s", journal).trials
    assert trials[0].state == optuna.trial.TrialState.FAIL and "worker" not in trials[0].user_attrs
    assert trials[drawing.number].state == optuna.trial.TrialState.RUNNING
    (retry,) = [t for t in trials if retried_from(t) == 0]
    # run by this run's worker: the drawn lr again, the rest drawn anew
    assert retry.state == optuna.trial.TrialState.COMPLETE and retry.user_attrs["worker"]
    assert retry.params["lr"] == 1e-3 and len(retry.params) == 7


@pytest.mark.skipif(not HAS_PROC, reason="the start time is read from Linux's /proc")
def test_a_tag_names_the_process_not_only_its_pid(tmp_path):
    host, pid = socket.gethostname(), os.getpid()
    assert tune_workers.worker_tag() == f"{host}:{pid}:{start_time(pid)}"
    ended = subprocess.Popen(["true"])  # ends at once; not waited for, so a zombie
    ended_start = start_time(ended.pid)
    deadline = time.monotonic() + 10
    while Path(f"/proc/{ended.pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z":
        assert time.monotonic() < deadline, "the child did not end"
        time.sleep(0.01)
    tags = {
        "this process": f"{host}:{pid}:{start_time(pid)}",
        "this process, as old tags name it": f"{host}:{pid}",
        # a process that had this pid before this one: same pid, an earlier start
        "a pid used again": f"{host}:{pid}:{int(start_time(pid)) - 1}",
        "an ended process not yet waited for": f"{host}:{ended.pid}:{ended_start}",
    }
    storage = tune.open_storage(tmp_path / "s.log")
    study = tune.create_study("s", storage, n_seeds=1, max_steps=300)
    number = {}
    for name, tag in tags.items():
        trial = study.ask()
        trial.set_user_attr("worker", tag)
        number[name] = trial.number
    try:
        failed = tune.recover_dead_trials(study, storage)
    finally:
        ended.wait()
    assert failed == [number["a pid used again"], number["an ended process not yet waited for"]]
    states = {t.number: t.state for t in study.get_trials()}
    running = [number["this process"], number["this process, as old tags name it"]]
    assert [states[n] for n in running] == [optuna.trial.TrialState.RUNNING] * 2
    retried = study.get_trials(states=(optuna.trial.TrialState.WAITING,))
    assert sorted(retried_from(t) for t in retried) == failed


def test_on_a_database_an_untagged_trial_is_left_to_optunas_heartbeat(tmp_path):
    storage = tune.open_storage(f"sqlite:///{tmp_path / 's.db'}")
    study = tune.create_study("s", storage, n_seeds=1, max_steps=300)
    untagged = optuna.trial.create_trial(state=optuna.trial.TrialState.RUNNING)
    untagged.datetime_start = datetime.now() - timedelta(hours=1)
    study.add_trial(untagged)
    process = multiprocessing.get_context("spawn").Process(target=int)
    process.start()
    process.join()
    dead_tag = {"worker": f"{socket.gethostname()}:{process.pid}"}
    study.add_trial(
        optuna.trial.create_trial(state=optuna.trial.TrialState.RUNNING, user_attrs=dead_tag)
    )
    # the untagged trial is the heartbeat's to judge; a dead worker on this machine is ours
    assert tune.recover_dead_trials(study, storage) == [1]
    assert study.trials[0].state == optuna.trial.TrialState.RUNNING


NOT_NAMES = ["../x", "../../etc", "a/b", "/tmp/x", ".hidden", "..", "", " ", "a b", "x" * 101,
             "ünï", "x\n", None]  # fmt: skip
NAME_RULE = "study_name may hold only letters"


def test_a_study_name_is_a_name_not_a_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in NOT_NAMES:
        with pytest.raises(tune.TuneError, match=NAME_RULE):
            tune.default_storage_path(name)
        with pytest.raises(tune.TuneError, match=NAME_RULE):
            tune.tune(name, 1, seeds=1, max_steps=300, progress=False)
    assert list(tmp_path.iterdir()) == []  # nothing written, not even runs/tune/
    storage = tune.open_storage(tmp_path / "s.log")
    for name in NOT_NAMES:
        with pytest.raises(tune.TuneError, match=NAME_RULE):
            tune.create_study(name, storage, n_seeds=1, max_steps=300)
    assert optuna.get_all_study_names(storage) == []

    names = ["demo", "cartpole-dqn", "v1.2_B", "x" * 100]
    assert [tune.default_storage_path(n) for n in names] == [
        Path("runs", "tune", f"{n}.log") for n in names
    ]


def test_the_command_refuses_a_study_name_that_is_a_path(tmp_path):
    here = tmp_path / "here"
    here.mkdir()
    # runs/tune/../../../x.log would be a file beside the working folder, not in it
    result = run_tune("--study", "../../../x", "--trials", "1", *TINY, cwd=here)
    assert result.returncode == 2, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith(f"tutorial-lib: error: {NAME_RULE}") and "'../../../x'" in line
    assert list(tmp_path.rglob("*")) == [here]  # nothing created, here or above


def test_a_bad_storage_says_so_in_one_line():
    with pytest.raises(tune.TuneError, match="cannot open the storage nosuch://x"):
        tune.open_storage("nosuch://x")
    with pytest.raises(tune.TuneError, match=r"cannot open the storage .*\*\*\*@127\.0\.0\.1:1"):
        tune.open_storage("postgresql+psycopg://me:secret@127.0.0.1:1/db")


def test_tune_checks_its_arguments(tmp_path):
    with pytest.raises(ValueError, match="trials"):
        tune.tune("s", 0, storage=tmp_path / "s.log")
    with pytest.raises(ValueError, match="workers must be at most trials"):
        tune.tune("s", 2, workers=3, storage=tmp_path / "s.log")
    with pytest.raises(ValueError, match="study_name"):
        tune.tune(" ", 2, storage=tmp_path / "s.log")


def test_the_library_imports_without_optuna():
    """Every module but the three of tuning imports without Optuna (tests/test_packaging.py
    imports them all in a bare environment); those three say what to install."""
    code = (
        "import sys; sys.modules['optuna'] = None\n"
        "import tutorial_lib, tutorial_lib.dqn, tutorial_lib.cli, tutorial_lib.experiments\n"
        "import tutorial_lib.experiments.tuning, tutorial_lib.cli.tune\n"
        "for name in ('tune', 'tune_search', 'tune_workers'):\n"
        "    try:\n        __import__('tutorial_lib.' + name)\n"
        "    except ImportError as e:\n        print(name, e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == ["tune", "tune_search", "tune_workers"]
    assert all("pip install 'tutorial_lib[tune]'" in line for line in lines), lines


# ---------------------------------------------------------------- the command, as processes


def test_two_workers_share_one_journal_study_and_a_second_run_resumes_it(tmp_path):
    first = run_tune("--study", "demo", "--trials", "4", "--workers", "2", *TINY, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert "best: trial" in first.stdout and "this run finished 4" in first.stdout
    journal = tmp_path / "runs" / "tune" / "demo.log"
    study = load("demo", journal)
    assert [t.number for t in study.trials] == [0, 1, 2, 3]
    assert len(workers_of(study.trials)) == 2  # both workers ran trials
    assert all(t.state.is_finished() for t in study.trials)

    again = run_tune("--study", "demo", "--trials", "2", *TINY, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "demo' in runs/tune/demo.log: 6 trials" in again.stdout
    assert [t.number for t in load("demo", journal).trials] == list(range(6))


def test_the_command_runs_the_reliable_search(tmp_path):
    result = run_tune("--study", "r", "--trials", "2", "--design", "reliable", *TINY, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "75% quantile 300 steps to solve" in result.stdout
    study = load("r", tmp_path / "runs" / "tune" / "r.log")
    assert study.trials[0].params == tune.STABLE_PARAMS
    assert "endings_per_batch" in study.trials[1].params  # drawn from the second space
    bad = run_tune("--study", "r", "--trials", "1", "--design", "mean", *TINY, cwd=tmp_path)
    assert bad.returncode == 2 and "invalid choice: 'mean'" in bad.stderr


def test_two_commands_share_one_postgres_study(tmp_path):
    with postgres_server() as url:
        args = ["--study", "shared", "--trials", "3", "--storage", url, *TINY]
        create = run_tune(*args[:3], "1", *args[4:], cwd=tmp_path)  # creates the study
        assert create.returncode == 0, create.stderr
        # the same command on "two machines": two processes started side by side
        both = [
            subprocess.Popen([*COMMAND, *args], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
            for _ in range(2)
        ]
        outputs = [p.communicate(timeout=240)[0] for p in both]
        assert [p.returncode for p in both] == [0, 0], outputs
        study = load("shared", url)
        numbers = [t.number for t in study.trials]
        assert sorted(numbers) == list(range(7)) and len(set(numbers)) == 7
        assert len(workers_of(study.trials)) == 3  # the first command and the two side by side
        assert all(t.state.is_finished() for t in study.trials)
        assert all(0 < t.value <= 300 for t in study.trials if t.value is not None)


def test_errors_are_one_line_without_traceback(tmp_path):
    cases = [
        (["--storage", "nosuch://x"], "cannot open the storage nosuch://x"),
        (["--storage", "postgresql+psycopg://me:secret@127.0.0.1:1/db"], "cannot open the storage"),
        (["--trials", "0"], "--trials: expected an integer >= 1, got 0"),
        (["--trials", "2", "--workers", "3"], "workers must be at most trials (2), got 3"),
    ]
    for extra, message in cases:
        result = run_tune("--study", "e", *TINY, *extra, cwd=tmp_path)
        assert result.returncode == 2, (extra, result.stderr)
        assert message in result.stderr
        assert "Traceback" not in result.stderr and "secret" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr

    made = run_tune("--study", "e", "--trials", "1", *TINY, cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    other = run_tune("--study", "e", "--trials", "1", "--seeds", "2", "--max-steps", "300",
                     cwd=tmp_path)  # fmt: skip
    assert other.returncode == 2
    assert f"study 'e' exists with search space {tune.SEARCH_SPACE}, --seeds 1" in other.stderr
    assert len(load("e", tmp_path / "runs" / "tune" / "e.log").trials) == 1  # nothing lost


def _wait_for_running_trial(study_name, journal, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        # the command creates the journal file a moment before it records the study in it
        studies = optuna.get_all_study_names(tune.open_storage(journal)) if journal.exists() else []
        if study_name in studies:
            for trial in load(study_name, journal).get_trials(deepcopy=False):
                tag = trial.user_attrs.get("worker")
                if trial.state == optuna.trial.TrialState.RUNNING and tag:
                    return trial.number, tag
        time.sleep(0.05)
    raise AssertionError("no trial started")


def test_a_worker_killed_mid_trial_loses_only_its_trial(tmp_path):
    journal = tmp_path / "runs" / "tune" / "k.log"
    args = ["--study", "k", "--trials", "6", "--workers", "2", "--seeds", "1"]
    command = subprocess.Popen(
        [*COMMAND, *args, "--max-steps", "3000"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    number, tag = _wait_for_running_trial("k", journal)
    pid = pid_of(tag)
    if HAS_PROC:  # the tag names the worker process itself: host, pid and start time
        assert tag == f"{socket.gethostname()}:{pid}:{start_time(pid)}"
    os.kill(pid, signal.SIGKILL)
    out, err = command.communicate(timeout=240)
    assert command.returncode == 1, err
    assert "stopped early: killed by signal 9" in err
    assert "run the same command again" in err and "Traceback" not in err

    study = load("k", journal)
    killed = study.trials[number]
    assert killed.state == optuna.trial.TrialState.FAIL
    assert killed.user_attrs["worker"] == tag
    retried = [t for t in study.trials if retried_from(t) == number]
    assert len(retried) == 1 and retried[0].params == killed.params
    assert not study.get_trials(states=(optuna.trial.TrialState.RUNNING,))
    # the other worker went on: its three trials finished (the retry may be one of them)
    victims = [t for t in study.trials if t.user_attrs.get("worker") == tag]
    others = [t for t in study.trials if t not in victims and t.state.is_finished()]
    assert len(others) == 3 and all(t.state != optuna.trial.TrialState.FAIL for t in others)


def _command(sigint):
    """``tutorial-lib tune`` in a fresh Python, with SIGINT handled as ``sigint`` says."""
    return [
        sys.executable,
        "-c",
        f"import signal, sys\nsignal.signal(signal.SIGINT, {sigint})\n"
        "from tutorial_lib.cli import main\nsys.exit(main())",
        "tune",
    ]


# The command as a terminal starts it, with Ctrl-C's default handler. A test run started in the
# background by a shell without job control (``pytest ... &``) inherits SIGINT ignored, and so
# would the command: the Unix convention for background jobs, which the command keeps.
WITH_CTRL_C = _command("signal.default_int_handler")
# The command as a script's shell starts a background job (``tutorial-lib tune ... &``): with
# Ctrl-C ignored, in the command and in every worker it starts.
IN_THE_BACKGROUND = _command("signal.SIG_IGN")


def _start_search(command, name, tmp_path):
    """A search of 4 trials on 2 workers, in its own process group (as a terminal or a shell's
    job gives it); once one of its trials runs, the process and the study's journal."""
    journal = tmp_path / "runs" / "tune" / f"{name}.log"
    process = subprocess.Popen(
        [*command, "--study", name, "--trials", "4", "--workers", "2", "--seeds", "1",
         "--max-steps", "20000"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    _wait_for_running_trial(name, journal)
    return process, journal


def _stopped_cleanly(process, name, journal):
    """The command ended as interrupted, and its study holds only finished trials, one failed."""
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "tutorial-lib: interrupted"
    assert "Traceback" not in err
    states = [t.state for t in load(name, journal).trials]
    assert optuna.trial.TrialState.FAIL in states
    assert optuna.trial.TrialState.RUNNING not in states
    assert np.all([s.is_finished() for s in states])


def test_ctrl_c_stops_every_worker_and_keeps_the_study(tmp_path):
    command, journal = _start_search(WITH_CTRL_C, "c", tmp_path)
    os.killpg(command.pid, signal.SIGINT)  # Ctrl-C reaches the command and its workers
    _stopped_cleanly(command, "c", journal)


def test_sigterm_to_the_command_stops_a_search_that_ignores_ctrl_c(tmp_path):
    command, journal = _start_search(IN_THE_BACKGROUND, "b", tmp_path)
    os.killpg(command.pid, signal.SIGINT)  # ignored, as a background job ignores it
    time.sleep(1.0)
    assert command.poll() is None, "Ctrl-C should be ignored here"
    os.kill(command.pid, signal.SIGTERM)  # `kill PID`: to the command alone
    _stopped_cleanly(command, "b", journal)
    assert _workers_running_in_group(command.pid) == []


def _workers_running_in_group(group):
    """The command lines of the worker processes of process group ``group`` that still run,
    read from /proc. A worker is a process that multiprocessing spawned (``spawn_main``); the
    resource tracker it also starts ends on its own a moment after the command, and a zombie
    that the machine's init has not reaped yet runs nothing."""
    running = []
    for folder in Path("/proc").glob("[0-9]*"):
        try:
            fields = (folder / "stat").read_text().rsplit(")", 1)[1].split()  # after "pid (name)"
            args = (folder / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, IndexError):
            continue  # it ended while being read
        state, pgrp = fields[0], int(fields[2])
        if pgrp == group and state != "Z" and "spawn_main" in args:
            running.append(args)
    return running


def test_sigterm_as_ctrl_c_raises_once_and_puts_the_handler_back():
    previous = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt), tune_workers.sigterm_as_ctrl_c():
        handler = signal.getsignal(signal.SIGTERM)
        assert callable(handler) and handler is not previous
        try:
            handler(signal.SIGTERM, None)
        finally:
            # a second SIGTERM during the clean-up is ignored
            assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    assert signal.getsignal(signal.SIGTERM) is previous


def test_a_sigterm_between_trials_fails_the_next_trial_instead_of_leaving_one_running(
    monkeypatch,
):
    """Ctrl-C reaches a worker as SIGTERM. Raised while Optuna creates a trial, before the
    objective runs, it would leave that trial "running" with no worker; so between trials it is
    only noted, and the next trial stops as it starts, inside the objective."""
    monkeypatch.setattr(tune_workers, "_STOP_REQUESTED", False)
    monkeypatch.setattr(tune_workers, "_IN_OBJECTIVE", False)
    previous = signal.getsignal(signal.SIGTERM)
    try:
        tune_workers._stop_worker(signal.SIGTERM, None)  # between trials: noted, not raised
        assert tune_workers._STOP_REQUESTED

        def objective(trial):
            with tune_workers._stoppable():
                return 1.0

        study = optuna.create_study()
        with pytest.raises(KeyboardInterrupt):
            study.optimize(objective, n_trials=3)
        assert [t.state for t in study.trials] == [optuna.trial.TrialState.FAIL]
        assert not tune_workers._IN_OBJECTIVE
        # inside the objective a SIGTERM stops the trial at once
        monkeypatch.setattr(tune_workers, "_STOP_REQUESTED", False)
        with pytest.raises(KeyboardInterrupt), tune_workers._stoppable():
            tune_workers._stop_worker(signal.SIGTERM, None)
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_lock_left_by_a_killed_writer_is_cleared(tmp_path, monkeypatch):
    # A worker killed while writing leaves Optuna's lock (a symbolic link to the journal)
    # behind; after its grace period (30 s) the next writer clears it, whatever the
    # current directory was when the storage was opened.
    monkeypatch.chdir(tmp_path)
    tune.create_study("s", tune.open_storage("runs/s.log"), n_seeds=1, max_steps=300)
    journal = (tmp_path / "runs" / "s.log").resolve()
    os.symlink(journal, f"{journal}.lock")  # what the killed writer held
    start = time.monotonic()
    study = tune.create_study("s", tune.open_storage("runs/s.log"), n_seeds=1, max_steps=300)
    study.set_user_attr("written", True)
    assert 25 < time.monotonic() - start < 90
    assert load("s", journal).user_attrs["written"] is True
