"""Controlling the swing by hand, and measuring an episode (the chapter "The pymunk swing").

A hand-written pumping controller (:class:`PumpingController`) and the exploit
of the original group's first reward (:class:`Jiggler`); one 60 s episode with
everything recorded (:func:`run_swing_episode`, a :class:`SwingEpisode`); how
high a policy swings over several episodes (:func:`evaluate_swing`); the phase
of the swing at each step (:func:`swing_phase`); the swing's actions and
observations as tables, and a plot of the rope angle (:func:`plot_angles`).

Units are SI throughout: metres, kilograms, seconds, radians (degrees only
where a name says ``_deg``).
"""

import math
from dataclasses import dataclass, field

import numpy as np

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.errors import ArgumentError
from tutorial_lib.gym_setup import check_policy_fits
from tutorial_lib.swing_env import (
    ACTION_MEANINGS,
    CONTROL_HZ,
    OBSERVATION_MEANINGS,
    SwingEnv,
    make_swing,
)

__all__ = [
    "COM_WINDOW_S",
    "Jiggler",
    "PumpingController",
    "SwingEpisode",
    "action_table",
    "check_swing",
    "discounted_return",
    "evaluate_swing",
    "observation_table",
    "plot_angles",
    "run_swing_episode",
    "swing_phase",
]


class PumpingController:
    """A hand-written pumping policy: lean back and stretch the legs while swinging forward.

    This is how a child pumps a seated swing. While the swing moves forward
    the robot leans back and stretches its legs ("out"); while it moves
    backward it sits up and tucks its legs ("in"). The whole body turns
    against the seat in time with the swing, and each turn nudges the swing's
    amplitude up.

    The switch is timed on the swing's angular velocity predicted
    ``phase_deg`` degrees of swing phase ahead (360 is one period), so that
    the slow limbs start moving a little before the apex. Moving a limb kicks
    the rope back, which can flip the sign of a small angular velocity, so the
    controller holds each posture at least ``min_hold_steps`` steps. Since an
    action moves one limb, it sends the legs command first and the torso
    command on the next step.

    Args:
        phase_deg: how far ahead, in degrees of swing phase, the switch is timed.
        omega_rad_s: the swing's natural angular frequency
            (``env.unwrapped.natural_frequency_rad_s``).
        min_hold_steps: the fewest steps between two switches.
        use_legs: move the legs.
        use_torso: move the torso.

    Call ``reset()`` at the start of each episode (``run_swing_episode`` does).
    """

    def __init__(
        self, phase_deg=25.0, omega_rad_s=2.2, min_hold_steps=20, use_legs=True, use_torso=True
    ):
        self.phase_deg = check_range("phase_deg", phase_deg, -180, 180)
        self.omega_rad_s = check_range("omega_rad_s", omega_rad_s, 0, math.inf, low_open=True)
        self.min_hold_steps = check_positive_int("min_hold_steps", min_hold_steps)
        if not (use_legs or use_torso):
            raise ArgumentError("use_legs and use_torso cannot both be False")
        self.use_legs, self.use_torso = bool(use_legs), bool(use_torso)
        phase = math.radians(self.phase_deg)
        self._cos, self._sin = math.cos(phase), math.sin(phase)
        self.reset()

    @classmethod
    def for_env(cls, env, **kwargs):
        """A controller tuned to ``env``'s natural frequency (other arguments as for the class)."""
        return cls(omega_rad_s=check_swing(env).natural_frequency_rad_s, **kwargs)

    def reset(self):
        """Forget the postures commanded in the previous episode."""
        self._out = None
        self._legs_out = None
        self._torso_out = None
        self._since_switch = 0

    def predicted_velocity(self, theta, theta_dot):
        """The rope's angular velocity ``phase_deg`` degrees of phase ahead (small-angle pendulum)."""
        return theta_dot * self._cos - self.omega_rad_s * theta * self._sin

    def __call__(self, obs):
        """The action for observation ``obs`` (an integer in [0, 4])."""
        out = self.predicted_velocity(float(obs[0]), float(obs[1])) > 0
        self._since_switch += 1
        if self._out is None or (out != self._out and self._since_switch >= self.min_hold_steps):
            self._out, self._since_switch = out, 0
        out = self._out
        if self.use_legs and self._legs_out is not out:
            self._legs_out = out
            return 0 if out else 1
        if self.use_torso and self._torso_out is not out:
            self._torso_out = out
            return 2 if out else 3
        return 4


class Jiggler:
    """The exploit of the original group's first reward: shake one limb fast, in and out.

    Every ``every_steps`` steps the limb flips between out and in, whatever
    the swing does. Each flip kicks the rope and makes a tiny apex; it never
    builds a swing.

    Args:
        every_steps: steps between flips.
        limb: ``"legs"`` or ``"torso"``.
    """

    def __init__(self, every_steps=4, limb="torso"):
        self.every_steps = check_positive_int("every_steps", every_steps)
        if limb not in ("legs", "torso"):
            raise ArgumentError(f"limb must be 'legs' or 'torso', got {limb!r}")
        self.limb = limb
        self.reset()

    def reset(self):
        """Start a new episode."""
        self._t = 0

    def __call__(self, obs):
        """The action for this step (the observation is ignored)."""
        self._t += 1
        if self._t % self.every_steps:
            return 4
        out = (self._t // self.every_steps) % 2 == 1
        return (0 if out else 1) if self.limb == "legs" else (2 if out else 3)


def discounted_return(rewards, gamma):
    """``sum_t gamma^t r_t``: what a discounted agent expects from the first step.

    Args:
        rewards: the rewards of an episode, in order.
        gamma: the discount factor in [0, 1].

    Returns:
        The discounted return (a float).
    """
    gamma = check_range("gamma", gamma, 0, 1)
    rewards = np.asarray(rewards, dtype=float)
    return float(np.sum(gamma ** np.arange(len(rewards)) * rewards))


#: Seconds at the end of an episode over which :attr:`SwingEpisode.com_amplitude_deg` averages.
COM_WINDOW_S = 10.0


@dataclass
class SwingEpisode:
    """What one swing episode produced.

    Attributes:
        angles_deg: the rope angle after reset and after every step, in degrees.
        actions: the action taken at every step.
        rewards: the reward of every step.
        frames: rendered frames if recorded (every ``frame_every``-th step), else empty.
        dt_s: simulated seconds per step.
        observations: the observation after reset and after every step, one row each.
        com_amplitudes_deg: the centre of mass's equivalent amplitude
            (:meth:`SwingEnv.swing_amplitude_deg`) after reset and after every step, or None.
    """

    angles_deg: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    frames: list = field(default_factory=list)
    dt_s: float = 1 / CONTROL_HZ
    observations: np.ndarray | None = None
    com_amplitudes_deg: np.ndarray | None = None

    @property
    def max_amplitude_deg(self):
        """The largest swing angle reached in the episode, in degrees (the peak rope angle)."""
        return float(np.max(np.abs(self.angles_deg)))

    @property
    def com_amplitude_deg(self):
        """The swing's energy as an angle: the centre of mass's amplitude over the last 10 s.

        The mean of ``com_amplitudes_deg`` over the episode's last :data:`COM_WINDOW_S`
        seconds (all of it if shorter). A limb's kick moves the rope but hardly the centre of
        mass, so, unlike :attr:`max_amplitude_deg`, kicks cannot inflate it.

        Raises:
            ValueError: if the episode did not record ``com_amplitudes_deg``.
        """
        if self.com_amplitudes_deg is None:
            raise ArgumentError("this episode has no com_amplitudes_deg (see run_swing_episode)")
        last = max(1, round(COM_WINDOW_S / self.dt_s))
        return float(np.mean(self.com_amplitudes_deg[-last:]))

    @property
    def total_reward(self):
        """The sum of the rewards."""
        return float(np.sum(self.rewards))

    @property
    def times_s(self):
        """The simulated time of each entry of ``angles_deg``."""
        return np.arange(len(self.angles_deg)) * self.dt_s


def check_swing(env, name="env"):
    """Raise ``ArgumentError`` unless ``env`` is a swing (a :class:`~tutorial_lib.swing_env.SwingEnv`,
    wrapped or not); returns the unwrapped swing."""
    if not isinstance(getattr(env, "unwrapped", None), SwingEnv):
        got = type(getattr(env, "unwrapped", env)).__name__
        raise ArgumentError(f"{name} must be a swing (make_swing() or SwingEnv()), got {got}")
    return env.unwrapped


def run_swing_episode(env, policy, seed=None, record_frames=False, frame_every=2):
    """Run one episode of the swing with ``policy`` until the time limit.

    Args:
        env: a swing environment with a time limit (``make_swing()``).
        policy: a function from an observation to an action; if it has a
            ``reset`` method (like :class:`PumpingController`) it is called first.
        seed: the seed of ``env.reset``.
        record_frames: keep rendered frames (needs ``render_mode="rgb_array"``).
        frame_every: keep one frame every this many steps.

    Returns:
        A :class:`SwingEpisode`.

    Raises:
        ValueError: if ``env`` is not a swing, if frames are asked of an env that does not
            render arrays, or if ``policy`` says it does not fit the swing (a network's
            greedy policy made for another environment, :func:`~tutorial_lib.gym_setup.check_policy_fits`).
    """
    check_swing(env)
    if record_frames and env.render_mode != "rgb_array":
        raise ArgumentError(
            f"record_frames=True needs render_mode='rgb_array', got render_mode={env.render_mode!r}"
        )
    frame_every = check_positive_int("frame_every", frame_every)
    check_policy_fits(policy, env)
    if hasattr(policy, "reset"):
        policy.reset()
    obs, _ = env.reset(seed=seed)
    swing = env.unwrapped
    observations, actions, rewards = [obs], [], []
    com = [swing.swing_amplitude_deg()]
    frames = [env.render()] if record_frames else []
    done = False
    while not done:
        action = policy(obs)
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        actions.append(int(action))
        rewards.append(float(reward))
        com.append(swing.swing_amplitude_deg())
        done = terminated or truncated
        if record_frames and len(actions) % frame_every == 0:
            frames.append(env.render())
    observations = np.array(observations)
    return SwingEpisode(
        np.degrees(observations[:, 0].astype(float)),
        np.array(actions, dtype=np.int64),
        np.array(rewards),
        frames,
        swing.dt_s,
        observations,
        np.array(com),
    )


def evaluate_swing(policy, episodes=20, seed=0, **env_kwargs):
    """How high ``policy`` swings: one 60 s episode each, by the book's one seeding rule.

    Episode ``i`` starts from ``reset(seed=seed + i)``, as in
    :func:`tutorial_lib.gym_setup.evaluate_policy`.

    Args:
        policy: a function from an observation to an action (with an
            optional ``reset`` method).
        episodes: how many episodes (at least 1).
        seed: the seed of the first episode, ``>= 0``.
        **env_kwargs: arguments of :class:`~tutorial_lib.swing_env.SwingEnv`.

    Returns:
        dict: one value per episode under each key: ``"return"`` (the total reward),
        ``"peak_rope_deg"`` (:attr:`SwingEpisode.max_amplitude_deg`) and ``"com_deg"``
        (:attr:`SwingEpisode.com_amplitude_deg`).
    """
    episodes = check_positive_int("episodes", episodes)
    seed = check_positive_int("seed", seed, minimum=0)
    env = make_swing(**env_kwargs)
    try:
        played = [run_swing_episode(env, policy, seed=seed + i) for i in range(episodes)]
    finally:
        env.close()
    return {
        "return": np.array([e.total_reward for e in played]),
        "peak_rope_deg": np.array([e.max_amplitude_deg for e in played]),
        "com_deg": np.array([e.com_amplitude_deg for e in played]),
    }


def swing_phase(episode, omega_rad_s):
    """Phase of the swing at each step: 0 front apex, 180 back apex (degrees).

    Args:
        episode: a :class:`tutorial_lib.swing.SwingEpisode`.
        omega_rad_s: the swing's natural angular frequency.

    Returns:
        numpy.ndarray: one phase in [0, 360) per action of the episode.
    """
    theta, theta_dot = episode.observations[:-1, 0], episode.observations[:-1, 1]
    return np.degrees(np.arctan2(-theta_dot / omega_rad_s, theta)) % 360


def action_table(env=None):
    """The swing's five actions as a table, read from ``env``'s targets.

    Args:
        env: a swing environment (``make_swing()``); ``None`` makes one.

    Returns:
        A :class:`tutorial_lib.gym_setup.Table`: action, meaning, the joint and the target
        angle it sets (radians, relative to the seat).
    """
    from tutorial_lib.gym_setup import Table

    swing = check_swing(env or make_swing())
    (legs_in, legs_out), (torso_in, torso_out) = swing.LEGS_TARGETS, swing.TORSO_TARGETS
    joints = ["knee", "knee", "hip", "hip", "-"]
    targets = [legs_out, legs_in, torso_out, torso_in, None]
    scale = swing.pump_range
    rows = [
        (a, ACTION_MEANINGS[a], joints[a], "keep both" if t is None else round(t * scale, 2))
        for a, t in enumerate(targets)
    ]
    return Table(("action", "meaning", "joint", "target angle (rad)"), rows)


def observation_table(env=None):
    """The swing's six observations as a table, bounds read from ``env``.

    Args:
        env: a swing environment (``make_swing()``); ``None`` makes one.

    Returns:
        A :class:`tutorial_lib.gym_setup.Table`: index, observation, unit, low and high
        bound (from ``env.observation_space``), meaning.
    """
    from tutorial_lib.gym_setup import Table

    space = check_swing(env or make_swing()).observation_space
    rows = [
        (i, name, unit, round(float(space.low[i]), 2), round(float(space.high[i]), 2), meaning)
        for i, (name, unit, meaning) in enumerate(OBSERVATION_MEANINGS)
    ]
    return Table(("index", "observation", "unit", "low", "high", "meaning"), rows)


def plot_angles(episodes, ax=None):
    """Plot the rope angle against time for several episodes.

    Args:
        episodes: a dict from a label to a :class:`SwingEpisode`.
        ax: a matplotlib axis (a new figure if ``None``).

    Returns:
        The matplotlib axis.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3))
    for label, episode in episodes.items():
        ax.plot(episode.times_s, episode.angles_deg, lw=1, label=label)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("rope angle (deg)")
    ax.grid(alpha=0.3)
    if episodes:
        ax.legend(loc="upper left", fontsize="small")
    return ax
