"""Tuning the DQN, the page's held-out comparisons: each search's best against the hand-tuned preset.

Part of the page's experiments (:mod:`tutorial_lib.experiments.tuning` re-exports every name):
the best configuration of a search and the hand-tuned preset trained on the report seeds no
search used (:func:`compare_on_held_out`, shipped because it takes minutes), the numbers and the
plot of that comparison, one report seed trained again at build time (:func:`rerun_seed`),
whether a search's winner stays solved (:func:`staying_numbers`), and how many times faster than
Stable-Baselines3 it solves (:func:`speed_numbers`, from ``benchmarks/bench_dqn.py --save``).
"""

from __future__ import annotations

import json

import numpy as np

from tutorial_lib.dqn import STABLE, TUNED, TUNED_RUN
from tutorial_lib.experiments import CHECKPOINT_DIR
from tutorial_lib.experiments.runs import held_out_means, load_shipped, tuned_runs

__all__ = [
    "HELDOUT_FILE",
    "HELD_OUT_EPISODES",
    "RELIABLE_HELDOUT_FILE",
    "SPEED_FILE",
    "compare_on_held_out",
    "heldout_numbers",
    "load_heldout",
    "load_speed",
    "plot_heldout",
    "plot_speed",
    "rerun_numbers",
    "rerun_seed",
    "save_heldout",
    "solved_seconds",
    "speed_numbers",
    "speed_ratio",
    "staying_numbers",
    "swing_heldout_numbers",
]

#: The search's best configuration against ``TUNED`` on the report seeds.
HELDOUT_FILE = CHECKPOINT_DIR / "tune_heldout.npz"
#: The second search's best configuration against ``STABLE`` on the report seeds.
RELIABLE_HELDOUT_FILE = CHECKPOINT_DIR / "tune_reliable_heldout.npz"
#: Greedy episodes each final network is scored on after training, from
#: :data:`~tutorial_lib.experiments.runs.HELD_OUT_EVAL_SEED`.
HELD_OUT_EPISODES = 100
#: A preset as shipped against Stable-Baselines3 with rl-baselines3-zoo's settings, each seed's
#: seconds to solved on one CPU: ``benchmarks/bench_dqn.py --preset PROMPT --first-seed 400
#: --sb3-first-seed 400 --skip-study --save`` (in the ``bench`` environment).
SPEED_FILE = CHECKPOINT_DIR / "cartpole_speed.json"


def _tune():
    from tutorial_lib import tune  # needs Optuna, the `tune` extra

    return tune


# ---------------------------------------------------------------------------
# The search's best against TUNED on seeds no search used
# ---------------------------------------------------------------------------


def compare_on_held_out(best_params, seeds=None, jobs=2, design="median"):
    """Train the hand-tuned preset and the search's best config on each report seed; score both.

    The hand-tuned preset is ``TUNED`` for the first search (``design="median"``) and
    ``STABLE``, the recipe that kept every seed, for the second (``"reliable"``).

    Both train under :data:`~tutorial_lib.dqn.TUNED_RUN` (60 000 steps at most, solved when the
    greedy mean over 100 episodes reaches 475), and each final network is then scored on 100
    fresh greedy episodes no decision used.

    Args:
        best_params: the best trial's ``params``.
        seeds: the seeds (default :data:`tutorial_lib.tune.REPORT_SEEDS`).
        jobs: processes to train in.
        design: the search's design, ``"median"`` or ``"reliable"``.

    Returns:
        dict: ``seeds``, ``design``, ``hand`` (``"tuned"`` or ``"stable"``), and for the hand
        preset and ``searched``: ``solved_step`` (-1 unsolved), ``wall_s`` and ``held_out``
        arrays; ``params`` (the best params as JSON).
    """
    tune = _tune()
    seeds = list(tune.REPORT_SEEDS if seeds is None else seeds)
    searched = tune.config_from_params(best_params, design)
    hand, hand_config = ("tuned", TUNED) if design == "median" else ("stable", STABLE)
    data = {"seeds": np.array(seeds), "params": json.dumps(dict(best_params), sort_keys=True),
            "design": design, "hand": hand}  # fmt: skip
    for name, config in ((hand, hand_config), ("searched", searched)):
        runs = tuned_runs(seeds=seeds, jobs=jobs, config=config)
        data[f"{name}_solved_step"] = np.array([_solved_step(r) for r in runs])
        data[f"{name}_wall_s"] = np.array([r.wall_time_s for r in runs])
        data[f"{name}_held_out"] = held_out_means(runs, episodes=HELD_OUT_EPISODES)
    return data


def _solved_step(run):
    return run.solved_step if run.solved else -1


def save_heldout(data, path=HELDOUT_FILE):
    """Write :func:`compare_on_held_out`'s result."""
    np.savez(path, **data)


def load_heldout(path=HELDOUT_FILE):
    """Read :func:`save_heldout`'s file (a missing one names the command that writes it)."""
    with load_shipped(path, "bench_tune.py --heldout") as file:
        data = {key: file[key] for key in file.files}
    for key, default in (("params", None), ("design", "median"), ("hand", "tuned")):
        data[key] = str(data.get(key, default))  # the first search's file predates the last two
    return data


def _steps(data, name):
    """Steps to solve, an unsolved run counted at the budget."""
    steps = data[f"{name}_solved_step"].astype(float)
    return np.where(steps < 0, TUNED_RUN.max_steps, steps)


def _hand(data):
    """The name of the hand-tuned preset in a comparison: ``tuned`` (the first search's) or ``stable``."""
    return str(data.get("hand", "tuned"))


def heldout_numbers(data, prefix="tuning"):
    """Glued numbers of the comparison: solved runs, median steps and held-out scores of each.

    Named ``<prefix>_<name>_...``, ``name`` the hand preset's (``tuned`` or ``stable``) or
    ``searched``.
    """
    hand = _hand(data)
    numbers = {f"{prefix}_report_seeds": len(data["seeds"]),
               f"{prefix}_report_first": int(data["seeds"][0]),
               f"{prefix}_report_last": int(data["seeds"][-1])}  # fmt: skip
    for name in (hand, "searched"):
        solved = data[f"{name}_solved_step"] >= 0
        numbers[f"{prefix}_{name}_solved"] = int(solved.sum())
        numbers[f"{prefix}_{name}_median_steps"] = float(np.median(_steps(data, name)))
        numbers[f"{prefix}_{name}_median_s"] = float(np.median(data[f"{name}_wall_s"]))
        numbers[f"{prefix}_{name}_heldout_median"] = float(np.median(data[f"{name}_held_out"]))
        numbers[f"{prefix}_{name}_heldout_min"] = float(np.min(data[f"{name}_held_out"]))
    quicker = _steps(data, "searched") < _steps(data, hand)
    numbers[f"{prefix}_searched_quicker_seeds"] = int(quicker.sum())
    numbers[f"{prefix}_verdict"] = _verdict(numbers, prefix, hand)
    return numbers


def _verdict(n, prefix="tuning", hand="tuned"):
    """One sentence: did the search beat the hand-tuned preset on the held-out seeds?"""
    fewer = n[f"{prefix}_searched_median_steps"] < n[f"{prefix}_{hand}_median_steps"]
    solved = (n[f"{prefix}_searched_solved"] > n[f"{prefix}_{hand}_solved"]) - (
        n[f"{prefix}_searched_solved"] < n[f"{prefix}_{hand}_solved"]
    )
    if fewer and solved >= 0:
        return "the search's configuration beat the hand-tuned preset on these seeds"
    if not fewer and solved <= 0:
        return "the search did not beat the hand-tuned preset on these seeds"
    return "neither configuration beat the other on both counts"


def plot_heldout(data):
    """Steps to solve and held-out score of each report seed, the two configs side by side."""
    import matplotlib.pyplot as plt

    figure, (steps_axis, score_axis) = plt.subplots(1, 2, figsize=(10, 3.8))
    names = (
        (_hand(data), f"{_hand(data).upper()} (by hand)"),
        ("searched", "best of the search"),
    )
    for x, (name, label) in enumerate(names):
        steps, scores = _steps(data, name), data[f"{name}_held_out"]
        jitter = np.linspace(-0.15, 0.15, len(steps))
        steps_axis.scatter(x + jitter, steps, s=18, label=label)
        steps_axis.hlines(np.median(steps), x - 0.3, x + 0.3, color="k")
        score_axis.scatter(x + jitter, scores, s=18)
        score_axis.hlines(np.median(scores), x - 0.3, x + 0.3, color="k")
    for axis in (steps_axis, score_axis):
        axis.set_xticks([0, 1], [label for _, label in names])
        axis.set_xlim(-0.6, 1.6)
    steps_axis.axhline(TUNED_RUN.max_steps, color="grey", ls=":", label="budget (unsolved)")
    steps_axis.set_ylabel("steps until solved")
    steps_axis.set_title(f"{len(data['seeds'])} held-out seeds (line: median)")
    score_axis.axhline(475, color="grey", ls="--", label="475")
    score_axis.set_ylabel("mean return, 100 fresh greedy episodes")
    score_axis.set_title("The final networks, scored afterwards")
    score_axis.legend(loc="lower right")
    figure.tight_layout()
    return figure


def rerun_seed(data, index=None):
    """Re-train the searched config on one report seed now, as the page does at build time.

    Args:
        data: the shipped comparison (:func:`load_heldout`).
        index: which report seed (``None``: the one the shipped run solved in the fewest
            steps, so that the page's build stays short).
    """
    config = _tune().config_from_params(json.loads(data["params"]), data.get("design", "median"))
    if index is None:
        solved = np.where(data["searched_solved_step"] > 0, data["searched_solved_step"], np.inf)
        index = int(np.argmin(solved))
    seed = int(data["seeds"][index])
    (run,) = tuned_runs(seeds=[seed], jobs=1, config=config)
    return {"seed": seed, "solved_step": _solved_step(run)}


def rerun_numbers(data, rerun):
    """Glued numbers of :func:`rerun_seed` beside the shipped run of the same seed."""
    shipped = int(data["searched_solved_step"][list(data["seeds"]).index(rerun["seed"])])
    return {
        "tuning_rerun_seed": rerun["seed"],
        "tuning_rerun_steps": rerun["solved_step"],
        "tuning_rerun_shipped_steps": shipped,
        "tuning_rerun_same": "the same number of steps"
        if rerun["solved_step"] == shipped
        else "a different number of steps (this machine's CPU kernels round differently)",
    }


def staying_numbers(presets=("SEARCHED", "STABLE"), prefix="tuning_second"):
    """Whether each of ``presets`` stays solved: its runs in the stability file of "Making DQN
    reliable" (``benchmarks/bench_dqn.py --stability``), as glued numbers
    ``<prefix>_stays_<preset>_{fixed,after}`` (seeds solved at the end of the fixed budget, and
    after training on past the first solve), ``_share`` (of the greedy records after the first
    solve, at or above 475, in %) and ``_first`` (the median first solve, in steps), with
    ``<prefix>_stays_seeds``."""
    from tutorial_lib.experiments import stability

    data = stability.load_stability()
    numbers = {}
    for preset in presets:
        if preset not in data:
            raise KeyError(
                f"{stability.STABILITY_FILE.name} holds no runs of {preset}: run benchmarks/"
                f"bench_dqn.py --stability --preset {preset} --update --save"
            )
        s = stability.summary(data[preset], data["threshold"])
        numbers[f"{prefix}_stays_seeds"] = s["seeds"]
        numbers[f"{prefix}_stays_{preset.lower()}_fixed"] = s["fixed"]
        numbers[f"{prefix}_stays_{preset.lower()}_after"] = s["after"]
        numbers[f"{prefix}_stays_{preset.lower()}_share"] = 100 * s["share"]
        numbers[f"{prefix}_stays_{preset.lower()}_first"] = s["median_first"]
    return numbers


def swing_heldout_numbers():
    """The searched swing recipe on the held-out starts (``tuning_swing_heldout_...``): the
    numbers the swing's page glues as ``swing_tuned_...``, from the same shipped runs."""
    from tutorial_lib.experiments.swing_dqn import load_runs
    from tutorial_lib.experiments.swing_tuned import load_tuned_runs, tuned_numbers

    tuned = load_tuned_runs()
    numbers = tuned_numbers(tuned, load_runs())
    numbers = {
        f"tuning_swing_heldout_{k.removeprefix('swing_tuned_')}": v for k, v in numbers.items()
    }
    numbers["tuning_swing_heldout_ctrl_deg"] = float(tuned["controller_heldout_rope_deg"].mean())
    return numbers


# ---------------------------------------------------------------------------
# Seconds to solved against Stable-Baselines3 (benchmarks/bench_dqn.py --save)
# ---------------------------------------------------------------------------


def speed_ratio(sb3, ours, statistic=np.median, draws=10_000, seed=0):
    """How many times faster ours solved: ``statistic(sb3) / statistic(ours)`` of the seconds,
    with a 90 % interval.

    Both sides are bimodal over seeds (a run solves early or much later), so a median of 20 can
    fall anywhere in the gap between the modes. The interval is a bootstrap that draws each
    side's seeds apart (the two libraries share no randomness, so a seed pairs nothing).

    Returns:
        tuple: ``(ratio, low, high)``, floats.
    """
    sb3, ours = np.asarray(sb3, dtype=float), np.asarray(ours, dtype=float)
    rng = np.random.default_rng(seed)
    a = sb3[rng.integers(0, len(sb3), size=(draws, len(sb3)))]
    b = ours[rng.integers(0, len(ours), size=(draws, len(ours)))]
    low, high = np.percentile(statistic(a, axis=1) / statistic(b, axis=1), [5, 95])
    return float(statistic(sb3) / statistic(ours)), float(low), float(high)


def load_speed(path=SPEED_FILE):
    """The shipped comparison with Stable-Baselines3: a dict with ``preset``, ``eval_trigger``,
    the machine, and per seed of each side (``ours``, ``ours_every_episode``, ``sb3``) whether it
    solved, after how many steps and seconds (ours: and the seconds of its checks)."""
    return json.loads(path.read_text())


def solved_seconds(side, without_checks=False):
    """The seconds to solved of the seeds of ``side`` (one side of :func:`load_speed`'s
    comparison) that solved, as an array; ``without_checks``: less the seconds of the checks."""
    seconds = np.array(side["seconds"]) - (np.array(side["checks"]) if without_checks else 0)
    return seconds[np.array(side["solved"], dtype=bool)]


def speed_numbers(data, prefix="tuning_speed"):
    """The glued numbers of :func:`load_speed`'s comparison (``tuning_speed_...``): seeds and
    seeds solved on each side, our median steps and seconds as shipped (checks counted) and SB3's
    median seconds, the ratio of the medians with its 90 % interval (:func:`speed_ratio`), and
    the same like for like (each checked whenever its policy can have changed, no check
    counted)."""
    ours, every, sb3 = data["ours"], data["ours_every_episode"], data["sb3"]
    ours_s, sb3_s = solved_seconds(ours), solved_seconds(sb3)
    shipped = speed_ratio(sb3_s, ours_s)
    like = speed_ratio(sb3_s, solved_seconds(every, without_checks=True))
    steps = np.array(ours["steps"], dtype=float)[np.array(ours["solved"], dtype=bool)]
    numbers = {
        "seeds": len(ours["seeds"]),
        "solved": len(ours_s),
        "median_steps": float(np.median(steps)),
        "median_s": float(np.median(ours_s)),
        "sb3_seeds": len(sb3["seeds"]),
        "sb3_solved": len(sb3_s),
        "sb3_median_s": float(np.median(sb3_s)),
        "ratio": shipped[0],
        "ratio_low": shipped[1],
        "ratio_high": shipped[2],
        "like_ratio": like[0],
        "trigger": data["eval_trigger"],
    }
    return {f"{prefix}_{key}": value for key, value in numbers.items()}


def plot_speed(data):
    """Each seed's seconds to solved, ours as shipped beside Stable-Baselines3's, with the
    medians as bars (a log scale: the two differ tenfold); a seed that never solved is marked
    at the top."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    sides = [(f"{data['preset']} (ours), checks counted", data["ours"], "C0"),
             ("Stable-Baselines3, rl-zoo's settings", data["sb3"], "C1")]  # fmt: skip
    top = max(max(side["seconds"]) for _, side, _ in sides) * 1.5
    for row, (_, side, color) in enumerate(sides):
        solved = np.array(side["solved"], dtype=bool)
        seconds = np.array(side["seconds"])
        jitter = np.random.default_rng(row).uniform(-0.15, 0.15, len(seconds))
        ax.scatter(seconds[solved], row + jitter[solved], s=18, color=color, alpha=0.7)
        ax.scatter(np.full((~solved).sum(), top), row + jitter[~solved], marker="x", color="k")
        median = np.median(seconds[solved])
        ax.plot([median, median], [row - 0.3, row + 0.3], color=color, linewidth=3)
        ax.annotate(f"median {median:.1f} s", (median, row + 0.32), ha="center", fontsize=9)
    ax.set_yticks([0, 1], [label for label, _, _ in sides])
    ax.set_ylim(-0.5, 1.7)
    ax.set_xscale("log")
    ax.set_xlabel("seconds to solved, one CPU (log scale)")
    ax.set_title(f"CartPole-v1, held-out seeds {data['ours']['seeds'][0]}-"
                 f"{data['ours']['seeds'][-1]}", fontsize=11)  # fmt: skip
    fig.tight_layout()
    return fig
