"""Tabular methods, the page: its figures and quoted numbers.

The page ``book/04_tabular.md`` calls these functions; :func:`items` calls the same ones, in
page order, for ``tutorial-lib figures``. Planning on FrozenLake-v1, Monte Carlo against
TD(0) on the random walk (Sutton & Barto, Example 6.2), SARSA, Q-learning and Expected SARSA
on CliffWalking-v1 (Example 6.6), and exploration measured on the cliff.
"""

import gymnasium
import matplotlib.pyplot as plt
import numpy as np

from tutorial_lib.control import greedy_path, q_learning_episode
from tutorial_lib.control_runs import control_runs
from tutorial_lib.experiments import Item
from tutorial_lib.experiments.plots import running_mean
from tutorial_lib.planning import (
    greedy,
    linear_solve_v,
    model_of,
    policy_evaluation,
    policy_iteration,
    uniform_policy,
    value_iteration,
)
from tutorial_lib.prediction import random_walk_episode, rms_errors, td0_update, true_values

#: The discount of the FrozenLake section.
LAKE_GAMMA = 0.99
#: Step sizes of the random-walk study: Sutton & Barto's, Example 6.2.
TD_ALPHAS = (0.05, 0.1, 0.15)
MC_ALPHAS = (0.01, 0.02, 0.03, 0.04)
#: CliffWalking-v1's start state (bottom left) and its shape.
CLIFF_START = 36
CLIFF_SHAPE = (4, 12)
#: The three control methods, with the label the page's figures give them.
METHODS = {"sarsa": "SARSA", "q_learning": "Q-learning", "expected_sarsa": "Expected SARSA"}
#: The exploration rules of the last section, each with SARSA on the cliff.
EXPLORATIONS = {
    "epsilon-greedy, epsilon = 0.1": dict(exploration="epsilon", epsilon=0.1),
    "GLIE, epsilon = 0.1 x 10 / (10 + k)": dict(exploration="glie", epsilon=0.1, glie_scale=10.0),
    "softmax, temperature 1": dict(exploration="softmax", temperature=1.0),
    "greedy, optimistic Q = 0": dict(exploration="epsilon", epsilon=0.0, initial_q=0.0),
}

# FrozenLake's actions are left, down, right, up; CliffWalking's up, right, down, left.
LAKE_ARROWS = {0: (-1, 0), 1: (0, -1), 2: (1, 0), 3: (0, 1)}


def frozen_lake():
    """FrozenLake-v1 (4 x 4, slippery) and its model ``P``."""
    env = gymnasium.make("FrozenLake-v1")
    return env, model_of(env)


# --------------------------------------------------------------------------
# Planning
# --------------------------------------------------------------------------


def planning_results(P, gamma=LAKE_GAMMA):
    """Policy evaluation of the random policy, policy iteration and value iteration on ``P``."""
    return {
        "random": policy_evaluation(P, uniform_policy(P), gamma),
        "pi": policy_iteration(P, gamma),
        "vi": value_iteration(P, gamma),
    }


def planning_numbers(P, results, gamma=LAKE_GAMMA):
    """The planning section's glued numbers (``tabular_...``)."""
    random, pi, vi = results["random"], results["pi"], results["vi"]
    exact = linear_solve_v(P, uniform_policy(P), gamma)
    return {
        "tabular_eval_sweeps": random.sweeps,
        "tabular_eval_vs_solve": float(np.abs(random.v - exact).max()),
        "tabular_random_start": float(random.v[0]),
        "tabular_pi_iterations": pi.iterations,
        "tabular_pi_sweeps": pi.sweeps,
        "tabular_vi_sweeps": vi.sweeps,
        "tabular_pi_vi_same_actions": int((pi.policy == vi.policy).sum()),
        "tabular_pi_vi_max_diff": float(np.abs(pi.v - vi.v).max()),
        "tabular_optimal_start": float(vi.v[0]),
        "tabular_lake_gamma": gamma,
    }


def _draw_lake(ax, env, v, policy=None, title=""):
    desc = env.unwrapped.desc.astype(str)
    rows, cols = desc.shape
    ax.imshow(v.reshape(rows, cols), cmap="Blues", vmin=0, vmax=1)
    for s in range(rows * cols):
        r, c = divmod(s, cols)
        letter = desc[r, c]
        if letter in "HG":
            ax.text(c, r, "hole" if letter == "H" else "goal", ha="center", va="center",
                    color="tab:red" if letter == "H" else "tab:green", fontsize=9)  # fmt: skip
            continue
        ax.text(c, r + 0.3, f"{v[s]:.2f}", ha="center", va="center", fontsize=8)
        if policy is not None:
            dx, dy = LAKE_ARROWS[int(policy[s])]
            ax.arrow(c - 0.2 * dx, r + 0.2 * dy - 0.1, 0.4 * dx, -0.4 * dy, head_width=0.12,
                     length_includes_head=True, color="k")  # fmt: skip
    ax.set(xticks=[], yticks=[], title=title)


def plot_planning(env, results):
    """Left: the random policy's values. Middle: v* and its greedy policy. Right: convergence."""
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6))
    _draw_lake(axes[0], env, results["random"].v, title="random policy: v_pi")
    vi = results["vi"]
    _draw_lake(axes[1], env, vi.v, vi.policy, title="value iteration: v* and its greedy policy")
    axes[2].semilogy(results["random"].deltas, label="policy evaluation (random policy)")
    axes[2].semilogy(results["pi"].deltas, label="policy iteration (all evaluations)")
    axes[2].semilogy(vi.deltas, label="value iteration")
    axes[2].set(xlabel="sweeps over the states", ylabel="largest change of a value")
    axes[2].legend(fontsize=7)
    fig.tight_layout()
    return fig


def lake_q_learning(env, episodes=2000, alpha=0.1, epsilon=0.1, gamma=LAKE_GAMMA, seed=0):
    """Q-learning from experience on the same lake: the learned Q-table after ``episodes``."""
    rng = np.random.default_rng(seed)
    q = np.zeros((env.observation_space.n, env.action_space.n))
    q_learning_episode(env, q, alpha, gamma, epsilon, rng, seed=seed)
    for _ in range(episodes - 1):
        q_learning_episode(env, q, alpha, gamma, epsilon, rng)
    return q


def lake_q_learning_numbers(P, q, results, gamma=LAKE_GAMMA):
    """How Q-learning's greedy policy compares with the planned one (``tabular_ql_...``)."""
    learned = greedy(q)
    value = linear_solve_v(P, np.eye(q.shape[1])[learned], gamma)
    optimal = results["vi"].v
    return {
        "tabular_ql_start_value": float(value[0]),
        "tabular_ql_max_value_gap": float(np.abs(value - optimal).max()),
        "tabular_ql_q_start": float(q[0].max()),
    }


# --------------------------------------------------------------------------
# Prediction: the random walk
# --------------------------------------------------------------------------


def random_walk_study(n_runs=100, episodes=100, seed=0):
    """RMS error against episodes for every step size, averaged over runs.

    Every run draws its episodes once; TD and Monte Carlo learn from the same ones.

    Returns:
        dict from ``("td" | "mc", alpha)`` to the mean RMS error after each episode
        (``episodes + 1`` values, the first before any).
    """
    rng = np.random.default_rng(seed)
    runs = [[random_walk_episode(rng) for _ in range(episodes)] for _ in range(n_runs)]
    study = {}
    for method, alphas in (("td", TD_ALPHAS), ("mc", MC_ALPHAS)):
        for alpha in alphas:
            study[method, alpha] = np.mean([rms_errors(method, alpha, e) for e in runs], axis=0)
    return study


def td_values_after(episode_counts=(0, 1, 10, 100), alpha=0.1, seed=0):
    """One TD(0) run's estimates of the five cells after each of ``episode_counts`` episodes."""
    rng = np.random.default_rng(seed)
    v = np.zeros(7)
    v[1:-1] = 0.5
    snapshots = {}
    for k in range(max(episode_counts) + 1):
        if k in episode_counts:
            snapshots[k] = v[1:-1].copy()
        states, rewards = random_walk_episode(rng)
        for t, reward in enumerate(rewards):
            td0_update(v, states[t], reward, states[t + 1], t == len(rewards) - 1, alpha)
    return snapshots


def random_walk_numbers(study):
    """The best (lowest final) error of each method and its step size (``tabular_td_...``)."""
    numbers = {}
    for method in ("td", "mc"):
        finals = {alpha: curve[-1] for (m, alpha), curve in study.items() if m == method}
        best = min(finals, key=finals.get)
        numbers[f"tabular_{method}_best_rms"] = float(finals[best])
        numbers[f"tabular_{method}_best_alpha"] = best
    return numbers


def plot_random_walk(study, snapshots):
    """Left: TD's estimates after some episodes. Right: RMS error against episodes."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    cells = np.arange(1, 6)
    for k, v in snapshots.items():
        axes[0].plot(cells, v, "o-", label=f"after {k} episodes")
    axes[0].plot(cells, true_values(), "k--", label="true values")
    axes[0].set(xticks=cells, xticklabels=list("ABCDE"), xlabel="state", ylabel="estimated value",
                title="TD(0), alpha = 0.1, one run")  # fmt: skip
    axes[0].legend(fontsize=7)
    for (method, alpha), curve in study.items():
        style = "-" if method == "td" else "--"
        axes[1].plot(curve, style, label=f"{method.upper()}, alpha = {alpha}")
    axes[1].set(xlabel="episodes", ylabel="RMS error (mean of 100 runs)",
                title="Monte Carlo (dashed) against TD(0) (solid)")  # fmt: skip
    axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# Control: the cliff
# --------------------------------------------------------------------------


def cliff():
    """CliffWalking-v1's model ``P``."""
    return model_of(gymnasium.make("CliffWalking-v1"))


def cliff_study(P, n_runs=100, episodes=500, seed=0):
    """:func:`~tutorial_lib.control_runs.control_runs` of each method, epsilon 0.1, alpha 0.5."""
    return {m: control_runs(P, m, CLIFF_START, n_runs, episodes, alpha=0.5, epsilon=0.1,
                            seed=seed) for m in METHODS}  # fmt: skip


def path_lengths(P, runs):
    """The steps of each run's greedy path from the start, None where it never reaches the goal."""
    lengths = []
    for q in runs.q:
        states, reached = greedy_path(P, q, CLIFF_START)
        lengths.append(len(states) - 1 if reached else None)
    return lengths


def cliff_numbers(P, study, last=100):
    """Online returns over the ``last`` episodes and greedy paths (``tabular_cliff_...``).

    For every method the mean return and the length of the greedy path of the mean Q-table;
    for Q-learning the runs whose greedy path is the 13-step edge; for SARSA the runs whose
    greedy policy reaches the goal and the median length of their paths.
    """
    numbers = {"tabular_cliff_runs": len(next(iter(study.values())).returns)}
    for method, runs in study.items():
        numbers[f"tabular_cliff_{method}_return"] = float(runs.returns[:, -last:].mean())
        states, _ = greedy_path(P, runs.q.mean(axis=0), CLIFF_START)
        numbers[f"tabular_cliff_{method}_mean_q_path"] = len(states) - 1
    numbers["tabular_cliff_q_learning_edge_runs"] = path_lengths(P, study["q_learning"]).count(13)
    reached = [n for n in path_lengths(P, study["sarsa"]) if n is not None]
    numbers["tabular_cliff_sarsa_reached"] = len(reached)
    numbers["tabular_cliff_sarsa_median_path"] = float(np.median(reached))
    return numbers


def plot_cliff_returns(study, window=10):
    """Sum of rewards per episode, mean over the runs, smoothed over ``window`` episodes."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for method, runs in study.items():
        ax.plot(running_mean(runs.returns.mean(axis=0), window), label=METHODS[method])
    n_runs = len(next(iter(study.values())).returns)
    ax.set(xlabel="episodes", ylabel="sum of rewards during episode", ylim=(-100, 0),
           title=f"CliffWalking-v1, epsilon = 0.1, alpha = 0.5: mean of {n_runs} runs, "
           f"running mean of {window} episodes")  # fmt: skip
    ax.title.set_fontsize(9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_cliff_paths(P, study):
    """The grid, the cliff, and the greedy path of each method's mean Q-table over the runs."""
    rows, cols = CLIFF_SHAPE
    fig, ax = plt.subplots(figsize=(9, 3.4))
    ax.add_patch(plt.Rectangle((0.5, rows - 1.5), cols - 2, 1, color="0.6"))
    ax.text(cols / 2 - 0.5, rows - 1, "the cliff (-100, back to the start)", ha="center",
            va="center")  # fmt: skip
    ax.text(0, rows - 1, "S", ha="center", va="center", fontsize=12)
    ax.text(cols - 1, rows - 1, "G", ha="center", va="center", fontsize=12)
    for i, (method, runs) in enumerate(study.items()):
        states, _ = greedy_path(P, runs.q.mean(axis=0), CLIFF_START)
        r, c = np.divmod(np.array(states), cols)
        offset = (i - 1) * 0.12
        ax.plot(
            c + offset, r + offset, "o-", ms=3, label=f"{METHODS[method]}: {len(states) - 1} steps"
        )
    ax.set(xlim=(-0.5, cols - 0.5), ylim=(rows - 0.5, -0.5), xticks=[], yticks=[], aspect="equal")
    ax.grid(False)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------
# Exploration
# --------------------------------------------------------------------------


def exploration_study(P, n_runs=100, episodes=500, seed=0, sarsa_runs=None):
    """SARSA on the cliff with each rule of :data:`EXPLORATIONS` (alpha 0.5).

    Args:
        sarsa_runs: the epsilon = 0.1 SARSA runs of :func:`cliff_study`, to reuse.
    """
    study = {}
    for name, kwargs in EXPLORATIONS.items():
        if sarsa_runs is not None and kwargs == dict(exploration="epsilon", epsilon=0.1):
            study[name] = sarsa_runs
            continue
        study[name] = control_runs(P, "sarsa", CLIFF_START, n_runs, episodes, alpha=0.5,
                                   seed=seed, **kwargs)  # fmt: skip
    return study


def exploration_numbers(P, study, last=100):
    """Online return over the first and the last ``last`` episodes, runs at the 13-step path."""
    keys = ("epsilon", "glie", "softmax", "optimistic")
    numbers = {}
    for key, runs in zip(keys, study.values(), strict=True):
        lengths = path_lengths(P, runs)
        numbers[f"tabular_explore_{key}_first"] = float(runs.returns[:, :last].mean())
        numbers[f"tabular_explore_{key}_last"] = float(runs.returns[:, -last:].mean())
        numbers[f"tabular_explore_{key}_edge_runs"] = sum(n == 13 for n in lengths)
    return numbers


def plot_exploration(study, window=10):
    """SARSA's sum of rewards per episode with each exploration rule."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for name, runs in study.items():
        ax.plot(running_mean(runs.returns.mean(axis=0), window), label=name)
    ax.set(xlabel="episodes", ylabel="sum of rewards during episode", ylim=(-100, 0),
           title="SARSA on the cliff: four ways to explore")  # fmt: skip
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def items(quick=False):
    """Yield the page's figures and numbers, in page order.

    Args:
        quick: 10 runs instead of 100 and fewer episodes, to check the plumbing.

    Yields:
        :class:`~tutorial_lib.experiments.Item` objects.
    """
    n_runs, episodes, lake_episodes = (10, 100, 300) if quick else (100, 500, 2000)
    env, P = frozen_lake()
    results = planning_results(P)
    yield Item("planning", figure=plot_planning(env, results), numbers=planning_numbers(P, results))
    q = lake_q_learning(env, episodes=lake_episodes)
    yield Item("lake_q_learning", numbers=lake_q_learning_numbers(P, q, results))
    study = random_walk_study(n_runs=n_runs)
    yield Item("random_walk", figure=plot_random_walk(study, td_values_after()),
               numbers=random_walk_numbers(study))  # fmt: skip
    cliff_P = cliff()
    control = cliff_study(cliff_P, n_runs, episodes)
    yield Item("cliff_returns", figure=plot_cliff_returns(control),
               numbers=cliff_numbers(cliff_P, control))  # fmt: skip
    yield Item("cliff_paths", figure=plot_cliff_paths(cliff_P, control))
    explore = exploration_study(cliff_P, n_runs, episodes, sarsa_runs=control["sarsa"])
    yield Item("exploration", figure=plot_exploration(explore),
               numbers=exploration_numbers(cliff_P, explore))  # fmt: skip
