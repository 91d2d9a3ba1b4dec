"""Check functions for the swing lab (``notebooks/07_swing_lab.ipynb``, the chapter "The pymunk swing").

Exercise 1 asks for a pumping controller that beats a given amplitude;
exercise 2 for a reward that makes pumping, not jiggling, the behaviour an
agent should prefer. :class:`ControllerExplorer` is the lab's widget.
"""

import numpy as np

from tutorial_lib.exercises import ExerciseFailed, LabWidget, exercise, figure_image, passed
from tutorial_lib.swing import (
    ACTION_MEANINGS,
    SWING,
    Jiggler,
    PumpingController,
    discounted_return,
    make_swing,
    plot_angles,
    run_swing_episode,
)

CHECK_SEEDS = (11, 12, 13)


@exercise("my_controller")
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


@exercise("my_reward")
def score_reward(reward_fn, gamma=SWING.gamma, seed=0):
    """What a discounted agent starting at rest would expect from each behaviour under a reward.

    Args:
        reward_fn: a function ``reward_fn(obs, action, next_obs)`` returning a
            float (observations as in ``SwingEnv``); if it has a ``reset``
            method it is called before each episode.
        gamma: the discount factor of the agent (default: the swing DQN's, 0.98).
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


@exercise("my_reward")
def check_reward_design(reward_fn, gamma=SWING.gamma):
    """Check that under ``reward_fn`` pumping beats every exploit, for a discounted agent at rest.

    Args:
        reward_fn: a function ``reward_fn(obs, action, next_obs)`` returning a float.
        gamma: the discount factor of the agent (default: the swing DQN's, 0.98).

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


class ControllerExplorer(LabWidget):
    """A widget: set the pumping controller's phase and amplitude, run 60 s, see the swing.

    The controls are attributes, so code (and tests) can drive the widget:
    set ``explorer.phase.value`` and ``explorer.amplitude.value`` and call
    :meth:`run` (the button does the same). ``episode`` is the last
    :class:`SwingEpisode` and ``label.value`` the text shown.

    Args:
        seed: the seed of the episodes.
        phase_deg: the starting value of the phase slider (see :class:`PumpingController`).
        pump_range: the starting value of the amplitude slider (the env's ``pump_range``).
        animate: also show an animation of each run (slower).
    """

    def __init__(self, seed=0, phase_deg=25.0, pump_range=1.0, animate=False):
        import ipywidgets as widgets

        self.seed = seed
        self.phase = widgets.FloatSlider(
            value=phase_deg, min=-180, max=180, step=5, description="phase (deg)"
        )
        self.amplitude = widgets.FloatSlider(
            value=pump_range, min=0.1, max=1.0, step=0.05, description="amplitude"
        )
        self.animate = widgets.Checkbox(value=animate, description="animation")
        self.run_button = widgets.Button(description="Run 60 s")
        self.label = widgets.HTML()
        self.output = widgets.Output()
        self.run_button.on_click(lambda _: self.run())
        self.widget = widgets.VBox(
            [
                widgets.HBox([self.phase, self.amplitude]),
                widgets.HBox([self.animate, self.run_button]),
                self.label,
                self.output,
            ]
        )
        self.episode = None
        self.run()

    def run(self):
        """Run a 60 s episode with the current settings and show it.

        Returns:
            The :class:`SwingEpisode`.
        """
        from IPython.display import clear_output, display
        from matplotlib.figure import Figure

        from tutorial_lib.gym_setup import frames_to_html

        animate = bool(self.animate.value)
        env = make_swing(
            render_mode="rgb_array" if animate else None, pump_range=self.amplitude.value
        )
        controller = PumpingController.for_env(env, phase_deg=self.phase.value)
        self.episode = run_swing_episode(
            env, controller, seed=self.seed, record_frames=animate, frame_every=3
        )
        env.close()
        self.label.value = (
            f"<b>largest angle {self.episode.max_amplitude_deg:.1f} deg</b> "
            f"(phase {self.phase.value:.0f} deg, amplitude {self.amplitude.value:.2f})"
        )
        with self.output:
            clear_output(wait=True)
            fig = Figure(figsize=(8, 2.5))
            plot_angles({"pumping controller": self.episode}, ax=fig.add_subplot())
            display(figure_image(fig))
            if animate:
                display(frames_to_html(self.episode.frames, fps=10))
        return self.episode
