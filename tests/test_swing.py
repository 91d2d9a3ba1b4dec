"""Tests of tutorial_lib.swing ("The pymunk swing"): the DQN on the swing, and the re-exports."""

import ast
import inspect
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch

import tutorial_lib
from tutorial_lib import swing, swing_control, swing_env, swing_physics
from tutorial_lib.dqn import (
    LinearEpsilon,
    Steps,
    check_fits,
    load_checkpoint,
    make_network,
    train_dqn,
)
from tutorial_lib.errors import ArgumentError
from tutorial_lib.exercises import swing as exercises_swing
from tutorial_lib.swing import (
    SWING,
    SWING_RUN,
    TRAIN_EPISODE_STEPS,
    AmplitudeRecorder,
    CustomReward,
    PumpingController,
    SwingTraining,
    make_swing,
    run_swing_episode,
    train_swing_dqn,
)

CHECKPOINTS = Path(tutorial_lib.__file__).resolve().parent / "checkpoints"
SEED_NETWORK_FILE = "swing_dqn_seed_{seed}.pt"  # as tutorial_lib.experiments.swing_dqn names it


# ----------------------------------------------------------------- one module to import


def shipped_runs():
    """The shipped swing runs' arrays, read and the file closed again."""
    with np.load(CHECKPOINTS / "swing_dqn_runs.npz") as file:
        return {key: file[key] for key in file.files}


def test_every_name_is_re_exported_from_its_own_module():
    """``from tutorial_lib.swing import ...`` finds the environment's and the controllers' names."""
    for name in swing.__all__:
        assert hasattr(swing, name), name
    assert set(swing_control.__all__) <= set(swing.__all__)
    for name in swing_control.__all__:
        assert getattr(swing, name) is getattr(swing_control, name)
    for name in ("ACTION_MEANINGS", "CONTROL_HZ", "OBSERVATION_MEANINGS", "REWARDS", "SwingEnv"):
        assert getattr(swing, name) is getattr(swing_env, name)
    assert swing.make_swing is swing_env.make_swing


def test_the_moved_and_removed_names_are_gone():
    """The studies live in experiments.swing, the widget in exercises.swing, the physics apart."""
    for name in ("evaluate_amplitude", "robot_postures", "exploit_table", "controller_study",
                 "ControllerExplorer"):  # fmt: skip
        assert not hasattr(swing, name), name
    for method in ("pendulum_constants", "compound_pendulum_period", "mechanical_energy",
                   "equivalent_amplitude_deg"):  # fmt: skip
        assert not hasattr(swing.SwingEnv, method), method
        assert callable(getattr(swing_physics, method))


def imported_modules(module):
    """Every module named by an import statement anywhere in ``module``'s source."""
    names = []
    for node in ast.walk(ast.parse(inspect.getsource(module))):
        if isinstance(node, ast.Import):
            names += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):  # ``from tutorial_lib import exercises`` too
            names += [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
    return names


def test_the_swing_modules_import_nothing_from_the_lab_layer():
    """No import of tutorial_lib.exercises, not even a lazy one inside a function."""
    for module in (swing, swing_env, swing_physics, swing_control):
        lab = [name for name in imported_modules(module) if "tutorial_lib.exercises" in name]
        assert lab == [], module.__name__
        assert not hasattr(module, "__getattr__"), module.__name__  # no lazy attributes
    # the check sees such an import: the lab's own module has one
    assert "tutorial_lib.exercises" in imported_modules(exercises_swing)


# ----------------------------------------------------------------- the preset
def test_swing_preset_is_a_valid_dqn_config_for_this_env():
    assert SWING_RUN.env_id == tutorial_lib.SWING_ENV_ID
    assert SWING_RUN.max_steps == 120_000 == 200 * TRAIN_EPISODE_STEPS
    assert SWING_RUN.max_episodes is None
    assert not SWING.truncation_is_terminal  # the time limit is not the end of the future
    assert SWING.train_every == Steps(4)
    assert SWING.target_update_every == Steps(2_000)
    assert SWING.epsilon == LinearEpsilon(1.0, 0.01, 40_000)
    assert SWING.gamma == 0.98 and SWING.hidden == (64, 64)
    assert TRAIN_EPISODE_STEPS * make_swing().unwrapped.dt_s == pytest.approx(20.0)


# ----------------------------------------------------------------- wrappers
def test_amplitude_recorder_keeps_each_episodes_largest_angle():
    env = AmplitudeRecorder(make_swing(max_episode_steps=300))
    controller = PumpingController.for_env(env)
    episodes = [run_swing_episode(env, controller, seed=s) for s in (0, 1)]
    expected = [e.max_amplitude_deg for e in episodes]
    np.testing.assert_allclose(env.max_angles_deg, expected, rtol=1e-5)
    assert len(env.end_times_s) == 2 and env.end_times_s[0] < env.end_times_s[1]


def test_custom_reward_replaces_the_reward_and_is_reset_with_the_env():
    class Counter:
        """Pays 1, 2, 3, ... and starts again at every reset; remembers what it was given."""

        def reset(self):
            self.n, self.calls = 0, []

        def __call__(self, obs, action, next_obs):
            self.n += 1
            self.calls.append((obs.copy(), action, next_obs.copy()))
            return self.n

    counter = Counter()
    env = CustomReward(make_swing(max_episode_steps=5), counter)
    episode = run_swing_episode(env, lambda obs: 2, seed=0)
    np.testing.assert_array_equal(episode.rewards, [1, 2, 3, 4, 5])
    obs, action, next_obs = counter.calls[1]
    np.testing.assert_array_equal(obs, episode.observations[1])
    np.testing.assert_array_equal(next_obs, episode.observations[2])
    assert action == 2
    again = run_swing_episode(env, lambda obs: 2, seed=0)
    np.testing.assert_array_equal(again.rewards, [1, 2, 3, 4, 5])
    with pytest.raises(ArgumentError, match="reward_fn must be callable, got 3"):
        CustomReward(make_swing(), 3)


# ----------------------------------------------------------------- training
def test_time_to_reach_is_the_end_of_the_first_episode_that_swung_that_high():
    training = SwingTraining(None, np.array([5.0, 21.0, 18.0, 46.0]), np.array([1, 2, 3, 4.0]))
    assert training.time_to_reach(20) == 2.0
    assert training.time_to_reach(46) == 4.0
    assert training.time_to_reach(50) is None


def test_train_swing_dqn_records_every_training_episode():
    """Three 100-step episodes, before any gradient step: the bookkeeping, on a reward of one's own."""
    run = SWING_RUN.replace(max_steps=300)
    training = train_swing_dqn(0, run=run, episode_steps=100, reward_fn=lambda o, a, n: 0.5)
    assert len(training.max_angles_deg) == 3 and len(training.episode_end_s) == 3
    np.testing.assert_array_equal(training.result.returns, [50.0, 50.0, 50.0])
    assert training.result.steps == 300
    assert np.all(np.diff(training.episode_end_s) > 0) and training.episode_end_s[0] > 0
    assert np.all((training.max_angles_deg > 0) & (training.max_angles_deg < 90))
    with pytest.raises(ArgumentError, match=r"episode_steps must be an integer >= 1, got 0"):
        train_swing_dqn(0, episode_steps=0)


# ----------------------------------------------------------------- the shipped DQN
def test_shipped_files_fit_the_swing():
    """The runs file has one row per seed; the network takes the swing's observations and actions."""
    with np.load(CHECKPOINTS / "swing_dqn_runs.npz") as runs:
        seeds, eval_seeds = runs["seeds"], runs["eval_seeds"]
        assert runs["max_angles_deg"].shape == runs["returns"].shape == (len(seeds), 200)
        assert runs["greedy_deg"].shape == (len(seeds), len(eval_seeds))
        assert runs["controller_deg"].shape == (len(eval_seeds),)
        assert int(runs["checkpoint_seed"]) in seeds
    # consecutive starts: evaluate_swing(policy, len(eval_seeds), eval_seeds[0]) replays them
    np.testing.assert_array_equal(eval_seeds, np.arange(eval_seeds[0], eval_seeds[0] + 5))
    network, config, run = load_checkpoint(CHECKPOINTS / "swing_dqn.pt")
    assert config == SWING and run == SWING_RUN
    check_fits(network, make_swing())  # raises ArgumentError if it does not
    # every seed's network, scored on the held-out starts by both measures
    runs = shipped_runs()
    held_out = runs["heldout_seeds"]
    np.testing.assert_array_equal(held_out, np.arange(held_out[0], held_out[0] + len(held_out)))
    assert not set(held_out.tolist()) & set(eval_seeds.tolist())
    shape = (len(runs["seeds"]), len(held_out))
    assert runs["heldout_rope_deg"].shape == runs["heldout_com_deg"].shape == shape
    assert runs["controller_heldout_rope_deg"].shape == (len(held_out),)
    assert runs["controller_heldout_com_deg"].shape == (len(held_out),)
    for seed in runs["seeds"]:
        path = CHECKPOINTS / SEED_NETWORK_FILE.format(seed=int(seed))
        seed_network, config, run = load_checkpoint(path)
        assert config == SWING and run == SWING_RUN
        check_fits(seed_network, make_swing())
        if seed == int(runs["checkpoint_seed"]):  # the shipped network is that seed's
            weights = zip(network.state_dict().values(), seed_network.state_dict().values(),
                          strict=True)  # fmt: skip
            assert all(torch.equal(a, b) for a, b in weights)


class _Observations(gymnasium.Wrapper):
    """Keeps every observation the training env returns (the dynamics are untouched)."""

    def __init__(self, env):
        super().__init__(env)
        self.seen = []

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.seen.append(obs)
        return obs, info

    def step(self, action):
        obs, *rest = self.env.step(action)
        self.seen.append(obs)
        return (obs, *rest)


def test_the_first_training_episode_of_the_shipped_seed_is_the_shipped_one():
    """The shipped seed's first training episode, trained again, is the shipped one exactly.

    Exact on any machine, not only on the one that wrote the file: before learning starts
    (step 1 000) the actions come from the exploration stream and from the untrained network,
    whose weights come from torch's seeded generator, and the test checks that on every state
    of the episode that network's two best Q-values (about 0.1 to 0.3) differ by far more
    (at least 1e-5) than torch's CPU kernels disagree on a network this size (a few 1e-7,
    the last bits of float32 at these values): no kernel can flip a greedy action there. The physics is pymunk's, the same compiled code everywhere.
    **False-failure rate on another machine: zero**, while that margin holds (it is checked).
    """
    runs = shipped_runs()
    seed = int(runs["checkpoint_seed"])
    row = list(runs["seeds"]).index(seed)
    assert TRAIN_EPISODE_STEPS < SWING.learning_starts  # the episode ends before learning
    env = _Observations(make_swing(max_episode_steps=TRAIN_EPISODE_STEPS))
    recorder = AmplitudeRecorder(env)
    result = train_dqn(recorder, SWING, seed, run=SWING_RUN.replace(max_steps=TRAIN_EPISODE_STEPS),
                       progress=False)  # fmt: skip
    assert len(result.returns) == 1 and len(result.losses) == 0
    assert recorder.max_angles_deg[0] == runs["max_angles_deg"][row][0]
    assert result.returns[0] == runs["returns"][row][0]
    untrained = make_network(6, 5, SWING, seed)
    with torch.no_grad():
        q = untrained(torch.as_tensor(np.array(env.seen)))
    best_two = q.topk(2, dim=1).values
    assert (best_two[:, 0] - best_two[:, 1]).min() > 1e-5


#: The mean peak angle of the shipped network over the five evaluation starts may move this far
#: on another machine (see the test's docstring).
GREEDY_BAND_DEG = 2.0


def test_the_shipped_network_scores_what_the_runs_file_says():
    """The shipped network, played greedily from the five evaluation starts, swings as high as
    the runs file says, within ``GREEDY_BAND_DEG`` on the mean.

    On the machine that wrote the file it is the same to the last bit. On another one, a greedy
    action whose two best Q-values nearly tie can flip (the trained network has a few states per
    episode whose best two Q-values differ by less than 1e-4), and the episode goes another
    way. To see how far, the evaluation was repeated 150 times each with every Q-value
    multiplied by 1 + noise of relative size 1e-6 (about what torch's CPU kernels differ by:
    nothing changed), 1e-5 and 1e-4: the mean over the five starts moved with a standard
    deviation of at most 0.39 degrees and by at most 1.1 degrees. The band is 2 degrees, more
    than five such standard deviations: **a false-failure rate on another machine below 1 in
    1 000 000** if that spread is normal, and it comes from noise ten to a hundred times
    larger than the kernels' (``benchmarks/bench_rounding.py`` prints these figures).
    """
    from tutorial_lib.swing import evaluate_swing, greedy_policy

    runs = shipped_runs()
    row = list(runs["seeds"]).index(int(runs["checkpoint_seed"]))
    network, config, protocol = load_checkpoint(CHECKPOINTS / "swing_dqn.pt")
    assert config == SWING and protocol == SWING_RUN
    eval_seeds = runs["eval_seeds"]
    scores = evaluate_swing(greedy_policy(network), len(eval_seeds), int(eval_seeds[0]))
    greedy = scores["peak_rope_deg"]
    assert abs(greedy.mean() - runs["greedy_deg"][row].mean()) <= GREEDY_BAND_DEG
    assert greedy.mean() >= 20.0  # beats the guide's 20 degrees


#: How many held-out starts the replay of every seed's network plays (of the file's twenty).
REPLAYED_STARTS = 5


def test_every_seeds_network_replays_its_held_out_scores():
    """Every seed's shipped network, played from the first five held-out starts, swings as high
    as the runs file's held-out scores say, within ``GREEDY_BAND_DEG`` on the mean; the
    controller, which has no network, exactly.

    On the machine that wrote the file the networks' scores are the same to the last bit; on
    another one a greedy action whose best two Q-values nearly tie can flip, as in
    :func:`test_the_shipped_network_scores_what_the_runs_file_says`, whose band this test
    takes over. ``benchmarks/bench_rounding.py --trials 20 --levels 1e-5 --start 20000
    --seeds 0 1 2 3`` repeated the five episodes of each network 20 times with every Q-value
    multiplied by 1 + noise of relative size 1e-5 (ten times what torch's CPU kernels differ
    by): the five-start means moved with a standard deviation of at most 0.28 degrees (peak
    rope angle; 0.13 for the centre-of-mass amplitude) and by at most 0.57 degrees. The band
    of 2 degrees is more than seven such standard deviations: **a false-failure rate on
    another machine below 1 in 1 000** if that spread is normal (an estimate from 20 trials
    per network). The controller's episodes are pymunk's physics and a few comparisons, the
    same compiled code everywhere: **false-failure rate zero**.
    """
    from tutorial_lib.swing import evaluate_swing, greedy_policy

    runs = shipped_runs()
    first = int(runs["heldout_seeds"][0])
    controller = evaluate_swing(PumpingController.for_env(make_swing()), REPLAYED_STARTS, first)
    np.testing.assert_array_equal(
        controller["peak_rope_deg"], runs["controller_heldout_rope_deg"][:REPLAYED_STARTS]
    )
    np.testing.assert_array_equal(
        controller["com_deg"], runs["controller_heldout_com_deg"][:REPLAYED_STARTS]
    )
    for row, seed in enumerate(runs["seeds"]):
        network, _, _ = load_checkpoint(CHECKPOINTS / SEED_NETWORK_FILE.format(seed=int(seed)))
        scores = evaluate_swing(greedy_policy(network), REPLAYED_STARTS, first)
        for measure, key in [("peak_rope_deg", "heldout_rope_deg"), ("com_deg", "heldout_com_deg")]:
            shipped = runs[key][row][:REPLAYED_STARTS].mean()
            assert abs(scores[measure].mean() - shipped) <= GREEDY_BAND_DEG, (seed, measure)


def test_each_recipe_comes_with_its_training_episodes_and_one_set_of_selection_starts():
    from tutorial_lib.experiments import swing_dqn
    from tutorial_lib.swing import (
        LONG_EPISODE_STEPS,
        SELECTION_STARTS,
        SWING_RECIPES,
        SWING_TUNED,
    )
    from tutorial_lib.tune_swing import TUNING_STARTS

    assert SWING_RECIPES == {
        "SWING": (SWING, TRAIN_EPISODE_STEPS),
        "SWING_TUNED": (SWING_TUNED, LONG_EPISODE_STEPS),
    }
    assert list(SELECTION_STARTS) == [1000, 1001, 1002, 1003, 1004]
    # the starts that ship a network and the starts a search scores on are the same ones
    assert swing_dqn.EVAL_SEEDS is SELECTION_STARTS and TUNING_STARTS is SELECTION_STARTS
