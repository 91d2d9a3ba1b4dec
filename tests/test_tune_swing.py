"""The swing's search design (tutorial_lib.tune_swing, ``--design swing``): its space, its score
(the lower quartile of the seeds' centre-of-mass amplitudes, maximised) and a study of it, with
real Optuna and real training at tiny budgets."""

import subprocess
import sys

import numpy as np
import optuna
import pytest

from tutorial_lib import tune
from tutorial_lib.dqn import LinearEpsilon, Steps
from tutorial_lib.swing import SWING, SWING_RUN, evaluate_swing, greedy_policy, train_swing_dqn
from tutorial_lib.tune_swing import SEARCH_EPISODE_STEPS, swing_amplitude


def test_the_swing_space_holds_swing_and_maps_its_eight_numbers():
    assert tune.config_from_params(tune.SWING_PARAMS, "swing") == SWING
    params = {**tune.SWING_PARAMS, "gamma": 0.99, "width": 128, "train_every": 2,
              "exploration_steps": 80_000, "n_step": 3, "target_update_every": 500}  # fmt: skip
    config = tune.config_from_params(params, "swing")
    assert config.gamma == 0.99 and config.hidden == (128, 128) and config.n_step == 3
    assert config.train_every == Steps(2) and config.target_update_every == Steps(500)
    assert config.epsilon == LinearEpsilon(start=1.0, end=0.01, steps=80_000)
    assert config.double_dqn and not config.truncation_is_terminal  # not searched: SWING's
    with pytest.raises(ValueError, match="search space swing-dqn/1"):
        tune.config_from_params({**params, "train_every": 1}, "swing")  # not in this space
    assert tune.search_space("swing") == tune.SWING_SEARCH_SPACE == "swing-dqn/1"


def test_the_swing_score_is_the_lower_quartile_of_the_amplitudes():
    amplitudes = [40.0, 42.0, 44.0, 10.0]  # one seed in four that hardly pumps
    assert tune.score(amplitudes) == 41.0  # the median does not see it
    assert tune.score(amplitudes, "swing") == 10.0 + 0.75 * 30.0  # the lower quartile does
    assert tune.direction_of("swing") == "maximize" and tune.direction_of("reliable") == "minimize"
    assert tune.env_of("swing") == "tutorial_lib/Swing-v0" and tune.env_of() == "CartPole-v1"
    assert tune.default_max_steps("swing") == SWING_RUN.max_steps == 120_000
    assert tune.default_max_steps("median") == tune.DEFAULT_MAX_STEPS


def test_successive_halving_keeps_the_higher_half_when_maximising():
    study = optuna.create_study(direction="maximize", pruner=tune.make_pruner("swing"))
    for values, stops in [([30, 30, 30], [False] * 3), ([40, 40, 40], [False] * 3),
                          ([50, 5], [False, True]), ([50, 50, 5], [False, False, True])]:  # fmt: skip
        trial = study.ask()
        seen = []
        for step, value in enumerate(values):
            trial.report(value, step=step)
            seen.append(trial.should_prune())
        assert seen == stops


def test_a_seed_is_scored_after_60_s_episodes_on_the_tuning_starts(one_torch_thread):
    budget = 2 * SEARCH_EPISODE_STEPS  # two training episodes, learning from the 1 000th step
    value = swing_amplitude(SWING, seed=3, max_steps=budget)
    training = train_swing_dqn(3, SWING, SWING_RUN.replace(max_steps=budget), episode_steps=1_800)
    assert len(training.max_angles_deg) == 2  # 60 s episodes, not the chapter's 20 s ones
    scores = evaluate_swing(greedy_policy(training.result.network), episodes=5, seed=1000)
    assert value == pytest.approx(np.mean(scores["com_deg"]), abs=1e-9)
    assert list(tune.TUNING_STARTS) == [1000, 1001, 1002, 1003, 1004]


def test_a_swing_study_maximises_from_swing_and_refuses_another_design(tmp_path):
    storage = tune.open_storage(tmp_path / "w.log")
    study = tune.create_study("w", storage, n_seeds=1, design="swing")
    assert study.direction == optuna.study.StudyDirection.MAXIMIZE
    assert study.user_attrs["max_steps"] == 120_000  # the swing's budget by default
    assert study.user_attrs["env_id"] == "tutorial_lib/Swing-v0"
    small = tune.create_study("small", storage, n_seeds=2, max_steps=1_200, design="swing")
    small.optimize(
        lambda t: tune.objective(t, tune.tuning_seeds(2), max_steps=1_200, design="swing"),
        n_trials=1,
    )
    first = small.trials[0]
    assert first.params == tune.SWING_PARAMS  # the chapter's preset is trial 0
    amplitudes = first.user_attrs["amplitudes"]
    assert len(amplitudes) == 2 and all(0 <= a <= 180 for a in amplitudes)
    assert first.value == pytest.approx(np.quantile(amplitudes, 0.25))
    assert "degrees of centre-of-mass amplitude" in tune.best_summary(small)
    assert tune.design_of(small) == "swing"
    with pytest.raises(tune.TuneError, match="search space swing-dqn/1.*cartpole-dqn-reliable/1"):
        tune.create_study("small", storage, n_seeds=2, max_steps=1_200, design="reliable")


def test_the_command_runs_the_swing_search(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "tutorial_lib", "tune", "--study", "w", "--trials", "2",
         "--design", "swing", "--seeds", "1", "--max-steps", "600"],
        cwd=tmp_path, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert (
        "25% quantile" in result.stdout and "degrees of centre-of-mass amplitude" in result.stdout
    )
    study = optuna.load_study(
        study_name="w", storage=tune.open_storage(tmp_path / "runs" / "tune" / "w.log")
    )
    assert study.trials[0].params == tune.SWING_PARAMS
    assert "gamma" in study.trials[1].params  # drawn from the swing's space
