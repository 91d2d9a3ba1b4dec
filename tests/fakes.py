"""Stand-ins shared by the experiments' tests: a training result with only what summaries read."""

import numpy as np

from tutorial_lib.dqn import TUNED, TUNED_RUN, TrainResult


def fake_run(returns, solved_step=None, eval_mean=None, seed=0):
    """A TrainResult with only the fields the summaries read."""
    returns = np.asarray(returns, dtype=float)
    return TrainResult(
        returns=returns,
        lengths=returns.astype(int),
        epsilons=np.zeros(len(returns)),
        losses=np.ones(len(returns)),
        solved_episode=None if solved_step is None else len(returns),
        solved_step=solved_step,
        wall_time_s=0.0,
        solved_wall_time_s=None,
        steps=int(returns.sum()),
        network=None,
        config=TUNED,
        run=TUNED_RUN,
        seed=seed,
        eval_returns=None if eval_mean is None else np.full(100, float(eval_mean)),
    )
