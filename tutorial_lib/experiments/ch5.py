"""The pymunk swing (Chapter 6; the module keeps the name ``ch5``): figures and numbers.

The page ``book/06_swing.md`` (Chapter 6) calls these functions and glues the numbers they
return; :func:`items` calls the same functions in page order for
``tutorial-lib figures --chapter 5``.

The DQN is not trained here (a run takes many minutes): the learning curves
and per-seed scores come from ``swing_dqn_runs.npz`` and the best seed's
network from ``swing_dqn.pt``, both in the shipped ``tutorial_lib/checkpoints/``
folder unless another folder is given. Everything else (the controller, the
phase sweep, the shipped network's episodes) is simulated afresh.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.gym_setup import even_frames
from tutorial_lib.swing import (  # the studies the page shows are the chapter's library code
    ACTION_MEANINGS,
    PumpingController,
    controller_study,
    evaluate_amplitude,
    exploit_table,
    greedy_policy,
    make_swing,
    plot_angles,
    robot_postures,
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

#: The controller phases of the sweep, in degrees.
PHASES_DEG = np.arange(-180, 181, 15)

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


# --------------------------------------------------------- the environment
def pendulum_numbers(env=None):
    """The swing seen as one rigid pendulum, robot frozen upright.

    Args:
        env: a swing (wrapped or not) just made or reset; ``None`` makes one.

    Returns:
        dict: ``ch5_mass`` (kg), ``ch5_period`` (small-angle period, s) and
        ``ch5_distance`` (pivot to centre of mass, m).
    """
    swing = (make_swing() if env is None else env).unwrapped
    _, mass, distance = swing.pendulum_constants()
    return {
        "ch5_mass": float(mass),
        "ch5_period": float(swing.compound_pendulum_period()),
        "ch5_distance": float(distance),
    }


def plot_robot(upright, leaning):
    """Show the two frames of :func:`robot_postures` side by side, cropped around the seat.

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3))
    for ax, frame in zip(axes, [upright, leaning], strict=True):
        ax.imshow(frame[130:260, 160:320])  # the part of the frame around the seat
        ax.set_axis_off()
    return fig


# ------------------------------------------------------------- the rewards
def format_exploit_table(table):
    """The table of :func:`exploit_table` as text: one behaviour a line, one reward a column."""
    rewards = list(dict.fromkeys(reward for reward, _ in table))
    names = list(dict.fromkeys(name for _, name in table))
    lines = [f"{'behaviour':20s} {'largest angle':>14s}" + "".join(f"{r:>16s}" for r in rewards)]
    for name in names:
        row = "".join(f"{table[r, name][0]:16.3g}" for r in rewards)
        lines.append(f"{name:20s} {table['apex', name][1]:12.1f} °" + row)
    return "\n".join(lines)


def exploit_numbers(table):
    """What the first reward pays for jiggling the torso and for pumping, and their ratio.

    Args:
        table: the result of :func:`exploit_table`.

    Returns:
        dict: ``ch5_exploit_jiggle``, ``ch5_exploit_pump``, ``ch5_exploit_ratio``.
    """
    jiggle = float(table["apex_theta2", "jiggling the torso"][0])
    pump = float(table["apex_theta2", "pumping"][0])
    return {
        "ch5_exploit_jiggle": jiggle,
        "ch5_exploit_pump": pump,
        "ch5_exploit_ratio": jiggle / pump,
    }


# ------------------------------------------------------------ the controller
def controller_numbers(study):
    """The numbers the page quotes from :func:`controller_study`.

    Returns:
        dict: ``ch5_controller_deg`` (mean), ``ch5_controller_min``,
        ``ch5_torso_only`` and ``ch5_legs_only`` (means), in degrees.
    """
    whole = study["whole body"]
    return {
        "ch5_controller_deg": float(whole.mean()),
        "ch5_controller_min": float(whole.min()),
        "ch5_torso_only": float(study["torso only"].mean()),
        "ch5_legs_only": float(study["legs only"].mean()),
    }


def phase_sweep(phases_deg=PHASES_DEG, seed=0):
    """The controller's largest angle in 60 s for each ``phase_deg``.

    Args:
        phases_deg: the phases to try, in degrees (each in [-180, 180]).
        seed: the seed of every episode.

    Returns:
        dict: ``"phase_deg"`` (the phases) and ``"largest_deg"`` (one angle per phase).
    """
    env = make_swing()
    phases_deg = np.asarray(phases_deg)
    largest = [
        evaluate_amplitude(PumpingController.for_env(env, phase_deg=p), [seed])[0]
        for p in phases_deg
    ]
    return {"phase_deg": phases_deg, "largest_deg": np.array(largest)}


def plot_phase_sweep(sweep):
    """Plot the largest angle against the controller's phase (:func:`phase_sweep`).

    Returns:
        matplotlib.figure.Figure: the figure.
    """
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(sweep["phase_deg"], sweep["largest_deg"], "o-")
    ax.set_xlabel("phase_deg (how early the controller switches)")
    ax.set_ylabel("largest angle in 60 s (deg)")
    ax.grid(alpha=0.3)
    return fig


def phase_numbers(sweep, period_s):
    """The best phase of the sweep, in degrees and in seconds ahead of the apex.

    Args:
        sweep: the result of :func:`phase_sweep`.
        period_s: the swing's period in seconds (``ch5_period``).

    Returns:
        dict: ``ch5_best_phase`` and ``ch5_best_phase_s``.
    """
    best = sweep["phase_deg"][int(np.argmax(sweep["largest_deg"]))]
    return {"ch5_best_phase": float(best), "ch5_best_phase_s": float(best / 360 * period_s)}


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
        dict: ``ch5_dqn_seeds``, ``ch5_dqn_best``, ``ch5_dqn_worst``,
        ``ch5_dqn_mean`` (of the per-seed means), ``ch5_dqn_over20`` (seeds
        whose mean reaches 20 degrees), ``ch5_failed_starts`` (evaluation
        episodes under 10 degrees), ``ch5_eval_episodes``, ``ch5_dqn_ratio`` (the
        mean of all seeds as a percentage of the file's controller, not the best
        seed's) and ``ch5_dqn_per_seed`` (every seed's mean, as text).
    """
    greedy = runs["greedy_deg"]
    per_seed = greedy.mean(axis=1)
    means = [f"{m:.1f}" for m in per_seed]
    per_seed_text = means[0] if len(means) == 1 else ", ".join(means[:-1]) + " and " + means[-1]
    return {
        "ch5_dqn_seeds": len(runs["seeds"]),
        "ch5_dqn_best": float(per_seed.max()),
        "ch5_dqn_worst": float(per_seed.min()),
        "ch5_dqn_mean": float(per_seed.mean()),
        "ch5_dqn_over20": int(np.sum(per_seed >= 20)),
        "ch5_failed_starts": int(np.sum(greedy < 10)),
        "ch5_eval_episodes": int(greedy.size),
        "ch5_dqn_ratio": float(100 * per_seed.mean() / runs["controller_deg"].mean()),
        "ch5_dqn_per_seed": per_seed_text,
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
    from tutorial_lib.swing import evaluate_swing

    controller = PumpingController.for_env(make_swing())
    return {"DQN": evaluate_swing(agent, seeds), "controller": evaluate_swing(controller, seeds)}


def checkpoint_numbers(scores, seeds=HELD_OUT_SEEDS):
    """The shipped network's glued scores on the held-out starts, beside the controller's.

    Args:
        scores: the result of :func:`held_out_scores`.
        seeds: the starts they were played from (for the page's text).

    Returns:
        dict: ``ch5_ckpt_deg`` and ``ch5_ckpt_com_deg`` (the network's mean peak rope angle
        and mean centre-of-mass amplitude), ``ch5_ctrl_heldout_deg`` and
        ``ch5_ctrl_heldout_com_deg`` (the controller's), ``ch5_ckpt_com_pct`` (the network's
        centre-of-mass amplitude as a percentage of the controller's), and
        ``ch5_heldout_n``, ``ch5_heldout_first`` and ``ch5_heldout_last`` (the starts).
    """
    dqn, ctrl = scores["DQN"], scores["controller"]
    return {
        "ch5_ckpt_deg": float(np.mean(dqn["peak_rope_deg"])),
        "ch5_ckpt_com_deg": float(np.mean(dqn["com_deg"])),
        "ch5_ctrl_heldout_deg": float(np.mean(ctrl["peak_rope_deg"])),
        "ch5_ctrl_heldout_com_deg": float(np.mean(ctrl["com_deg"])),
        "ch5_ckpt_com_pct": float(100 * np.mean(dqn["com_deg"]) / np.mean(ctrl["com_deg"])),
        "ch5_heldout_n": len(seeds),
        "ch5_heldout_first": int(min(seeds)),
        "ch5_heldout_last": int(max(seeds)),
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
        dict: ``ch5_torso_switches``, ``ch5_pump_switches`` and
        ``ch5_nothing_pct`` (percentage of the DQN's steps with "do nothing").
    """
    return {
        "ch5_torso_switches": torso_switches(dqn_episode),
        "ch5_pump_switches": torso_switches(controller_episode),
        "ch5_nothing_pct": float(100 * np.mean(dqn_episode.actions == 4)),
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
        dict: ``ch5_torso_forward`` and ``ch5_torso_back``, in degrees (positive leans back).
    """
    forward = dqn_episode.observations[:-1, 1] > 0
    torso = np.degrees(dqn_episode.observations[:-1, 2])
    return {
        "ch5_torso_forward": float(torso[forward].mean()),
        "ch5_torso_back": float(torso[~forward].mean()),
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
    """``ch5_verdict``: how many seeds reach 20 degrees, 45 degrees and 90% of the controller.

    Args:
        runs: the result of :func:`load_runs`.
        controller_deg: the controller's largest angles on the evaluation starts.

    Returns:
        dict: ``ch5_verdict``, a Markdown string (the page glues it as Markdown).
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
    return {"ch5_verdict": verdict}


# ----------------------------------------------------------------- speed
def measure_env_speed(steps=30_000, seed=0):
    """Time random-action steps of the bare :class:`tutorial_lib.swing.SwingEnv`.

    A timing: the wall-clock figure falls when other jobs share the machine.

    Args:
        steps: how many steps to time.
        seed: the seed of the reset and of the random actions.

    Returns:
        dict: ``ch5_steps_wall`` and ``ch5_steps_cpu``, steps per second of
        wall-clock and of CPU time.
    """
    from tutorial_lib.swing import SwingEnv

    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    env = SwingEnv()
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(0, 5, steps).tolist()
    wall, cpu = time.perf_counter(), time.process_time()
    for a in actions:
        env.step(a)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"ch5_steps_wall": float(steps / wall), "ch5_steps_cpu": float(steps / max(cpu, 1e-9))}


def reach_text(times_s, angle_deg):
    """A phrase on how long the runs took to first reach ``angle_deg`` (``None``: never)."""
    reached = [t for t in times_s if t is not None]
    if not reached:
        return f"no training episode reached {angle_deg} degrees in any run"
    return (
        f"a training episode first reached {angle_deg} degrees after a median of "
        f"{np.median(reached):.0f} s of training, in {len(reached)} of {len(times_s)} runs"
    )


def training_numbers(runs):
    """How long the shipped runs trained, from the runs file's ``info``.

    Returns:
        dict: ``ch5_train_s`` (median wall-clock seconds of a run) and
        ``ch5_reach`` (a Markdown sentence on the time to reach 20 and 45 degrees).
    """
    info = runs["info"]
    reach = f"{reach_text(info['time_to_20_s'], 20)}; {reach_text(info['time_to_45_s'], 45)}."
    return {"ch5_train_s": float(np.median(info["train_wall_s"])), "ch5_reach": reach}


# ------------------------------------------------------------------ items
def items(quick=False):
    """Yield the chapter's figures and numbers, in page order, as Item objects.

    The page has no quick mode; ``quick=True`` uses two evaluation starts
    instead of five, a coarser phase sweep, fewer animation frames and a
    shorter timing, to check the plumbing in a few seconds.
    """
    seeds = EVAL_SEEDS[:2] if quick else EVAL_SEEDS
    phases = PHASES_DEG[::3] if quick else PHASES_DEG

    pendulum = pendulum_numbers()
    yield Item("pendulum", numbers=pendulum)
    yield Item("robot", figure=plot_robot(*robot_postures()))
    yield Item("exploit", numbers=exploit_numbers(exploit_table()))

    study = controller_study(seeds)
    yield Item("controller", numbers=controller_numbers(study))
    sweep = phase_sweep(phases)
    yield Item(
        "phase_sweep",
        figure=plot_phase_sweep(sweep),
        numbers=phase_numbers(sweep, pendulum["ch5_period"]),
    )

    runs = load_runs()
    yield Item("dqn_curves", figure=plot_training_curves(runs), numbers=seed_numbers(runs))

    agent = load_agent()
    held_out = HELD_OUT_SEEDS[:3] if quick else HELD_OUT_SEEDS
    scores = held_out_scores(agent, held_out)
    dqn_deg = scores["DQN"]["peak_rope_deg"]
    episodes = demo_episodes(agent, frame_every=15 if quick else 3)
    yield Item(
        "shipped_angles",
        figure=plot_demo_angles(episodes),
        numbers=checkpoint_numbers(scores, held_out),
    )
    dqn_episode, controller_episode = episodes["DQN"], episodes["hand-written controller"]
    yield Item("shipped_swing", frames=animation_frames(dqn_episode), fps=ANIMATION_FPS)

    omega = natural_frequency()
    yield Item(
        "action_shares",
        figure=plot_action_shares(action_shares(dqn_episode, omega)),
        numbers=action_numbers(dqn_episode, controller_episode),
    )
    postures = {
        "DQN": posture_by_phase(dqn_episode, omega),
        "controller": posture_by_phase(controller_episode, omega),
    }
    yield Item(
        "posture_by_phase",
        figure=plot_posture_by_phase(postures),
        numbers=posture_numbers(dqn_episode),
    )

    controller_deg = study["whole body"]
    yield Item(
        "comparison",
        figure=plot_comparison(runs, dqn_deg, scores["controller"]["peak_rope_deg"]),
        numbers=verdict_numbers(runs, controller_deg),
    )
    speed = measure_env_speed(3_000 if quick else 30_000)  # quoted by the measuring appendix
    yield Item("speed", numbers={**training_numbers(runs), **speed})
