"""Checks for the lab of "Tabular methods" (``notebooks/04_tabular_lab.ipynb``).

- :func:`check_policy_evaluation` -- the student's ``policy_evaluation(P, policy, gamma)``;
- :func:`check_value_iteration` -- ``value_iteration(P, gamma)``;
- :func:`check_sarsa_target` -- ``sarsa_target(reward, next_q_values, next_action,
  terminated, gamma)``;
- :func:`check_discounted_returns` -- ``discounted_returns(rewards, gamma)``, the Monte
  Carlo returns.

Each runs the answer on cases where the usual mistakes give a different number, and a wrong
answer is compared with those mistakes to say which one it is.
"""

import gymnasium
import numpy as np

from tutorial_lib.control import sarsa_target
from tutorial_lib.exercises import ExerciseFailed, LabWidget, exercise, passed
from tutorial_lib.planning import linear_solve_v, uniform_policy, value_iteration
from tutorial_lib.prediction import discounted_returns


def _fmt(x):
    return np.array2string(np.asarray(x, dtype=float), precision=4, separator=", ")


def ending_model():
    """A three-state model where a terminating transition leads into a state worth something.

    From state 0, action 0 ends the episode with reward 1 in state 1 (the next state of a
    terminating transition is where the episode stopped, not a place to go on from); action
    1 costs 0.1 and goes on to state 1 or stays, each with probability 1/2. State 1 pays 1 and moves to state 2, which ends.
    A method that forgets to stop at a terminating transition counts state 1's value twice.
    """
    return {
        0: {0: [(1.0, 1, 1.0, True)], 1: [(0.5, 1, -0.1, False), (0.5, 0, -0.1, False)]},
        1: {0: [(1.0, 2, 1.0, False)], 1: [(1.0, 2, 1.0, False)]},
        2: {0: [(1.0, 2, 0.0, True)], 1: [(1.0, 2, 0.0, True)]},
    }


def _values(P, policy, gamma, cut=True, use_max=False, weigh=True, sweeps=2000):
    """Sweeps of the Bellman equations with one of the usual mistakes switched on."""
    v = np.zeros(len(P))
    for _ in range(sweeps):
        q = np.zeros((len(P), len(P[0])))
        for s in P:
            for a in P[s]:
                for prob, s2, r, done in P[s][a]:
                    future = 0.0 if (done and cut) else gamma * v[s2]
                    q[s, a] += (prob if weigh else 1.0) * (r + future)
        v = q.max(axis=1) if use_max else (policy * q).sum(axis=1)
        v = np.clip(v, -1e6, 1e6)  # a mistake can diverge: keep it a number to compare
    return v


def _cases():
    lake = gymnasium.make("FrozenLake-v1").unwrapped.P
    ending = ending_model()
    skewed = np.array([[0.7, 0.1, 0.1, 0.1]] * 16)
    return [
        ("the three-state model of exercise 1", ending, np.array([[0.5, 0.5]] * 3), 0.9),
        ("FrozenLake-v1, the random policy", lake, uniform_policy(lake), 0.9),
        ("FrozenLake-v1, mostly left", lake, skewed, 0.5),
    ]


def _diagnose(got, mistakes):
    hint = next((m for m, v in mistakes.items() if np.allclose(got, v, atol=1e-4)), None)
    return f" It looks like {hint}." if hint else ""


def _check_shape(got, expected, where, one):
    """Raise ``ExerciseFailed`` unless ``got`` has ``expected``'s shape (``one``: of what)."""
    if got.shape != expected.shape:
        raise ExerciseFailed(
            f"{where}: expected one {one}, shape {expected.shape}, got shape {got.shape}"
        )


def _call(student_fn, name, what, *args):
    try:
        got = student_fn(*args)
    except Exception as exc:  # report the student's error as feedback
        raise ExerciseFailed(f"{name} raised {type(exc).__name__}: {exc} on {what}") from exc
    return np.asarray(got, dtype=float)


@exercise("policy_evaluation")
def check_policy_evaluation(student_fn):
    """Test ``student_fn(P, policy, gamma)`` (returns ``v``) against the exact linear solve.

    Returns:
        a message saying the answer passed.

    Raises:
        ExerciseFailed: with the first failing case and a diagnosis.
    """
    for what, P, policy, gamma in _cases():
        expected = linear_solve_v(P, policy, gamma)
        got = _call(student_fn, "policy_evaluation", what, P, policy.copy(), gamma)
        _check_shape(got, expected, f"on {what}", "value per state")
        if np.allclose(got, expected, atol=1e-6):
            continue
        mistakes = {
            "the future is not cut after a terminating transition: bootstrap from 0 "
            "where terminated is true": _values(P, policy, gamma, cut=False),
            "this is the max over the actions (value iteration), not the policy's average "
            "sum_a pi(a|s) ...": _values(P, policy, gamma, use_max=True),
            "the outcomes are not weighted by their probabilities p(s', r | s, a)": _values(
                P, policy, gamma, weigh=False
            ),
            "gamma is missing in front of v(s')": _values(P, policy, 1.0),
        }
        raise ExerciseFailed(
            f"on {what} (gamma {gamma}): expected v = {_fmt(expected)}, got {_fmt(got)}."
            + _diagnose(got, mistakes)
        )
    return passed("policy_evaluation")


@exercise("value_iteration")
def check_value_iteration(student_fn):
    """Test ``student_fn(P, gamma)`` (returns ``v``) against the library's value iteration.

    Returns:
        a message saying the answer passed.

    Raises:
        ExerciseFailed: with the first failing case and a diagnosis.
    """
    cases = _cases()
    for what, P, _, gamma in [*cases[:2], ("FrozenLake-v1", cases[1][1], None, 0.99)]:
        expected = value_iteration(P, gamma, theta=1e-12).v
        got = _call(student_fn, "value_iteration", what, P, gamma)
        _check_shape(got, expected, f"on {what}", "value per state")
        if np.allclose(got, expected, atol=1e-6):
            continue
        uniform = uniform_policy(P)
        mistakes = {
            "the future is not cut after a terminating transition: bootstrap from 0 "
            "where terminated is true": _values(P, uniform, gamma, cut=False, use_max=True),
            "this averages over the actions (policy evaluation of the random policy): "
            "take the max over actions": _values(P, uniform, gamma),
            "the outcomes are not weighted by their probabilities p(s', r | s, a)": _values(
                P, uniform, gamma, use_max=True, weigh=False
            ),
        }
        raise ExerciseFailed(
            f"on {what} (gamma {gamma}): expected v* = {_fmt(expected)}, got {_fmt(got)}."
            + _diagnose(got, mistakes)
        )
    return passed("value_iteration")


@exercise("sarsa_target")
def check_sarsa_target(student_fn, n_cases=100, seed=0):
    """Test ``student_fn(reward, next_q_values, next_action, terminated, gamma)`` on single
    transitions.

    Returns:
        a message saying the answer passed.

    Raises:
        ExerciseFailed: with the first failing case and a diagnosis.
    """
    rng = np.random.default_rng(seed)
    cases = [(-1.0, np.array([-5.0, -2.0, -9.0, -4.0]), 0, False, 1.0),
             (-1.0, np.array([-5.0, -2.0, -9.0, -4.0]), 3, True, 1.0)]  # fmt: skip
    for _ in range(n_cases):
        next_q = rng.normal(size=4).round(2)
        # The next action is rarely the best one here, so SARSA and Q-learning differ.
        a = int(rng.choice(np.flatnonzero(next_q < next_q.max())))
        cases.append((round(float(rng.normal()), 2), next_q, a, bool(rng.random() < 0.3),
                      float(rng.choice([0.5, 0.9, 1.0]))))  # fmt: skip
    for reward, next_q, a, done, gamma in cases:
        expected = sarsa_target(reward, next_q, a, done, gamma)
        what = (f"reward={reward}, next_q_values={_fmt(next_q)}, next_action={a}, "
                f"terminated={done}, gamma={gamma}")  # fmt: skip
        got = _call(student_fn, "sarsa_target", what, reward, next_q.copy(), a, done, gamma)
        if got.shape != ():
            raise ExerciseFailed(f"for {what}: expected one number, got shape {got.shape}")
        if np.isclose(got, expected, atol=1e-9):
            continue
        cut = 0.0 if done else 1.0
        mistakes = {
            "this is Q-learning's target: the max of next_q_values instead of "
            "next_q_values[next_action], the action the agent will really take": (
                reward + gamma * cut * next_q.max()
            ),
            "the bootstrap term is not cut where terminated is true (target = reward there)": (
                reward + gamma * next_q[a]
            ),
            "gamma is missing in front of Q(s', a')": reward + cut * next_q[a],
            "this is the mean of next_q_values, not the value of next_action": (
                reward + gamma * cut * next_q.mean()
            ),
        }
        raise ExerciseFailed(
            f"for {what}: expected {expected:.4f}, got {float(got):.4f}." + _diagnose(got, mistakes)
        )
    return passed("sarsa_target")


@exercise("discounted_returns")
def check_discounted_returns(student_fn):
    """Test ``student_fn(rewards, gamma)`` (the returns ``G_0 .. G_{T-1}``) on short episodes.

    Returns:
        a message saying the answer passed.

    Raises:
        ExerciseFailed: with the first failing case and a diagnosis.
    """
    cases = [([0.0, 0.0, 1.0], 0.9), ([1.0, 2.0, 3.0, 4.0], 0.5), ([-1.0] * 5, 0.9),
             ([2.0], 0.9), ([1.0, 0.0, -1.0, 2.0, 0.5], 1.0)]  # fmt: skip
    for rewards, gamma in cases:
        expected = discounted_returns(rewards, gamma)
        what = f"rewards={rewards}, gamma={gamma}"
        got = _call(student_fn, "discounted_returns", what, list(rewards), gamma)
        _check_shape(got, expected, f"for {what}", "return per step")
        if np.allclose(got, expected, atol=1e-9):
            continue
        forwards, g = [], 0.0
        for r in rewards:
            g = r + gamma * g
            forwards.append(g)
        mistakes = {
            "the returns are accumulated forwards (from the first reward) instead of "
            "backwards from the end: G_t = R_{t+1} + gamma G_{t+1} needs G_{t+1} first": forwards,
            "the returns are in reverse order: returns[t] must be G_t, the return after "
            "step t": expected[::-1],
            "gamma is missing (or 1)": discounted_returns(rewards, 1.0),
            "gamma also multiplies the first reward: G_t = R_{t+1} + gamma R_{t+2} + ...": (
                gamma * expected
            ),
        }
        raise ExerciseFailed(
            f"for {what}: expected {_fmt(expected)}, got {_fmt(got)}." + _diagnose(got, mistakes)
        )
    return passed("discounted_returns")


class CliffExplorer(LabWidget):
    """A widget: SARSA against Q-learning on the cliff, for an epsilon you choose.

    Press "Run" (or call :meth:`run`) and both methods learn CliffWalking-v1 with the
    epsilon of the slider, ``n_runs`` runs each side by side; the plot shows each method's
    online return per episode (the mean over the runs, smoothed over 10 episodes), and
    ``summary`` the mean over the last 100 episodes. With epsilon near 0 the two methods
    learn the same path; the larger it is, the further SARSA keeps from the edge.

    Args:
        epsilon: the slider's starting value, in [0, 0.3].
        n_runs: runs of each method, an integer ``>= 1``.
        episodes: episodes of each run, an integer ``>= 100``.
        seed: seed of the runs.

    Attributes:
        epsilon: the slider of the exploration probability.
        run_button: the "Run" button.
        summary: HTML of each method's mean return over the last 100 episodes.
        means: those means, by method, after the last run.
        widget: the whole explorer as one ipywidgets box.
    """

    METHODS = ("sarsa", "q_learning")

    def __init__(self, epsilon=0.1, n_runs=20, episodes=300, seed=0):
        import ipywidgets as w

        from tutorial_lib._validate import check_positive_int, check_range

        check_range("epsilon", epsilon, 0.0, 0.3)
        self.n_runs = check_positive_int("n_runs", n_runs)
        self.episodes = check_positive_int("episodes", episodes, minimum=100)
        self.seed = check_positive_int("seed", seed, minimum=0)
        self.model = _cliff_model()
        self.epsilon = w.FloatSlider(epsilon, min=0.0, max=0.3, step=0.05, description="epsilon")
        self.run_button = w.Button(description="Run")
        self.summary = w.HTML()
        self.output = w.Output()
        self.means = {}
        self.run_button.on_click(lambda _button: self.run())
        self.widget = w.VBox([w.HBox([self.epsilon, self.run_button]), self.summary, self.output])
        self.run()

    def run(self):
        """Learn with both methods at the slider's epsilon; redraw; return the means."""
        from matplotlib.figure import Figure

        from tutorial_lib.control_runs import control_runs

        epsilon = float(self.epsilon.value)
        fig = Figure(figsize=(6, 3))
        ax = fig.add_subplot()
        for method in self.METHODS:
            runs = control_runs(self.model, method, start=36, n_runs=self.n_runs,
                                episodes=self.episodes, epsilon=epsilon, seed=self.seed)  # fmt: skip
            returns = runs.returns.mean(axis=0)
            self.means[method] = float(returns[-100:].mean())
            smooth = np.convolve(returns, np.ones(10) / 10, mode="valid")
            ax.plot(np.arange(10, len(returns) + 1), smooth, label=method.replace("_", "-"))
        ax.set(xlabel="episode", ylabel="return per episode", ylim=(-100, 0),
               title=f"the cliff, epsilon = {epsilon:.2f}, {self.n_runs} runs")  # fmt: skip
        ax.legend(loc="lower right")
        fig.tight_layout()
        self.summary.value = "Mean return over the last 100 episodes: " + ", ".join(
            f"{method.replace('_', '-')} <b>{mean:.1f}</b>" for method, mean in self.means.items()
        )
        self.show_figure(fig)
        return dict(self.means)


def _cliff_model():
    from tutorial_lib.planning import model_of

    env = gymnasium.make("CliffWalking-v1")
    try:
        return model_of(env)
    finally:
        env.close()
