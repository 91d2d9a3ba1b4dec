"""Tuning the DQN: the search space, a trial's objective, the sampler and the pruner.

The part of :mod:`tutorial_lib.tune` that a worker process runs (:mod:`tutorial_lib.tune_workers`),
so both import it: :func:`suggest_config` (the search space; :func:`suggest_reliable_config`,
the second search's), :func:`objective` (one trial),
the sampler and pruner; where a study lives (:func:`open_storage`) is
:mod:`tutorial_lib.tune_storage`'s. Both modules' names are re-exported by
:mod:`tutorial_lib.tune`.

Optuna is an optional dependency (``pip install "tutorial_lib[tune]"``); the rest of the library
imports without it.
"""

from __future__ import annotations

import numpy as np

from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import STABLE, TUNED, TUNED_RUN, LinearEpsilon, Steps, train_dqn
from tutorial_lib.errors import ArgumentError
from tutorial_lib.tune_fast import (
    FAST_MAX_STEPS,
    FAST_SEARCH_SPACE,
    LASTING_MAX_STEPS,
    LASTING_SEARCH_SPACE,
    PROMPT_SEARCH_SPACE,
    PROMPT_SOLVE_STEPS,
    seconds_to_stay_solved,
)
from tutorial_lib.tune_storage import optuna  # without the `tune` extra: what to install
from tutorial_lib.tune_swing import (
    SWING_ENV_ID,
    SWING_MAX_STEPS,
    SWING_PARAMS,
    SWING_QUANTILE,
    SWING_SEARCH_SPACE,
    suggest_swing_config,
    swing_amplitude,
)

#: The environment every trial trains on.
ENV_ID = "CartPole-v1"

#: The name of the search space below; a study remembers it, and a study made with another
#: space (or other seeds or budget) refuses to be continued with this one.
SEARCH_SPACE = "cartpole-dqn/2"

#: The name of the second search's space (:func:`suggest_reliable_config`); its objective is the
#: 75th percentile and its pruner successive halving (:func:`objective`, :func:`make_pruner`).
RELIABLE_SEARCH_SPACE = "cartpole-dqn-reliable/1"

#: The searches: ``"median"``, the first (:func:`suggest_config`, the median over seeds, the
#: median stopping rule), ``"reliable"``, the second (:func:`suggest_reliable_config`, the 75th
#: percentile over seeds, successive halving over seeds), and ``"swing"``, the swing's
#: (:func:`~tutorial_lib.tune_swing.suggest_swing_config`, the lower quartile of the seeds'
#: amplitudes, maximised, successive halving over seeds), and ``"fast"``, the third
#: (the second's space and halving, each seed's seconds to solve if it is still solved at the
#: end of a fixed budget: :func:`~tutorial_lib.tune_fast.seconds_to_stay_solved`), and
#: ``"lasting"``, the fourth (the third's score over a budget of 50 000 steps, in a space of
#: cheaper steps: :func:`suggest_lasting_config`), and ``"prompt"``, the fifth (the fourth's,
#: a first solve after 6 000 steps failing too: :func:`suggest_prompt_config`).
DESIGNS = ("median", "reliable", "swing", "fast", "lasting", "prompt")

#: The designs whose seeds are worth seconds (:func:`seconds_to_stay_solved`), not steps.
SECONDS_DESIGNS = ("fast", "lasting", "prompt")

#: The quantile of the steps to solve over seeds that the second search minimises.
RELIABLE_QUANTILE = 0.75

#: Tuning seeds are ``200, 201, ...`` (:func:`tuning_seeds`): never the seeds a result is
#: reported on.
TUNING_SEED_START = 200

#: The 20 seeds on which a tuned configuration is reported: no search ever trains on them.
REPORT_SEEDS = range(300, 320)

#: The step budget of each seed of a trial, unless told otherwise.
DEFAULT_MAX_STEPS = 30_000


def tuning_seeds(n_seeds):
    """The seeds a trial trains on: ``n_seeds`` of them from :data:`TUNING_SEED_START`."""
    n_seeds = check_positive_int("seeds", n_seeds)
    if n_seeds > len(range(TUNING_SEED_START, REPORT_SEEDS.start)):
        raise ArgumentError(
            f"seeds must be at most {REPORT_SEEDS.start - TUNING_SEED_START} "
            f"(tuning seeds stop below the report seeds, {REPORT_SEEDS.start}), got {n_seeds}"
        )
    return range(TUNING_SEED_START, TUNING_SEED_START + n_seeds)


# ---------------------------------------------------------------------------
# The search: what a trial tries, and how it is scored
# ---------------------------------------------------------------------------


def suggest_config(trial):
    """The search space: a :class:`~tutorial_lib.dqn.DQNConfig` drawn by an Optuna trial.

    Seven hyperparameters are searched, the ones the fixes ladder showed to matter; the rest
    (Huber loss, ReLU, gradient clipping at 10, a 50 000-transition memory, learning from step
    500, epsilon down to 0.02) stay as in :data:`~tutorial_lib.dqn.TUNED`.

    - ``lr``, the learning rate, on a log scale: it matters by factors, not by amounts.
    - ``width``, the units of each of the two hidden layers.
    - ``batch_size``, the transitions in one gradient step.
    - ``target_update_every``, environment steps between target-network syncs, on a log
      scale.
    - ``exploration_steps``, the environment steps over which epsilon falls from 1.
    - ``n_step``, the rewards summed before bootstrapping.
    - ``train_every``, environment steps per gradient step.

    Args:
        trial: an ``optuna.Trial`` (or ``optuna.trial.FixedTrial`` to rebuild a config).

    Returns:
        DQNConfig: the configuration to train.
    """
    width = trial.suggest_categorical("width", [32, 64, 128, 256])
    target_every = trial.suggest_int("target_update_every", 10, 10_000, log=True)
    exploration = trial.suggest_int("exploration_steps", 500, 10_000, step=500)
    return TUNED.replace(
        lr=trial.suggest_float("lr", 1e-4, 3e-2, log=True),
        hidden=(width, width),
        batch_size=trial.suggest_categorical("batch_size", [32, 64, 128, 256]),
        target_update_every=Steps(target_every),
        epsilon=LinearEpsilon(start=1.0, end=TUNED.epsilon.end, steps=exploration),
        n_step=trial.suggest_categorical("n_step", [1, 2, 3, 5]),
        train_every=Steps(trial.suggest_categorical("train_every", [1, 2, 4, 8])),
    )


def suggest_reliable_config(
    trial, widths=(64, 128, 256), batch_sizes=(32, 64, 128), halvings=(0, 5_000, 15_000, 45_000),
    intervals=(1, 2, 4),
):  # fmt: skip
    """The second search's space: :data:`~tutorial_lib.dqn.STABLE` with eleven numbers drawn.

    STABLE's memory of 200 000 transitions, Huber loss, ReLU and clipping at 10 stay. Drawn: the
    seven of :func:`suggest_config` (``train_every`` now 1, 2 or 4), and four that STABLE added:

    - ``lr_halved_after``: gradient steps after which the learning rate is halved (its
      ``lr_decay`` is one over it); 0 keeps it constant.
    - ``epsilon_end``, where exploration ends.
    - ``learning_starts``, the transitions in memory before the first gradient step.
    - ``endings_per_batch``, the transitions of each batch drawn from the memory of endings.

    Args:
        trial: an ``optuna.Trial`` (or ``optuna.trial.FixedTrial``).
        widths, batch_sizes, halvings, intervals: the choices of ``width``, ``batch_size``,
            ``lr_halved_after`` and ``train_every`` (the fourth and fifth searches' are
            narrower: :func:`suggest_lasting_config`, :func:`suggest_prompt_config`).

    Returns:
        DQNConfig: the configuration to train.
    """
    width = trial.suggest_categorical("width", list(widths))
    halved_after = trial.suggest_categorical("lr_halved_after", list(halvings))
    epsilon = LinearEpsilon(
        start=1.0,
        end=trial.suggest_categorical("epsilon_end", [0.02, 0.05, 0.1]),
        steps=trial.suggest_int("exploration_steps", 500, 5_000, step=500),
    )
    return STABLE.replace(
        lr=trial.suggest_float("lr", 3e-4, 1e-2, log=True),
        lr_decay=0.0 if halved_after == 0 else 1 / halved_after,
        hidden=(width, width),
        batch_size=trial.suggest_categorical("batch_size", list(batch_sizes)),
        target_update_every=Steps(trial.suggest_int("target_update_every", 50, 2_000, log=True)),
        epsilon=epsilon,
        n_step=trial.suggest_categorical("n_step", [1, 3, 5]),
        train_every=Steps(trial.suggest_categorical("train_every", list(intervals))),
        learning_starts=trial.suggest_categorical("learning_starts", [100, 250, 500, 1_000]),
        endings_per_batch=trial.suggest_categorical("endings_per_batch", [0, 4, 8]),
    )


def suggest_lasting_config(trial):
    """The fourth search's space: the second's with cheaper steps (two layers of 64 or 128
    units, batches of 32 or 64) and the learning rate halved as soon as after 2 000 updates."""
    return suggest_reliable_config(
        trial, widths=(64, 128), batch_sizes=(32, 64), halvings=(0, 2_000, 5_000, 15_000)
    )


def suggest_prompt_config(trial):
    """The fifth search's space: the fourth's, with a gradient step every 1 or 2 environment
    steps (not 4): fewer updates cost steps, and this search counts them."""
    return suggest_reliable_config(
        trial, widths=(64, 128), batch_sizes=(32, 64), halvings=(0, 2_000, 5_000, 15_000),
        intervals=(1, 2),
    )  # fmt: skip


#: STABLE as a point of :func:`suggest_reliable_config`'s space: the second search's first trial.
STABLE_PARAMS = {
    "width": 128, "lr_halved_after": 15_000, "epsilon_end": 0.1, "exploration_steps": 3_000,
    "lr": 2e-3, "batch_size": 64, "target_update_every": 125, "n_step": 3, "train_every": 1,
    "learning_starts": 500, "endings_per_batch": 4,
}  # fmt: skip

#: SEARCHED, the second search's best, as a point of the same space: the third search's second
#: trial.
SEARCHED_PARAMS = {
    "width": 256, "lr_halved_after": 45_000, "epsilon_end": 0.05, "exploration_steps": 1_500,
    "lr": 0.007289510349408332, "batch_size": 128, "target_update_every": 60, "n_step": 3,
    "train_every": 1, "learning_starts": 100, "endings_per_batch": 8,
}  # fmt: skip

#: The fourth search's second and third trials: SEARCHED with cheaper steps (128 units, batches
#: of 64) and its learning rate halved after 5 000 updates, with 8 and then 4 endings per batch.
#: Both were found by hand, on tuning seeds only.
CHEAPER_SEARCHED_PARAMS = (
    {**SEARCHED_PARAMS, "width": 128, "batch_size": 64, "lr_halved_after": 5_000},
    {**SEARCHED_PARAMS, "width": 128, "batch_size": 64, "lr_halved_after": 5_000,
     "endings_per_batch": 4},
)  # fmt: skip

#: The fifth search's second and third trials: the fourth search's two best with a gradient step
#: every 2 environment steps (its trials 66 and 26, on tuning seeds).
PROMPT_FIRST_PARAMS = tuple(
    {"width": 128, "lr_halved_after": halved, "epsilon_end": 0.05, "exploration_steps": 3_500,
     "lr": lr, "batch_size": 64, "target_update_every": target, "n_step": 3, "train_every": 2,
     "learning_starts": 100, "endings_per_batch": 8}
    for halved, lr, target in ((0, 0.008757309643537726, 87), (2_000, 0.009782027118002225, 68))
)  # fmt: skip

#: The trials a new study of each design tries first, in order, before the sampler's: the
#: hand-tuned recipe, and for the later searches the earlier searches' best.
FIRST_TRIALS = {
    "median": (),
    "reliable": (STABLE_PARAMS,),
    "fast": (STABLE_PARAMS, SEARCHED_PARAMS),
    "lasting": (STABLE_PARAMS, *CHEAPER_SEARCHED_PARAMS),
    "prompt": (STABLE_PARAMS, *PROMPT_FIRST_PARAMS),
    "swing": (SWING_PARAMS,),
}


def check_design(design):
    """``design`` if it is one of :data:`DESIGNS`; :class:`ArgumentError` if not."""
    if design not in DESIGNS:
        raise ArgumentError(f"design must be one of {', '.join(DESIGNS)}; got {design!r}")
    return design


_SPACES = {"median": SEARCH_SPACE, "reliable": RELIABLE_SEARCH_SPACE, "swing": SWING_SEARCH_SPACE,
           "fast": FAST_SEARCH_SPACE, "lasting": LASTING_SEARCH_SPACE,
           "prompt": PROMPT_SEARCH_SPACE}  # fmt: skip


def search_space(design="median"):
    """The name of the search space of ``design``, which a study remembers."""
    return _SPACES[check_design(design)]


def design_of(study):
    """The design of a study's search, from the search space it remembers (``"median"`` if it
    remembers none)."""
    space = study.user_attrs.get("search_space", SEARCH_SPACE)
    return next((design for design, name in _SPACES.items() if name == space), "median")


def env_of(design="median"):
    """The environment the trials of ``design`` train on."""
    return SWING_ENV_ID if check_design(design) == "swing" else ENV_ID


def direction_of(design="median"):
    """``"minimize"`` (steps to solve, CartPole's searches) or ``"maximize"`` (the swing's
    amplitude)."""
    return "maximize" if check_design(design) == "swing" else "minimize"


def default_max_steps(design="median"):
    """The step budget of each seed unless told otherwise: :data:`DEFAULT_MAX_STEPS` on
    CartPole, the swing's 120 000 steps (:data:`~tutorial_lib.tune_swing.SWING_MAX_STEPS`),
    the third search's fixed 20 000 (:data:`~tutorial_lib.tune_fast.FAST_MAX_STEPS`), the
    fourth's and fifth's 50 000 (:data:`~tutorial_lib.tune_fast.LASTING_MAX_STEPS`)."""
    budgets = {"swing": SWING_MAX_STEPS, "fast": FAST_MAX_STEPS, "lasting": LASTING_MAX_STEPS,
               "prompt": LASTING_MAX_STEPS}  # fmt: skip
    return budgets.get(check_design(design), DEFAULT_MAX_STEPS)


def suggest(trial, design="median"):
    """The config ``trial`` draws from the search space of ``design``: :func:`suggest_config`
    for ``"median"``, :func:`suggest_reliable_config` for ``"reliable"`` and ``"fast"``,
    :func:`suggest_lasting_config` for ``"lasting"``, :func:`suggest_prompt_config` for
    ``"prompt"``, :func:`~tutorial_lib.tune_swing.suggest_swing_config` for ``"swing"``."""
    spaces = {"median": suggest_config, "reliable": suggest_reliable_config,
              "fast": suggest_reliable_config, "lasting": suggest_lasting_config,
              "prompt": suggest_prompt_config, "swing": suggest_swing_config}  # fmt: skip
    return spaces[check_design(design)](trial)


def config_from_params(params, design="median"):
    """The :class:`~tutorial_lib.dqn.DQNConfig` of a trial's ``params`` (e.g. ``study.best_params``)
    in the search space of ``design``."""
    try:
        return suggest(optuna.trial.FixedTrial(dict(params)), design)
    except ValueError as error:
        raise ArgumentError(
            f"params do not fit the search space {search_space(design)}: {error}"
        ) from None


def steps_to_solve(config, seed, max_steps=DEFAULT_MAX_STEPS):
    """Train ``config`` on CartPole-v1 under ``TUNED_RUN``'s rule; the steps it took to solve.

    Solved is :data:`~tutorial_lib.dqn.TUNED_RUN`'s rule: the greedy policy's mean over 100
    fresh episodes reaches 475. A run that does not solve within ``max_steps`` counts as
    ``max_steps``: an unsolved seed is the worst score, not a missing one.
    """
    run = TUNED_RUN.replace(max_steps=check_positive_int("max_steps", max_steps))
    result = train_dqn(ENV_ID, config, seed, run=run, progress=False)
    if result.interrupted:
        raise KeyboardInterrupt  # a run stopped by Ctrl-C is not a result
    return result.solved_step if result.solved else max_steps


def seed_value(config, seed, max_steps=None, design="median"):
    """One seed's result: its steps to solve (:func:`steps_to_solve`), on the swing its
    amplitude (:func:`~tutorial_lib.tune_swing.swing_amplitude`), in the third, fourth and fifth
    searches its seconds (:func:`~tutorial_lib.tune_fast.seconds_to_stay_solved`; in the fifth,
    a first solve within :data:`~tutorial_lib.tune_fast.PROMPT_SOLVE_STEPS`);
    ``max_steps=None`` is :func:`default_max_steps` of ``design``."""
    max_steps = default_max_steps(design) if max_steps is None else max_steps
    if design == "swing":
        return swing_amplitude(config, seed, max_steps)
    if design in SECONDS_DESIGNS:
        within = PROMPT_SOLVE_STEPS if design == "prompt" else None
        return seconds_to_stay_solved(config, seed, max_steps, solve_within=within)
    return steps_to_solve(config, seed, max_steps)


def values_name(design="median"):
    """The trial attribute that keeps each seed's value: ``"steps"``, on the swing
    ``"amplitudes"``, in the third, fourth and fifth searches ``"seconds"``."""
    if check_design(design) == "swing":
        return "amplitudes"
    return "seconds" if design in SECONDS_DESIGNS else "steps"


def score(values, design="median"):
    """A trial's value from its seeds' values: the median of the steps to solve, or
    (``"reliable"``; :data:`SECONDS_DESIGNS`, of the seconds) their 75th percentile, which
    one slow seed in four already raises, or (``"swing"``) the lower quartile of the amplitudes,
    which one weak seed in four lowers."""
    if check_design(design) == "median":
        return float(np.median(values))
    if design in ("reliable", *SECONDS_DESIGNS):
        return float(np.quantile(values, RELIABLE_QUANTILE))
    return float(np.quantile(values, SWING_QUANTILE))


def objective(trial, seeds, max_steps=None, design="median"):
    """One trial: train the drawn config on each seed in turn; its score over the seeds.

    After each seed the score so far is reported to Optuna, and the trial stops early
    (``optuna.TrialPruned``) if the pruner (:func:`make_pruner`) says so. Each seed's value
    (:func:`seed_value`) is kept in the trial's attribute :func:`values_name`: ``steps`` (on the
    swing: ``amplitudes``; in the third, fourth and fifth searches: ``seconds``).

    Args:
        trial: the ``optuna.Trial``.
        seeds: the seeds to train, in order (:func:`tuning_seeds`).
        max_steps: the step budget of each seed (``None``: :func:`default_max_steps`).
        design: ``"median"`` (the space of :func:`suggest_config`, the median),
            ``"reliable"`` (:func:`suggest_reliable_config`, the 75th percentile) or
            ``"swing"`` (:func:`~tutorial_lib.tune_swing.suggest_swing_config`, the lower
            quartile of the amplitudes) or ``"fast"`` (the second's space, the 75th percentile
            of the seconds to a solve that lasts) or ``"lasting"`` (the same score over a
            longer budget, in :func:`suggest_lasting_config`'s space of cheaper steps) or
            ``"prompt"`` (the same, a first solve after 6 000 steps failing too, in
            :func:`suggest_prompt_config`'s space).

    Returns:
        float: :func:`score` of the seeds' values (steps: lower is better; the swing's
        amplitudes: higher is better).
    """
    config = suggest(trial, design)
    values = []
    for i, seed in enumerate(seeds):
        values.append(seed_value(config, seed, max_steps, design))
        trial.set_user_attr(values_name(design), values)
        trial.report(score(values, design), step=i)
        if trial.should_prune():
            raise optuna.TrialPruned()
    return score(values, design)


def make_sampler(seed=None):
    """The sampler: TPE, after 8 trials drawn at random.

    ``constant_liar`` lets workers running side by side avoid drawing the same point.
    """
    return optuna.samplers.TPESampler(n_startup_trials=8, constant_liar=True, seed=seed)


def make_pruner(design="median"):
    """The pruner: the median stopping rule, or (every other design)
    successive halving over seeds.

    ``"median"``: after seed ``i`` it stops the trial if the best value the trial has reported
    so far (the lowest of its medians after seeds 0 .. i) is worse than the median of the
    values the complete trials reported after their seed ``i``. It prunes nothing until 5
    trials are complete.

    ``"reliable"``: seeds are the budget that successive halving shares out. At rungs after 2,
    3 and 5 seeds (steps 1, 2 and 4), a trial goes on only if its value there is in the better
    half of all the values reported at that rung so far; so half the trials stop after 2 seeds,
    and only the best eighth trains every seed. A value equal to the rung's cut goes on: while
    most trials fail every seed, a trial at the budget ties with the cut and is not stopped.
    """
    if check_design(design) == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=0)
    return optuna.pruners.SuccessiveHalvingPruner(min_resource=1, reduction_factor=2)
