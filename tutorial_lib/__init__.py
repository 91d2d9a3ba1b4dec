"""Companion library of the book *Deep Q-Learning from CartPole to the Swing*.

One module per chapter, each naming the chapter that teaches it:

- :mod:`tutorial_lib.gym_setup` -- Chapter 1, Gymnasium setup
- :mod:`tutorial_lib.qtable` -- Chapter 2, Q-tables
- :mod:`tutorial_lib.bellman` -- Chapter 3, the Bellman update
- :mod:`tutorial_lib.dqn` -- Chapters 4 and 5, the Deep Q-Network and making it reliable
- :mod:`tutorial_lib.swing_env` and :mod:`tutorial_lib.swing` -- Chapter 6, the
  pymunk swing (the environment, and what is built on it)
- :mod:`tutorial_lib.tune` -- Chapter 7, tuning the DQN with Optuna (the ``tune``
  extra; nothing else imports it)

Beside them: :mod:`tutorial_lib.exercises` (the labs' checks and widgets),
:mod:`tutorial_lib.experiments` (each chapter's runs over seeds, shipped
results, figures and glued numbers), :mod:`tutorial_lib.cli` (the
``tutorial-lib`` command) and :mod:`tutorial_lib.links` (the repository's address).

Importing the package is cheap (torch and pymunk load only with the modules
that need them) and registers the swing environment with Gymnasium as
``"tutorial_lib/Swing-v0"``.
"""

import gymnasium

__version__ = "0.1.0"

SWING_ENV_ID = "tutorial_lib/Swing-v0"

if SWING_ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=SWING_ENV_ID,
        entry_point="tutorial_lib.swing_env:SwingEnv",
        max_episode_steps=1800,
    )
