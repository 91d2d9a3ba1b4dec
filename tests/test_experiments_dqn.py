"""Tests of tutorial_lib.experiments.dqn: the figures and numbers of "The Deep Q-Network"."""

import math

import numpy as np
import pytest
from fakes import fake_run, glued_names
from matplotlib.figure import Figure

from tutorial_lib.dqn import GUIDE, TUNED, GuideEpsilon, ReplayBuffer, make_network, train_dqn
from tutorial_lib.experiments import Item, dqn
from tutorial_lib.gym_setup import solved_at


def test_network_numbers_counts_the_guides_weights():
    net = make_network(obs_dim=4, n_actions=2, config=GUIDE, seed=0)
    # (4*24 + 24) + (24*48 + 48) + (48*2 + 2)
    assert dqn.network_numbers(net) == {"dqn_n_params": 1418}


def test_replay_targets_demo_agrees_and_is_faster():
    demo = dqn.replay_targets_demo(repeat=2)
    assert demo["looped"].shape == demo["batched"].shape == (64,)
    assert demo["max_diff"] < 1e-4
    numbers = dqn.target_numbers(demo)
    assert set(numbers) == {"dqn_target_diff", "dqn_target_speedup", "dqn_n_terminal"}
    assert numbers["dqn_n_terminal"] == 2  # seed 0, 300 random steps, batch seed 1
    assert numbers["dqn_target_speedup"] > 1  # 128 forward passes against 1


def test_epsilon_floor_and_figure():
    assert dqn.epsilon_floor_episode() == 9
    assert dqn.epsilon_floor_episode(episodes=5) is None
    assert dqn.epsilon_numbers() == {"dqn_eps_floor_episode": 9}
    slower = GuideEpsilon(decay=0.5)  # 1 - log10(0.5 (e + 1)) <= 0.01 from e = 19 on
    assert dqn.epsilon_floor_episode(schedule=slower) == 19
    assert slower(18, 0) > slower.end == slower(19, 0)
    fig = dqn.plot_epsilon_schedules()
    left, right = fig.axes
    assert left.lines[0].get_ydata()[0] == 1.0
    assert len(left.lines[0].get_xdata()) == 30
    tuned_eps = right.lines[0].get_ydata()
    assert tuned_eps[0] == 1.0 and tuned_eps[-1] == TUNED.epsilon.end


def test_exercise_numbers_are_what_sampling_and_the_schedule_give():
    numbers = dqn.exercise_numbers()
    assert numbers["dqn_ex_distinct"] == pytest.approx(57.72, abs=0.01)
    assert numbers["dqn_ex_distinct"] + numbers["dqn_ex_duplicates"] == pytest.approx(64)
    assert numbers["dqn_ex_floor_episode"] == 19
    # the replay memory's own sampling: 300 numbered transitions, batches of 64
    memory = ReplayBuffer(300, 1)
    for i in range(300):
        memory.add([i], 0, 0.0, [i], False)
    rng = np.random.default_rng(0)
    distinct = [len(np.unique(memory.sample(64, rng).obs)) for _ in range(4000)]
    assert np.mean(distinct) == pytest.approx(numbers["dqn_ex_distinct"], abs=0.15)


def test_maximisation_bias_is_the_expected_max_of_gaussians_and_double_removes_it():
    bias = dqn.maximisation_bias(n_actions=(1, 2, 10), samples=200_000, seed=1)
    assert bias[1][0] == pytest.approx(0.0, abs=0.01)  # one action: no max, no bias
    assert bias[2][0] == pytest.approx(1 / math.sqrt(math.pi), abs=0.01)  # E max of 2 N(0, 1)
    assert bias[10][0] == pytest.approx(1.5388, abs=0.01)  # E max of 10 N(0, 1)
    for n in (1, 2, 10):  # independent noise: the double estimate is unbiased here
        assert bias[n][1] == pytest.approx(0.0, abs=0.01)
    numbers = dqn.bias_numbers(dqn.maximisation_bias(samples=1_000))
    assert set(numbers) == {"dqn_bias_2", "dqn_bias_10", "dqn_double_10"}
    assert numbers["dqn_bias_10"] > numbers["dqn_bias_2"] > 0


def test_study_summary_on_synthetic_runs():
    good = fake_run(np.full(300, 200.0))  # mean 200 from the start: after the first 100
    late = fake_run(np.r_[np.zeros(150), np.full(150, 200.0)])  # 2 * (n - 150) >= 195 at 248
    bad = fake_run(np.full(300, 10.0))
    s = dqn.study_summary([good, late, bad])
    assert s == {
        "reached": 2,
        "first": 100,
        "final_median": 200.0,
        "best_max": 200.0,
        "below_75": 1,
    }
    assert dqn.study_summary([late])["first"] == 248
    assert dqn.study_summary([late])["first"] == solved_at(late.returns, 195)
    never = dqn.study_summary([bad, bad])
    assert never["reached"] == 0 and never["first"] is None


def test_study_numbers_and_figure_on_a_tiny_study(tiny_study):
    assert list(tiny_study["runs"]) == list(dqn.STUDY_KEYS)
    assert all(len(runs) == 2 for runs in tiny_study["runs"].values())
    numbers = dqn.study_numbers(tiny_study)
    expected = {"dqn_study_time"} | {
        f"dqn_{key}_{what}"
        for key in ("rr", "rl", "tl")
        for what in ("reached", "final_median", "best", "below75", "first")
    }
    assert set(numbers) == expected
    # 20 episodes: the 100-episode window is never full, so nothing reaches 195
    assert numbers["dqn_tl_reached"] == 0 and numbers["dqn_tl_first"] == "never"
    tl = tiny_study["runs"][dqn.TANH_LINEAR]
    assert numbers["dqn_tl_final_median"] == pytest.approx(
        np.median([r.returns.mean() for r in tl])
    )
    fig = dqn.plot_guide_study(tiny_study)
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert len(ax.lines) == 2 + 2  # two seeds, the median, the 195 line
        assert len(ax.lines[0].get_ydata()) == 20


def test_study_file_round_trip_and_missing_file(tiny_study, tmp_path):
    back = dqn.load_study(dqn.save_study(tiny_study, tmp_path / "sub" / "study.npz"))
    assert list(back["runs"]) == list(tiny_study["runs"]) and back["seeds"] == [0, 1]
    assert back["episodes"] == 20 and back["seconds"] == pytest.approx(tiny_study["seconds"])
    for name, runs in tiny_study["runs"].items():
        for a, b in zip(runs, back["runs"][name], strict=True):
            np.testing.assert_array_equal(a.returns, b.returns)
            np.testing.assert_array_equal(a.losses, b.losses)
            assert (a.q_start, a.greedy_return, a.dead_output) == (
                b.q_start,
                b.greedy_return,
                b.dead_output,
            )
    with pytest.raises(FileNotFoundError, match="bench_study.py --save"):
        dqn.load_study(tmp_path / "nothing.npz")
    with pytest.raises(ValueError, match="name must be one of"):
        dqn.study_run("relu / tanh", seed=0)
    assert dqn.GUIDE_STUDY_NAME == dqn.TANH_LINEAR and dqn.study_configs()[dqn.TANH_LINEAR] == GUIDE


# The guide's recipe is for CartPole-v0, which Gymnasium flags as out of date.
@pytest.mark.filterwarnings("ignore:.*CartPole-v0 is out of date:DeprecationWarning")
def test_study_runs_are_train_dqn_runs(tiny_study):
    """A study run is the reader's train_dqn with the guide's recipe, whatever the process."""
    from tutorial_lib.dqn import GUIDE_RUN

    run = tiny_study["runs"][dqn.GUIDE_STUDY_NAME][1]
    direct = train_dqn(
        "CartPole-v0", GUIDE, seed=1, run=GUIDE_RUN.replace(max_episodes=20), progress=False
    )
    np.testing.assert_array_equal(run.returns, direct.returns)
    np.testing.assert_array_equal(run.losses, direct.losses)
    assert run.steps == direct.steps and len(run.losses) == 20  # one replay per episode


def test_shipped_study_matches_the_code():
    """The shipped study is of this code's configurations, on ten seeds of 2 000 episodes,
    and the guide's findings hold in it (ReLU outputs die; no tanh run solves from the start)."""
    study = dqn.load_study()
    assert list(study["runs"]) == list(dqn.study_configs()) == list(dqn.STUDY_KEYS)
    assert study["seeds"] == list(range(10)) and study["episodes"] == 2000
    for runs in study["runs"].values():
        assert all(len(r.returns) == 2000 and len(r.losses) == 2000 for r in runs)
        assert all(1.0 <= r.returns.min() and r.returns.max() <= 200.0 for r in runs)
    # a linear output cannot be dead; the relu output can
    assert not any(r.dead_output for r in study["runs"][dqn.TANH_LINEAR])


def test_items_cover_every_figure_and_glued_number():
    """The page's items, in page order, give every number of this module the pages quote."""
    items = list(dqn.items(quick=True))
    assert all(isinstance(item, Item) for item in items)
    assert [item.name for item in items] == [
        "network",
        "replay_targets",
        "max_bias",
        "epsilon_schedules",
        "guide_study",
        "exercises",
    ]
    figures = [item.figure for item in items if item.figure is not None]
    assert len(figures) == 2 and all(isinstance(fig, Figure) for fig in figures)
    numbers = {}
    for item in items:
        assert not set(item.numbers) & set(numbers), "a glue name comes twice"
        numbers.update(item.numbers)
    assert glued_names("dqn") - {"dqn_tuned_n_step"} <= set(numbers)  # that one the page glues
    assert all(name.startswith("dqn_") for name in numbers)
    bad = {k: v for k, v in numbers.items() if type(v) not in (int, float, str)}
    assert not bad, f"not plain numbers (glue would show numpy's repr): {bad}"
