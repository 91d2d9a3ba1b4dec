"""The swing page's last section (tutorial_lib.experiments.swing_tuned): the searched recipe's
shipped runs and networks, its numbers, and the controller's first 20 seconds."""

import numpy as np
import pytest
import torch

from tutorial_lib.dqn import check_fits, load_checkpoint
from tutorial_lib.experiments import CHECKPOINT_DIR, swing_tuned
from tutorial_lib.experiments import swing as experiments
from tutorial_lib.swing import (
    LONG_EPISODE_STEPS,
    SWING_RUN,
    SWING_TUNED,
    PumpingController,
    evaluate_swing,
    make_swing,
    run_swing_episode,
)

#: As in tests/test_swing.py, the first five held-out starts; the band of the replay (wider than
#: that file's 2 degrees: these swings pass the horizontal, where a flipped action moves more).
REPLAYED_STARTS = 5
GREEDY_BAND_DEG = 5.0


def test_the_searched_recipes_files_fit_the_swing_and_its_held_out_starts():
    tuned, first = experiments.load_tuned_runs(), experiments.load_runs()
    np.testing.assert_array_equal(tuned["seeds"], [0, 1, 2, 3])
    np.testing.assert_array_equal(tuned["heldout_seeds"], list(experiments.HELD_OUT_SEEDS))
    np.testing.assert_array_equal(tuned["eval_seeds"], list(experiments.EVAL_SEEDS))
    assert tuned["heldout_rope_deg"].shape == tuned["heldout_com_deg"].shape == (4, 20)
    assert tuned["info"]["episode_steps"] == LONG_EPISODE_STEPS == 1_800
    # 120 000 steps of 1 800-step episodes: 66 whole episodes recorded
    assert tuned["max_angles_deg"].shape == (4, SWING_RUN.max_steps // LONG_EPISODE_STEPS)
    # the same controller on the same starts as the first recipe's file: the same numbers
    for key in ("controller_heldout_rope_deg", "controller_heldout_com_deg", "controller_deg"):
        np.testing.assert_array_equal(tuned[key], first[key])
    # the network the page plays is the seed that did best on the starts that chose it
    chosen = int(tuned["checkpoint_seed"])
    assert chosen == int(tuned["seeds"][np.argmax(tuned["greedy_deg"].mean(axis=1))])
    shipped, config, run = load_checkpoint(CHECKPOINT_DIR / "swing_tuned.pt")
    assert config == SWING_TUNED and run == SWING_RUN
    for seed in tuned["seeds"]:
        path = CHECKPOINT_DIR / swing_tuned.TUNED_SEED_NETWORK_FILE.format(seed=int(seed))
        network, config, run = load_checkpoint(path)
        assert config == SWING_TUNED and run == SWING_RUN
        check_fits(network, make_swing())
        if seed == chosen:
            pairs = zip(shipped.state_dict().values(), network.state_dict().values(), strict=True)
            assert all(torch.equal(a, b) for a, b in pairs)


def test_every_searched_network_replays_its_held_out_scores():
    """Every seed's network of ``SWING_TUNED``, played from the first five held-out starts,
    swings as high as the runs file says, within ``GREEDY_BAND_DEG`` on the mean (about 100
    degrees).

    On the machine that wrote the file the scores are the same to the last bit; on another one
    a greedy action whose best two Q-values nearly tie can flip. ``benchmarks/bench_rounding.py
    --trials 20 --levels 1e-5 --start 20000 --seeds 0 1 2 3 --stem swing_tuned`` repeated the
    five episodes of each network 20 times with every Q-value multiplied by 1 + noise of
    relative size 1e-5 (ten times what torch's CPU kernels differ by). The five-start means of
    the peak rope angle moved with a standard deviation of at most 0.79 degrees (0.35 for the
    centre-of-mass amplitude), their mean lay up to 1.4 degrees from the unperturbed score,
    and no trial moved further than 2.46 degrees. The band of 5 degrees is that offset plus
    4.5 of those standard deviations: **a false-failure rate on another machine below 1 in
    1 000** over the eight comparisons if the spread is normal (an estimate from 20 trials per
    network, at noise ten times the kernels').
    """
    tuned = experiments.load_tuned_runs()
    first = int(tuned["heldout_seeds"][0])
    for row, seed in enumerate(tuned["seeds"]):
        scores = evaluate_swing(experiments.load_tuned_agent(seed), REPLAYED_STARTS, first)
        for measure, key in [("peak_rope_deg", "heldout_rope_deg"), ("com_deg", "heldout_com_deg")]:
            shipped = tuned[key][row][:REPLAYED_STARTS].mean()
            assert abs(scores[measure].mean() - shipped) <= GREEDY_BAND_DEG, (seed, measure)


def _runs(rope_means, com_means, controller=(40.0, 36.0)):
    """A runs dict whose seeds score ``rope_means`` and ``com_means`` on two starts each."""
    rope = np.repeat(np.array(rope_means, float)[:, None], 2, axis=1)
    com = np.repeat(np.array(com_means, float)[:, None], 2, axis=1)
    rope[0] = [rope_means[0] - 1, rope_means[0] + 1]  # the mean is what counts
    return {
        "seeds": np.arange(len(rope_means)),
        "heldout_rope_deg": rope,
        "heldout_com_deg": com,
        "controller_heldout_rope_deg": np.array([controller[0]] * 2),
        "controller_heldout_com_deg": np.array([controller[1]] * 2),
    }


def test_tuned_numbers_count_the_seeds_at_each_mark():
    tuned = _runs([50.0, 44.0, 41.0, 5.0], [45.0, 38.0, 30.0, 2.0])
    first = _runs([20.0, 30.0], [15.0, 25.0])
    numbers = experiments.tuned_numbers(tuned, first)
    assert numbers["swing_tuned_seeds"] == 4
    assert numbers["swing_tuned_over45"] == 1  # only 50
    assert numbers["swing_tuned_over_ctrl"] == 3  # 50, 44 and 41 reach the controller's 40
    assert numbers["swing_tuned_both"] == 1
    assert numbers["swing_tuned_com_over_ctrl"] == 2  # 45 and 38 reach 36
    assert numbers["swing_tuned_per_seed"] == "50.0, 44.0, 41.0 and 5.0"
    assert numbers["swing_tuned_pct_per_seed"] == "125%, 110%, 102% and 12%"
    assert numbers["swing_tuned_mean"] == pytest.approx(35.0)
    assert numbers["swing_tuned_first_mean"] == pytest.approx(25.0)
    assert numbers["swing_tuned_first_com_mean"] == pytest.approx(20.0)
    assert numbers["swing_tuned_failed_starts"] == 2  # the last seed's two starts, under 10
    assert numbers["swing_tuned_episodes"] == 8


def test_the_controller_reaches_about_half_its_minutes_angle_in_20_s():
    starts = range(20_000, 20_002)
    numbers = experiments.controller_early_numbers(starts)
    env = make_swing()
    angles = [
        np.abs(run_swing_episode(env, PumpingController.for_env(env), seed=s).angles_deg)
        for s in starts
    ]
    assert numbers["swing_ctrl_early_deg"] == pytest.approx(
        np.mean([a[:601].max() for a in angles])
    )
    assert numbers["swing_ctrl_minute_deg"] == pytest.approx(np.mean([a.max() for a in angles]))
    assert 0.3 < numbers["swing_ctrl_early_deg"] / numbers["swing_ctrl_minute_deg"] < 0.7
    assert numbers["swing_early_s"] == 20


def test_a_missing_runs_file_names_the_command_that_writes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match="bench_swing.py --preset SWING_TUNED"):
        experiments.load_tuned_runs(tmp_path)


def test_the_replay_numbers_are_the_means_of_the_dqns_scores():
    scores = {"peak_rope_deg": np.array([40.0, 50.0]), "com_deg": np.array([30.0, 34.0])}
    assert experiments.tuned_replay_numbers(scores) == {
        "swing_tuned_ckpt_deg": 45.0,
        "swing_tuned_ckpt_com_deg": 32.0,
    }
