"""The pymunk swing, the page's last section: the recipe a search found, :data:`SWING_TUNED`.

``benchmarks/bench_swing.py --preset SWING_TUNED --save`` trained it on seeds 0 to 3 and
scored every seed's final network on the held-out starts (:data:`HELD_OUT_SEEDS`), beside the
controller on the same starts; the page reads those scores from ``swing_tuned_runs.npz`` and
plays one network again. The search that chose the recipe (``tutorial-lib tune --design
swing``) scored its trials on other seeds (from 200) and other starts (1000 to 1004).
:mod:`tutorial_lib.experiments.swing` re-exports these names.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.runs import load_shipped_runs
from tutorial_lib.experiments.swing_dqn import HELD_OUT_SEEDS, MARKS_DEG, _and
from tutorial_lib.swing import (
    PumpingController,
    evaluate_swing,
    greedy_policy,
    make_swing,
    run_swing_episode,
)

#: The searched recipe's runs: every seed's curves and scores, as ``swing_dqn_runs.npz``.
TUNED_RUNS_FILE = "swing_tuned_runs.npz"

#: Every seed's final network of the searched recipe: ``TUNED_SEED_NETWORK_FILE.format(seed=0)``.
TUNED_SEED_NETWORK_FILE = "swing_tuned_seed_{seed}.pt"

#: The swing's two marks for the searched recipe: the peak rope angle of :data:`MARKS_DEG`'s
#: 45 degrees, and the controller's own score on the same starts.
TUNED_MARK_DEG = MARKS_DEG[1]

#: Seconds of the early window of :func:`controller_early_numbers`: a training episode of
#: :data:`~tutorial_lib.swing.SWING`.
EARLY_WINDOW_S = 20


def load_tuned_runs(checkpoint_dir=None):
    """Read the searched recipe's runs (``swing_tuned_runs.npz``), ``"info"`` decoded.

    Raises:
        FileNotFoundError: if the file is missing, naming the command that writes it.
    """
    path = Path(CHECKPOINT_DIR if checkpoint_dir is None else checkpoint_dir) / TUNED_RUNS_FILE
    return load_shipped_runs(path, "bench_swing.py --preset SWING_TUNED --seeds 0 1 2 3")


def load_tuned_agent(seed, checkpoint_dir=None):
    """Seed ``seed``'s final network of the searched recipe, as a greedy policy."""
    from tutorial_lib.dqn import load_checkpoint

    folder = Path(CHECKPOINT_DIR if checkpoint_dir is None else checkpoint_dir)
    network, _, _ = load_checkpoint(folder / TUNED_SEED_NETWORK_FILE.format(seed=int(seed)))
    return greedy_policy(network)


def controller_early_numbers(seeds=HELD_OUT_SEEDS):
    """How high the controller swings in a training episode of ``SWING`` (the first 20 s) and
    in the whole minute, on the held-out starts.

    Returns:
        dict: ``swing_ctrl_early_deg`` and ``swing_ctrl_minute_deg``, the mean peak rope angles,
        and ``swing_early_s``.
    """
    env = make_swing()
    controller = PumpingController.for_env(env)
    early, minute = [], []
    for seed in seeds:
        angles = np.abs(run_swing_episode(env, controller, seed=seed).angles_deg)
        early.append(angles[: round(EARLY_WINDOW_S / env.unwrapped.dt_s) + 1].max())
        minute.append(angles.max())
    env.close()
    return {
        "swing_ctrl_early_deg": float(np.mean(early)),
        "swing_ctrl_minute_deg": float(np.mean(minute)),
        "swing_early_s": EARLY_WINDOW_S,
    }


def tuned_numbers(tuned, first):
    """The glued numbers of the searched recipe's seeds (``tuned``, :func:`load_tuned_runs`)
    against the controller and the chapter's first recipe (``first``, ``load_runs()``), on the
    held-out starts.

    Returns:
        dict: ``swing_tuned_seeds``; per seed, as text, the mean peak rope angle
        (``swing_tuned_per_seed``), its share of the controller's (``swing_tuned_pct_per_seed``)
        and the centre-of-mass amplitude (``swing_tuned_com_per_seed``,
        ``swing_tuned_com_pct_per_seed``); their means over seeds (``swing_tuned_mean``,
        ``swing_tuned_com_mean``, ``swing_tuned_first_mean``, ``swing_tuned_first_com_mean``
        for the first recipe); how many seeds reach 45 degrees (``swing_tuned_over45``), the
        controller's mean (``swing_tuned_over_ctrl``, ``swing_tuned_com_over_ctrl``) and both
        on the rope (``swing_tuned_both``); the episodes that never got going, under 10 degrees
        (``swing_tuned_failed_starts`` of ``swing_tuned_episodes``).
    """
    rope, com = tuned["heldout_rope_deg"], tuned["heldout_com_deg"]
    ctrl_rope = tuned["controller_heldout_rope_deg"].mean()
    ctrl_com = tuned["controller_heldout_com_deg"].mean()
    per_seed, per_seed_com = rope.mean(axis=1), com.mean(axis=1)
    over45, over_ctrl = per_seed >= TUNED_MARK_DEG, per_seed >= ctrl_rope
    return {
        "swing_tuned_seeds": len(tuned["seeds"]),
        "swing_tuned_per_seed": _and([f"{m:.1f}" for m in per_seed]),
        "swing_tuned_pct_per_seed": _and([f"{p:.0f}%" for p in 100 * per_seed / ctrl_rope]),
        "swing_tuned_com_per_seed": _and([f"{m:.1f}" for m in per_seed_com]),
        "swing_tuned_com_pct_per_seed": _and([f"{p:.0f}%" for p in 100 * per_seed_com / ctrl_com]),
        "swing_tuned_mean": float(per_seed.mean()),
        "swing_tuned_com_mean": float(per_seed_com.mean()),
        "swing_tuned_first_mean": float(first["heldout_rope_deg"].mean(axis=1).mean()),
        "swing_tuned_first_com_mean": float(first["heldout_com_deg"].mean(axis=1).mean()),
        "swing_tuned_over45": int(over45.sum()),
        "swing_tuned_over_ctrl": int(over_ctrl.sum()),
        "swing_tuned_com_over_ctrl": int(np.sum(per_seed_com >= ctrl_com)),
        "swing_tuned_both": int(np.sum(over45 & over_ctrl)),
        "swing_tuned_failed_starts": int(np.sum(rope < 10)),
        "swing_tuned_episodes": int(rope.size),
    }


def plot_tuned_seeds(tuned, first):
    """Every seed of both recipes on the held-out starts, by both measures, beside the
    controller (a dashed line) and, on the rope, 45 degrees (dotted). Returns the figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2), sharey=True)
    measures = [
        ("heldout_rope_deg", "peak rope angle"),
        ("heldout_com_deg", "centre-of-mass amplitude"),
    ]
    for ax, (key, title) in zip(axes, measures, strict=True):
        for shift, runs, label, color in [
            (-0.2, first, "SWING (20 s episodes)", "tab:gray"),
            (0.2, tuned, "SWING_TUNED (60 s episodes)", "tab:blue"),
        ]:
            means = runs[key].mean(axis=1)
            x = np.arange(len(means)) + shift
            ax.bar(x, means, width=0.4, color=color, label=label)
            ax.plot(np.repeat(x, runs[key].shape[1]), runs[key].ravel(), ".", color="k", ms=2)
        controller = tuned[f"controller_{key}"].mean()
        ax.axhline(controller, color="tab:green", ls="--", label="controller")
        if key == "heldout_rope_deg":
            ax.axhline(
                TUNED_MARK_DEG, color="tab:red", ls=":", label=f"{TUNED_MARK_DEG:.0f} degrees"
            )
        ax.set_xticks(np.arange(len(tuned["seeds"])), [f"seed {s}" for s in tuned["seeds"]])
        ax.set_title(f"{title} (held-out starts)", fontsize="medium")
    axes[0].set_ylabel("degrees; dots: single starts")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=4, fontsize="small")
    fig.tight_layout(rect=(0, 0, 1, 0.88))
    return fig


def tuned_replay_numbers(scores):
    """``swing_tuned_ckpt_deg`` and ``swing_tuned_ckpt_com_deg``: the means of ``scores``
    (``evaluate_swing`` of the searched recipe's network, played again on the page)."""
    return {
        "swing_tuned_ckpt_deg": float(np.mean(scores["peak_rope_deg"])),
        "swing_tuned_ckpt_com_deg": float(np.mean(scores["com_deg"])),
    }


def tuned_items(first, held_out=HELD_OUT_SEEDS):
    """Yield the section's figure and numbers, in page order, as Item objects (``first``: the
    first recipe's runs, ``load_runs()``)."""
    tuned = load_tuned_runs()
    yield Item("controller_early", numbers=controller_early_numbers(held_out))
    yield Item(
        "tuned_seeds", figure=plot_tuned_seeds(tuned, first), numbers=tuned_numbers(tuned, first)
    )
    agent = load_tuned_agent(tuned["checkpoint_seed"])  # the controller's scores are in the file
    scores = evaluate_swing(agent, len(held_out), held_out.start)
    yield Item("tuned_replay", numbers=tuned_replay_numbers(scores))
