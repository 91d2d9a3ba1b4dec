"""Tests of tutorial_lib.experiments.reliable: the figures and numbers of "Making DQN reliable"."""

import dataclasses
import math

import numpy as np
import pytest
from bands import median_band
from fakes import fake_run, glued_names
from matplotlib.figure import Figure

from tutorial_lib.dqn import GUIDE, TUNED, TUNED_RUN, Episodes, Steps, make_network
from tutorial_lib.experiments import Item, reliable, runs, stability, transfer
from tutorial_lib.experiments.dqn import GUIDE_STUDY_NAME
from tutorial_lib.gym_setup import even_frames


def test_budgets_quick_and_full():
    assert reliable.budgets(quick=True) == {"tuned_budget": 1_500}
    assert reliable.budgets() == {"tuned_budget": TUNED_RUN.max_steps}
    # the run on a new environment: the default protocol's budget in a full build
    assert (transfer.sample_budget(quick=True), transfer.sample_budget()) == (1_500, 50_000)


def test_count_collapses():
    rise_and_fall = fake_run(np.r_[np.full(200, 200.0), np.zeros(200)])
    steady = fake_run(np.full(300, 200.0))
    weak = fake_run(np.full(300, 50.0))
    assert reliable.count_collapses([rise_and_fall, steady, weak]) == (2, 1)
    assert reliable.count_collapses([weak]) == (0, 0)


def test_diagnosis_on_a_tiny_study(tiny_study):
    diagnosis = reliable.diagnose_study(tiny_study)
    tl = tiny_study["runs"][GUIDE_STUDY_NAME]
    # the guide replays once after each episode: 20 updates per run
    assert all(len(r.losses) == 20 for r in tl)
    assert diagnosis["steps_per_update"] == pytest.approx(np.median([r.steps / 20 for r in tl]))
    assert diagnosis["random_steps"] == np.median([r.lengths[:9].sum() for r in tl])
    numbers = reliable.diagnosis_numbers(diagnosis)
    assert set(numbers) == {
        "reliable_steps_per_update",
        "reliable_random_steps",
        "reliable_n_peaked",
        "reliable_n_collapsed",
        "reliable_q_ratio_median",
        "reliable_dead_relu",
        "reliable_lr_factor",
    }
    # the guide's rate lr / (1 + 0.01 k) after the 20 updates of each tiny run
    assert numbers["reliable_lr_factor"] == pytest.approx(1 + 0.01 * 20)
    assert 0 <= numbers["reliable_n_collapsed"] <= numbers["reliable_n_peaked"] <= 6
    assert 0 <= numbers["reliable_dead_relu"] <= 2
    assert np.all(diagnosis["greedy_return"] >= 8)  # a CartPole episode lasts 8 steps at least
    fig = reliable.plot_diagnosis(diagnosis)
    assert len(fig.axes) == 2
    assert len(fig.axes[0].lines) == 2  # one loss curve per tanh/linear seed
    assert len(fig.axes[1].collections[0].get_offsets()) == 2


def test_ladder_configs_add_one_fix_at_a_time():
    ladder = reliable.ladder_configs()
    assert list(ladder) == [
        "start",
        "+ target network",
        "+ Huber loss",
        "+ more updates",
        "+ clipping",
        "+ 3-step returns (= TUNED)",
        "TUNED + Double DQN",
    ]
    assert reliable.TUNED_STAGE == "+ 3-step returns (= TUNED)"
    assert ladder[reliable.TUNED_STAGE] == TUNED
    assert TUNED.n_step == 3 and not TUNED.double_dqn
    start = ladder["start"]
    assert start.target_update_every is None and start.loss == "mse"
    assert not start.double_dqn and start.max_grad_norm is None and start.n_step == 1
    assert start.train_every == Steps(2 * TUNED.train_every.n)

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


# The ladder's intervals, verdicts, lines and figures: tests/test_experiments_ladder.py.


def test_ladder_median_counts_unsolved_runs_as_never():
    assert reliable.ladder_median_steps([9000, -1, 30000]) == 30000.0
    assert reliable.ladder_median_steps([-1, -1, 5000]) == math.inf
    assert reliable.ladder_median_steps([4000, 1000, 2000, -1]) == 3000.0


def test_ladder_file_round_trip_and_missing_file(tmp_path):
    ladder = synthetic_ladder()
    back = reliable.load_ladder(reliable.save_ladder(ladder, tmp_path / "sub" / "ladder.npz"))
    assert back["stages"] == ladder["stages"] and back["budget"] == 60_000
    for key in ("seeds", "solved_step", "wall_s"):
        np.testing.assert_array_equal(back[key], ladder[key])
    with pytest.raises(FileNotFoundError, match="bench_ladder.py --save"):
        reliable.load_ladder(tmp_path / "nothing.npz")
    with pytest.raises(ValueError, match="stage must be one of"):
        reliable.ladder_run("+ dropout", seed=0)


def test_run_ladder_runs_every_stage_on_every_seed():
    lines = []
    ladder = reliable.run_ladder([3, 4], budget=300, jobs=2, report=lines.append)
    assert ladder["stages"] == list(reliable.ladder_configs())
    assert ladder["solved_step"].shape == ladder["wall_s"].shape == (7, 2)
    assert (ladder["solved_step"] == -1).all()  # 300 steps solve nothing
    assert len(lines) == 14 and lines[0].startswith("start") and "seed   3: not solved" in lines[0]


def test_shipped_ladder_is_this_codes_stages():
    ladder = reliable.load_ladder()
    assert ladder["stages"] == list(reliable.ladder_configs())
    assert ladder["budget"] == TUNED_RUN.max_steps
    assert ladder["solved_step"].shape == (7, len(ladder["seeds"])) and len(ladder["seeds"]) >= 10
    assert ladder["seeds"].tolist() == list(range(len(ladder["seeds"])))


#: Re-runs of the tuned preset compared with the shipped ladder, and the false-failure rate.
RERUNS, RATE = 5, 1e-3


def test_shipped_ladder_matches_the_code():
    """Five seeds of TUNED's stage, trained again, land where the shipped twenty did.

    On the machine that wrote the file a re-run gives its steps to the last bit. On another
    processor torch picks other CPU kernels, thousands of updates amplify their last-bit
    differences, and a run is solved at the first check that passes, so a re-run becomes a
    fresh draw of the stage (a seed's steps to solve moved from 3 717 to 5 410 under
    ``ATEN_CPU_CAPABILITY=avx2`` in an earlier ladder). So the median of the five re-runs is
    compared with the band in which the median of five fresh draws of the shipped seeds'
    log-normal falls with probability 0.999 (``tests/bands.py``; ``tests/test_bands.py``
    checks the rate): **this test fails on one machine in 1 000** whose kernels differ from
    ours, if steps to solve are log-normal across seeds. An unsolved re-run counts as never,
    so up to two of five may fail without failing the median. The shipped stage solved on
    every seed (checked), so the band is fitted to all of them.
    """
    ladder = reliable.load_ladder()
    k = ladder["stages"].index(reliable.TUNED_STAGE)
    shipped = ladder["solved_step"][k]
    assert (shipped > 0).all(), "TUNED's stage no longer solves on every shipped seed"
    low, high = median_band(shipped, RERUNS, RATE)
    seeds = [int(s) for s in ladder["seeds"][:RERUNS]]
    reruns = runs.tuned_runs(seeds, jobs=2)
    steps = [r.solved_step if r.solved else math.inf for r in reruns]
    assert low <= np.median(steps) <= high, (steps, shipped.tolist(), (low, high))


def test_tuned_numbers_and_lines():
    runs = [
        fake_run([500.0], solved_step=1000, eval_mean=480.0, seed=100),
        fake_run([500.0], solved_step=3000, eval_mean=500.0, seed=101),
        fake_run([20.0], seed=102),
    ]
    held_out = np.array([470.0, 490.0, 25.0])  # the unsolved run's score is not counted
    numbers = reliable.tuned_numbers(runs, held_out)
    # plain Python numbers: the page's {glue:text} cannot format numpy's np.float64(...) repr
    assert all(type(v) in (int, float) for v in numbers.values()), numbers
    assert numbers == {
        "reliable_tuned_solved": 2,
        "reliable_tuned_seeds": 3,
        "reliable_tuned_median_steps": 2000.0,
        "reliable_tuned_heldout_min": 470.0,
        "reliable_tuned_heldout_median": 480.0,
        "reliable_tuned_check_median": 490.0,
    }
    none = reliable.tuned_numbers(runs[2:], held_out[2:])
    assert none["reliable_tuned_solved"] == 0
    assert math.isnan(none["reliable_tuned_median_steps"]) and math.isnan(
        none["reliable_tuned_heldout_min"]
    )
    with pytest.raises(ValueError, match="one score per run"):
        reliable.tuned_numbers(runs, held_out[:2])
    assert reliable.tuned_lines(runs, held_out) == [
        "seed 100: solved after 1000 steps (the check that stopped it: 480.0); "
        "100 fresh episodes: 470.0",
        "seed 101: solved after 3000 steps (the check that stopped it: 500.0); "
        "100 fresh episodes: 490.0",
        "seed 102: NOT solved; 100 fresh episodes: 25.0",
    ]


def test_greedy_episode_records_every_frame():
    net = make_network(obs_dim=4, n_actions=2, config=TUNED, seed=0)
    episode = reliable.greedy_episode(net, seed=2024)
    assert len(episode.frames) == episode.length + 1  # the first state too
    frame = episode.frames[0]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    kept = even_frames(list(range(600)), 250)
    assert len(kept) == 250 and kept[0] == 0 and kept[-1] == 599


def test_guide_to_start_changes_lists_every_setting_that_differs():
    table = reliable.guide_to_start_changes()
    rows = {name: (guide, start) for name, guide, start in table.rows}
    start = reliable.ladder_configs()["start"]
    assert rows["hidden"] == (GUIDE.hidden, start.hidden) == ((24, 48), (128, 128))
    assert rows["gamma"] == (1.0, 0.99)
    assert rows["env_id"] == ("CartPole-v0", "CartPole-v1")
    assert rows["truncation_is_terminal"] == (True, False)
    assert rows["epsilon"] == (GUIDE.epsilon, start.epsilon)
    assert rows["train_every"] == (Episodes(1), Steps(8))
    assert all(guide != ours for guide, ours in rows.values())
    # settings the two share are not listed
    assert GUIDE.batch_size == start.batch_size and "batch_size" not in rows
    assert "target_update_every" not in rows  # neither has a target network


def test_items_cover_every_figure_and_glued_number(monkeypatch):
    # the page's order and names, on budgets far smaller than even the quick build's
    monkeypatch.setattr(reliable, "budgets", lambda quick=False: {"tuned_budget": 600})
    monkeypatch.setattr(transfer, "sample_budget", lambda quick=False: 600)
    monkeypatch.setattr(stability, "endings_budget", lambda quick=False: 600)
    items = list(reliable.items(quick=True))
    assert all(isinstance(item, Item) for item in items)
    assert [item.name for item in items] == [
        "why_unreliable",
        "huber",
        "baird",
        "overestimation",
        "fixes_ladder",
        "ladder_profiles",
        "tuned",
        "tuned_agent",
        "stability_endings",
        "stability",
        "transfer_facts",
        "transfer_curves",
        "transfer_sample",
        "transfer_agent",
    ]
    figures = [item.figure for item in items if item.figure is not None]
    assert len(figures) == 9
    for fig in figures:
        assert isinstance(fig, Figure)
        assert all(ax.has_data() for ax in fig.axes)
    agents = [item for item in items if item.frames is not None]
    assert [len(agent.frames) <= 250 for agent in agents] == [True, True]
    assert len(agents[0].frames) >= 9  # CartPole's pole falls after 9 steps at the soonest
    numbers = {}
    for item in items:
        assert not set(item.numbers) & set(numbers), "a glue name comes twice"
        numbers.update(item.numbers)
    assert glued_names("reliable") <= set(numbers)
    assert all(name.startswith("reliable_") for name in numbers)
    bad = {k: v for k, v in numbers.items() if type(v) not in (int, float, str)}
    assert not bad, f"not plain numbers (glue would show numpy's repr): {bad}"
    assert numbers["reliable_ladder_budget"] == "60 000"  # the shipped ladder, whatever the budgets
    assert numbers["reliable_tuned_seeds"] == 10 and numbers["reliable_ladder_seeds"] >= 10
    assert numbers["reliable_transfer_seeds"] == 10  # the shipped transfer runs
    assert numbers["reliable_sample_steps"] == "600" and numbers["reliable_acrobot_steps"] == 500


def test_huber_and_baird_figures():
    fig = reliable.plot_huber()
    left, right = fig.axes
    assert len(left.lines) == len(right.lines) == 2
    slope = right.lines[1].get_ydata()
    assert slope.min() == -1.0 and slope.max() == 1.0  # the Huber slope, clipped
    curves = reliable.baird_curves(updates=3000)
    assert list(curves) == list(reliable.BAIRD_VARIANTS)
    free, hard, soft = curves.values()
    assert free[-1] > 1e20 and hard.max() < 24 and soft.max() < 24  # the start is 12
    assert len(reliable.plot_baird(curves).axes[0].lines) == 3


def synthetic_overestimation():
    # 2 variants, 3 seeds, 2 start states: DQN predicts 5 above what it gets, Double 1 above
    obtained = np.array([[[90.0, 94.0], [80.0, 80.0], [99.0, 99.0]]] * 2)
    predicted = obtained + np.array([5.0, 1.0])[:, None, None]
    predicted[0, 2] = 104.5  # one DQN network above 1 / (1 - gamma) = 100
    return {
        "variants": ["DQN", "Double DQN"],
        "seeds": np.array([300, 301, 302]),
        "budget": 20_000,
        "predicted": predicted,
        "obtained": obtained,
    }


def test_overestimation_numbers_figure_and_file(tmp_path):
    data = synthetic_overestimation()
    numbers = reliable.overestimation_numbers(data)
    assert numbers == {
        "reliable_over_dqn": 5.0,  # per seed 5, 5, 5.5
        "reliable_over_double": 1.0,
        "reliable_over_above_max": 1,
        "reliable_over_ceiling": pytest.approx(100.0),
        "reliable_over_seeds": 3,
    }
    (ax,) = reliable.plot_overestimation(data).axes
    assert [len(c.get_offsets()) for c in ax.collections] == [3, 3]
    back = reliable.load_overestimation(
        reliable.save_overestimation(data, tmp_path / "sub" / "over.npz")
    )
    assert back["variants"] == data["variants"] and back["budget"] == 20_000
    for key in ("seeds", "predicted", "obtained"):
        np.testing.assert_array_equal(back[key], data[key])
    with pytest.raises(FileNotFoundError, match="bench_overestimation.py --save"):
        reliable.load_overestimation(tmp_path / "nothing.npz")


def test_run_overestimation_shapes_and_bad_variant():
    data = reliable.run_overestimation([7], budget=300, jobs=1)
    assert data["variants"] == ["DQN", "Double DQN"] and data["seeds"].tolist() == [7]
    assert data["predicted"].shape == data["obtained"].shape == (2, 1, 20)
    # 300 steps learn nothing: the greedy episodes are short, their returns small
    assert (data["obtained"] >= 7.5).all() and (data["obtained"] < 1 / (1 - TUNED.gamma)).all()
    with pytest.raises(ValueError, match="variant must be one of"):
        reliable.overestimation_run("Dueling DQN", seed=0)


def test_shipped_overestimation_is_this_codes_and_uses_held_out_seeds():
    data = reliable.load_overestimation()
    assert data["variants"] == list(reliable.OVERESTIMATION_VARIANTS)
    assert data["seeds"].tolist() == list(reliable.OVERESTIMATION_SEEDS)
    assert not set(data["seeds"].tolist()) & {0, 1}  # the budget was chosen on seeds 0 and 1
    assert data["budget"] == reliable.OVERESTIMATION_BUDGET
    shape = (2, len(reliable.OVERESTIMATION_SEEDS), reliable.OVERESTIMATION_STARTS)
    assert data["predicted"].shape == data["obtained"].shape == shape
    assert (data["obtained"] <= 1 / (1 - TUNED.gamma)).all()  # no return beats the ceiling
