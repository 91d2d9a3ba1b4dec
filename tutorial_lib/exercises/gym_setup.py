"""The lab of "Gymnasium setup" (``notebooks/01_gym_setup_lab.ipynb``): its checks and its episode player."""

import numpy as np

from tutorial_lib.exercises import ExerciseFailed, LabWidget, exercise, passed
from tutorial_lib.gym_setup import (
    evaluate_policy,
    heuristic_policy,
    lookahead_policy,
    make_cartpole,
    run_episode,
    termination_limits,
)

# A policy that balances for the whole 500 steps (it uses the angular velocity
# too), used to check that a loop stops on truncation.
_BALANCER = lookahead_policy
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


class EpisodePlayer(LabWidget):
    """A notebook widget: choose a policy and a seed, then step through the episode's frames.

    Build it with a dict of named policies; display it as the last expression
    of a cell. Its controls are attributes, so code (and tests) can drive it:
    set ``policy_dropdown.value`` or ``seed_box.value`` to replay, and
    ``frame_slider.value`` to show one frame.

    Args:
        policies: a dict from a name to a policy (a function obs -> action).
        version: the CartPole version, ``"v0"`` or ``"v1"``.
        seed: the episode seed shown first.
        max_steps: cut long episodes to this many steps so replays stay quick.

    Attributes:
        policy_dropdown: ``ipywidgets.Dropdown`` of the policy names.
        seed_box: ``ipywidgets.IntText`` with the episode seed.
        play: ``ipywidgets.Play`` that advances ``frame_slider``.
        frame_slider: ``ipywidgets.IntSlider`` over the frame numbers.
        image: ``ipywidgets.Image`` showing the current frame (PNG bytes).
        info: ``ipywidgets.HTML`` with the episode's return, length and end reason.
        result: the :class:`EpisodeResult` of the episode on show.
    """

    def __init__(self, policies, version="v1", seed=0, max_steps=300):
        import ipywidgets as widgets

        if not policies:
            raise ValueError("policies must be a non-empty dict of name -> policy")
        self.policies = dict(policies)
        self.env = make_cartpole(version, render_mode="rgb_array")
        self.max_steps = max_steps
        self.policy_dropdown = widgets.Dropdown(options=list(self.policies), description="policy")
        self.seed_box = widgets.IntText(value=seed, description="seed")
        self.play = widgets.Play(min=0, max=1, step=1, interval=33, description="play")
        self.frame_slider = widgets.IntSlider(min=0, max=1, description="frame")
        widgets.jslink((self.play, "value"), (self.frame_slider, "value"))
        self.image = widgets.Image(format="png")
        self.info = widgets.HTML()
        self.policy_dropdown.observe(lambda change: self.replay(), names="value")
        self.seed_box.observe(lambda change: self.replay(), names="value")
        self.frame_slider.observe(lambda change: self.show_frame(change["new"]), names="value")
        self.widget = widgets.VBox(
            [
                widgets.HBox([self.policy_dropdown, self.seed_box]),
                widgets.HBox([self.play, self.frame_slider]),
                self.image,
                self.info,
            ]
        )
        self.replay()

    def replay(self):
        """Run the chosen policy from the chosen seed and show its first frame."""
        policy = self.policies[self.policy_dropdown.value]
        self.result = run_episode(
            self.env, policy, seed=self.seed_box.value, record_frames=True, max_steps=self.max_steps
        )
        last = len(self.result.frames) - 1
        self.frame_slider.max = self.play.max = last
        reason = (
            "terminated (pole fell or cart left the track)"
            if self.result.terminated
            else "truncated (time limit)"
            if self.result.truncated
            else f"cut at {self.max_steps} steps for the replay"
        )
        self.info.value = (
            f"<b>{self.policy_dropdown.value}</b>, seed {self.seed_box.value}: "
            f"return {self.result.total_reward:.0f} over {self.result.length} steps, {reason}"
        )
        if self.frame_slider.value == 0:
            self.show_frame(0)
        else:
            self.frame_slider.value = 0

    def show_frame(self, index):
        """Show frame ``index`` of the current episode."""
        import io

        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(self.result.frames[index]).save(buffer, format="PNG")
        self.image.value = buffer.getvalue()
