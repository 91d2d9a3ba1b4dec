"""Tests of tutorial_lib.experiments.ch4: Chapter 4's figures and quoted numbers."""

import dataclasses
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from tutorial_lib.dqn import (  # noqa: E402
    GUIDE,
    TUNED,
    TUNED_RUN,
    TrainResult,
    make_network,
    train_dqn,
)
from tutorial_lib.experiments import Item, ch4  # noqa: E402
from tutorial_lib.gym_setup import even_frames  # noqa: E402

BOOK = Path(__file__).resolve().parents[1] / "book"
# Chapter 4 (the network), Chapter 5 (making it reliable) and the measurement appendix all
# quote numbers of this module.
PAGES = [BOOK / "04_dqn.md", BOOK / "05_reliable.md", BOOK / "measuring.md"]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def fake_run(returns, solved_step=None, eval_mean=None, seed=0):
    """A TrainResult with only the fields the summaries read."""
    returns = np.asarray(returns, dtype=float)
    return TrainResult(
        returns=returns,
        lengths=returns.astype(int),
        epsilons=np.zeros(len(returns)),
        losses=np.ones(len(returns)),
        solved_episode=None if solved_step is None else len(returns),
        solved_step=solved_step,
        wall_time_s=0.0,
        solved_wall_time_s=None,
        steps=int(returns.sum()),
        network=None,
        config=TUNED,
        run=TUNED_RUN,
        seed=seed,
        eval_returns=None if eval_mean is None else np.full(100, float(eval_mean)),
    )


def page_glue_names():
    """Every glue name the page's prose quotes."""
    return {
        name
        for page in PAGES
        for name in re.findall(r"\{glue:text\}`(?:[\w/.]+::)?(ch4_\w+)", page.read_text())
    }


@pytest.fixture(scope="module")
def tiny_study():
    return ch4.guide_study(episodes=20, seeds=[0, 1], jobs=2)


def test_budgets_quick_and_full():
    assert ch4.budgets(quick=True) == {"study_episodes": 60, "tuned_budget": 1_500}
    assert ch4.budgets() == {"study_episodes": 2000, "tuned_budget": TUNED_RUN.max_steps}


def test_network_numbers_counts_the_guides_weights():
    net = make_network(obs_dim=4, n_actions=2, config=GUIDE, seed=0)
    # (4*24 + 24) + (24*48 + 48) + (48*2 + 2)
    assert ch4.network_numbers(net) == {"ch4_n_params": 1418}


def test_replay_targets_demo_agrees_and_is_faster():
    demo = ch4.replay_targets_demo(repeat=2)
    assert demo["looped"].shape == demo["batched"].shape == (64,)
    assert demo["max_diff"] < 1e-4
    numbers = ch4.target_numbers(demo)
    assert set(numbers) == {"ch4_target_diff", "ch4_target_speedup", "ch4_n_terminal"}
    assert numbers["ch4_n_terminal"] == 2  # seed 0, 300 random steps, batch seed 1
    assert numbers["ch4_target_speedup"] > 1  # 128 forward passes against 1


def test_epsilon_floor_and_figure():
    assert ch4.epsilon_floor_episode() == 9
    assert ch4.epsilon_floor_episode(episodes=5) is None
    assert ch4.epsilon_numbers() == {"ch4_eps_floor_episode": 9}
    fig = ch4.plot_epsilon_schedules()
    left, right = fig.axes
    assert left.lines[0].get_ydata()[0] == 1.0
    assert len(left.lines[0].get_xdata()) == 30
    tuned_eps = right.lines[0].get_ydata()
    assert tuned_eps[0] == 1.0 and tuned_eps[-1] == pytest.approx(TUNED.epsilon_end)


def test_study_summary_on_synthetic_runs():
    good = fake_run(np.full(300, 200.0))  # mean 200 from the start: first full window
    late = fake_run(np.r_[np.zeros(150), np.full(150, 200.0)])  # 2 * (i - 149) >= 195 at 247
    bad = fake_run(np.full(300, 10.0))
    s = ch4.study_summary([good, late, bad])
    assert s == {
        "reached": 2,
        "first": 99,
        "final_median": 200.0,
        "best_max": 200.0,
        "below_75": 1,
    }
    assert ch4.study_summary([late])["first"] == 247
    never = ch4.study_summary([bad, bad])
    assert never["reached"] == 0 and never["first"] is None


def test_study_numbers_and_figure_on_a_tiny_study(tiny_study):
    assert list(tiny_study["runs"]) == list(ch4.STUDY_KEYS)
    assert all(len(runs) == 2 for runs in tiny_study["runs"].values())
    numbers = ch4.study_numbers(tiny_study)
    expected = {"ch4_study_time"} | {
        f"ch4_{key}_{what}"
        for key in ("rr", "rl", "tl")
        for what in ("reached", "final_median", "best", "below75", "first")
    }
    assert set(numbers) == expected
    # 20 episodes: the 100-episode window is never full, so nothing reaches 195
    assert numbers["ch4_tl_reached"] == 0 and numbers["ch4_tl_first"] == "never"
    tl = tiny_study["runs"]["tanh / linear (Figure 10)"]
    assert numbers["ch4_tl_final_median"] == pytest.approx(
        np.median([r.returns.mean() for r in tl])
    )
    fig = ch4.plot_guide_study(tiny_study)
    assert len(fig.axes) == 3
    for ax in fig.axes:
        assert len(ax.lines) == 2 + 2  # two seeds, the median, the 195 line
        assert len(ax.lines[0].get_ydata()) == 20


def test_study_file_round_trip_and_missing_file(tiny_study, tmp_path):
    back = ch4.load_study(ch4.save_study(tiny_study, tmp_path / "sub" / "study.npz"))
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
        ch4.load_study(tmp_path / "nothing.npz")
    with pytest.raises(ValueError, match="name must be one of"):
        ch4.study_run("relu / tanh", seed=0)


def test_study_runs_are_train_dqn_runs(tiny_study):
    """A study run is the reader's train_dqn with the guide's recipe, whatever the process."""
    from tutorial_lib.dqn import GUIDE_RUN

    run = tiny_study["runs"]["tanh / linear (Figure 10)"][1]
    direct = train_dqn(
        "CartPole-v0", GUIDE, seed=1, run=GUIDE_RUN.replace(max_episodes=20), progress=False
    )
    np.testing.assert_array_equal(run.returns, direct.returns)
    np.testing.assert_array_equal(run.losses, direct.losses)
    assert run.steps == direct.steps and len(run.losses) == 20  # one replay per episode


def test_rerun_sample_on_the_tiny_study(tiny_study):
    """Re-running a seed on the machine that made the study gives its returns exactly."""
    sample = ch4.rerun_sample(tiny_study, seed=1, episodes=12, jobs=1)
    assert sample["seed"] == 1 and list(sample["runs"]) == list(tiny_study["runs"])
    for name, shipped in tiny_study["runs"].items():
        assert len(sample["shipped"][name].returns) == 12
        np.testing.assert_array_equal(sample["runs"][name].returns, shipped[1].returns[:12])
    numbers = ch4.rerun_numbers(sample)
    assert numbers["ch4_rerun_same"] == numbers["ch4_rerun_configs"] == 3
    assert numbers["ch4_rerun_max_gap"] == 0.0 and numbers["ch4_rerun_seed"] == 1
    fig = ch4.plot_rerun(sample)
    assert len(fig.axes) == 3 and all(len(ax.lines) == 2 for ax in fig.axes)
    with pytest.raises(ValueError, match="seed must be one of"):
        ch4.rerun_sample(tiny_study, seed=7)
    one = ch4.rerun_sample(tiny_study, seed=0, episodes=5, jobs=2, names=[ch4.GUIDE_STUDY_NAME])
    assert list(one["runs"]) == [ch4.GUIDE_STUDY_NAME] and len(ch4.plot_rerun(one).axes) == 1
    np.testing.assert_array_equal(
        one["runs"][ch4.GUIDE_STUDY_NAME].returns,
        tiny_study["runs"][ch4.GUIDE_STUDY_NAME][0].returns[:5],
    )
    with pytest.raises(ValueError, match="names must be among"):
        ch4.rerun_sample(tiny_study, names=["relu / tanh"])


def test_shipped_study_matches_the_code():
    """The shipped study is of this code's configurations, on ten seeds of 2 000 episodes,
    and the guide's findings hold in it (ReLU outputs die; no tanh run solves from the start)."""
    study = ch4.load_study()
    assert list(study["runs"]) == list(ch4.study_configs()) == list(ch4.STUDY_KEYS)
    assert study["seeds"] == list(range(10)) and study["episodes"] == 2000
    for runs in study["runs"].values():
        assert all(len(r.returns) == 2000 and len(r.losses) == 2000 for r in runs)
        assert all(1.0 <= r.returns.min() and r.returns.max() <= 200.0 for r in runs)
    # a linear output cannot be dead; the relu output can
    assert not any(r.dead_output for r in study["runs"]["tanh / linear (Figure 10)"])


def test_count_collapses():
    rise_and_fall = fake_run(np.r_[np.full(200, 200.0), np.zeros(200)])
    steady = fake_run(np.full(300, 200.0))
    weak = fake_run(np.full(300, 50.0))
    assert ch4.count_collapses([rise_and_fall, steady, weak]) == (2, 1)
    assert ch4.count_collapses([weak]) == (0, 0)


def test_diagnosis_on_a_tiny_study(tiny_study):
    diagnosis = ch4.diagnose_study(tiny_study)
    tl = tiny_study["runs"]["tanh / linear (Figure 10)"]
    # the guide replays once after each episode: 20 updates per run
    assert all(len(r.losses) == 20 for r in tl)
    assert diagnosis["steps_per_update"] == pytest.approx(np.median([r.steps / 20 for r in tl]))
    assert diagnosis["random_steps"] == np.median([r.lengths[:9].sum() for r in tl])
    numbers = ch4.diagnosis_numbers(diagnosis)
    assert set(numbers) == {
        "ch4_steps_per_update",
        "ch4_random_steps",
        "ch4_n_peaked",
        "ch4_n_collapsed",
        "ch4_q_ratio_median",
        "ch4_dead_relu",
    }
    assert 0 <= numbers["ch4_n_collapsed"] <= numbers["ch4_n_peaked"] <= 6
    assert 0 <= numbers["ch4_dead_relu"] <= 2
    assert np.all(diagnosis["greedy_return"] >= 8)  # a CartPole episode lasts 8 steps at least
    fig = ch4.plot_diagnosis(diagnosis)
    assert len(fig.axes) == 2
    assert len(fig.axes[0].lines) == 2  # one loss curve per tanh/linear seed
    assert len(fig.axes[1].collections[0].get_offsets()) == 2


def test_ladder_configs_add_one_fix_at_a_time():
    ladder = ch4.ladder_configs()
    assert list(ladder) == [
        "start",
        "+ target network",
        "+ Huber loss",
        "+ more updates",
        "+ clipping",
        "+ 3-step returns (= TUNED)",
        "TUNED + Double DQN",
    ]
    assert ch4.TUNED_STAGE == "+ 3-step returns (= TUNED)"
    assert ladder[ch4.TUNED_STAGE] == TUNED
    assert TUNED.n_step == 3 and not TUNED.double_dqn
    start = ladder["start"]
    assert start.target_update_every == 0 and start.loss == "mse"
    assert not start.double_dqn and start.max_grad_norm is None and start.n_step == 1
    assert start.train_every == 2 * TUNED.train_every

    def changed(a, b):
        return {f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)}

    configs = list(ladder.values())
    steps = [changed(a, b) for a, b in zip(configs, configs[1:], strict=False)]
    assert steps == [
        {"target_update_every"},
        {"loss"},
        {"train_every"},
        {"max_grad_norm"},
        {"n_step"},
        {"double_dqn"},
    ]


def synthetic_ladder():
    solved = [[9000, -1, 30000], [-1, -1, 5000], [1000, 2000, 4000]]
    names = ["start", "+ target network", "+ Huber loss"]
    return {
        "stages": names,
        "seeds": np.array([0, 1, 2]),
        "budget": 60_000,
        "solved_step": np.array(solved),
        "wall_s": np.full((3, 3), 20.0),
    }


def test_ladder_median_counts_unsolved_runs_as_never():
    assert ch4.ladder_median_steps([9000, -1, 30000]) == 30000.0
    assert ch4.ladder_median_steps([-1, -1, 5000]) == math.inf
    assert ch4.ladder_median_steps([4000, 1000, 2000, -1]) == 3000.0


def test_ladder_numbers_lines_and_figure():
    ladder = synthetic_ladder()
    numbers = ch4.ladder_numbers(ladder)
    assert numbers["ch4_ladder_seeds"] == 3
    assert numbers["ch4_ladder_budget"] == "60 000"
    assert numbers["ch4_ladder_cpu_min"] == 3.0  # 9 runs of 20 s
    assert numbers["ch4_explore_steps"] == TUNED.exploration_steps
    assert numbers["ch4_start_train_every"] == 2 * TUNED.train_every
    assert numbers["ch4_tuned_train_every"] == TUNED.train_every
    assert [numbers[f"ch4_ladder_{k}_median"] for k in range(3)] == ["30 000", "never", "2 000"]
    assert [numbers[f"ch4_ladder_{k}_solved"] for k in range(3)] == [2, 1, 3]
    assert [numbers[f"ch4_ladder_{k}_worst"] for k in range(3)] == ["never", "never", "4 000"]
    assert numbers["ch4_ladder_2_seconds"] == 20.0
    assert numbers["ch4_ladder_target_ratio"] == math.inf  # 30 000 steps, then never
    assert numbers["ch4_tuned_n_step"] == TUNED.n_step
    assert "ch4_ladder_n_step_ratio" not in numbers  # no TUNED stage in this ladder
    with_tuned = dict(ladder, stages=["start", "+ target network", ch4.TUNED_STAGE])
    with_tuned["solved_step"] = np.array(
        [[9000, -1, 30000], [4000, 6000, 8000], [1000, 2000, 4000]]
    )
    assert ch4.ladder_numbers(with_tuned)["ch4_ladder_n_step_ratio"] == 3.0  # 6 000 / 2 000
    lines = ch4.ladder_lines(ladder)
    assert lines[0] == (
        f"{'start':34s} solved 2/3; median steps to solve 30 000; per seed: 9.0k - 30.0k"
    )
    assert lines[1].endswith("solved 1/3; median steps to solve never; per seed: - - 5.0k")
    fig = ch4.plot_ladder(ladder)
    (ax,) = fig.axes
    # per stage a scatter of the solved seeds and one of the others; a median bar
    # where it is finite (not for the stage that mostly never solved)
    assert len(ax.collections) == 3 * 2 + 2
    assert [t.get_text() for t in ax.get_xticklabels()] == ladder["stages"]


def test_ladder_file_round_trip_and_missing_file(tmp_path):
    ladder = synthetic_ladder()
    back = ch4.load_ladder(ch4.save_ladder(ladder, tmp_path / "sub" / "ladder.npz"))
    assert back["stages"] == ladder["stages"] and back["budget"] == 60_000
    for key in ("seeds", "solved_step", "wall_s"):
        np.testing.assert_array_equal(back[key], ladder[key])
    with pytest.raises(FileNotFoundError, match="bench_ladder.py --save"):
        ch4.load_ladder(tmp_path / "nothing.npz")
    with pytest.raises(ValueError, match="stage must be one of"):
        ch4.ladder_run("+ dropout", seed=0)


def test_run_ladder_runs_every_stage_on_every_seed():
    lines = []
    ladder = ch4.run_ladder([3, 4], budget=300, jobs=2, report=lines.append)
    assert ladder["stages"] == list(ch4.ladder_configs())
    assert ladder["solved_step"].shape == ladder["wall_s"].shape == (7, 2)
    assert (ladder["solved_step"] == -1).all()  # 300 steps solve nothing
    assert len(lines) == 14 and lines[0].startswith("start") and "seed   3: not solved" in lines[0]


def test_shipped_ladder_matches_the_code():
    """The shipped file records the stages this code defines, and a re-run lands in its range.

    Training is bit-reproducible on one machine only: torch picks other CPU kernels on
    another instruction set, and thousands of updates amplify their last-bit differences.
    A run is solved at the first check that passes, so a tiny drift can move that check a
    long way (TUNED's quickest seed: 3 717 steps under this machine's AVX-512 kernels, 5 410
    under ``ATEN_CPU_CAPABILITY=avx2``). A re-run is then a fresh draw of the same stage,
    so it must solve within the budget, no later than the stage's slowest shipped seed and
    no sooner than half its quickest.
    """
    ladder = ch4.load_ladder()
    assert ladder["stages"] == list(ch4.ladder_configs())
    assert ladder["budget"] == TUNED_RUN.max_steps
    assert ladder["solved_step"].shape == (7, len(ladder["seeds"])) and len(ladder["seeds"]) >= 10
    for k in (0, ladder["stages"].index(ch4.TUNED_STAGE)):  # the start and TUNED
        solved = ladder["solved_step"][k][ladder["solved_step"][k] > 0]
        quickest = int(np.argmin(np.where(ladder["solved_step"][k] > 0, ladder["solved_step"][k],
                                          np.iinfo(np.int64).max)))  # fmt: skip
        stage, seed = ladder["stages"][k], int(ladder["seeds"][quickest])
        rerun = ch4.ladder_run(stage, seed)["solved_step"]
        assert solved.min() / 2 <= rerun <= solved.max(), (stage, seed, rerun, solved)


def test_tuned_runs_are_train_dqn_runs_in_any_number_of_processes():
    one = ch4.tuned_runs(budget=700, seeds=[3, 4], jobs=1)
    two = ch4.tuned_runs(budget=700, seeds=[3, 4], jobs=2)
    run = TUNED_RUN.replace(max_steps=700)
    direct = train_dqn("CartPole-v1", TUNED, seed=4, run=run, progress=False)
    assert [r.seed for r in one] == [r.seed for r in two] == [3, 4]
    for a, b in zip(one, two, strict=True):
        assert a.steps == b.steps == 700 and a.config == TUNED and a.run == run
        np.testing.assert_array_equal(a.returns, b.returns)
        np.testing.assert_array_equal(a.losses, b.losses)
    np.testing.assert_array_equal(one[1].losses, direct.losses)
    assert not np.array_equal(one[0].returns, one[1].returns)
    # a check after every episode: the same training, and the checks ran
    every = ch4.tuned_runs(budget=700, seeds=[3], jobs=1, eval_trigger=-math.inf)[0]
    assert every.run.eval_trigger == -math.inf and one[0].run.eval_trigger is None
    np.testing.assert_array_equal(every.losses, one[0].losses)
    assert every.eval_time_s > 0.0 and one[0].eval_time_s == 0.0
    with pytest.raises(ValueError, match="jobs"):
        ch4.tuned_runs(budget=700, seeds=[3], jobs=0)
    with pytest.raises(ValueError, match="seeds"):
        ch4.tuned_runs(budget=700, seeds=[-1])


def test_tuned_numbers_and_lines():
    runs = [
        fake_run([500.0], solved_step=1000, eval_mean=480.0, seed=100),
        fake_run([500.0], solved_step=3000, eval_mean=500.0, seed=101),
        fake_run([20.0], seed=102),
    ]
    held_out = np.array([470.0, 490.0, 25.0])  # the unsolved run's score is not counted
    numbers = ch4.tuned_numbers(runs, held_out)
    # plain Python numbers: the page's {glue:text} cannot format numpy's np.float64(...) repr
    assert all(type(v) in (int, float) for v in numbers.values()), numbers
    assert numbers == {
        "ch4_tuned_solved": 2,
        "ch4_tuned_seeds": 3,
        "ch4_tuned_first_seed": 100,
        "ch4_tuned_last_seed": 102,
        "ch4_tuned_median_steps": 2000.0,
        "ch4_tuned_max_steps": 3000,
        "ch4_tuned_heldout_min": 470.0,
        "ch4_tuned_heldout_median": 480.0,
        "ch4_tuned_heldout_pass": 1,
        "ch4_tuned_check_median": 490.0,
    }
    none = ch4.tuned_numbers(runs[2:], held_out[2:])
    assert none["ch4_tuned_solved"] == 0 and none["ch4_tuned_max_steps"] == 0
    assert math.isnan(none["ch4_tuned_median_steps"]) and math.isnan(none["ch4_tuned_heldout_min"])
    assert none["ch4_tuned_heldout_pass"] == 0
    with pytest.raises(ValueError, match="one score per run"):
        ch4.tuned_numbers(runs, held_out[:2])
    assert ch4.tuned_lines(runs, held_out) == [
        "seed 100: solved after 1000 steps (the check that stopped it: 480.0); "
        "100 fresh episodes: 470.0",
        "seed 101: solved after 3000 steps (the check that stopped it: 500.0); "
        "100 fresh episodes: 490.0",
        "seed 102: NOT solved; 100 fresh episodes: 25.0",
    ]


def test_held_out_means_score_fresh_episodes_no_check_used():
    net = make_network(obs_dim=4, n_actions=2, config=TUNED, seed=0)
    run = fake_run([500.0], solved_step=1000, eval_mean=480.0, seed=100)
    run.network = net
    (score,) = ch4.held_out_means([run], episodes=7)
    from tutorial_lib.dqn import evaluate as dqn_evaluate

    expected = dqn_evaluate(net, "CartPole-v1", 7, seed=ch4.HELD_OUT_EVAL_SEED).mean()
    assert score == expected
    # far from every check's seeds: 10 000 + episode, and a 60 000-step run has < 7 500 episodes
    assert ch4.HELD_OUT_EVAL_SEED > 10_000 + TUNED_RUN.max_steps // 8 + 100
    assert list(ch4.TUNED_SEEDS) == list(range(100, 110))  # none of the tuning seeds 0-19


def test_detection_numbers():
    shipped = [
        fake_run([500.0], solved_step=9000, seed=0),
        fake_run([500.0], solved_step=5000, seed=1),
        fake_run([20.0], seed=2),
    ]
    every = [
        fake_run([300.0], solved_step=6500, seed=0),  # found 2 500 steps earlier
        fake_run([500.0], solved_step=5000, seed=1),  # at the same episode
        fake_run([20.0], seed=2),
    ]
    # seconds to solved, and of checks in them: training took 3.8, 2.7 | 2.6, 2.0 s
    for run, solved_s, checks_s in zip(
        shipped + every,
        [4.0, 3.0, None, 4.6, 3.0, None],
        [0.2, 0.3, 0.0, 2.0, 1.0, 4.0],
        strict=True,
    ):
        run.solved_wall_time_s, run.eval_time_s = solved_s, checks_s
    assert ch4.detection_numbers(shipped, every) == {
        "ch4_every_median_steps": 5750.0,
        "ch4_every_earlier": 1,
        "ch4_every_most_earlier": 2500,
        "ch4_every_check_s": pytest.approx(7.0),
        "ch4_shipped_check_s": pytest.approx(0.5),
        "ch4_every_saved_s": pytest.approx(1.9),  # 1.2 + 0.7
    }
    with pytest.raises(ValueError, match="same seeds"):
        ch4.detection_numbers(shipped, every[::-1])


def test_greedy_episode_records_every_frame():
    net = make_network(obs_dim=4, n_actions=2, config=TUNED, seed=0)
    episode = ch4.greedy_episode(net, seed=2024)
    assert len(episode.frames) == episode.length + 1  # the first state too
    frame = episode.frames[0]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    kept = even_frames(list(range(600)), 250)
    assert len(kept) == 250 and kept[0] == 0 and kept[-1] == 599


def test_items_cover_every_figure_and_glued_number(monkeypatch):
    # the page's order and names, on budgets far smaller than even the quick build's
    tiny = {"study_episodes": 20, "tuned_budget": 600}
    monkeypatch.setattr(ch4, "budgets", lambda quick=False: tiny)
    items = list(ch4.items(quick=True))
    assert all(isinstance(item, Item) for item in items)
    assert [item.name for item in items] == [
        "network",
        "replay_targets",
        "max_bias",
        "epsilon_schedules",
        "guide_study",
        "study_rerun",
        "why_unreliable",
        "fixes_ladder",
        "tuned",
        "tuned_agent",
        "detection",
        "page_time",
    ]
    figures = [item.figure for item in items if item.figure is not None]
    assert len(figures) == 5
    for fig in figures:
        assert isinstance(fig, Figure)
        assert all(ax.has_data() for ax in fig.axes)
    (agent,) = [item for item in items if item.frames is not None]
    assert 9 <= len(agent.frames) <= 250
    numbers = {}
    for item in items:
        assert not set(item.numbers) & set(numbers), "a glue name comes twice"
        numbers.update(item.numbers)
    assert page_glue_names() <= set(numbers)
    bad = {k: v for k, v in numbers.items() if type(v) not in (int, float, str)}
    assert not bad, f"not plain numbers (glue would show numpy's repr): {bad}"
    assert numbers["ch4_ladder_budget"] == "60 000"  # the shipped ladder, whatever the budgets
    assert numbers["ch4_tuned_seeds"] == 10 and numbers["ch4_ladder_seeds"] >= 10


def test_guide_to_start_changes_lists_every_setting_that_differs():
    table = ch4.guide_to_start_changes()
    rows = {name: (guide, start) for name, guide, start in table.rows}
    start = ch4.ladder_configs()["start"]
    assert rows["hidden"] == (GUIDE.hidden, start.hidden) == ((24, 48), (128, 128))
    assert rows["gamma"] == (1.0, 0.99)
    assert rows["env_id"] == ("CartPole-v0", "CartPole-v1")
    assert rows["truncation_is_terminal"] == (True, False)
    assert rows["exploration_steps"] == ("(not used by its schedule)", start.exploration_steps)
    assert all(guide != ours for guide, ours in rows.values())
    # settings the two share are not listed
    assert GUIDE.batch_size == start.batch_size and "batch_size" not in rows
    assert "target_update_every" not in rows  # neither has a target network


def test_maximisation_bias_is_the_expected_max_of_gaussians_and_double_removes_it():
    bias = ch4.maximisation_bias(n_actions=(1, 2, 10), samples=200_000, seed=1)
    assert bias[1][0] == pytest.approx(0.0, abs=0.01)  # one action: no max, no bias
    assert bias[2][0] == pytest.approx(1 / math.sqrt(math.pi), abs=0.01)  # E max of 2 N(0, 1)
    assert bias[10][0] == pytest.approx(1.5388, abs=0.01)  # E max of 10 N(0, 1)
    for n in (1, 2, 10):  # independent noise: the double estimate is unbiased here
        assert bias[n][1] == pytest.approx(0.0, abs=0.01)
    numbers = ch4.bias_numbers(ch4.maximisation_bias(samples=1_000))
    assert set(numbers) == {"ch4_bias_2", "ch4_bias_10", "ch4_double_10"}
    assert numbers["ch4_bias_10"] > numbers["ch4_bias_2"] > 0
