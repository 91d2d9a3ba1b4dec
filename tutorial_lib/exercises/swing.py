"""Check functions for the Chapter 5 lab (``notebooks/05_swing_lab.ipynb``): the swing.

Exercise 1 asks for a pumping controller that beats a given amplitude;
exercise 2 for a reward that makes pumping, not jiggling, the behaviour an
agent should prefer.
"""

import numpy as np

from tutorial_lib.exercises import ExerciseFailed, passed
from tutorial_lib.swing import (
    ACTION_MEANINGS,
    Jiggler,
    PumpingController,
    discounted_return,
    make_swing,
    run_swing_episode,
)

CHECK_SEEDS = (11, 12, 13)


def check_pumping_controller(policy, target_deg=25.0, seeds=CHECK_SEEDS):
    """Check that ``policy`` swings the robot to at least ``target_deg`` in 60 s on every seed.

    Args:
        policy: a function from an observation to an action in [0, 4]; if it
            has a ``reset`` method it is called at the start of each episode.
        target_deg: the largest angle to beat, in degrees.
        seeds: the episodes' seeds.

    Returns:
        A message saying the controller passed, with its amplitudes.

    Raises:
        ExerciseFailed: with the amplitudes reached and a hint.
    """
    env = make_swing()
    amplitudes, counts = [], np.zeros(len(ACTION_MEANINGS), dtype=int)
    for seed in seeds:
        try:
            episode = run_swing_episode(env, policy, seed=seed)
        except ValueError as error:
            raise ExerciseFailed(
                f"expected actions that are integers in [0, 4], but the env said: {error}"
            ) from None
        amplitudes.append(episode.max_amplitude_deg)
        counts += np.bincount(episode.actions, minlength=len(ACTION_MEANINGS))
    amplitudes = np.round(amplitudes, 1)
    if min(amplitudes) < target_deg:
        used = ", ".join(f"{name}: {n}" for name, n in zip(ACTION_MEANINGS, counts, strict=True))
        hint = (
            "it never moved the torso, the heavy part that does most of the pumping"
            if counts[2] + counts[3] == 0
            else "lean back and stretch the legs while the swing moves forward "
            "(obs[1] > 0), sit up and tuck them while it moves back"
        )
        raise ExerciseFailed(
            f"expected a largest angle of at least {target_deg} deg on every seed {list(seeds)}, "
            f"got {amplitudes.tolist()} deg. Actions used ({used}). Hint: {hint}."
        )
    return passed(f"your controller ({amplitudes.tolist()} deg)")


BEHAVIOURS = {
    "pumping": lambda: PumpingController(phase_deg=25.0, omega_rad_s=2.27),
    "jiggling the torso": lambda: Jiggler(every_steps=4, limb="torso"),
    "jiggling the legs": lambda: Jiggler(every_steps=1, limb="legs"),
    "sitting still": lambda: lambda obs: 4,
}
"""The behaviours a reward is judged on: the wanted one and the exploits."""


def score_reward(reward_fn, gamma=0.995, seed=0):
    """What a discounted agent starting at rest would expect from each behaviour under a reward.

    Args:
        reward_fn: a function ``reward_fn(obs, action, next_obs)`` returning a
            float (observations as in ``SwingEnv``); if it has a ``reset``
            method it is called before each episode.
        gamma: the discount factor of the agent.
        seed: the seed of the episodes.

    Returns:
        A dict from behaviour name to the discounted return of its 60 s episode.
    """
    env = make_swing()
    scores = {}
    for name, make_policy in BEHAVIOURS.items():
        policy = make_policy()
        for thing in (policy, reward_fn):
            if hasattr(thing, "reset"):
                thing.reset()
        obs, _ = env.reset(seed=seed)
        rewards, done = [], False
        while not done:
            action = policy(obs)
            next_obs, _, terminated, truncated, _ = env.step(action)
            rewards.append(float(reward_fn(obs, action, next_obs)))
            obs, done = next_obs, terminated or truncated
        scores[name] = discounted_return(rewards, gamma)
    return scores


def check_reward_design(reward_fn, gamma=0.995):
    """Check that under ``reward_fn`` pumping beats every exploit, for a discounted agent at rest.

    Args:
        reward_fn: a function ``reward_fn(obs, action, next_obs)`` returning a float.
        gamma: the discount factor of the agent.

    Returns:
        A message saying the reward passed, with the scores.

    Raises:
        ExerciseFailed: naming the behaviour the reward prefers and the scores.
    """
    scores = score_reward(reward_fn, gamma)
    if not all(np.isfinite(v) for v in scores.values()):
        raise ExerciseFailed(f"expected finite rewards, got discounted returns {scores}")
    best = max(scores, key=scores.get)
    table = ", ".join(f"{name} {value:.3g}" for name, value in scores.items())
    if best != "pumping":
        raise ExerciseFailed(
            f"expected pumping to score highest, got '{best}' ({table}). An agent trained "
            f"on this reward would learn {best}: pay for swing that lasts, not for each apex."
        )
    return passed(f"your reward ({table})")
