"""Tuning the DQN, the page's held-out comparisons: each search's best against the hand-tuned preset.

Part of the page's experiments (:mod:`tutorial_lib.experiments.tuning` re-exports every name):
the best configuration of a search and the hand-tuned preset trained on the report seeds no
search used (:func:`compare_on_held_out`, shipped because it takes minutes), the numbers and the
plot of that comparison, one report seed trained again at build time (:func:`rerun_seed`), and
whether the second search's winner stays solved (:func:`staying_numbers`).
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
    "compare_on_held_out",
    "heldout_numbers",
    "load_heldout",
    "plot_heldout",
    "rerun_numbers",
    "rerun_seed",
    "save_heldout",
    "staying_numbers",
]

#: The search's best configuration against ``TUNED`` on the report seeds.
HELDOUT_FILE = CHECKPOINT_DIR / "tune_heldout.npz"
#: The second search's best configuration against ``STABLE`` on the report seeds.
RELIABLE_HELDOUT_FILE = CHECKPOINT_DIR / "tune_reliable_heldout.npz"
#: Greedy episodes each final network is scored on after training, from
#: :data:`~tutorial_lib.experiments.runs.HELD_OUT_EVAL_SEED`.
HELD_OUT_EPISODES = 100


def _tune():
    from tutorial_lib import tune  # needs Optuna, the `tune` extra

    return tune


# ---------------------------------------------------------------------------
# The search's best against TUNED on seeds no search used
# ---------------------------------------------------------------------------


def compare_on_held_out(best_params, seeds=None, jobs=2, design="median"):
    """Train the hand-tuned preset and the search's best config on each report seed; score both.

    The hand-tuned preset is ``TUNED`` for the first search (``design="median"``) and
    ``STABLE``, the recommended one, for the second (``"reliable"``).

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
