"""Checks and widgets for the lab of "Q-tables" (``notebooks/02_qtable_lab.ipynb``).

- :func:`check_discretize_index` -- the student's ``discretize_index(observation, low, high, bins)``;
- :func:`check_epsilon_greedy` -- the student's ``epsilon_greedy(q_values, epsilon, rng)``;
- :class:`ScheduleExplorer` -- sliders for an epsilon schedule, redrawing its curve.
"""

import numpy as np

from tutorial_lib.exercises import ExerciseFailed, LabWidget, exercise, passed
from tutorial_lib.qtable import SCHEDULES, Discretizer

# --------------------------------------------------------------------------
# Exercise 1: the discretiser's index
# --------------------------------------------------------------------------


def _index_cases(rng, n_cases):
    """Random (observation, low, high, bins) cases, some far outside the range."""
    cases = []
    for _ in range(n_cases):
        n = int(rng.integers(1, 5))
        low = rng.uniform(-3, 0, size=n)
        high = low + rng.uniform(0.5, 4, size=n)
        bins = rng.integers(1, 7, size=n)
        # Mostly inside the range, sometimes well outside it.
        obs = rng.uniform(low - 0.3 * (high - low), high + 0.3 * (high - low))
        cases.append((obs, low, high, bins))
    return cases


@exercise("discretize_index")
def check_discretize_index(student_fn, n_cases=300, seed=0):
    """Test ``student_fn(observation, low, high, bins) -> int`` against the reference.

    The reference is :meth:`tutorial_lib.qtable.Discretizer.index`: equal-width
    bins, values outside ``[low, high]`` clipped into the edge bins, cells
    numbered in C order (the last dimension changes fastest).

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
    # A hand-made case first: two dimensions, so the numbering order shows.
    cases = [(np.array([0.1, 2.9]), np.array([-1.0, 0.0]), np.array([1.0, 3.0]), np.array([4, 3]))]
    cases += _index_cases(rng, n_cases)
    for obs, low, high, bins in cases:
        ref = Discretizer(low, high, bins)
        expected = ref.index(obs)
        try:
            got = student_fn(obs.copy(), low.copy(), high.copy(), bins.copy())
        except Exception as exc:  # report the student's error as feedback
            raise ExerciseFailed(
                f"discretize_index raised {type(exc).__name__}: {exc} for observation="
                f"{obs.round(3).tolist()}, low={low.round(3).tolist()}, "
                f"high={high.round(3).tolist()}, bins={bins.tolist()}"
            ) from exc
        if isinstance(got, bool) or not isinstance(got, int | np.integer):
            raise ExerciseFailed(f"expected an int, got {type(got).__name__} {got!r}")
        if got == expected:
            continue
        where = (
            f"observation={obs.round(3).tolist()}, low={low.round(3).tolist()}, "
            f"high={high.round(3).tolist()}, bins={bins.tolist()}"
        )
        per_dim = ref.bin_indices(obs)
        hint = ""
        outside = (obs < low) | (obs >= high)
        if got == int(np.ravel_multi_index(per_dim, bins, order="F")):
            hint = " The cells are numbered in the wrong order: the LAST dimension must change fastest (C order, like numpy.ravel_multi_index)."
        elif outside.any():
            hint = " This observation is outside [low, high] in some dimension: clip it into the first or last bin."
        elif not (0 <= got < ref.n_states):
            hint = f" The index must be in [0, {ref.n_states - 1}]."
        else:
            hint = " Check the bin width (high - low) / bins and that you floor, not round."
        raise ExerciseFailed(f"for {where}: expected {expected}, got {got}.{hint}")
    return passed("discretize_index")


# --------------------------------------------------------------------------
# Exercise 2: epsilon-greedy
# --------------------------------------------------------------------------


@exercise("epsilon_greedy")
def check_epsilon_greedy(student_fn, seed=0):
    """Test ``student_fn(q_values, epsilon, rng) -> int`` statistically.

    Checks: with ``epsilon = 0`` the best action is always taken; ties are
    broken at random (each tied action about equally often, not always the
    first); the exploration rate matches ``epsilon``; the same seed gives the
    same choices; ``rng`` is the only randomness used.

    Args:
        student_fn: the function to test.
        seed: seed of the test's generators.

    Returns:
        a message saying the answer passed.

    Raises:
        ExerciseFailed: with what was expected and what came back.
    """

    def picks(q, eps, n, s):
        rng = np.random.default_rng(s)
        out = []
        for _ in range(n):
            a = student_fn(np.array(q, dtype=float), eps, rng)
            if isinstance(a, bool) or not isinstance(a, int | np.integer):
                raise ExerciseFailed(f"expected an int action, got {type(a).__name__} {a!r}")
            if not 0 <= a < len(q):
                raise ExerciseFailed(f"expected an action in [0, {len(q) - 1}], got {a}")
            out.append(int(a))
        return np.array(out)

    q = [0.5, 2.0, -1.0, 1.9]
    greedy = picks(q, 0.0, 200, seed)
    if not np.all(greedy == 1):
        wrong = int(greedy[greedy != 1][0])
        raise ExerciseFailed(
            f"with epsilon=0 and q_values={q} expected always action 1 (the largest), "
            f"got action {wrong} in {int(np.sum(greedy != 1))} of 200 calls"
        )
    tied = picks([3.0, 1.0, 3.0, 3.0], 0.0, 3000, seed + 1)
    counts = np.bincount(tied, minlength=4)
    if counts[1] > 0:
        raise ExerciseFailed(
            f"with epsilon=0 and q_values=[3, 1, 3, 3] action 1 is never best, got it {counts[1]} times"
        )
    if counts[0] == 3000 or counts[2] == 0 or counts[3] == 0:
        raise ExerciseFailed(
            "ties are not broken at random: with q_values=[3, 1, 3, 3] expected actions 0, 2 "
            f"and 3 about 1000 times each, got counts {counts.tolist()} (np.argmax always "
            "returns the first best; pick among all the best at random with rng)"
        )
    if np.abs(counts[[0, 2, 3]] - 1000).max() > 150:
        raise ExerciseFailed(
            f"ties should be chosen equally often: expected about 1000 each of 0, 2, 3, got {counts.tolist()}"
        )
    for eps in (0.2, 0.6, 1.0):
        explored = np.mean(picks([5.0, 0.0], eps, 4000, seed + 2) == 1)
        # Action 1 is taken only when exploring and the random pick lands on it.
        if abs(explored - eps / 2) > 0.035:
            raise ExerciseFailed(
                f"with epsilon={eps} and 2 actions the worse action should be picked "
                f"epsilon/2 = {eps / 2:.2f} of the time (random action, uniform), got {explored:.3f}"
            )
    a = picks([0.0, 0.0, 0.0], 0.5, 50, 123)
    b = picks([0.0, 0.0, 0.0], 0.5, 50, 123)
    if not np.array_equal(a, b):
        raise ExerciseFailed(
            "two runs with the same seed chose different actions: use only the rng "
            "argument for randomness (no random.random or np.random.rand)"
        )
    return passed("epsilon_greedy")


# --------------------------------------------------------------------------
# Widget: the epsilon-schedule explorer
# --------------------------------------------------------------------------


class ScheduleExplorer(LabWidget):
    """Sliders for an epsilon schedule and the curve they give.

    Each control is an attribute, so code (and tests) can set it as a
    student would: ``explorer.kind.value = "linear"`` redraws the curve.

    Args:
        episodes: number of episodes plotted, an integer ``>= 2``.

    Attributes:
        kind: dropdown of the schedule (``"log10"``, ``"exponential"``, ``"linear"``).
        start: slider of the starting value.
        floor: slider of the floor.
        log_decay: ``decay`` of the log10 schedule (the guide: 0.995).
        exp_decay: factor per episode of the exponential schedule.
        duration: episodes of the linear schedule's decay.
        summary: text under the plot saying when the floor is reached.
        values: the current curve, one value per episode.
        floor_episode: first episode at the floor, or ``None``.
        widget: the whole explorer as one ipywidgets box.
    """

    def __init__(self, episodes=300):
        import ipywidgets as w
        from matplotlib.figure import Figure

        if episodes < 2:
            raise ValueError(f"episodes must be an integer >= 2, got {episodes!r}")
        self.episodes = int(episodes)
        style = {"description_width": "110px"}
        self.kind = w.Dropdown(options=list(SCHEDULES), value="log10", description="schedule")
        self.start = w.FloatSlider(
            1.0, min=0.05, max=1.0, step=0.05, description="start", style=style
        )
        self.floor = w.FloatSlider(
            0.01, min=0.0, max=0.5, step=0.01, description="floor", style=style
        )
        self.log_decay = w.FloatLogSlider(
            0.995, base=10, min=-3, max=0, step=0.05, description="log10 decay", style=style
        )
        self.exp_decay = w.FloatSlider(
            0.97, min=0.8, max=0.999, step=0.001, readout_format=".3f",
            description="exp. factor", style=style,
        )  # fmt: skip
        self.duration = w.IntSlider(
            100, min=1, max=self.episodes, description="linear duration", style=style
        )
        self.summary = w.HTML()
        self.output = w.Output()
        self._figure = Figure(figsize=(6, 3))
        self._axes = self._figure.add_subplot()
        controls = [
            self.kind,
            self.start,
            self.floor,
            self.log_decay,
            self.exp_decay,
            self.duration,
        ]
        for control in controls:
            control.observe(lambda _change: self.redraw(), names="value")
        self.widget = w.HBox([w.VBox(controls + [self.summary]), self.output])
        self.redraw()

    def _values(self):
        start = self.start.value
        floor = min(self.floor.value, start)
        kind = self.kind.value
        episodes = range(self.episodes)
        if kind == "log10":
            return np.array(
                [SCHEDULES[kind](e, start, floor, self.log_decay.value) for e in episodes]
            )
        if kind == "exponential":
            return np.array(
                [SCHEDULES[kind](e, start, floor, self.exp_decay.value) for e in episodes]
            )
        return np.array([SCHEDULES[kind](e, start, floor, self.duration.value) for e in episodes])

    def redraw(self):
        """Recompute the curve from the controls and redraw the plot."""

        kind = self.kind.value
        self.log_decay.disabled = kind != "log10"
        self.exp_decay.disabled = kind != "exponential"
        self.duration.disabled = kind != "linear"
        self.values = self._values()
        floor = min(self.floor.value, self.start.value)
        at_floor = np.flatnonzero(self.values <= floor + 1e-12)
        self.floor_episode = int(at_floor[0]) if at_floor.size else None
        explore = float(np.sum(self.values))
        if self.floor_episode is None:
            text = f"Does not reach its floor of {floor:.2f} within {self.episodes} episodes."
        else:
            text = f"Reaches its floor of {floor:.2f} at episode {self.floor_episode}."
        self.summary.value = (
            f"{text}<br>Expected random actions per step, summed over the episodes: {explore:.1f}"
        )
        ax = self._axes
        ax.clear()
        ax.plot(self.values, color="C0")
        ax.axhline(floor, color="0.6", lw=0.8, ls="--")
        if self.floor_episode is not None:
            ax.axvline(self.floor_episode, color="C3", lw=0.8)
        ax.set(xlabel="episode", ylabel="epsilon", ylim=(-0.02, 1.02), title=f"{kind} schedule")
        self._figure.tight_layout()
        self.show_figure(self._figure)
