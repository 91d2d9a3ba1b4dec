"""Tests of tutorial_lib.experiments.tuning_steps: the shipped step timings, their numbers, the figure."""

import matplotlib.pyplot as plt
import pytest

from tutorial_lib import dqn
from tutorial_lib.experiments import tuning, tuning_steps
from tutorial_lib.experiments.tuning_steps import GROUPS, LEVER_PRESET, STEP_PRESETS

PARTS = [name for names in GROUPS.values() for name in names]


@pytest.fixture(scope="module")
def shipped():
    return tuning.load_step_times()


def made_up():
    """A file of made-up timings with round numbers, in the shipped file's shape."""

    def parts(adam):
        return {name: 10.0 for name in PARTS} | {"update: Adam step": adam}

    def preset(scale, compiled):
        cuts = [
            {"part": "Adam step", "before": "for-loop (default)", "after": "fused=True",
             "us_before": 120.0 * scale, "us_after": 40.0 * scale, "saves_us_per_step": 80.0,
             "in_train_dqn": True},
            {"part": "targets", "before": "one transition at a time",
             "after": "one forward pass", "us_before": 1000.0, "us_after": 50.0,
             "saves_us_per_step": 950.0, "in_train_dqn": True},
            {"part": "clip_grad_norm_", "before": "parameters()", "after": "a stored list",
             "us_before": 50.0, "us_after": 40.0, "saves_us_per_step": 10.0 * scale,
             "in_train_dqn": False},
        ]  # fmt: skip
        return {
            "train_every": 1, "steps": 100, "train_dqn_us_per_step": 200.0 * scale,
            "parts": {"before": parts(50.0), "after": parts(20.0)}, "cuts": cuts,
            "compile": {"plain": {"us_per_update": 100.0, "first_two_s": 0.0},
                        "compiled": {"us_per_update": compiled, "first_two_s": 2.5 * scale}},
        }  # fmt: skip

    times = {"date": "2026-12-24", "torch": "2.13.0+cpu", "presets": {
        "TUNED": preset(1.0, 110.0), "STABLE": preset(2.0, 150.0), "SEARCHED": preset(4.0, 125.0),
    }}  # fmt: skip
    times["presets"][LEVER_PRESET]["levers"] = [
        {"hidden": [width, width], "train_every": every, "us_per_step": cost}
        for (width, every), cost in {(64, 1): 300.0, (128, 1): 400.0, (256, 1): 900.0,
                                     (64, 4): 100.0, (128, 4): 125.0, (256, 4): 200.0}.items()
    ]  # fmt: skip
    return times


def test_the_groups_hold_every_part_of_the_loop_once():
    assert len(PARTS) == len(set(PARTS)) == 12


def test_step_numbers_are_computed_from_the_file():
    numbers = tuning.step_numbers(made_up())
    # 12 parts: 11 at 10 us and Adam at 20; of them 7 are the update's (Adam among them)
    assert numbers["tuning_steps_tuned_after_us"] == 130.0
    assert numbers["tuning_steps_tuned_before_us"] == 160.0
    assert numbers["tuning_steps_stable_update_share"] == pytest.approx(80 / 130)
    assert numbers["tuning_steps_stable_us"] == 400.0
    assert numbers["tuning_steps_stable_adam_before_us"] == 240.0
    assert numbers["tuning_steps_stable_adam_after_us"] == 80.0
    assert numbers["tuning_steps_targets_ratio"] == 20.0
    # the left-out cut saves 10 * scale of a step of 200 * scale: 5% on every preset
    assert numbers["tuning_steps_left_out_max_share"] == pytest.approx(0.05)
    assert numbers["tuning_steps_compile_ratio_min"] == pytest.approx(1.1)
    assert numbers["tuning_steps_compile_ratio_max"] == pytest.approx(1.5)
    assert numbers["tuning_steps_stable_compile_first_s"] == 5.0
    assert numbers["tuning_steps_every_ratio_128"] == pytest.approx(3.2)
    assert numbers["tuning_steps_width_ratio_every_1"] == pytest.approx(3.0)
    assert numbers["tuning_steps_width_ratio_every_4"] == pytest.approx(2.0)
    assert numbers["tuning_steps_date"] == "2026-12-24"


def test_the_figure_stacks_each_preset_before_and_after_and_draws_the_levers():
    times = made_up()
    figure = tuning.plot_step_cost(times)
    parts_axis, lever_axis = figure.axes
    bars = parts_axis.patches
    assert len(bars) == 2 * len(STEP_PRESETS) * len(GROUPS)
    # each bar's pieces add up to its preset's parts: 160 before, 130 after
    ends = {}
    for bar in bars:
        ends[bar.get_y()] = max(ends.get(bar.get_y(), 0), bar.get_x() + bar.get_width())
    assert sorted(ends.values()) == pytest.approx([130.0] * 3 + [160.0] * 3)
    labels = [tick.get_text() for tick in parts_axis.get_yticklabels()]
    assert labels[:2] == ["TUNED, defaults", "TUNED, train_dqn"]  # at the top
    lines = lever_axis.get_lines()
    assert [list(line.get_ydata()) for line in lines] == [[300, 400, 900], [100, 125, 200]]
    plt.close(figure)


def test_a_missing_file_names_the_script_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="benchmarks/bench_step.py --save"):
        tuning_steps.load_step_times(tmp_path / "step_times.json")


def test_the_shipped_file_times_every_part_of_every_preset(shipped):
    assert set(shipped["presets"]) == set(STEP_PRESETS)
    for preset in STEP_PRESETS:
        measured = shipped["presets"][preset]
        assert measured["train_every"] == getattr(dqn, preset).train_every.n
        for key in ("before", "after"):
            assert set(measured["parts"][key]) == set(PARTS)
        # the parts, timed one by one, add up to about the whole loop timed on its own
        after = sum(measured["parts"]["after"].values())
        assert 0.75 < after / measured["train_dqn_us_per_step"] < 1.25, preset
    assert len(shipped["presets"][LEVER_PRESET]["levers"]) == 6


def test_what_the_page_says_holds_in_the_shipped_file(shipped):
    numbers = tuning.step_numbers(shipped)
    for preset in STEP_PRESETS:
        measured = shipped["presets"][preset]
        after = measured["parts"]["after"]
        key = f"tuning_steps_{preset.lower()}"
        # "the update is most of a step", "the backward pass is its largest part"
        assert numbers[f"{key}_update_share"] > 0.5
        assert max(after, key=after.get) == "update: zero_grad and backward"
        assert after["env.step"] < 0.15 * sum(after.values())
        # the cuts in train_dqn are cuts, on every preset
        cuts = {(c["part"], c["before"]): c for c in measured["cuts"]}
        adam = cuts["Adam step", "for-loop (default)"]
        assert adam["us_after"] < 0.5 * adam["us_before"]
        assert cuts["greedy action", "autograd tracking"]["saves_us_per_step"] > 0
        assert cuts["targets", "one transition at a time"]["saves_us_per_step"] > 0
        assert measured["parts"]["before"]["update: Adam step"] > after["update: Adam step"]
        step = measured["train_dqn_us_per_step"]
        assert adam["saves_us_per_step"] > 0.05 * step
        for cut in measured["cuts"]:
            if not cut["in_train_dqn"]:  # "too little to be worth a line"
                assert cut["saves_us_per_step"] < 0.03 * step, cut
    # "in the loop each part ... can cost more than it does alone": fused Adam in STABLE's
    # loop (an update per step) against the same step timed alone
    stable = shipped["presets"]["STABLE"]
    alone = next(c for c in stable["cuts"] if c["part"] == "Adam step")["us_after"]
    assert stable["parts"]["after"]["update: Adam step"] > alone
    # "none saved more than ... of a step", "torch.compile made the update slower"
    assert numbers["tuning_steps_left_out_max_share"] < 0.03
    assert numbers["tuning_steps_compile_ratio_min"] > 1
    # "the recipe is the lever": an update at every step costs more than twice as much at
    # every width, and four times the width costs less than the period and far less than the
    # sixteen-fold arithmetic of the middle layer
    levers = {(lever["hidden"][0], lever["train_every"]): lever["us_per_step"]
              for lever in shipped["presets"][LEVER_PRESET]["levers"]}  # fmt: skip
    assert all(levers[width, 1] > 2 * levers[width, 4] for width in (64, 128, 256))
    for every in (1, 4):
        width_ratio = numbers[f"tuning_steps_width_ratio_every_{every}"]
        assert 1 < width_ratio < min(4, numbers["tuning_steps_every_ratio_128"])
