"""The third CartPole search (the chapter "Tuning the DQN"): seconds to solve, and still solved.

The second search scored the steps to a first solve, and its winner
(:data:`~tutorial_lib.dqn.SEARCHED`) solves quickly in steps but not in seconds (a gradient
step at every environment step on a wide network) and does not always stay solved. This
design keeps the second search's space and its successive halving over seeds, and changes
what a seed is worth (:func:`seconds_to_stay_solved`):

- every seed trains a fixed budget of :data:`FAST_MAX_STEPS` steps, without stopping at its
  first solve;
- its value is the seconds its run took to the first solve, checks counted, as a run that
  stops there would take;
- unless the network it ends the budget with is no longer solved (the greedy mean of 100
  fresh episodes below 475), or it never solved: then the seed counts as
  :data:`FAILED_S`, longer than any solved run takes.

A trial's value is the 75th percentile of its seeds' values, minimised. The
``tutorial_lib.tune`` engine runs it with ``--design fast``; this module needs no Optuna.

The fourth search (``--design lasting``) scores seeds the same way over a longer budget,
:data:`LASTING_MAX_STEPS`, long enough to see a solve that is lost tens of thousands of steps
later, in a space of cheaper steps (:func:`~tutorial_lib.tune_search.suggest_lasting_config`).

The fifth search (``--design prompt``) asks for the same solve sooner in steps: a seed whose
first solve comes after :data:`PROMPT_SOLVE_STEPS` steps fails too (and its run stops there),
in the fourth search's space with a gradient step every one or two environment steps
(:func:`~tutorial_lib.tune_search.suggest_prompt_config`).
"""

from __future__ import annotations

import gymnasium as gym

from tutorial_lib._validate import check_positive_int
from tutorial_lib.dqn import TUNED_RUN, evaluate, train_dqn

__all__ = [
    "FAILED_S",
    "FAST_MAX_STEPS",
    "FAST_SEARCH_SPACE",
    "FINAL_EVAL_SEED",
    "LASTING_MAX_STEPS",
    "LASTING_SEARCH_SPACE",
    "PROMPT_SEARCH_SPACE",
    "PROMPT_SOLVE_STEPS",
    "seconds_to_stay_solved",
]

#: The name of the third search's space (the second's space, scored in seconds and staying).
FAST_SEARCH_SPACE = "cartpole-dqn-fast/1"

#: Each seed's fixed budget: the network at its end must still be solved.
FAST_MAX_STEPS = 20_000

#: The name of the fourth search's space (cheaper steps, a sooner decay of the learning rate).
LASTING_SEARCH_SPACE = "cartpole-dqn-lasting/1"

#: The fourth search's fixed budget: the third's test of staying solved, two and a half times
#: as long.
LASTING_MAX_STEPS = 50_000

#: The name of the fifth search's space (the fourth's, with a gradient step every 1 or 2 steps).
PROMPT_SEARCH_SPACE = "cartpole-dqn-prompt/1"

#: In the fifth search a seed fails unless its first solve comes within this many steps.
PROMPT_SOLVE_STEPS = 6_000

#: The value of a seed that never solved, or was no longer solved at the end of its budget.
FAILED_S = 60.0

#: The final check of seed ``s`` plays episodes from seed ``FINAL_EVAL_SEED + 1000 * s``: none is
#: a training episode or a solved check's.
FINAL_EVAL_SEED = 3_000_000


def seconds_to_stay_solved(
    config, seed, max_steps=FAST_MAX_STEPS, threshold=None, solve_within=None
):
    """Train ``config`` on CartPole-v1 for ``max_steps`` steps; the seconds to its first solve,
    if the network it ends with is still solved, else :data:`FAILED_S`.

    The first solve is :data:`~tutorial_lib.dqn.TUNED_RUN`'s rule (the greedy mean of 100 fresh
    episodes, tried after a training episode that reaches 475), and its seconds count the
    checks, as a run that stopped there would. The run does not stop there: it trains on to
    ``max_steps``, and its last network plays 100 fresh episodes (from
    :data:`FINAL_EVAL_SEED` ``+ 1000 * seed``).

    Args:
        config: the :class:`~tutorial_lib.dqn.DQNConfig` to train.
        seed: the training seed.
        max_steps: the fixed budget in environment steps.
        threshold: the greedy mean that counts as solved, at the first solve and at the end
            (``None``: the run's rule, CartPole-v1's ``reward_threshold`` of 475).
        solve_within: a first solve after this many steps fails too, and a run that has not
            solved by then stops (``None``: any first solve in the budget counts).

    Returns:
        float: seconds (lower is better).
    """
    max_steps = check_positive_int("max_steps", max_steps)
    run = TUNED_RUN.replace(
        max_steps=max_steps, stop_when_solved=False, solved_threshold=threshold,
        give_up_after=solve_within,
    )  # fmt: skip
    result = train_dqn("CartPole-v1", config, seed, run=run, progress=False)
    if result.interrupted:
        raise KeyboardInterrupt  # a run stopped by Ctrl-C is not a result
    late = solve_within is not None and result.solved and result.solved_step > solve_within
    if not result.solved or late:
        return FAILED_S
    line = run.threshold(gym.spec("CartPole-v1"))  # the line the first solve was held to
    final = evaluate(
        result.network, "CartPole-v1", run.eval_episodes, FINAL_EVAL_SEED + 1_000 * seed,
        stop_below=line,
    )  # fmt: skip
    if final.mean() < line:
        return FAILED_S
    return float(result.solved_wall_time_s)
