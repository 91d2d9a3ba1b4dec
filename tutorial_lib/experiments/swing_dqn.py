"""The pymunk swing, the page: the shipped DQN agent and what it does.

The second half of the swing page's experiments (:mod:`tutorial_lib.experiments.swing`
re-exports every name): the shipped runs and network (:func:`load_runs`,
:func:`load_agent`), how high the network swings on held-out starts
(:func:`held_out_scores`), how it moves in the swing's phase (:func:`action_shares`,
:func:`posture_by_phase`) and the verdict against the guide and the hand-written
controller (:func:`verdict_numbers`).

The DQN is not trained here (a run takes many minutes): the learning curves
and per-seed scores come from ``swing_dqn_runs.npz`` and the best seed's
network from ``swing_dqn.pt``, both in the shipped ``tutorial_lib/checkpoints/``
folder unless another folder is given.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tutorial_lib.experiments import CHECKPOINT_DIR
from tutorial_lib.experiments.runs import load_shipped_runs
from tutorial_lib.gym_setup import even_frames
from tutorial_lib.swing import (
    ACTION_MEANINGS,
    SELECTION_STARTS,
    PumpingController,
    evaluate_swing,
    greedy_policy,
    make_swing,
    plot_angles,
    run_swing_episode,
    swing_phase,
)

RUNS_FILE = "swing_dqn_runs.npz"
NETWORK_FILE = "swing_dqn.pt"
#: Every seed's final network, ``SEED_NETWORK_FILE.format(seed=0)`` and so on (the one of the
#: shipped seed is the same network as :data:`NETWORK_FILE`).
SEED_NETWORK_FILE = "swing_dqn_seed_{seed}.pt"

#: The starts on which ``benchmarks/bench_swing.py`` scored every seed's final network and
#: chose the one it ships (reset seeds 1000 to 1004). That choice used them, so no number on
#: the page is computed on them.
EVAL_SEEDS = SELECTION_STARTS

#: Held-out starts (reset seeds 20 000 to 20 019), on which every number of the page's second
#: half is computed: every seed's final network, the shipped one and the controller. No
#: decision used them. They are disjoint from :data:`EVAL_SEEDS` (the choice of the network),
#: from seed 0 (the exploit table and the phase sweep, which set the controller's phase), from
#: training (a run resets its env once, from ``reset(seed=run seed)``, seeds 0 to 3, and then
#: continues the env's random stream) and from the ``10 000 + episode`` starts of
#: ``train_dqn``'s solved check (which never runs here: the swing has no threshold).
HELD_OUT_SEEDS = range(20_000, 20_020)

#: The seed of the episode shown as an animation and analysed by phase (held out).
DEMO_SEED = HELD_OUT_SEEDS[0]

#: Edges of the twelve bins of swing phase of the action and posture plots, in degrees.
PHASE_BINS = np.arange(0, 361, 30)

#: The most frames an animation keeps (as many as ``frames_to_html`` shows).
MAX_FRAMES = 300

#: Frames per second of the swing's animation.
ANIMATION_FPS = 10

_MISSING_HELP = (
    "the shipped files are written by "
    "`python benchmarks/bench_swing.py --seeds 0 1 2 3 --save --jobs 2`"
)


# ----------------------------------------------------------- shipped files
def checkpoint_files(checkpoint_dir=None):
    """The paths of the shipped runs file and network, checked to exist.

    Args:
        checkpoint_dir: the folder holding ``swing_dqn_runs.npz`` and
            ``swing_dqn.pt``; ``None`` for the shipped ``tutorial_lib/checkpoints/``.

    Returns:
        tuple: ``(runs_path, network_path)``, two ``pathlib.Path``.

    Raises:
        FileNotFoundError: if the folder or either file is missing.
    """
    folder = Path(CHECKPOINT_DIR if checkpoint_dir is None else checkpoint_dir)
    paths = (folder / RUNS_FILE, folder / NETWORK_FILE)
    missing = [p.name for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(
            f"checkpoint_dir {str(folder)!r} lacks {', '.join(missing)}; {_MISSING_HELP}"
        )
    return paths


def load_runs(checkpoint_dir=None):
    """Read the shipped training runs (``swing_dqn_runs.npz``).

    Args:
        checkpoint_dir: the folder of the file; ``None`` for the shipped ``tutorial_lib/checkpoints/``.

    Returns:
        dict: the file's arrays by key (``"seeds"``; one row per seed of ``"max_angles_deg"``,
        the training episodes, of ``"greedy_deg"``, the evaluation starts that chose the
        shipped network, and of ``"heldout_rope_deg"`` and ``"heldout_com_deg"``, the held-out
        starts; ``"controller_heldout_rope_deg"``, ...), ``"info"`` decoded from JSON.

    Raises:
        FileNotFoundError: if the files are missing (see :func:`checkpoint_files`).
    """
    runs_path, _ = checkpoint_files(checkpoint_dir)
    return load_shipped_runs(runs_path, "bench_swing.py --seeds 0 1 2 3")


def load_agent(checkpoint_dir=None):
    """The shipped network (``swing_dqn.pt``) as a greedy policy (``load_checkpoint``, then
    ``greedy_policy``).

    Args:
        checkpoint_dir: the folder of the file; ``None`` for the shipped ``tutorial_lib/checkpoints/``.

    Returns:
        A function from an observation to an action.

    Raises:
        FileNotFoundError: if the files are missing (see :func:`checkpoint_files`).
    """
    from tutorial_lib.dqn import load_checkpoint

    _, network_path = checkpoint_files(checkpoint_dir)
    network, _, _ = load_checkpoint(network_path)
    return greedy_policy(network)


# ------------------------------------------------------------------- the DQN
def plot_training_curves(runs):
    """Plot every seed's largest angle per training episode (:func:`load_runs`).

    The guide's 20 degrees and the controller's mean peak rope angle on the held-out starts
    (from the runs file) are drawn as horizontal lines.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    controller = runs["controller_heldout_rope_deg"].mean()
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for seed, angles in zip(runs["seeds"], runs["max_angles_deg"], strict=True):
        ax.plot(np.arange(1, len(angles) + 1), angles, lw=1, label=f"seed {seed}")
    ax.axhline(20, color="k", ls=":", lw=1)
    ax.text(1, 21, "the guide's 20°", fontsize="small")
    ax.axhline(controller, color="tab:green", ls="--", lw=1)
    ax.text(1, controller + 1, "hand-written controller", fontsize="small")
    from tutorial_lib.swing import CONTROL_HZ, TRAIN_EPISODE_STEPS

    seconds = TRAIN_EPISODE_STEPS / CONTROL_HZ
    ax.set_xlabel(f"training episode ({seconds:.0f} s each)")
    ax.set_ylabel("largest angle (deg)")
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)
    return fig


def _and(texts):
    return texts[0] if len(texts) == 1 else ", ".join(texts[:-1]) + " and " + texts[-1]


def seed_numbers(runs):
    """The numbers the page quotes from every seed's final network on the held-out starts.

    ``runs`` is :func:`load_runs`'s; its ``heldout_*`` arrays (every seed's final greedy
    network and the controller on :data:`HELD_OUT_SEEDS`) are ``bench_swing.py``'s. Returns
    ``swing_dqn_mean``/``_best``/``_worst``/``_per_seed`` (the per-seed means of the peak rope
    angle, as text for ``_per_seed``), ``swing_dqn_over20`` (seeds at 20 degrees or more),
    ``swing_dqn_ratio`` (the mean of all seeds, not the best one, in % of the controller's),
    the same by the centre-of-mass amplitude (``swing_dqn_com_...``), ``swing_failed_starts``
    (episodes under 10 degrees), ``swing_eval_episodes`` and ``swing_dqn_seeds``.
    """
    rope, com = runs["heldout_rope_deg"], runs["heldout_com_deg"]
    per_seed, per_seed_com = rope.mean(axis=1), com.mean(axis=1)
    controller = runs["controller_heldout_rope_deg"].mean()
    controller_com = runs["controller_heldout_com_deg"].mean()
    return {
        "swing_dqn_seeds": len(runs["seeds"]),
        "swing_dqn_best": float(per_seed.max()),
        "swing_dqn_worst": float(per_seed.min()),
        "swing_dqn_mean": float(per_seed.mean()),
        "swing_dqn_over20": int(np.sum(per_seed >= 20)),
        "swing_dqn_ratio": float(100 * per_seed.mean() / controller),
        "swing_dqn_per_seed": _and([f"{m:.1f}" for m in per_seed]),
        "swing_dqn_com_best": float(per_seed_com.max()),
        "swing_dqn_com_worst": float(per_seed_com.min()),
        "swing_dqn_com_mean": float(per_seed_com.mean()),
        "swing_dqn_com_ratio": float(100 * per_seed_com.mean() / controller_com),
        "swing_dqn_com_per_seed": _and([f"{m:.1f}" for m in per_seed_com]),
        "swing_failed_starts": int(np.sum(rope < 10)),
        "swing_eval_episodes": int(rope.size),
    }


def held_out_scores(agent, seeds=HELD_OUT_SEEDS):
    """The shipped network and the controller on held-out starts, both measures each.

    Args:
        agent: the shipped network's policy (:func:`load_agent`).
        seeds: the starts, :data:`HELD_OUT_SEEDS` by default.

    Returns:
        dict: ``"DQN"`` and ``"controller"``, each the dict of
        :func:`tutorial_lib.swing.evaluate_swing` (``"peak_rope_deg"`` and ``"com_deg"``,
        one value per start).
    """
    controller = PumpingController.for_env(make_swing())
    episodes, seed = len(seeds), seeds[0]
    return {
        "DQN": evaluate_swing(agent, episodes, seed),
        "controller": evaluate_swing(controller, episodes, seed),
    }


def checkpoint_numbers(scores, seeds=HELD_OUT_SEEDS):
    """The shipped network's glued scores on the held-out starts, beside the controller's.

    Args:
        scores: the result of :func:`held_out_scores`.
        seeds: the starts they were played from (for the page's text).

    Returns:
        dict: ``swing_ckpt_deg`` and ``swing_ckpt_com_deg`` (the network's mean peak rope angle
        and mean centre-of-mass amplitude), ``swing_ctrl_heldout_deg`` and
        ``swing_ctrl_heldout_com_deg`` (the controller's), ``swing_ckpt_com_pct`` (the network's
        centre-of-mass amplitude as a percentage of the controller's), and
        ``swing_heldout_n``, ``swing_heldout_first`` and ``swing_heldout_last`` (the starts).
    """
    dqn, ctrl = scores["DQN"], scores["controller"]
    return {
        "swing_ckpt_deg": float(np.mean(dqn["peak_rope_deg"])),
        "swing_ckpt_com_deg": float(np.mean(dqn["com_deg"])),
        "swing_ctrl_heldout_deg": float(np.mean(ctrl["peak_rope_deg"])),
        "swing_ctrl_heldout_com_deg": float(np.mean(ctrl["com_deg"])),
        "swing_ckpt_com_pct": float(100 * np.mean(dqn["com_deg"]) / np.mean(ctrl["com_deg"])),
        "swing_heldout_n": len(seeds),
        "swing_heldout_first": int(min(seeds)),
        "swing_heldout_last": int(max(seeds)),
    }


def demo_episodes(agent, seed=DEMO_SEED, frame_every=3):
    """One episode of ``agent`` (with frames) and one of the controller, from the same start.

    Args:
        agent: the DQN's policy (:func:`load_agent`).
        seed: the seed of both episodes.
        frame_every: keep one frame of the DQN's episode every this many steps.

    Returns:
        dict: ``"DQN"`` and ``"hand-written controller"``, two
        :class:`tutorial_lib.swing.SwingEpisode`.
    """
    render_env = make_swing(render_mode="rgb_array")
    dqn = run_swing_episode(render_env, agent, seed, record_frames=True, frame_every=frame_every)
    render_env.close()
    controller_env = make_swing()
    controller = run_swing_episode(controller_env, PumpingController.for_env(controller_env), seed)
    return {"DQN": dqn, "hand-written controller": controller}


def plot_demo_angles(episodes):
    """Plot the rope angle of the episodes of :func:`demo_episodes` against time.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3))
    plot_angles(episodes, ax=ax)
    return fig


def animation_frames(episode, max_frames=MAX_FRAMES):
    """At most ``max_frames`` of the episode's frames, evenly spaced (as ``frames_to_html`` keeps).

    Raises:
        ValueError: if the episode has no frames or ``max_frames`` is below 1.
    """
    frames = episode.frames
    if not frames:
        raise ValueError("episode has no frames: run it with record_frames=True")
    return list(even_frames(frames, max_frames))  # even_frames checks max_frames


# ---------------------------------------------------- what the DQN does
def natural_frequency():
    """The default swing's natural angular frequency, in rad/s."""
    return make_swing().unwrapped.natural_frequency_rad_s


def _phase_bin(episode, omega_rad_s):
    return np.digitize(swing_phase(episode, omega_rad_s), PHASE_BINS) - 1


def action_shares(episode, omega_rad_s=None):
    """The share of each action in each twelfth of the swing's cycle.

    Args:
        episode: a :class:`tutorial_lib.swing.SwingEpisode`.
        omega_rad_s: the natural angular frequency; ``None`` for the default swing's.

    Returns:
        numpy.ndarray: shape ``(5, 12)``; row ``a`` is the share of action
        ``a`` among the steps of each phase bin.
    """
    if omega_rad_s is None:
        omega_rad_s = natural_frequency()
    which = _phase_bin(episode, omega_rad_s)
    actions = episode.actions
    return np.array(
        [
            [np.mean(actions[which == b] == a) for b in range(12)]
            for a in range(len(ACTION_MEANINGS))
        ]
    )


def plot_action_shares(shares):
    """Stacked bars of :func:`action_shares`, one bar per phase bin.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 3))
    bottom = np.zeros(12)
    for a, name in enumerate(ACTION_MEANINGS):
        ax.bar(PHASE_BINS[:-1] + 15, shares[a], width=28, bottom=bottom, label=name)
        bottom += shares[a]
    ax.set_xticks(PHASE_BINS)
    ax.set_xlabel("swing phase (deg): 0 front apex, 180 back apex")
    ax.set_ylabel("share of steps")
    ax.legend(fontsize="small", bbox_to_anchor=(1.01, 1), loc="upper left")
    fig.tight_layout()
    return fig


def torso_switches(episode):
    """How many times the torso's target changed (torso actions that differ from the last one)."""
    torso = episode.actions[np.isin(episode.actions, [2, 3])]
    return int(np.sum(np.diff(torso) != 0))


def action_numbers(dqn_episode, controller_episode):
    """How often the DQN and the controller flip the torso, and how often the DQN does nothing.

    Returns:
        dict: ``swing_torso_switches``, ``swing_pump_switches`` and
        ``swing_nothing_pct`` (percentage of the DQN's steps with "do nothing").
    """
    return {
        "swing_torso_switches": torso_switches(dqn_episode),
        "swing_pump_switches": torso_switches(controller_episode),
        "swing_nothing_pct": float(100 * np.mean(dqn_episode.actions == 4)),
    }


def posture_by_phase(episode, omega_rad_s=None):
    """The mean torso and legs angles in each twelfth of the swing's cycle.

    Args:
        episode: a :class:`tutorial_lib.swing.SwingEpisode`.
        omega_rad_s: the natural angular frequency; ``None`` for the default swing's.

    Returns:
        dict: ``"torso"`` and ``"legs"``, each a list of 12 mean angles in degrees.
    """
    if omega_rad_s is None:
        omega_rad_s = natural_frequency()
    which = _phase_bin(episode, omega_rad_s)
    return {
        limb: [np.degrees(episode.observations[:-1, column][which == b].mean()) for b in range(12)]
        for limb, column in [("torso", 2), ("legs", 3)]
    }


def plot_posture_by_phase(postures):
    """Plot :func:`posture_by_phase` of several episodes, torso and legs side by side.

    Args:
        postures: a dict from a label to the result of :func:`posture_by_phase`.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3), sharex=True)
    titles = {"torso": "torso (+ leans back)", "legs": "legs (+ out)"}
    for label, posture in postures.items():
        for ax, limb in zip(axes, ["torso", "legs"], strict=True):
            ax.plot(PHASE_BINS[:-1] + 15, posture[limb], "o-", label=label)
            ax.set_title(titles[limb], fontsize="medium")
    for ax in axes:
        ax.set_xticks(PHASE_BINS[::2])
        ax.set_xlabel("swing phase (deg)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean angle (deg)")
    axes[0].legend(fontsize="small")
    fig.tight_layout()
    return fig


def posture_numbers(dqn_episode):
    """The DQN's mean torso angle while the swing moves forward and while it moves back.

    Returns:
        dict: ``swing_torso_forward`` and ``swing_torso_back``, in degrees (positive leans back).
    """
    forward = dqn_episode.observations[:-1, 1] > 0
    torso = np.degrees(dqn_episode.observations[:-1, 2])
    return {
        "swing_torso_forward": float(torso[forward].mean()),
        "swing_torso_back": float(torso[~forward].mean()),
    }


# ------------------------------------------------------- against the guide
#: The marks every seed is held to, by both measures (the page gives the reason for each):
#: the guide's reported 20 degrees, 45 degrees (as high as the hand-written controller swings
#: the rope), and 90% of the controller's own score on the same starts.
MARKS_DEG = (20.0, 45.0)
MARK_CONTROLLER_SHARE = 0.9


def plot_comparison(runs, scores):
    """Grouped bars, both measures: the guide's results, the DQN and the controller.

    ``runs`` (:func:`load_runs`) gives every seed's held-out scores, ``scores``
    (:func:`held_out_scores`) the shipped network's and the controller's. Returns the figure.
    """
    import matplotlib.pyplot as plt

    labels = [
        "guide's DQN\n(2020)",
        "neuroevolution\n(2020)",
        "this DQN\n(mean of seeds)",
        "this DQN\n(shipped)",
        "hand-written\ncontroller",
    ]
    rope = [20, 26, runs["heldout_rope_deg"].mean(axis=1).mean()]
    com = [np.nan, np.nan, runs["heldout_com_deg"].mean(axis=1).mean()]
    for name in ("DQN", "controller"):
        rope.append(np.mean(scores[name]["peak_rope_deg"]))
        com.append(np.mean(scores[name]["com_deg"]))
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.bar(x - 0.2, rope, width=0.4, color="tab:blue", label="peak rope angle")
    ax.bar(x + 0.2, com, width=0.4, color="tab:orange", label="centre-of-mass amplitude")
    for i, (r, c) in enumerate(zip(rope, com, strict=True)):
        ax.text(i - 0.2, r + 0.5, f"{r:.0f}", ha="center", fontsize="small")
        if np.isnan(c):
            ax.text(i + 0.2, 0.5, "not\nreported", ha="center", fontsize="x-small")
        else:
            ax.text(i + 0.2, c + 0.5, f"{c:.0f}", ha="center", fontsize="small")
    ax.set_xticks(x, labels)
    ax.set_ylabel("degrees (held-out starts)")
    ax.legend(fontsize="small", loc="upper left")
    fig.tight_layout()
    return fig


def verdict_numbers(runs):
    """``swing_verdict`` (Markdown): how many seeds of ``runs`` (:func:`load_runs`) reach
    each mark, :data:`MARKS_DEG` and :data:`MARK_CONTROLLER_SHARE` of the controller's mean on
    the same held-out starts, by each measure."""
    n = len(runs["seeds"])
    counts = {}
    for measure, key in [("rope", "heldout_rope_deg"), ("com", "heldout_com_deg")]:
        per_seed = runs[key].mean(axis=1)
        controller = runs[f"controller_{key}"].mean()
        marks = [*MARKS_DEG, MARK_CONTROLLER_SHARE * controller]
        counts[measure] = [int(np.sum(per_seed >= mark)) for mark in marks]
    share = f"{100 * MARK_CONTROLLER_SHARE:.0f}%"
    (r20, r45, rc), (c20, c45, cc) = counts["rope"], counts["com"]

    def reach(k):
        return f"{k} reaches" if k == 1 else f"{k} reach"

    verdict = (
        f"by the peak rope angle, {r20} of {n} seeds reach {MARKS_DEG[0]:.0f} degrees on "
        f"average over the held-out starts, {reach(r45)} {MARKS_DEG[1]:.0f} and {reach(rc)} "
        f"{share} of the controller; by the centre-of-mass amplitude, {c20}, {c45} and {cc}."
    )
    return {"swing_verdict": verdict}
