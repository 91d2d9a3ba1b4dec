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

import json
from pathlib import Path

import numpy as np

from tutorial_lib.experiments import CHECKPOINT_DIR
from tutorial_lib.gym_setup import even_frames
from tutorial_lib.swing import (
    ACTION_MEANINGS,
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

#: The starts on which ``benchmarks/bench_swing.py`` scored every seed's final network
#: (and chose the one it ships), and on which the page runs the controller's studies.
EVAL_SEEDS = range(1000, 1005)

#: Held-out starts: the shipped network is reported on these, which no choice used
#: (not training, whose episodes are seeded from the run's seed, nor the choice of the
#: network, made on :data:`EVAL_SEEDS`).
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
        dict: the file's arrays by key (``"seeds"``, ``"max_angles_deg"``
        with one row of training-episode angles per seed, ``"greedy_deg"``
        with one row of evaluation angles per seed, ``"controller_deg"``, ...),
        except ``"info"``, which is decoded from JSON into a dict.

    Raises:
        FileNotFoundError: if the files are missing (see :func:`checkpoint_files`).
    """
    runs_path, _ = checkpoint_files(checkpoint_dir)
    with np.load(runs_path) as data:
        runs = {key: data[key] for key in data.files}
    runs["info"] = json.loads(str(runs["info"]))
    return runs


def load_agent(checkpoint_dir=None):
    """The shipped network (``swing_dqn.pt``) as a greedy policy.

    It is :func:`tutorial_lib.dqn.load_checkpoint` followed by
    :func:`tutorial_lib.dqn.greedy_policy`.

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

    The guide's 20 degrees and the mean of the runs file's controller
    evaluation are drawn as horizontal lines.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    controller = runs["controller_deg"].mean()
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


def seed_numbers(runs):
    """The numbers the page quotes from the greedy evaluation of every seed.

    Args:
        runs: the result of :func:`load_runs`.

    Returns:
        dict: ``swing_dqn_seeds``, ``swing_dqn_best``, ``swing_dqn_worst``,
        ``swing_dqn_mean`` (of the per-seed means), ``swing_dqn_over20`` (seeds
        whose mean reaches 20 degrees), ``swing_failed_starts`` (evaluation
        episodes under 10 degrees), ``swing_eval_episodes``, ``swing_dqn_ratio`` (the
        mean of all seeds as a percentage of the file's controller, not the best
        seed's) and ``swing_dqn_per_seed`` (every seed's mean, as text).
    """
    greedy = runs["greedy_deg"]
    per_seed = greedy.mean(axis=1)
    means = [f"{m:.1f}" for m in per_seed]
    per_seed_text = means[0] if len(means) == 1 else ", ".join(means[:-1]) + " and " + means[-1]
    return {
        "swing_dqn_seeds": len(runs["seeds"]),
        "swing_dqn_best": float(per_seed.max()),
        "swing_dqn_worst": float(per_seed.min()),
        "swing_dqn_mean": float(per_seed.mean()),
        "swing_dqn_over20": int(np.sum(per_seed >= 20)),
        "swing_failed_starts": int(np.sum(greedy < 10)),
        "swing_eval_episodes": int(greedy.size),
        "swing_dqn_ratio": float(100 * per_seed.mean() / runs["controller_deg"].mean()),
        "swing_dqn_per_seed": per_seed_text,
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
def plot_comparison(runs, dqn_deg, controller_deg):
    """Bars: the guide's results, the DQN (mean of seeds, shipped) and the controller.

    Args:
        runs: the result of :func:`load_runs` (for the mean of the seeds).
        dqn_deg: the shipped network's largest angles on the held-out starts.
        controller_deg: the controller's largest angles on the same starts.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    labels = [
        "guide's DQN\n(2020)",
        "neuroevolution\n(2020)",
        "this DQN\n(mean of seeds)",
        "this DQN\n(shipped,\nheld-out starts)",
        "hand-written\ncontroller",
    ]
    per_seed = runs["greedy_deg"].mean(axis=1)
    values = [20, 26, per_seed.mean(), np.mean(dqn_deg), np.mean(controller_deg)]
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.bar(labels, values, color=["0.6", "0.6", "tab:blue", "tab:blue", "tab:green"])
    ax.set_ylabel("largest angle (deg)")
    for i, v in enumerate(values):
        ax.text(i, v + 0.5, f"{v:.0f}", ha="center")
    return fig


def verdict_numbers(runs, controller_deg):
    """``swing_verdict``: how many seeds reach 20 degrees, 45 degrees and 90% of the controller.

    Args:
        runs: the result of :func:`load_runs`.
        controller_deg: the controller's largest angles on the evaluation starts.

    Returns:
        dict: ``swing_verdict``, a Markdown string (the page glues it as Markdown).
    """
    per_seed = runs["greedy_deg"].mean(axis=1)
    n_20 = int(np.sum(per_seed >= 20))
    n_45 = int(np.sum(per_seed >= 45))
    n_90 = int(np.sum(per_seed >= 0.9 * np.mean(controller_deg)))

    def reach(n):
        return "reaches" if n == 1 else "reach"

    verdict = (
        f"{n_20} of {len(per_seed)} seeds {reach(n_20)} 20 degrees on average over five "
        f"starts, {n_45} {reach(n_45)} 45, and {n_90} {reach(n_90)} 90% of the controller."
    )
    return {"swing_verdict": verdict}
