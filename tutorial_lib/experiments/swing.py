"""The pymunk swing, the page: its studies, figures and glued numbers.

The page ``book/07_swing.md`` calls these functions and glues the numbers they return
(prefix ``swing_``); :func:`items` calls the same functions in page order for
``tutorial-lib figures --chapter swing``. The studies of the first half
(:func:`robot_postures`, :func:`apex_turns`, :func:`exploit_table`,
:func:`controller_study`, :func:`phase_sweep`) run the library's controllers and episodes
(:mod:`tutorial_lib.swing_control`) over starts and settings; the second half, the
shipped DQN agent, is in :mod:`tutorial_lib.experiments.swing_dqn`, and the last section,
the recipe a search found, in :mod:`tutorial_lib.experiments.swing_tuned`; this module
re-exports both.

Every score the page reports is played on the held-out starts :data:`HELD_OUT_SEEDS`
(reset seeds 20 000 to 20 019), which no decision used; seed 0 serves the illustrations
(the exploit table, the phase sweep). Everything but the DQN's training (shipped) is
simulated afresh.
"""

from __future__ import annotations

import numpy as np

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError
from tutorial_lib.experiments import Item
from tutorial_lib.experiments.swing_dqn import (  # re-exported: the page's second half
    ANIMATION_FPS,
    DEMO_SEED,
    EVAL_SEEDS,
    HELD_OUT_SEEDS,
    MAX_FRAMES,
    NETWORK_FILE,
    PHASE_BINS,
    RUNS_FILE,
    action_numbers,
    action_shares,
    animation_frames,
    checkpoint_files,
    checkpoint_numbers,
    demo_episodes,
    held_out_scores,
    load_agent,
    load_runs,
    natural_frequency,
    plot_action_shares,
    plot_comparison,
    plot_demo_angles,
    plot_posture_by_phase,
    plot_training_curves,
    posture_by_phase,
    posture_numbers,
    seed_numbers,
    torso_switches,
    verdict_numbers,
)
from tutorial_lib.experiments.swing_tuned import (  # re-exported: the page's last section
    controller_early_numbers,
    load_tuned_agent,
    load_tuned_runs,
    plot_tuned_seeds,
    tuned_items,
    tuned_numbers,
    tuned_replay_numbers,
)
from tutorial_lib.swing import (
    CONTROL_HZ,
    Jiggler,
    PumpingController,
    discounted_return,
    evaluate_swing,
    make_swing,
    run_swing_episode,
)
from tutorial_lib.swing_physics import compound_pendulum_period, pendulum_constants

__all__ = [
    "ANIMATION_FPS",
    "DEMO_SEED",
    "EVAL_SEEDS",
    "HELD_OUT_SEEDS",
    "MAX_FRAMES",
    "NETWORK_FILE",
    "PHASES_DEG",
    "PHASE_BINS",
    "RUNS_FILE",
    "action_numbers",
    "action_shares",
    "animation_frames",
    "apex_numbers",
    "apex_turns",
    "checkpoint_files",
    "checkpoint_numbers",
    "controller_early_numbers",
    "controller_numbers",
    "controller_study",
    "demo_episodes",
    "exploit_numbers",
    "exploit_table",
    "format_exploit_table",
    "held_out_scores",
    "horizon_numbers",
    "items",
    "load_agent",
    "load_runs",
    "load_tuned_agent",
    "load_tuned_runs",
    "natural_frequency",
    "peak_angles",
    "pendulum_numbers",
    "phase_numbers",
    "phase_sweep",
    "plot_action_shares",
    "plot_comparison",
    "plot_demo_angles",
    "plot_phase_sweep",
    "plot_posture_by_phase",
    "plot_robot",
    "plot_training_curves",
    "plot_tuned_seeds",
    "posture_by_phase",
    "posture_numbers",
    "robot_postures",
    "seed_numbers",
    "torso_switches",
    "tuned_items",
    "tuned_numbers",
    "tuned_replay_numbers",
    "verdict_numbers",
]

#: The controller phases of the sweep, in degrees.
PHASES_DEG = np.arange(-180, 181, 15)


# ------------------------------------------------------ the chapter's studies
def peak_angles(policy, seeds):
    """The peak rope angle of one 60 s episode of ``policy`` per seed of ``seeds``.

    Args:
        policy: a function from an observation to an action (with an optional ``reset``).
        seeds: a ``range`` of consecutive seeds (the book's seeding rule plays
            ``evaluate_swing(policy, len(seeds), seeds.start)``).

    Returns:
        numpy.ndarray: one angle in degrees per seed.
    """
    if not isinstance(seeds, range) or seeds.step != 1 or not seeds:
        raise ArgumentError(f"seeds must be a non-empty range of consecutive seeds, got {seeds!r}")
    return evaluate_swing(policy, len(seeds), seeds.start)["peak_rope_deg"]


def robot_postures(seed=0):
    """Two rendered frames of the robot: at reset, and half a second after two limb moves.

    Args:
        seed: the seed of the reset.

    Returns:
        tuple: ``(upright, leaning)``, two ``(H, W, 3)`` uint8 frames.
    """
    env = make_swing(render_mode="rgb_array")
    env.reset(seed=seed)
    upright = env.render()
    for action in [0, 2] + [4] * 13:  # legs out, torso out, then 13 steps of nothing
        env.step(action)
    leaning = env.render()
    env.close()
    return upright, leaning


def exploit_table(seed=0, gamma=0.98):
    """What four behaviours earn under each of the three rewards, in one episode each.

    Args:
        seed: the seed of every episode.
        gamma: the discount of the returns (0.98 is the DQN's).

    Returns:
        dict: ``(reward, behaviour) -> (discounted return, largest angle in degrees)``,
        rewards and behaviours in the order of the printed table.
    """

    def sit_still(obs):
        return 4  # "do nothing", whatever the swing does

    behaviours = {
        "pumping": lambda env: PumpingController.for_env(env),
        "jiggling the torso": lambda env: Jiggler(every_steps=4, limb="torso"),
        "jiggling the legs": lambda env: Jiggler(every_steps=1, limb="legs"),
        "sitting still": lambda env: sit_still,
    }
    table = {}
    for reward in ["apex_theta2", "apex", "amplitude_gain"]:
        env = make_swing(reward=reward)
        for name, make_policy in behaviours.items():
            episode = run_swing_episode(env, make_policy(env), seed=seed)
            table[reward, name] = (
                discounted_return(episode.rewards, gamma),
                episode.max_amplitude_deg,
            )
    return table


def controller_study(seeds=HELD_OUT_SEEDS):
    """The pumping controller in 60 s, by both measures: whole body, torso only, legs only.

    Args:
        seeds: the seeds of the episodes, a ``range`` of consecutive seeds
            (:data:`HELD_OUT_SEEDS` by default).

    Returns:
        dict: ``"whole body"``, ``"torso only"`` and ``"legs only"``, each the dict of
        :func:`tutorial_lib.swing.evaluate_swing` (``"peak_rope_deg"`` and ``"com_deg"``,
        one value per seed).
    """
    if not isinstance(seeds, range) or seeds.step != 1 or not seeds:
        raise ArgumentError(f"seeds must be a non-empty range of consecutive seeds, got {seeds!r}")
    env = make_swing()
    controllers = {
        "whole body": PumpingController.for_env(env),
        "torso only": PumpingController.for_env(env, use_legs=False),
        "legs only": PumpingController.for_env(env, use_torso=False),
    }
    return {
        name: evaluate_swing(policy, len(seeds), seeds.start)
        for name, policy in controllers.items()
    }


def apex_turns(angle_deg=20.0, steps=15):
    """What one turn of the torso at an apex does to the swing's centre-of-mass amplitude.

    The swing starts at rest at ``-angle_deg`` (the back apex) or ``+angle_deg`` (the front
    apex), the robot upright; it leans back ("torso out"), sits up ("torso in") or does
    nothing, and ``steps`` steps later (half a second, the move done) the amplitude is read.

    Args:
        angle_deg: the apex's rope angle, in degrees (in (0, 90]).
        steps: the steps after the command.

    Returns:
        dict: ``(apex, move) -> gain of the centre-of-mass amplitude in degrees`` for apex in
        ``"back"``, ``"front"`` and move in ``"lean back"``, ``"sit up"``, each against doing
        nothing from the same start.
    """
    angle_deg = check_range("angle_deg", angle_deg, 0, 90, low_open=True)
    steps = check_positive_int("steps", steps)

    def amplitude_after(start_deg, action):
        env = make_swing()
        env.reset(options={"angle_deg": start_deg})
        env.step(action)
        for _ in range(steps - 1):
            env.step(4)
        return env.unwrapped.swing_amplitude_deg()

    gains = {}
    for apex, start in [("back", -angle_deg), ("front", angle_deg)]:
        still = amplitude_after(start, 4)
        for move, action in [("lean back", 2), ("sit up", 3)]:
            gains[apex, move] = amplitude_after(start, action) - still
    return gains


def apex_numbers(gains):
    """The four gains of :func:`apex_turns`, as ``swing_apex_<apex>_<move>`` (degrees)."""
    return {
        f"swing_apex_{apex}_{move.replace(' ', '_')}": float(gain)
        for (apex, move), gain in gains.items()
    }


# --------------------------------------------------------- the environment
def pendulum_numbers(env=None):
    """The swing seen as one rigid pendulum, robot frozen upright.

    Args:
        env: a swing (wrapped or not) just made or reset; ``None`` makes one.

    Returns:
        dict: ``swing_mass`` (kg), ``swing_period`` (small-angle period, s) and
        ``swing_distance`` (pivot to centre of mass, m).
    """
    swing = (make_swing() if env is None else env).unwrapped
    _, mass, distance = pendulum_constants(swing.bodies)
    return {
        "swing_mass": float(mass),
        "swing_period": float(compound_pendulum_period(swing.bodies, swing.gravity)),
        "swing_distance": float(distance),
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
        dict: ``swing_exploit_jiggle``, ``swing_exploit_pump``, ``swing_exploit_ratio``.
    """
    jiggle = float(table["apex_theta2", "jiggling the torso"][0])
    pump = float(table["apex_theta2", "pumping"][0])
    return {
        "swing_exploit_jiggle": jiggle,
        "swing_exploit_pump": pump,
        "swing_exploit_ratio": jiggle / pump,
    }


# ------------------------------------------------------------ the controller
def controller_numbers(study):
    """The numbers the page quotes from :func:`controller_study`.

    Returns:
        dict: ``swing_controller_deg`` (mean peak rope angle), ``swing_controller_com_deg``
        (mean centre-of-mass amplitude), ``swing_controller_min`` (the lowest peak rope
        angle), ``swing_torso_only`` and ``swing_legs_only`` (mean peak rope angles), in
        degrees, and ``swing_controller_n`` (the starts).
    """
    whole = study["whole body"]
    return {
        "swing_controller_deg": float(np.mean(whole["peak_rope_deg"])),
        "swing_controller_com_deg": float(np.mean(whole["com_deg"])),
        "swing_controller_min": float(np.min(whole["peak_rope_deg"])),
        "swing_torso_only": float(np.mean(study["torso only"]["peak_rope_deg"])),
        "swing_legs_only": float(np.mean(study["legs only"]["peak_rope_deg"])),
        "swing_controller_n": len(whole["peak_rope_deg"]),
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
        peak_angles(PumpingController.for_env(env, phase_deg=p), range(seed, seed + 1))[0]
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
        period_s: the swing's period in seconds (``swing_period``).

    Returns:
        dict: ``swing_best_phase`` and ``swing_best_phase_s``.
    """
    best = sweep["phase_deg"][int(np.argmax(sweep["largest_deg"]))]
    return {"swing_best_phase": float(best), "swing_best_phase_s": float(best / 360 * period_s)}


# ------------------------------------------------------------ the DQN's horizon
def horizon_numbers(gamma, period_s, control_hz=CONTROL_HZ):
    """How far ahead a discount looks: ``1 / (1 - gamma)`` steps, in seconds and in periods.

    Args:
        gamma: the discount, in [0, 1).
        period_s: the swing's period in seconds (``swing_period``).
        control_hz: actions per second.

    Returns:
        dict: ``swing_horizon_steps``, ``swing_horizon_s`` and ``swing_horizon_periods`` (the
        horizon as a fraction of the period).
    """
    gamma = check_range("gamma", gamma, 0, 1, high_open=True)
    steps = 1 / (1 - gamma)
    seconds = steps / control_hz
    return {
        "swing_horizon_steps": float(steps),
        "swing_horizon_s": float(seconds),
        "swing_horizon_periods": float(seconds / period_s),
    }


# ------------------------------------------------------------------ items
def items(quick=False):
    """Yield the chapter's figures and numbers, in page order, as Item objects.

    The page has no quick mode; ``quick=True`` plays the controller's study and the shipped
    network on three held-out starts instead of twenty, a coarser phase sweep and fewer
    animation frames, to check the plumbing in a few seconds.
    """
    from tutorial_lib.swing import SWING

    held_out = HELD_OUT_SEEDS[:3] if quick else HELD_OUT_SEEDS
    phases = PHASES_DEG[::3] if quick else PHASES_DEG

    pendulum = pendulum_numbers()
    yield Item("pendulum", numbers=pendulum)
    yield Item("robot", figure=plot_robot(*robot_postures()))
    yield Item("apex_turns", numbers=apex_numbers(apex_turns()))
    horizon = horizon_numbers(SWING.gamma, pendulum["swing_period"])
    yield Item("exploit", numbers={**exploit_numbers(exploit_table()), **horizon})

    study = controller_study(held_out)
    yield Item("controller", numbers=controller_numbers(study))
    sweep = phase_sweep(phases)
    yield Item(
        "phase_sweep",
        figure=plot_phase_sweep(sweep),
        numbers=phase_numbers(sweep, pendulum["swing_period"]),
    )

    runs = load_runs()
    yield Item("dqn_curves", figure=plot_training_curves(runs), numbers=seed_numbers(runs))

    agent = load_agent()
    scores = held_out_scores(agent, held_out)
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
    yield Item(
        "comparison",
        figure=plot_comparison(runs, scores),
        numbers=verdict_numbers(runs),
    )
    yield from tuned_items(runs, held_out)
