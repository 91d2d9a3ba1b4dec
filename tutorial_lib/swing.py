"""The pymunk swing (Chapter 6 of the book).

The environment itself, :class:`SwingEnv` (a robot seated on a swing, a sibling
of Gymnasium's CartPole, registered as ``"tutorial_lib/Swing-v0"``), is in
:mod:`tutorial_lib.swing_env` and re-exported here. This module holds what is
built on it:
the three rewards the chapter compares, a hand-written pumping controller
(:class:`PumpingController`), a helper that runs a 60 s episode and records the
swing angle (:func:`run_swing_episode`), and the DQN preset for the swing
(:data:`SWING`, a :class:`tutorial_lib.dqn.DQNConfig`).

Units are SI throughout: metres, kilograms, seconds, radians (degrees only
where a name says ``_deg``).
"""

import math
import time
from dataclasses import dataclass, field

import gymnasium
import numpy as np

from tutorial_lib._validate import check_positive_int, check_range
from tutorial_lib.dqn import DQNConfig, RunConfig, greedy_policy, train_dqn
from tutorial_lib.swing_env import (  # the environment, re-exported here
    ACTION_MEANINGS,
    CONTROL_HZ,
    OBSERVATION_MEANINGS,
    REWARDS,
    SwingEnv,
    make_swing,
)

__all__ = [
    "swing_phase",
    "robot_postures",
    "exploit_table",
    "controller_study",
    "ACTION_MEANINGS",
    "CONTROL_HZ",
    "OBSERVATION_MEANINGS",
    "REWARDS",
    "SWING",
    "SWING_RUN",
    "TRAIN_EPISODE_STEPS",
    "AmplitudeRecorder",
    "CustomReward",
    "Jiggler",
    "PumpingController",
    "SwingEnv",
    "SwingEpisode",
    "SwingTraining",
    "discounted_return",
    "evaluate_amplitude",
    "evaluate_swing",
    "action_table",
    "observation_table",
    "COM_WINDOW_S",
    "greedy_policy",
    "make_swing",
    "plot_angles",
    "run_swing_episode",
    "train_swing_dqn",
]


# ---------------------------------------------------------------- controllers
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
            raise ValueError("use_legs and use_torso cannot both be False")
        self.use_legs, self.use_torso = bool(use_legs), bool(use_torso)
        phase = math.radians(self.phase_deg)
        self._cos, self._sin = math.cos(phase), math.sin(phase)
        self.reset()

    @classmethod
    def for_env(cls, env, **kwargs):
        """A controller tuned to ``env``'s natural frequency (other arguments as for the class)."""
        return cls(omega_rad_s=env.unwrapped.natural_frequency_rad_s, **kwargs)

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
            raise ValueError(f"limb must be 'legs' or 'torso', got {limb!r}")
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
            raise ValueError("this episode has no com_amplitudes_deg (see run_swing_episode)")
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
        ValueError: if frames are asked of an env that does not render arrays.
    """
    if record_frames and env.render_mode != "rgb_array":
        raise ValueError(
            f"record_frames=True needs render_mode='rgb_array', got render_mode={env.render_mode!r}"
        )
    frame_every = check_positive_int("frame_every", frame_every)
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


# ------------------------------------------------------------------ the DQN
class AmplitudeRecorder(gymnasium.Wrapper):
    """Record the largest swing angle of every episode (and when it ended) while training.

    Wrap the training env with it; :func:`tutorial_lib.dqn.train_dqn` does not
    need to know. ``max_angles_deg[i]`` is episode ``i``'s largest ``|theta|``
    and ``end_times_s[i]`` the ``time.perf_counter()`` at its end.

    Args:
        env: a swing environment.
    """

    def __init__(self, env):
        super().__init__(env)
        self.max_angles_deg, self.end_times_s = [], []
        self._max = 0.0

    def reset(self, **kwargs):
        """Reset the env and start a new record."""
        obs, info = self.env.reset(**kwargs)
        self._max = abs(float(obs[0]))
        return obs, info

    def step(self, action):
        """Step the env and keep the largest angle so far."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._max = max(self._max, abs(float(obs[0])))
        if terminated or truncated:
            self.max_angles_deg.append(math.degrees(self._max))
            self.end_times_s.append(time.perf_counter())
        return obs, reward, terminated, truncated, info


class CustomReward(gymnasium.Wrapper):
    """Replace the swing's reward by ``reward_fn(obs, action, next_obs)``.

    Args:
        env: a swing environment.
        reward_fn: a function of the observation before the step, the action
            and the observation after it, returning a float; if it has a
            ``reset`` method it is called at every ``reset``.
    """

    def __init__(self, env, reward_fn):
        super().__init__(env)
        if not callable(reward_fn):
            raise ValueError(f"reward_fn must be callable, got {reward_fn!r}")
        self.reward_fn = reward_fn
        self._obs = None

    def reset(self, **kwargs):
        """Reset the env (and the reward function, if it keeps state)."""
        obs, info = self.env.reset(**kwargs)
        if hasattr(self.reward_fn, "reset"):
            self.reward_fn.reset()
        self._obs = obs
        return obs, info

    def step(self, action):
        """Step the env and compute the custom reward."""
        obs, _, terminated, truncated, info = self.env.step(action)
        reward = float(self.reward_fn(self._obs, action, obs))
        self._obs = obs
        return obs, reward, terminated, truncated, info


#: The DQN recipe for the swing: Chapter 4's fixes (target network, Double
#: DQN, Huber loss, linear epsilon), one-step returns, a 64-64 network for the
#: six-number observation, and a budget of 120 000 steps (200 training
#: episodes of 20 s, :data:`TRAIN_EPISODE_STEPS`).
SWING = DQNConfig(
    hidden=(64, 64),
    activation="relu",
    loss="huber",
    lr=5e-4,
    # A 0.98 discount looks about 50 steps (1.7 s, half a swing) ahead: far
    # enough to see what a posture change does to the next apex. (With 0.99
    # some seeds never learnt to start the swing from rest.)
    gamma=0.98,
    batch_size=64,
    buffer_capacity=100_000,
    learning_starts=1_000,
    train_unit="step",
    train_every=4,
    target_update_every=500,
    double_dqn=True,
    max_grad_norm=10.0,
    epsilon_schedule="linear",
    epsilon_end=0.01,
    exploration_steps=40_000,
    truncation_is_terminal=False,  # the time limit is not the end of the swing's future
)

#: The swing's protocol: a budget of 120 000 steps (200 training episodes of
#: 20 s, :data:`TRAIN_EPISODE_STEPS`); the swing has no solved threshold.
SWING_RUN = RunConfig(env_id="tutorial_lib/Swing-v0", max_episodes=None, max_steps=120_000)


@dataclass
class SwingTraining:
    """A DQN run on the swing, with the largest angle of every training episode.

    Attributes:
        result: the :class:`tutorial_lib.dqn.TrainResult` of ``train_dqn``.
        max_angles_deg: the largest ``|theta|`` of each training episode
            (exploration included), in degrees.
        episode_end_s: wall-clock seconds from the start of training to the
            end of each episode.
    """

    result: object
    max_angles_deg: np.ndarray
    episode_end_s: np.ndarray

    def time_to_reach(self, angle_deg):
        """Training seconds until an episode first swung to ``angle_deg``, or ``None``."""
        reached = np.nonzero(self.max_angles_deg >= angle_deg)[0]
        return float(self.episode_end_s[reached[0]]) if len(reached) else None


#: Length of a training episode, in steps (20 s). Evaluation episodes last the
#: registered 60 s. With 60 s training episodes the agent learnt to swing higher
#: but, from some starts near rest, got stuck holding one posture (Chapter 6).
TRAIN_EPISODE_STEPS = 600


def train_swing_dqn(
    seed, config=SWING, run=SWING_RUN, progress=False, reward_fn=None,
    episode_steps=TRAIN_EPISODE_STEPS, **env_kwargs,
):  # fmt: skip
    """Train Chapter 4's DQN on the swing and record how high each episode swung.

    Args:
        seed: the seed of the run (network, exploration, episodes).
        config: a :class:`tutorial_lib.dqn.DQNConfig`, :data:`SWING` by default.
        run: a :class:`tutorial_lib.dqn.RunConfig`, :data:`SWING_RUN` by default.
        progress: show a progress bar.
        reward_fn: if given, train on this reward instead (see :class:`CustomReward`).
        episode_steps: steps of a training episode (:data:`TRAIN_EPISODE_STEPS`,
            20 s, by default; 1800 is the registered 60 s).
        **env_kwargs: arguments of :class:`SwingEnv` (``reward=...``).

    Returns:
        A :class:`SwingTraining`.
    """
    check_positive_int("episode_steps", episode_steps)
    env = make_swing(max_episode_steps=episode_steps, **env_kwargs)
    if reward_fn is not None:
        env = CustomReward(env, reward_fn)
    env = AmplitudeRecorder(env)
    start = time.perf_counter()
    result = train_dqn(env, config, seed=seed, run=run, progress=progress)
    env.close()
    return SwingTraining(
        result,
        np.array(env.max_angles_deg),
        np.array(env.end_times_s) - start,
    )


def evaluate_amplitude(policy, seeds, **env_kwargs):
    """The largest swing angle of a 60 s episode of ``policy`` for each seed.

    Args:
        policy: a function from an observation to an action (with an
            optional ``reset`` method).
        seeds: the seeds of the episodes' ``reset``.
        **env_kwargs: arguments of :class:`SwingEnv`.

    Returns:
        numpy.ndarray: one amplitude in degrees per seed.
    """
    return evaluate_swing(policy, seeds, **env_kwargs)["peak_rope_deg"]


def evaluate_swing(policy, seeds, **env_kwargs):
    """Both measures of how high ``policy`` swings, one 60 s episode per seed.

    Args:
        policy: a function from an observation to an action (with an
            optional ``reset`` method).
        seeds: the seeds of the episodes' ``reset``.
        **env_kwargs: arguments of :class:`SwingEnv`.

    Returns:
        dict: ``"peak_rope_deg"`` (:attr:`SwingEpisode.max_amplitude_deg`) and
        ``"com_deg"`` (:attr:`SwingEpisode.com_amplitude_deg`), one value per seed each.
    """
    env = make_swing(**env_kwargs)
    episodes = [run_swing_episode(env, policy, seed=int(s)) for s in seeds]
    env.close()
    return {
        "peak_rope_deg": np.array([e.max_amplitude_deg for e in episodes]),
        "com_deg": np.array([e.com_amplitude_deg for e in episodes]),
    }


def action_table(env=None):
    """The swing's five actions as a table, read from ``env``'s targets.

    Args:
        env: a swing environment (``make_swing()``); ``None`` makes one.

    Returns:
        A :class:`tutorial_lib.gym_setup.Table`: action, meaning, the joint and the target
        angle it sets (radians, relative to the seat).
    """
    from tutorial_lib.gym_setup import Table

    swing = (env or make_swing()).unwrapped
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

    space = (env or make_swing()).observation_space
    rows = [
        (i, name, unit, round(float(space.low[i]), 2), round(float(space.high[i]), 2), meaning)
        for i, (name, unit, meaning) in enumerate(OBSERVATION_MEANINGS)
    ]
    return Table(("index", "observation", "unit", "low", "high", "meaning"), rows)


# ------------------------------------------------------ the chapter's studies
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


def controller_study(seeds):
    """The pumping controller's largest angle in 60 s: whole body, torso only, legs only.

    Args:
        seeds: the seeds of the episodes.

    Returns:
        dict: ``"whole body"``, ``"torso only"`` and ``"legs only"``, each an
        array of one largest angle (degrees) per seed.
    """
    env = make_swing()
    return {
        "whole body": evaluate_amplitude(PumpingController.for_env(env), seeds),
        "torso only": evaluate_amplitude(PumpingController.for_env(env, use_legs=False), seeds),
        "legs only": evaluate_amplitude(PumpingController.for_env(env, use_torso=False), seeds),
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


# ------------------------------------------------------------------ plots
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


def __getattr__(name):
    # The lab widget lives with the other lab widgets; this keeps the old import working.
    if name == "ControllerExplorer":
        from tutorial_lib.exercises.swing import ControllerExplorer

        return ControllerExplorer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
