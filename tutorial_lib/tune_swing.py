"""Tuning the swing's DQN: the search design ``"swing"`` of :mod:`tutorial_lib.tune`.

The same engine as CartPole's searches (Optuna, successive halving over seeds, workers that
share a study), with what the swing needs instead of steps to solve, since a swing is never
solved:

- :func:`suggest_swing_config`, the space: :data:`~tutorial_lib.swing.SWING` with eight
  numbers drawn, trained on 60 s episodes (:data:`SEARCH_EPISODE_STEPS`);
- :func:`swing_amplitude`, one seed's value: train, then the greedy policy's mean
  centre-of-mass amplitude over the tuning starts (:data:`TUNING_STARTS`, reset seeds 1000 to
  1004). The centre-of-mass amplitude is the swing's energy as an angle, which a limb's kick
  cannot inflate (the peak rope angle it can);
- a trial's value is the lower quartile (:data:`SWING_QUANTILE`) of its seeds' amplitudes, to
  be *maximised*: one seed in four that pumps poorly already lowers it.

The starts a search chooses on (1000 to 1004) are never the held-out starts a result is
reported on (:data:`~tutorial_lib.experiments.swing_dqn.HELD_OUT_SEEDS`, 20 000 to 20 019), and
the tuning seeds (from 200) are never the seeds the swing's runs are reported on (0 to 3).

This module does not import Optuna: a trial is anything with Optuna's ``suggest_*`` methods.
"""

import numpy as np

from tutorial_lib.dqn import LinearEpsilon, Steps
from tutorial_lib.swing import (
    LONG_EPISODE_STEPS,
    SELECTION_STARTS,
    SWING,
    SWING_RUN,
    evaluate_swing,
    greedy_policy,
    train_swing_dqn,
)

#: The name of the swing's search space; a study remembers it.
SWING_SEARCH_SPACE = "swing-dqn/1"

#: The environment the swing's trials train on.
SWING_ENV_ID = SWING_RUN.env_id

#: The training budget of each seed, unless told otherwise: the chapter's 120 000 steps.
SWING_MAX_STEPS = SWING_RUN.max_steps

#: Training episodes of the search: the registered 60 s
#: (:data:`~tutorial_lib.swing.LONG_EPISODE_STEPS`, 1 800 steps), not :data:`SWING`'s 20 s.
SEARCH_EPISODE_STEPS = LONG_EPISODE_STEPS

#: The starts (reset seeds) every seed's greedy policy is scored on in a search: the five
#: starts that choose the swing's shipped network, :data:`~tutorial_lib.swing.SELECTION_STARTS`.
TUNING_STARTS = SELECTION_STARTS

#: The quantile over seeds that the swing's search maximises: the lower quartile.
SWING_QUANTILE = 0.25

#: SWING as a point of :func:`suggest_swing_config`'s space: the swing search's first trial.
SWING_PARAMS = {
    "gamma": 0.98, "lr": 5e-4, "width": 64, "batch_size": 64, "target_update_every": 2_000,
    "exploration_steps": 40_000, "train_every": 4, "n_step": 1,
}  # fmt: skip


def suggest_swing_config(trial):
    """The swing search's space: :data:`~tutorial_lib.swing.SWING` with eight numbers drawn.

    SWING's Double DQN, Huber loss, ReLU, clipping at 10, memory of 100 000 transitions and
    learning from the 1 000th stay. Drawn:

    - ``gamma``, the discount: 0.98, 0.99 or 0.995, a horizon of 50, 100 or 200 steps (1.7,
      3.3 or 6.7 s, from 0.6 to 2.4 of the swing's 2.75 s period).
    - ``lr``, the learning rate, on a log scale.
    - ``width``, the units of each of the two hidden layers.
    - ``batch_size``, the transitions in one gradient step.
    - ``target_update_every``, environment steps between target-network syncs.
    - ``exploration_steps``, the environment steps over which epsilon falls from 1 to 0.01.
    - ``train_every``, environment steps per gradient step.
    - ``n_step``, the rewards summed before bootstrapping.

    Args:
        trial: an ``optuna.Trial`` (or ``optuna.trial.FixedTrial`` to rebuild a config).

    Returns:
        DQNConfig: the configuration to train.
    """
    width = trial.suggest_categorical("width", [64, 128, 256])
    exploration = trial.suggest_categorical("exploration_steps", [20_000, 40_000, 80_000])
    return SWING.replace(
        gamma=trial.suggest_categorical("gamma", [0.98, 0.99, 0.995]),
        lr=trial.suggest_float("lr", 1e-4, 3e-3, log=True),
        hidden=(width, width),
        batch_size=trial.suggest_categorical("batch_size", [64, 128]),
        target_update_every=Steps(
            trial.suggest_categorical("target_update_every", [500, 1_000, 2_000, 4_000])
        ),
        epsilon=LinearEpsilon(start=1.0, end=SWING.epsilon.end, steps=exploration),
        train_every=Steps(trial.suggest_categorical("train_every", [2, 4])),
        n_step=trial.suggest_categorical("n_step", [1, 3]),
    )


def swing_amplitude(config, seed, max_steps=SWING_MAX_STEPS):
    """Train ``config`` on the swing for ``max_steps`` steps of 60 s episodes; the greedy
    policy's mean centre-of-mass amplitude over :data:`TUNING_STARTS`, in degrees.

    Every seed trains its whole budget: the swing has no solved rule to stop at.
    """
    training = train_swing_dqn(
        seed, config, SWING_RUN.replace(max_steps=max_steps), episode_steps=SEARCH_EPISODE_STEPS
    )
    if training.result.interrupted:
        raise KeyboardInterrupt  # a run stopped by Ctrl-C is not a result
    policy = greedy_policy(training.result.network)
    scores = evaluate_swing(policy, episodes=len(TUNING_STARTS), seed=TUNING_STARTS.start)
    return float(np.mean(scores["com_deg"]))
