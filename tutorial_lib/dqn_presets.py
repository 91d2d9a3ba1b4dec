"""The DQN's recipes: the guide's, a tuned one for CartPole, and one per environment measured.

Each is a :class:`~tutorial_lib.dqn_config.DQNConfig` (or a
:class:`~tutorial_lib.dqn_config.RunConfig`, a protocol), named after what it is for, with a
comment that says how it was chosen and which benchmark measures it on held-out seeds.
:func:`preset_for` gives the recommended recipe of an environment, :func:`protocol_for` the
protocol a recipe is measured under.
"""

from tutorial_lib.dqn_config import (
    DQNConfig,
    Episodes,
    GuideEpsilon,
    LinearEpsilon,
    RunConfig,
    Steps,
)
from tutorial_lib.errors import ArgumentError

__all__ = [
    "ACROBOT",
    "GENERAL",
    "GUIDE",
    "GUIDE_RUN",
    "MOUNTAINCAR",
    "PRESETS",
    "PROMPT",
    "PROMPT_RUN",
    "PROTOCOLS",
    "QUICK",
    "SEARCHED",
    "STABLE",
    "TUNED",
    "TUNED_RUN",
    "preset_for",
    "protocol_for",
]

#: The guide's recipe as its code ran it (Table 2, with the learning rate 0.01
#: that the code used, not the 1.0 that the table prints). Keras's Adam had an
#: epsilon of 1e-7 where torch's has 1e-8: a difference too small to matter here.
GUIDE = DQNConfig(
    hidden=(24, 48),
    activation="tanh",
    output_activation=None,
    loss="mse",
    lr=0.01,
    lr_decay=0.01,
    gamma=1.0,
    batch_size=64,
    buffer_capacity=100_000,
    learning_starts=1,
    train_every=Episodes(1),
    target_update_every=None,
    epsilon=GuideEpsilon(start=1.0, end=0.01, decay=0.995),
    truncation_is_terminal=True,
)

#: The guide's protocol: 2 000 episodes of CartPole-v0, "solved" read off the
#: mean of the last 100 training returns.
GUIDE_RUN = RunConfig(
    env_id="CartPole-v0", max_episodes=2000, solved_by="train_mean", solved_window=100
)

#: A tuned recipe for CartPole-v1: target network, Huber loss, a gradient step
#: every 4 steps of experience, clipped gradients, 3-step returns, linear epsilon.
#: Chosen by comparing variants over seeds 0-19; ``benchmarks/bench_dqn.py`` measures
#: it on seeds 100-119, which no choice used. Double DQN is left out (one forward pass
#: per update fewer); the fixes ladder of "Making DQN reliable" measures what that
#: costs in steps.
TUNED = DQNConfig(
    hidden=(128, 128),
    activation="relu",
    output_activation=None,
    loss="huber",
    lr=5e-3,
    lr_decay=0.0,
    gamma=0.99,
    batch_size=64,
    buffer_capacity=50_000,
    learning_starts=500,
    train_every=Steps(4),
    target_update_every=Steps(100),
    double_dqn=False,
    n_step=3,
    max_grad_norm=10.0,
    epsilon=LinearEpsilon(start=1.0, end=0.02, steps=3_000),
    truncation_is_terminal=False,
)

#: The tuned protocol: at most 60 000 steps of CartPole-v1, solved when the
#: greedy policy's mean over 100 fresh episodes reaches 475 (tried after each
#: training episode that reaches 475), stopping there.
TUNED_RUN = RunConfig(
    env_id="CartPole-v1",
    max_episodes=None,
    max_steps=60_000,
    solved_by="greedy_eval",
    eval_episodes=100,
    stop_when_solved=True,
)

#: :data:`TUNED` made to stay solved on CartPole-v1, the recipe that kept every seed. Once TUNED
#: balances, the transitions where an episode ended become rare in its memory (one run: about
#: 160 in its first 30 000 steps) and most batches hold none: the network forgets where failure
#: lies, and its greedy policy falls apart and recovers. So 4 transitions of each batch are
#: endings (``endings_per_batch``), with a memory of 200 000 and exploration ending at 0.1 (more
#: endings), and more, smaller updates: a gradient step at every environment step, the target
#: copied every 125, and a learning rate of 2e-3 that decays (``lr_decay``: half of it after
#: 15 000 updates, a third after 30 000). Chosen on tuning seeds 0-19 with the protocol of
#: ``benchmarks/bench_dqn.py --stability``: solved after a fixed 50 000 steps on 19 of 20, and
#: 50 000 steps after the first solve on 20 of 20, the first solve after a median of 7 352
#: steps. The same with a constant 1e-3 kept as many solved but took 12 287; a constant 2e-3
#: (target every 100, 8 endings) solved sooner, 7 882, and kept 16 and 19 of 20. The stability
#: bench measures it on seeds 420-439.
STABLE = TUNED.replace(
    train_every=Steps(1), lr=2e-3, lr_decay=1 / 15_000, target_update_every=Steps(125),
    buffer_capacity=200_000, epsilon=LinearEpsilon(start=1.0, end=0.1, steps=3_000),
    endings_per_batch=4,
)  # fmt: skip

#: The best of the second search of "Tuning the DQN" (``tutorial-lib tune --design reliable``,
#: trial 83 of 120): :data:`STABLE` with its numbers as the search drew them (the learning rate
#: to every digit, so that it is exactly the trial's point). Wider layers (256), a larger batch
#: (128, 8 of them endings), a higher rate that halves only after 45 000 updates, learning from
#: the 100th transition, exploration over 1 500 steps down to 0.05, the target copied every 60.
#: Chosen on tuning seeds 200-207 only (75th percentile 2 130 steps to solve); measured on the
#: report seeds 300-319 (``benchmarks/bench_tune.py --heldout --design reliable``), on seeds
#: 100-119 (``benchmarks/bench_dqn.py --preset SEARCHED``) and, staying solved, on 420-439
#: (``--stability``). The quickest of the presets to a first solve in steps; it stays solved
#: less often than :data:`STABLE` (the search scored only the first solve).
SEARCHED = STABLE.replace(
    hidden=(256, 256), lr=0.007289510349408332, lr_decay=1 / 45_000, batch_size=128,
    learning_starts=100, target_update_every=Steps(60),
    epsilon=LinearEpsilon(start=1.0, end=0.05, steps=1_500), endings_per_batch=8,
)  # fmt: skip

#: The best of the fourth search of "Tuning the DQN" (``tutorial-lib tune --design lasting``,
#: trial 78 of 80), scored in seconds to a first solve that still holds at the end of 50 000
#: steps: :data:`STABLE` with a gradient step every 4 environment steps (a quarter of the
#: updates, so a step costs far less), a rate of about 1e-2 halved after 5 000 updates, 8
#: endings per batch, learning from the 100th transition, exploration down to 0.05, the target
#: copied every 99 steps. Chosen on tuning seeds 200-207 only (75th percentile 1.70 s, two
#: workers sharing two cores); measured on seeds 400-419 against SB3
#: (``benchmarks/bench_dqn.py --preset QUICK``) and, staying solved, on 420-439 (``--stability``).
QUICK = STABLE.replace(
    lr=0.00966078472757288, lr_decay=1 / 5_000, train_every=Steps(4), learning_starts=100,
    target_update_every=Steps(99), epsilon=LinearEpsilon(start=1.0, end=0.05, steps=3_000),
    endings_per_batch=8,
)  # fmt: skip

#: The best of the fifth search of "Tuning the DQN" (``tutorial-lib tune --design prompt``,
#: trial 2 of 56), which also fails a seed whose first solve takes more than 6 000 steps:
#: :data:`STABLE` with a gradient step every 2 environment steps, a rate of about 1e-2 halved
#: after 2 000 updates, 8 endings per batch, learning from the 100th transition, exploration
#: over 3 500 steps down to 0.05, the target copied every 68 steps. It was the fourth search's
#: trial 26, tried again first. Chosen on tuning seeds 200-207 only (75th percentile 2.19 s);
#: measured, with its protocol :data:`PROMPT_RUN`, on seeds 400-419 against SB3
#: (``benchmarks/bench_dqn.py --preset PROMPT``) and, staying solved, on 420-439
#: (``--stability``). The recommended recipe for CartPole-v1 (:data:`PRESETS`).
PROMPT = STABLE.replace(
    lr=0.009782027118002225, lr_decay=1 / 2_000, train_every=Steps(2), learning_starts=100,
    target_update_every=Steps(68), epsilon=LinearEpsilon(start=1.0, end=0.05, steps=3_500),
    endings_per_batch=8,
)  # fmt: skip

#: :data:`PROMPT`'s protocol: :data:`TUNED_RUN` with its greedy check tried after every
#: training episode of at least 100 steps, not only after those that reach 475. The rule is the
#: same (a mean of 475 over 100 fresh greedy episodes); only when it is tried changes. With
#: epsilon at 0.05, a greedy policy that already balances still drops some training episodes
#: early, so waiting for a training return of 475 finds its solve late; trying from a return of
#: 100 costs more checks, most of which stop within a few steps (they end as soon as the mean
#: can no longer reach 475). Chosen on fresh tuning seeds 220-259 (``benchmarks/bench_trigger.py``):
#: the lowest median seconds to solved, checks counted, of the triggers 475, 300, 200, 100, 50
#: and 0 (1.79 s against 2.28 s at 475; 50 came close, at 1.93 s).
PROMPT_RUN = TUNED_RUN.replace(eval_trigger=100)

#: :data:`TUNED` for an environment other than CartPole: the same recipe, exploring for
#: 10 000 steps (down to epsilon = 0.05) instead of 3 000. CartPole rewards every step, so
#: even a poor policy sees its reward; on Acrobot-v1 or LunarLander-v3 the reward that
#: matters (the tip over the line, a soft landing) comes only after many right actions in a
#: row, and 3 000 steps of exploration end before a random policy has found it. Chosen from
#: one run of seed 0 on each; ``benchmarks/bench_transfer.py`` measures it on seeds 500-509.
GENERAL = TUNED.replace(epsilon=LinearEpsilon(start=1.0, end=0.05, steps=10_000))

#: :data:`GENERAL` with more, smaller updates for Acrobot-v1: a gradient step at every
#: environment step (not every 4), a learning rate of 1e-3 (not 5e-3) and a target copied
#: every 125 steps (not 100). Four times the gradient steps per environment step, in fewer
#: environment steps: on tuning seeds 0-5, all six runs solved, after a median of 10 280
#: steps, against 26 510 with :data:`GENERAL` (one of whose runs took 77 811).
#: ``benchmarks/bench_transfer.py`` measures it on seeds 500-509.
ACROBOT = GENERAL.replace(train_every=Steps(1), lr=1e-3, target_update_every=Steps(125))

#: rl-baselines3-zoo's MountainCar-v0 settings, with the network held fixed for 16 steps
#: between updates (one gradient step on 1 024 transitions every 16 steps; the zoo: 8 of 128)
#: and exploration over 6 000 steps. Until the car first reaches the flag all actions look
#: alike, and an update every 2 steps redraws the greedy actions every 2 steps: in eight runs
#: so (tuning seeds 0-3) no episode reached the flag; this solved all six of seeds 0-5.
#: ``benchmarks/bench_transfer.py`` measures it on seeds 500-509.
MOUNTAINCAR = TUNED.replace(
    hidden=(256, 256), lr=4e-3, gamma=0.98, batch_size=1024, buffer_capacity=10_000,
    learning_starts=1000, train_every=Steps(16), target_update_every=Steps(600), n_step=1,
    epsilon=LinearEpsilon(start=1.0, end=0.07, steps=6_000),
)  # fmt: skip

#: The recommended :class:`DQNConfig` of each environment the book has measured
#: (``benchmarks/bench_transfer.py``; CartPole-v1's, :data:`PROMPT`, trains under
#: :data:`PROMPT_RUN`); :func:`preset_for` gives :data:`GENERAL` for others.
PRESETS = {"CartPole-v1": PROMPT, "Acrobot-v1": ACROBOT, "MountainCar-v0": MOUNTAINCAR,
           "LunarLander-v3": GENERAL}  # fmt: skip


def preset_for(env_id):
    """The recommended :class:`DQNConfig` for the Gymnasium id ``env_id``: its entry in
    :data:`PRESETS`, else :data:`GENERAL`."""
    if not isinstance(env_id, str):
        raise ArgumentError(f"env_id must be a Gymnasium id (a str), got {env_id!r}")
    return PRESETS.get(env_id, GENERAL)


#: The protocol a recipe is measured and shipped under, where it is not :data:`TUNED_RUN`.
PROTOCOLS = {GUIDE: GUIDE_RUN, PROMPT: PROMPT_RUN}


def protocol_for(config):
    """The :class:`RunConfig` that ``config`` is measured under: its entry in :data:`PROTOCOLS`
    (:data:`GUIDE_RUN` for :data:`GUIDE`, :data:`PROMPT_RUN` for :data:`PROMPT`), else
    :data:`TUNED_RUN`. For another environment, replace its ``env_id``."""
    if not isinstance(config, DQNConfig):
        raise ArgumentError(f"config must be a DQNConfig, got {config!r}")
    return PROTOCOLS.get(config, TUNED_RUN)
