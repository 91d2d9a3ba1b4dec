"""Companion library of the book *Deep Q-Learning from CartPole to the Swing*.

A module (or a few small ones) per chapter, named after its topic; each module's docstring
names its chapter:

- :mod:`tutorial_lib.gym_setup` -- Gymnasium setup, with the book's one evaluator and solved rule
- :mod:`tutorial_lib.qtable`, :mod:`~tutorial_lib.discretize`, :mod:`~tutorial_lib.schedules`
  -- Q-tables
- :mod:`tutorial_lib.bellman` -- the Bellman update
- :mod:`tutorial_lib.planning`, :mod:`~tutorial_lib.prediction`, :mod:`~tutorial_lib.control`
  (with :mod:`~tutorial_lib.control_runs`) -- tabular methods: planning, Monte Carlo and TD
- :mod:`tutorial_lib.dqn` (with :mod:`~tutorial_lib.dqn_config`,
  :mod:`~tutorial_lib.dqn_network`, :mod:`~tutorial_lib.replay`, :mod:`~tutorial_lib.dqn_run`)
  -- the Deep Q-Network, and making it reliable (with :mod:`~tutorial_lib.dqn_fixes`, the fixes'
  maths spelt out)
- :mod:`tutorial_lib.statistics` -- how sure a result over seeds is: bootstrap confidence
  intervals, the interquartile mean and performance profiles (making DQN reliable)
- :mod:`tutorial_lib.swing` (with :mod:`~tutorial_lib.swing_env`,
  :mod:`~tutorial_lib.swing_physics`, :mod:`~tutorial_lib.swing_control`) -- the pymunk swing
- :mod:`tutorial_lib.tune` (with :mod:`~tutorial_lib.tune_search`,
  :mod:`~tutorial_lib.tune_workers`) -- tuning the DQN with Optuna (the ``tune`` extra;
  nothing else imports it)

Beside them: :mod:`tutorial_lib.errors` (the errors a user can cause),
:mod:`tutorial_lib.exercises` (the labs' checks and widgets), :mod:`tutorial_lib.experiments`
(each page's runs over seeds, shipped results, figures and glued numbers),
:mod:`tutorial_lib.cli` (the ``tutorial-lib`` command) and :mod:`tutorial_lib.links` (the
repository's address). ``CONTRIBUTING.md`` says which may import which.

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
