"""DQN on a new environment: the section "Moving DQN to a new environment" of "Making DQN reliable".

The worked example is Acrobot-v1, trained with its preset :data:`~tutorial_lib.dqn.ACROBOT`
(:data:`~tutorial_lib.dqn.GENERAL`, CartPole's recipe exploring longer, with more and smaller
updates). :func:`load_transfer` reads what ``benchmarks/bench_transfer.py --save`` measured
(ten held-out seeds on each environment: our DQN with each environment's preset, with
``GENERAL`` on Acrobot too, and Stable-Baselines3's; too long to train at build);
:func:`sample_run` trains one more seed when the page is built, on the default protocol a
student gets with no ``run``.
"""

from __future__ import annotations

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib import dqn_presets
from tutorial_lib._stats import running_mean, spaced
from tutorial_lib.dqn import (
    DEFAULT_RUN,
    DQNConfig,
    evaluate,
    preset_for,
    train_dqn,
)
from tutorial_lib.experiments import CHECKPOINT_DIR, Item
from tutorial_lib.experiments.runs import greedy_episode, load_shipped
from tutorial_lib.gym_setup import evaluate_policy, even_frames, random_policy

__all__ = [
    "ANIMATION_FPS",
    "ANIMATION_FRAMES",
    "EXAMPLE_ENV",
    "SAMPLE_SEED",
    "TRANSFER_FILE",
    "env_facts",
    "facts_numbers",
    "items",
    "PRESET_NAMES",
    "agent_name",
    "load_transfer",
    "plot_transfer_curves",
    "preset_name",
    "recipe_name",
    "sample_budget",
    "sample_run",
    "sample_numbers",
    "transfer_lines",
    "transfer_numbers",
]

#: ``benchmarks/bench_transfer.py --save`` writes this file.
TRANSFER_FILE = CHECKPOINT_DIR / "transfer_runs.npz"

#: The environment of the worked example.
EXAMPLE_ENV = "Acrobot-v1"

#: The seed of the run trained at build: neither the preset's choice (seed 0) nor the
#: benchmark (seeds 500-509) used it.
SAMPLE_SEED = 42

#: Reset seeds of the sample run's evaluation, far from every check's (10 000 + episode).
SAMPLE_EVAL_SEED = 4_000_000

#: The greedy agent's animation: frames per second, and at most this many frames.
ANIMATION_FPS, ANIMATION_FRAMES = 50, 250

#: The presets by the names the lines and plots print: every recipe of
#: :mod:`tutorial_lib.dqn_presets`.
PRESET_NAMES = {
    name: getattr(dqn_presets, name)
    for name in dqn_presets.__all__
    if isinstance(getattr(dqn_presets, name), DQNConfig)
}


def preset_name(env_id):
    """The name of ``preset_for(env_id)``, a key of :data:`PRESET_NAMES` (``"ACROBOT"``...)."""
    return next(name for name, config in PRESET_NAMES.items() if config == preset_for(env_id))


def recipe_name(env_id, agent):
    """The preset one of our agents of ``bench_transfer.py`` trained on ``env_id``: the
    environment's own (``"ours"``) or ``"GENERAL"`` (``"general"``)."""
    return preset_name(env_id) if agent == "ours" else "GENERAL"


def agent_name(env_id, agent):
    """How the lines name an agent of ``bench_transfer.py`` on ``env_id``."""
    if agent == "sb3":
        return "Stable-Baselines3 (rl-zoo settings)"
    return f"our DQN ({recipe_name(env_id, agent)})"


def env_facts(env_id=EXAMPLE_ENV, episodes=20, seed=0):
    """What the checklist asks of an environment, read off it: observation bounds, episode
    length, the solved threshold, and a random policy's mean return over ``episodes``."""
    env = gym.make(env_id)
    try:
        space = env.observation_space
        random_returns = evaluate_policy(random_policy(env.action_space, seed), env, episodes, seed)
        return {
            "obs_high": np.asarray(space.high, dtype=float),
            "n_actions": int(env.action_space.n),
            "max_episode_steps": int(env.spec.max_episode_steps),
            "threshold": float(env.spec.reward_threshold),
            "random_mean": float(np.mean(random_returns)),
        }
    finally:
        env.close()


def facts_numbers(facts):
    """``reliable_acrobot_*``: the checklist's numbers of :func:`env_facts`."""
    return {
        "reliable_acrobot_max_speed_1": float(facts["obs_high"][4]),
        "reliable_acrobot_max_speed_2": float(facts["obs_high"][5]),
        "reliable_acrobot_actions": facts["n_actions"],
        "reliable_acrobot_steps": facts["max_episode_steps"],
        "reliable_acrobot_threshold": facts["threshold"],
        "reliable_acrobot_random_mean": facts["random_mean"],
    }


def load_transfer(path=TRANSFER_FILE):
    """The shipped results of ``bench_transfer.py``: ``{env_id: {agent: {...}}}`` with, per agent
    (``"ours"``, ``"sb3"``), arrays ``solved``, ``steps`` (-1: never), ``seconds``, ``rescored``,
    and for ours the training ``returns`` and ``lengths`` of each seed; plus ``"seeds"``."""
    with load_shipped(path, "bench_transfer.py") as data:
        arrays = {key: data[key] for key in data.files}
    out = {"seeds": arrays.pop("seeds")}
    for key, value in arrays.items():
        env_id, agent, name, *index = key.split("/")
        entry = out.setdefault(env_id, {}).setdefault(agent, {})
        if index:
            entry.setdefault(name, {})[int(index[0])] = value
        else:
            entry[name] = value
    return out


def _summary(entry):
    solved = entry["solved"].astype(bool)
    if not solved.any():
        return int(solved.sum()), float("nan"), float("nan"), float("nan")
    return (
        int(solved.sum()),
        float(np.median(entry["steps"][solved])),
        float(np.median(entry["seconds"][solved])),
        float(np.median(entry["rescored"][solved])),
    )


def transfer_lines(data):
    """One line per environment and agent: seeds solved, median steps and seconds to solved."""
    lines, n = [], len(data["seeds"])
    for env_id in (k for k in data if k != "seeds"):
        for agent in ("general", "ours", "sb3"):
            if agent not in data[env_id]:
                continue
            solved, steps, seconds, rescored = _summary(data[env_id][agent])
            lines.append(
                f"{env_id:15s} {agent_name(env_id, agent):37s} solved {solved:2d}/{n}; "
                f"median {steps:7.0f} steps, {seconds:5.1f} s; "
                f"solved networks re-scored: median {rescored:6.1f}"
            )
    return lines


def transfer_numbers(data):
    """The glued numbers: ``reliable_transfer_<env>_<agent>_{solved,steps,seconds}``."""
    numbers = {"reliable_transfer_seeds": len(data["seeds"])}
    for env_id in (k for k in data if k != "seeds"):
        short = env_id.split("-")[0].lower()
        for agent in data[env_id]:
            solved, steps, seconds, _ = _summary(data[env_id][agent])
            numbers[f"reliable_transfer_{short}_{agent}_solved"] = solved
            numbers[f"reliable_transfer_{short}_{agent}_steps"] = steps
            numbers[f"reliable_transfer_{short}_{agent}_seconds"] = seconds
    return numbers


def plot_transfer_curves(data, env_id=EXAMPLE_ENV, window=20):
    """Each held-out seed's learning curve on ``env_id``, one panel per recipe of ours that
    ran there (``GENERAL`` first, then the environment's preset): the mean of the last
    ``window`` training returns against environment steps, the threshold dashed; a run ends
    where its greedy check passed (dotted: it never did, and ran to the budget)."""
    agents = [agent for agent in ("general", "ours") if agent in data[env_id]]
    fig, axes = plt.subplots(1, len(agents), figsize=(4.2 * len(agents) + 1, 3.8), sharey=True)
    axes = np.atleast_1d(axes)
    threshold = gym.spec(env_id).reward_threshold
    for ax, agent in zip(axes, agents, strict=True):
        runs = data[env_id][agent]
        for i, seed in enumerate(data["seeds"]):
            steps = np.cumsum(runs["lengths"][i])
            style = "-" if runs["solved"][i] else ":"
            ax.plot(steps, running_mean(runs["returns"][i], window), style, lw=1.2,
                    label=f"seed {seed}")  # fmt: skip
        ax.axhline(threshold, color="k", ls="--", lw=1, label="threshold")
        ax.set_xlabel("environment steps")
        solved = f"{int(runs['solved'].sum())}/{len(data['seeds'])} solved"
        ax.set_title(f"{recipe_name(env_id, agent)}: {solved}", fontsize=10)
    axes[0].set_ylabel(f"mean of the last {window} training returns")
    axes[-1].legend(fontsize=7, ncol=2, loc="lower right")
    fig.suptitle(f"DQN on {env_id}, {len(data['seeds'])} held-out seeds", fontsize=11)
    fig.tight_layout()
    return fig


def sample_run(seed=SAMPLE_SEED, budget=DEFAULT_RUN.max_steps, env_id=EXAMPLE_ENV):
    """``train_dqn(env_id, preset_for(env_id), seed)`` on the default protocol (a budget of
    ``budget`` steps, no early stop), and its final network's greedy returns on 100 fresh
    episodes."""
    run = DEFAULT_RUN.replace(max_steps=budget)
    result = train_dqn(env_id, preset_for(env_id), seed=seed, run=run, progress=False)
    return result, evaluate(result.network, env_id, 100, SAMPLE_EVAL_SEED)


def sample_numbers(result, returns, env_id=EXAMPLE_ENV):
    """``reliable_sample_*``: the build's run on ``env_id``, its wall time and its final
    network's scores (the fraction of them at ``env_id``'s threshold or above)."""
    return {
        "reliable_sample_seed": result.seed,
        "reliable_sample_steps": spaced(result.steps),  # "50 000"
        "reliable_sample_seconds": result.wall_time_s,
        "reliable_sample_mean": float(np.mean(returns)),
        "reliable_sample_solved_fraction": float(
            np.mean(returns >= gym.spec(env_id).reward_threshold)
        ),
    }


def sample_budget(quick=False):
    """The sample run's step budget: the default protocol's (50 000), 1 500 in a quick build."""
    return 1_500 if quick else DEFAULT_RUN.max_steps


def items(quick=False):
    """Yield the section's figures and numbers, in page order, as Item objects."""
    yield Item("transfer_facts", numbers=facts_numbers(env_facts()))
    shipped = load_transfer()  # see benchmarks/bench_transfer.py
    yield Item(
        "transfer_curves", figure=plot_transfer_curves(shipped), numbers=transfer_numbers(shipped)
    )
    sample, returns = sample_run(budget=sample_budget(quick))
    yield Item("transfer_sample", numbers=sample_numbers(sample, returns))
    episode = greedy_episode(sample.network, env_id=EXAMPLE_ENV)
    yield Item(
        "transfer_agent", frames=even_frames(episode.frames, ANIMATION_FRAMES), fps=ANIMATION_FPS
    )
