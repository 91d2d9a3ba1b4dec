"""Checks and widgets for the lab of "The Bellman update" (``notebooks/03_bellman_lab.ipynb``).

- :func:`check_bellman_target` -- the student's ``bellman_target(reward, next_q_values, terminated, gamma)``;
- :class:`BellmanStepper` -- a button that applies one Q-learning update on the
  corridor MDP and redraws the table.
"""

import numpy as np

from tutorial_lib.bellman import TabularQLearner, bellman_target, corridor, q_value_iteration
from tutorial_lib.exercises import ExerciseFailed, LabWidget, exercise, passed


def _fmt(x):
    return np.array2string(np.asarray(x, dtype=float), precision=3, separator=", ")


@exercise("bellman_target")
def check_bellman_target(student_fn, n_cases=200, seed=0):
    """Test ``student_fn(reward, next_q_values, terminated, gamma)`` against the reference.

    Cases: single transitions (``next_q_values`` of shape ``(n_actions,)``) and
    batches (shape ``(B, n_actions)``), terminated or not, several gammas.
    A wrong answer is compared with the usual mistakes (no cut at
    termination, the cut inverted, the max over the wrong axis, gamma
    forgotten) to say which one it is.

    Args:
        student_fn: the function to test.
        n_cases: number of random cases.
        seed: seed of the cases.

    Returns:
        a message saying the answer passed.

    Raises:
        ExerciseFailed: with the first failing case and a diagnosis.
    """
    rng = np.random.default_rng(seed)
    cases = [(1.0, np.array([2.0, 5.0]), False, 0.9), (1.0, np.array([2.0, 5.0]), True, 0.9)]
    for i in range(n_cases):
        gamma = float(rng.choice([0.0, 0.5, 0.9, 0.99, 1.0]))
        n_actions = int(rng.integers(2, 5))
        if i % 2 == 0:
            cases.append(
                (float(rng.normal()), rng.normal(size=n_actions), bool(rng.random() < 0.4), gamma)
            )
        else:
            # Batch sizes different from n_actions, so a wrong axis cannot go unnoticed.
            b = int(rng.integers(5, 9))
            cases.append(
                (rng.normal(size=b), rng.normal(size=(b, n_actions)), rng.random(b) < 0.4, gamma)
            )

    for reward, next_q, terminated, gamma in cases:
        expected = np.asarray(bellman_target(reward, next_q, terminated, gamma))
        what = (
            f"reward={_fmt(reward)}, next_q_values={_fmt(next_q)}, "
            f"terminated={np.asarray(terminated).tolist()}, gamma={gamma}"
        )
        try:
            got = student_fn(
                np.copy(reward) if np.ndim(reward) else reward,
                next_q.copy(),
                np.copy(terminated) if np.ndim(terminated) else terminated,
                gamma,
            )
        except Exception as exc:  # report the student's error as feedback
            hint = ""
            if next_q.ndim == 2:
                hint = (
                    " For a batch, next_q_values has shape (B, n_actions): take the max over "
                    "the LAST axis (the actions), next_q_values.max(axis=-1)."
                )
            raise ExerciseFailed(
                f"bellman_target raised {type(exc).__name__}: {exc} for {what}.{hint}"
            ) from exc
        got_arr = np.asarray(got, dtype=float)
        if got_arr.shape != expected.shape:
            hint = ""
            if next_q.ndim == 2:
                hint = " Take the max over the LAST axis (the actions): next_q_values.max(axis=-1)."
            raise ExerciseFailed(
                f"for {what}: expected shape {expected.shape}, got shape {got_arr.shape}.{hint}"
            )
        if np.allclose(got_arr, expected, atol=1e-9):
            continue
        done = np.asarray(terminated, dtype=float)
        best = next_q.max(axis=-1)
        mistakes = {
            "the bootstrap term is not cut where terminated is true (target = reward there)": (
                reward + gamma * best
            ),
            "the cut is inverted: bootstrap only where terminated is false": (
                reward + gamma * done * best
            ),
            "gamma is missing in front of the max": reward + (1 - done) * best,
            "this is the min, not the max, of next_q_values": (
                reward + gamma * (1 - done) * next_q.min(axis=-1)
            ),
            "this is the mean, not the max, of next_q_values": (
                reward + gamma * (1 - done) * next_q.mean(axis=-1)
            ),
        }
        hint = next((m for m, v in mistakes.items() if np.allclose(got_arr, v, atol=1e-9)), None)
        hint = f" It looks like {hint}." if hint else ""
        raise ExerciseFailed(f"for {what}: expected {_fmt(expected)}, got {_fmt(got_arr)}.{hint}")
    return passed("bellman_target")


class BellmanStepper(LabWidget):
    """Step through Q-learning on the corridor one update at a time.

    Each click of :attr:`step_button` applies one update
    (:meth:`tutorial_lib.bellman.TabularQLearner.step`), then redraws the
    Q-table with the changed cell highlighted, writes out the arithmetic of
    the update and the largest error against the exact Q*.

    Args:
        n_states: cells of the corridor, an integer ``>= 1``.
        gamma: discount factor in [0, 1].
        alpha: learning rate in (0, 1].
        epsilon: exploration probability in [0, 1].
        seed: seed of the learner.

    Attributes:
        learner: the :class:`~tutorial_lib.bellman.TabularQLearner` being stepped.
        q_star: the exact Q* of the corridor, from :func:`q_value_iteration`.
        step_button: applies one update.
        run_button: applies 100 updates.
        reset_button: starts again from an all-zero table.
        table: HTML of the current Q-table.
        explanation: HTML of the last update's arithmetic.
        last: the last :class:`~tutorial_lib.bellman.Transition`, or ``None``.
        widget: the whole stepper as one ipywidgets box.
    """

    def __init__(self, n_states=4, gamma=0.9, alpha=0.5, epsilon=0.3, seed=0):
        import ipywidgets as w

        self.mdp = corridor(n_states)
        self._args = {"gamma": gamma, "alpha": alpha, "epsilon": epsilon, "seed": seed}
        self.q_star = q_value_iteration(self.mdp, gamma).q
        self.step_button = w.Button(description="one update", button_style="primary")
        self.run_button = w.Button(description="100 updates")
        self.reset_button = w.Button(description="reset")
        self.table = w.HTML()
        self.explanation = w.HTML()
        self.step_button.on_click(lambda _b: self.step(1))
        self.run_button.on_click(lambda _b: self.step(100))
        self.reset_button.on_click(lambda _b: self.reset())
        self.widget = w.VBox(
            [
                w.HBox([self.step_button, self.run_button, self.reset_button]),
                self.table,
                self.explanation,
            ]
        )
        self.reset()

    @property
    def max_error(self):
        """Largest ``|Q - Q*|`` over the table."""
        return float(np.abs(self.learner.q - self.q_star).max())

    def reset(self):
        """Start again from an all-zero table."""
        self.learner = TabularQLearner(self.mdp, **self._args)
        self.last = None
        self.redraw()

    def step(self, n=1):
        """Apply ``n`` updates and redraw.

        Args:
            n: number of updates.
        """
        for _ in range(n):
            self.last = self.learner.step()
        self.redraw()

    def redraw(self):
        """Redraw the table and the explanation of the last update."""
        names = self.mdp.action_names
        q, t = self.learner.q, self.last
        rows = []
        for s in range(self.mdp.n_states):
            cells = []
            for a in range(self.mdp.n_actions):
                mark = t is not None and (s, a) == (t.state, t.action)
                style = ' style="background:#ffe08a;font-weight:bold"' if mark else ""
                cells.append(
                    f"<td{style}>{q[s, a]:.3f}</td><td style='color:#888'>{self.q_star[s, a]:.3f}</td>"
                )
            rows.append(f"<tr><td>{s}</td>{''.join(cells)}</tr>")
        head = "".join(f"<th>Q(s, {n})</th><th style='color:#888'>Q*(s, {n})</th>" for n in names)
        self.table.value = (
            f"<table><tr><th>state</th>{head}</tr>{''.join(rows)}</table>"
            f"<p>updates: {self.learner.updates}; largest error |Q - Q*| = {self.max_error:.4f}</p>"
        )
        if t is None:
            self.explanation.value = "<p>No update yet: every Q-value starts at 0.</p>"
            return
        gamma, alpha = self.learner.gamma, self.learner.alpha
        if t.terminated:
            target = f"target = r = {t.reward:g} (the episode ended: no future term)"
        else:
            target = (
                f"target = r + &gamma; max<sub>a'</sub> Q({t.next_state}, a') = {t.reward:g} + "
                f"{gamma:g} &times; {(t.target - t.reward) / gamma if gamma else 0.0:.3f} = {t.target:.3f}"
            )
        self.explanation.value = (
            f"<p>In state {t.state} took <b>{names[t.action]}</b>, got reward {t.reward:g}, "
            f"reached state {t.next_state}{' (episode over)' if t.terminated else ''}.<br>"
            f"{target}<br>Q({t.state}, {names[t.action]}) &larr; (1 - {alpha:g}) &times; {t.old_q:.3f} "
            f"+ {alpha:g} &times; {t.target:.3f} = {t.new_q:.3f}</p>"
        )
