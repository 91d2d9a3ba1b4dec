"""Check functions for the Chapter 1 lab (``notebooks/01_gym_setup_lab.ipynb``)."""

import numpy as np

from tutorial_lib.exercises import ExerciseFailed, exercise, passed
from tutorial_lib.gym_setup import (
    evaluate_policy,
    heuristic_policy,
    make_cartpole,
    run_episode,
    termination_limits,
)

# A policy that balances for the whole 500 steps (it uses the angular velocity
# too), used to check that a loop stops on truncation.
_BALANCER = lambda obs: int(obs[2] + 0.5 * obs[3] > 0)  # noqa: E731
_ALWAYS_LEFT = lambda obs: 0  # noqa: E731


class _StepCap:
    """Wraps an env and refuses to go on far past its time limit (no endless loops)."""

    def __init__(self, env, cap):
        self._env, self._cap, self.steps = env, cap, 0

    def __getattr__(self, name):
        return getattr(self._env, name)

    def reset(self, **kwargs):
        self.steps = 0
        return self._env.reset(**kwargs)

    def step(self, action):
        self.steps += 1
        if self.steps > self._cap:
            raise ExerciseFailed(
                f"your loop took more than {self._cap} steps in one episode: it must stop "
                "when terminated OR truncated is True (CartPole-v1 truncates at 500 steps)"
            )
        return self._env.step(action)


@exercise("episode_length")
def check_episode_length(episode_length):
    """Exercise 1: ``episode_length(env, policy, seed)`` written with the Gymnasium 1.x loop.

    It must reset with ``env.reset(seed=seed)`` and count steps until
    ``terminated or truncated``. Checked against :func:`run_episode` on three
    policies (one falls at once, one falls soon, one survives to the time limit).
    """
    env = make_cartpole("v1")
    for name, policy in [
        ("always push left", _ALWAYS_LEFT),
        ("the heuristic", heuristic_policy),
        ("a balancing policy", _BALANCER),
    ]:
        for seed in (0, 7):
            expected = run_episode(env, policy, seed=seed).length
            try:
                got = episode_length(_StepCap(env, 600), policy, seed)
            except ExerciseFailed:
                raise
            except Exception as error:
                raise ExerciseFailed(
                    f"episode_length raised {type(error).__name__}: {error}. Remember that "
                    "reset returns (obs, info) and step returns five values: "
                    "(obs, reward, terminated, truncated, info)"
                ) from error
            if got != expected:
                hint = (
                    "did you stop only on terminated? the time limit sets truncated"
                    if got > expected
                    else "did you count the reset, or stop one step early?"
                )
                raise ExerciseFailed(
                    f"with {name} and seed {seed} the episode lasts {expected} steps, "
                    f"your function returned {got!r} ({hint})"
                )
    return passed("episode_length")


@exercise("termination_angle_deg")
def check_termination_angle(angle_deg):
    """Exercise 2: the pole angle (degrees) past which CartPole-v1 ends the episode."""
    expected = termination_limits(make_cartpole("v1"))["angle_deg"]
    try:
        value = float(angle_deg)
    except (TypeError, ValueError):
        raise ExerciseFailed(f"expected a number of degrees, got {angle_deg!r}") from None
    if np.isclose(value, np.radians(expected), atol=1e-3):
        raise ExerciseFailed(f"{value:.4f} is the angle in radians; convert it to degrees")
    if np.isclose(value, 15.0):
        raise ExerciseFailed("15 degrees is the guide's mistake: read it from the environment")
    if np.isclose(value, 2 * expected):
        raise ExerciseFailed(
            f"{value:g} degrees is the observation bound (twice the limit), not the termination angle"
        )
    if not np.isclose(value, expected, atol=1e-6):
        raise ExerciseFailed(f"expected {expected:g} degrees, got {value:g}")
    return passed("the termination angle")


@exercise("my_policy")
def check_policy(policy, episodes=100, seed=0):
    """Exercise 3: a policy of your own that beats the heuristic on CartPole-v1.

    The policy must return 0 or 1 for any observation, and its mean return over
    ``episodes`` seeded episodes must be higher than the heuristic's.
    """
    env = make_cartpole("v1")
    rng = np.random.default_rng(seed)
    for obs in rng.uniform(-1.0, 1.0, size=(20, 4)):
        action = policy(obs.astype(np.float32))
        if not env.action_space.contains(action):
            raise ExerciseFailed(
                f"for the observation {np.round(obs, 3).tolist()} your policy returned "
                f"{action!r}; it must return an int, 0 (left) or 1 (right)"
            )
    mine = evaluate_policy(policy, env, episodes, seed)
    theirs = evaluate_policy(heuristic_policy, env, episodes, seed)
    if mine.mean() <= theirs.mean():
        raise ExerciseFailed(
            f"your policy's mean return over {episodes} episodes is {mine.mean():.1f}; "
            f"the heuristic's is {theirs.mean():.1f}. Try using the angular velocity obs[3] too."
        )
    return passed(
        f"your policy (mean return {mine.mean():.1f} vs the heuristic's {theirs.mean():.1f})"
    )
