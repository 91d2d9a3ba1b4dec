"""Staying solved: the section "Staying solved" of "Making DQN reliable".

A run of :data:`~tutorial_lib.dqn.TUNED` that is not stopped at its first solve can lose it.
:func:`load_stability` reads what ``benchmarks/bench_dqn.py --stability --save`` measured on
held-out seeds (too long to train at build): for :data:`~tutorial_lib.dqn.TUNED` and
:data:`~tutorial_lib.dqn.STABLE`, the final network of a fixed budget, the network trained on
for a fixed number of steps after its first solve, and the greedy score along that run.
:func:`endings_run` trains one run when the page is built, to count how rare the transitions
where an episode ended become in the replay memory.
"""

from __future__ import annotations

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib._stats import spaced
from tutorial_lib.dqn import TUNED, TUNED_RUN, train_dqn
from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.runs import load_shipped

__all__ = [
    "ENDINGS_SEED",
    "PRESETS",
    "STABILITY_FILE",
    "endings_budget",
    "endings_numbers",
    "endings_run",
    "items",
    "load_stability",
    "plot_endings",
    "plot_stability",
    "stability_lines",
    "stability_numbers",
    "summary",
]

#: ``benchmarks/bench_dqn.py --stability --preset TUNED STABLE --first-seed 420 --save``
#: writes this file.
STABILITY_FILE = CHECKPOINT_DIR / "reliable_stability.npz"

#: The presets the file holds, old then new.
PRESETS = ("TUNED", "STABLE")

#: The seed of the run trained at build (a seed no choice used, not the file's: the run only
#: shows a mechanism, it scores nothing).
ENDINGS_SEED = 400


def load_stability(path=STABILITY_FILE):
    """The shipped stability runs: ``{"budget", "after", "every", "threshold", preset: {...}}``,
    per preset the arrays ``seeds``, ``fixed`` (the greedy mean of the final network of a fixed
    budget), ``first`` (steps to the first solve, NaN: never), ``after`` (the greedy mean
    ``after`` steps later, NaN: never solved) and ``curves`` (seeds x records x (step, greedy
    mean) along that run, NaN-padded)."""
    with load_shipped(path, "bench_dqn.py --stability") as data:
        arrays = {key: data[key] for key in data.files}
    out = {key: arrays.pop(key).item() for key in ("budget", "after", "every", "threshold")}
    for key, value in arrays.items():
        preset, name = key.split("/")
        out.setdefault(preset, {})[name] = value
    return out


def summary(runs, threshold):
    """One preset's figures from its ``runs`` (the arrays of :func:`load_stability`): the seeds,
    those solved at the end of the fixed budget (``fixed``), at the first solve (``solved``) and
    after it (``after``), the median first solve, and the share of the greedy records at or
    above ``threshold`` after the first solve (``share``: the mean over seeds; ``lowest_share``)."""
    solved = ~np.isnan(runs["first"])
    shares = []
    for i in np.flatnonzero(solved):
        steps, means = runs["curves"][i].T
        later = ~np.isnan(steps) & (steps >= runs["first"][i])
        shares.append(float(np.mean(means[later] >= threshold)))
    return {
        "seeds": len(runs["seeds"]),
        "fixed": int(np.sum(runs["fixed"] >= threshold)),
        "solved": int(solved.sum()),
        "after": int(np.sum(runs["after"][solved] >= threshold)),
        "median_first": float(np.median(runs["first"][solved])) if solved.any() else np.nan,
        "share": float(np.mean(shares)) if shares else np.nan,
        "lowest_share": min(shares, default=np.nan),
    }


def stability_lines(data):
    """One line per preset: the two figures, the seeds solved and the median first solve."""
    lines = []
    for preset in PRESETS:
        s = summary(data[preset], data["threshold"])
        lines.append(
            f"{preset:7s} solved at the end of {spaced(data['budget'])} steps: {s['fixed']}/"
            f"{s['seeds']}; still solved {spaced(data['after'])} steps after the first solve: "
            f"{s['after']}/{s['seeds']} (first solve on {s['solved']}/{s['seeds']}, median "
            f"{spaced(s['median_first'])} steps)"
        )
    return lines


def stability_numbers(data):
    """The glued numbers: ``reliable_stability_<preset>_{fixed,after,solved,median_first,share}``
    (``share``: the greedy records at or above the threshold after the first solve, a
    percentage), with the seeds, the budget and the steps after."""
    numbers = {
        "reliable_stability_budget": spaced(data["budget"]),
        "reliable_stability_after": spaced(data["after"]),
        "reliable_stability_every": spaced(data["every"]),
        "reliable_stability_first_seed": int(data[PRESETS[0]]["seeds"][0]),
        "reliable_stability_last_seed": int(data[PRESETS[0]]["seeds"][-1]),
    }
    for preset in PRESETS:
        s = summary(data[preset], data["threshold"])
        prefix = f"reliable_stability_{preset.lower()}"
        numbers[f"{prefix}_seeds"] = s["seeds"]
        numbers[f"{prefix}_fixed"] = s["fixed"]
        numbers[f"{prefix}_after"] = s["after"]
        numbers[f"{prefix}_solved"] = s["solved"]
        numbers[f"{prefix}_median_first"] = spaced(s["median_first"])
        numbers[f"{prefix}_share"] = 100 * s["share"]
    return numbers


def plot_stability(data):
    """Each held-out seed's greedy score along a run trained on after its first solve, one
    panel per preset, against the steps since that first solve; the threshold dashed."""
    fig, axes = plt.subplots(1, len(PRESETS), figsize=(10, 3.8), sharey=True)
    threshold = data["threshold"]
    for ax, preset in zip(axes, PRESETS, strict=True):
        runs = data[preset]
        s = summary(runs, threshold)
        for i, first in enumerate(runs["first"]):
            if np.isnan(first):
                continue
            steps, means = runs["curves"][i].T
            keep = ~np.isnan(steps)
            ax.plot(steps[keep] - first, means[keep], lw=1, alpha=0.7)
        ax.axhline(threshold, color="k", ls="--", lw=1)
        ax.axvline(0, color="grey", lw=0.8)
        ax.set_xlabel("environment steps since the first solve")
        ax.set_title(
            f"{preset}: still solved {spaced(data['after'])} steps later on "
            f"{s['after']}/{s['seeds']}",
            fontsize=10,
        )
    axes[0].set_ylabel("greedy mean of 100 fresh episodes")
    fig.suptitle(
        f"CartPole-v1, {len(data[PRESETS[0]]['seeds'])} held-out seeds, a greedy check every "
        f"{spaced(data['every'])} steps",
        fontsize=11,
    )
    fig.tight_layout()
    return fig


def endings_run(seed=ENDINGS_SEED, budget=30_000):
    """:data:`~tutorial_lib.dqn.TUNED` on CartPole-v1 for ``budget`` steps, not stopped when
    solved (its memory, 50 000 transitions, then still holds every one of them)."""
    run = TUNED_RUN.replace(max_steps=budget, stop_when_solved=False)
    return train_dqn("CartPole-v1", TUNED, seed=seed, run=run, progress=False)


def _endings(result):
    """Steps at each episode's end, and the endings (episodes that fell) among them so far."""
    ends = np.cumsum(result.lengths)
    # an episode that lasts to the time limit did not fall
    limit = gym.spec("CartPole-v1").max_episode_steps
    return ends, np.cumsum(result.lengths < limit)


def endings_numbers(result, batch_size=TUNED.batch_size):
    """The glued numbers of :func:`endings_run`: the endings in memory and in a batch."""
    ends, endings = _endings(result)
    steps = int(ends[-1])
    half = int(np.searchsorted(ends, steps // 2))
    return {
        "reliable_endings_steps": spaced(steps),
        "reliable_endings_total": int(endings[-1]),
        "reliable_endings_half_steps": spaced(int(ends[half])),
        "reliable_endings_half": int(endings[half]),
        "reliable_endings_per_batch": float(batch_size * endings[-1] / steps),
        # the share of uniform batches with no ending at all, at the end of the run
        "reliable_endings_none": float(100 * (1 - endings[-1] / steps) ** batch_size),
        "reliable_endings_batch": batch_size,
    }


def plot_endings(result, batch_size=TUNED.batch_size):
    """The endings in memory along :func:`endings_run`, and the share of a uniform batch."""
    ends, endings = _endings(result)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.4))
    left.plot(ends, endings)
    left.set_xlabel("environment steps")
    left.set_ylabel("transitions that ended an episode")
    left.set_title("endings in memory", fontsize=10)
    right.plot(ends, batch_size * endings / ends)
    right.set_xlabel("environment steps")
    right.set_ylabel(f"expected endings in a batch of {batch_size}")
    right.set_title("endings in a batch drawn uniformly", fontsize=10)
    fig.suptitle(f"TUNED on CartPole-v1, seed {result.seed}, not stopped when solved", fontsize=11)
    fig.tight_layout()
    return fig


def endings_budget(quick=False):
    """The steps of the run trained at build (``TUTORIAL_QUICK_BUILD``: a few)."""
    return 3_000 if quick else 30_000


def items(quick=False):
    """Yield the section's figures and numbers, in page order, as Item objects."""
    result = endings_run(budget=endings_budget(quick))
    yield Item("stability_endings", figure=plot_endings(result), numbers=endings_numbers(result))
    data = load_stability()  # shipped: see benchmarks/bench_dqn.py --stability
    yield Item("stability", figure=plot_stability(data), numbers=stability_numbers(data))
