"""The DQN on the swing (the chapter "The pymunk swing").

The book's :func:`~tutorial_lib.dqn.train_dqn`, unchanged, on the pymunk swing: the
preset :data:`SWING` and its protocol :data:`SWING_RUN`, the wrappers that record how
high each training episode swung (:class:`AmplitudeRecorder`) or train on a reward of
one's own (:class:`CustomReward`), and :func:`train_swing_dqn`.

The rest of the chapter's code is in three modules, whose names this module re-exports
so that ``from tutorial_lib.swing import ...`` finds all of it:
:mod:`tutorial_lib.swing_env` (the environment, :class:`SwingEnv`),
:mod:`tutorial_lib.swing_physics` (the swing as a pendulum) and
:mod:`tutorial_lib.swing_control` (the hand-written controllers, episodes and their
measures).
"""

import math
import time
from dataclasses import dataclass

import gymnasium
import numpy as np

from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import (
    DQNConfig,
    LinearEpsilon,
    RunConfig,
    Steps,
    greedy_policy,
    train_dqn,
)
from tutorial_lib.errors import ArgumentError
from tutorial_lib.swing_control import (  # re-exported
    COM_WINDOW_S,
    Jiggler,
    PumpingController,
    SwingEpisode,
    action_table,
    check_swing,
    discounted_return,
    evaluate_swing,
    observation_table,
    plot_angles,
    run_swing_episode,
    swing_phase,
)
from tutorial_lib.swing_env import (  # re-exported
    ACTION_MEANINGS,
    CONTROL_HZ,
    OBSERVATION_MEANINGS,
    REWARDS,
    SwingEnv,
    make_swing,
)

__all__ = [
    "ACTION_MEANINGS",
    "COM_WINDOW_S",
    "CONTROL_HZ",
    "LONG_EPISODE_STEPS",
    "OBSERVATION_MEANINGS",
    "REWARDS",
    "SELECTION_STARTS",
    "SWING",
    "SWING_RECIPES",
    "SWING_RUN",
    "SWING_TUNED",
    "TRAIN_EPISODE_STEPS",
    "AmplitudeRecorder",
    "CustomReward",
    "Jiggler",
    "PumpingController",
    "SwingEnv",
    "SwingEpisode",
    "SwingTraining",
    "action_table",
    "check_swing",
    "discounted_return",
    "evaluate_swing",
    "greedy_policy",
    "make_swing",
    "observation_table",
    "plot_angles",
    "run_swing_episode",
    "swing_phase",
    "train_swing_dqn",
]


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
            raise ArgumentError(f"reward_fn must be callable, got {reward_fn!r}")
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


#: The DQN recipe for the swing: the DQN chapters' fixes (target network, Double
#: DQN, Huber loss, linear epsilon), one-step returns, a 64-64 network for the
#: six-number observation, and a budget of 120 000 steps (200 training
#: episodes of 20 s, :data:`TRAIN_EPISODE_STEPS`).
SWING = DQNConfig(
    hidden=(64, 64),
    activation="relu",
    loss="huber",
    lr=5e-4,
    # A 0.98 discount looks about 1 / (1 - 0.98) = 50 steps ahead: 1.7 s at 30 Hz,
    # 0.6 of the swing's 2.75 s period, a little more than half a back-and-forth, so
    # far enough to see what a turn at one apex does at the next. (The shipped runs
    # all use 0.98; other discounts were not compared in them.)
    gamma=0.98,
    batch_size=64,
    buffer_capacity=100_000,
    learning_starts=1_000,
    train_every=Steps(4),
    target_update_every=Steps(2_000),
    double_dqn=True,
    max_grad_norm=10.0,
    epsilon=LinearEpsilon(start=1.0, end=0.01, steps=40_000),
    truncation_is_terminal=False,  # the time limit is not the end of the swing's future
)

#: The swing's protocol: a budget of 120 000 steps (200 training episodes of
#: 20 s, :data:`TRAIN_EPISODE_STEPS`); the swing has no solved threshold.
SWING_RUN = RunConfig(env_id="tutorial_lib/Swing-v0", max_episodes=None, max_steps=120_000)

#: The starts (reset seeds) on which a swing network is chosen: ``benchmarks/bench_swing.py``
#: ships the seed that scores best on them, and the swing's search
#: (:mod:`tutorial_lib.tune_swing`) scores every seed on them. Results are reported on others.
SELECTION_STARTS = range(1000, 1005)

#: The recipe the swing's search found (``tutorial-lib tune --design swing``, the chapter
#: "Tuning the DQN", its best trial, number 10): SWING with a longer horizon (a discount of
#: 0.995, about 200 steps or 6.7 s ahead), three-step returns, two layers of 256 units, batches
#: of 128, a gradient step every 2 environment steps at a smaller rate, and epsilon down to
#: 0.01 over 40 000 steps, as SWING's. Train it on 60 s episodes, ``train_swing_dqn(seed,
#: SWING_TUNED, episode_steps=LONG_EPISODE_STEPS)``, on SWING's budget, :data:`SWING_RUN`.
SWING_TUNED = SWING.replace(
    hidden=(256, 256),
    lr=0.00019879228589570627,  # the trial's own rate, every digit
    gamma=0.995,
    batch_size=128,
    train_every=Steps(2),
    n_step=3,
)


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


#: Length of a training episode of :data:`SWING`, in steps (20 s): three times as many starts
#: from near rest as 60 s episodes in the same budget. Evaluation episodes last the registered
#: 60 s.
TRAIN_EPISODE_STEPS = 600

#: Length of a training episode of :data:`SWING_TUNED`: the registered 60 s (1 800 steps). In
#: 20 s from near rest even the hand-written controller swings only to about 20 degrees (half
#: its minute's angle), so an agent trained on 20 s episodes never meets the large swings it
#: is scored on.
LONG_EPISODE_STEPS = 1_800

#: The swing's recipes by name, each with the length of its training episodes: what
#: ``tutorial-lib train swing --preset`` and ``benchmarks/bench_swing.py --preset`` train.
SWING_RECIPES = {
    "SWING": (SWING, TRAIN_EPISODE_STEPS),
    "SWING_TUNED": (SWING_TUNED, LONG_EPISODE_STEPS),
}


def train_swing_dqn(
    seed, config=SWING, run=SWING_RUN, progress=False, reward_fn=None,
    episode_steps=TRAIN_EPISODE_STEPS, **env_kwargs,
):  # fmt: skip
    """Train the book's DQN on the swing and record how high each episode swung.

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
