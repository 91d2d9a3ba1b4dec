"""Checks for the lab of "Tuning the DQN" (``notebooks/08_tuning_lab.ipynb``): a search designed.

The lab tunes an agent cheap enough to tune in seconds: TD(0) or constant-alpha Monte Carlo
learning the values of Sutton & Barto's random walk (the chapter *Tabular methods: planning,
Monte Carlo and TD*), scored by the RMS error of its values after :data:`EPISODES` episodes
(:func:`walk_error`). A seed decides the episodes, so a score is noisy, like a DQN's.

- :func:`check_objective` -- the student's Optuna ``objective(trial)``;
- :func:`check_study` -- the study the search wrote, in a journal file;
- :func:`check_heldout_errors` -- the winner retrained on the held-out seeds;
- :func:`check_expected_error` -- the number to report for the winner;
- :func:`check_score_with_failures` -- ``score_with_failures(steps, budget)``, the chapter's
  objective (a median, a failure counted at the budget);
- :class:`WinnersCurseExplorer` -- a widget: how optimistic the best of many noisy trials is.

Each check names the usual mistake a wrong answer points to: tuning on the held-out seeds,
reporting the best trial's own score, dropping failures.
"""

import math
from pathlib import Path

import numpy as np

from tutorial_lib._validate import check_choice, check_positive_int, check_range
from tutorial_lib.exercises import ExerciseFailed, LabWidget, exercise, passed
from tutorial_lib.prediction import random_walk_episode, rms_errors

#: The seeds a trial of the lab's search trains on (the chapter's first three tuning seeds).
TUNING_SEEDS = range(200, 203)
#: The seeds the winner is judged on: no trial uses them (the chapter's report seeds).
REPORT_SEEDS = range(300, 320)
#: Episodes of one training run.
EPISODES = 50
#: The search space: ``method`` and ``alpha`` (log scale) with these choices and bounds.
METHODS = ("td", "mc")
ALPHA_RANGE = (0.01, 1.0)
#: Trials the lab's search must have run at least.
MIN_TRIALS = 30


def walk_error(method, alpha, seed, episodes=EPISODES):
    """Train ``method`` with step size ``alpha`` on the random walk; the RMS error at the end.

    One training run: ``episodes`` episodes of the five-state random walk drawn from
    ``numpy.random.default_rng(seed)``, values learned from 0.5 by TD(0) (``"td"``) or
    constant-alpha Monte Carlo (``"mc"``); returns the RMS error of the five values against the
    true ones after the last episode. Lower is better.
    """
    method = check_choice("method", method, METHODS)
    alpha = check_range("alpha", alpha, 0.0, 1.0, low_open=True)
    seed = check_positive_int("seed", seed, minimum=0)
    episodes = check_positive_int("episodes", episodes)
    rng = np.random.default_rng(seed)
    runs = [random_walk_episode(rng) for _ in range(episodes)]
    return float(rms_errors(method, alpha, runs)[-1])


def mean_error(method, alpha, seeds):
    """The mean of :func:`walk_error` over ``seeds``: the lab's score of a configuration."""
    return float(np.mean([walk_error(method, alpha, seed) for seed in seeds]))


def _fixed_trial(params):
    import optuna

    return optuna.trial.FixedTrial(dict(params))


def _candidates(method, alpha):
    """What the usual mistakes would return for the configuration ``(method, alpha)``."""
    tuning = [walk_error(method, alpha, s) for s in TUNING_SEEDS]
    report = [walk_error(method, alpha, s) for s in REPORT_SEEDS]
    return {
        "the held-out seeds (REPORT_SEEDS) were used: a search must never train on the seeds "
        "its winner is judged on; use TUNING_SEEDS": float(np.mean(report)),
        "only one seed was used: average over every seed of TUNING_SEEDS": tuning[0],
        "the best seed was returned: average over the seeds, min() makes every configuration "
        "look lucky": min(tuning),
        "the median was returned: this lab's objective is the mean over the seeds": float(
            np.median(tuning)
        ),
        "the error was not averaged but summed: divide by the number of seeds": float(
            np.sum(tuning)
        ),
    }


def _diagnose(got, mistakes):
    hint = next((m for m, v in mistakes.items() if math.isclose(got, v, rel_tol=1e-9)), None)
    return f" It looks like {hint}." if hint else ""


#: Configurations the objective is checked on.
_CASES = ({"method": "td", "alpha": 0.1}, {"method": "mc", "alpha": 0.03},
          {"method": "td", "alpha": 0.5})  # fmt: skip


@exercise("objective")
def check_objective(objective):
    """Test the student's ``objective(trial)`` on fixed trials of the lab's search space.

    It must draw ``method`` (a choice of ``"td"``, ``"mc"``) and ``alpha`` (a float), train
    :func:`walk_error` on each of :data:`TUNING_SEEDS` and return the mean error.
    """
    results = []
    for params in _CASES:
        try:
            got = objective(_fixed_trial(params))
        except ValueError as error:
            if "not found" in str(error) or "not contained" in str(error):
                raise ExerciseFailed(
                    "the objective must draw exactly two hyperparameters, named 'method' "
                    "(trial.suggest_categorical) and 'alpha' (trial.suggest_float); "
                    f"Optuna said: {error}"
                ) from error
            raise ExerciseFailed(f"objective raised ValueError: {error} on {params}") from error
        except NotImplementedError:
            raise
        except Exception as error:  # the student's error, as feedback
            raise ExerciseFailed(
                f"objective raised {type(error).__name__}: {error} on {params}"
            ) from error
        if not isinstance(got, int | float | np.floating) or isinstance(got, bool):
            raise ExerciseFailed(f"objective must return a number, got {got!r} on {params}")
        results.append(float(got))
    wrong = [
        (params, got) for params, got in zip(_CASES, results, strict=True)
        if not math.isclose(got, mean_error(params["method"], params["alpha"], TUNING_SEEDS),
                            rel_tol=1e-9, abs_tol=1e-12)
    ]  # fmt: skip
    if wrong:
        # a mistake is named only if it gives every answer the objective gave
        mistakes = [_candidates(p["method"], p["alpha"]) for p in _CASES]
        pairs = list(zip(results, mistakes, strict=True))
        hint = next(
            (m for m in mistakes[0] if all(math.isclose(g, c[m], rel_tol=1e-9) for g, c in pairs)),
            None,
        )
        params, got = wrong[0]
        expected = mean_error(params["method"], params["alpha"], TUNING_SEEDS)
        raise ExerciseFailed(
            f"on {params}: expected the mean error over seeds {list(TUNING_SEEDS)}, "
            f"{expected:.6f}, got {got:.6f}." + (f" It looks like {hint}." if hint else "")
        )
    return passed("objective")


@exercise("study")
def check_study(study, journal):
    """Test the student's search: minimising, at least :data:`MIN_TRIALS` complete trials of
    the lab's objective, stored in the journal file ``journal``."""
    import optuna

    from tutorial_lib.tune import open_storage

    if not isinstance(study, optuna.Study):
        raise ExerciseFailed(f"study must be an optuna.Study, got {type(study).__name__}")
    if study.direction != optuna.study.StudyDirection.MINIMIZE:
        raise ExerciseFailed(
            "the study maximises: the score is an error, lower is better, so the search must "
            "minimise (direction='minimize'); maximising looks for the worst configuration"
        )
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if len(complete) < MIN_TRIALS:
        raise ExerciseFailed(
            f"the study has {len(complete)} complete trials; run at least {MIN_TRIALS}"
        )
    journal = Path(journal)
    if not journal.exists():
        raise ExerciseFailed(f"there is no journal file {journal}: store the study there")
    names = optuna.get_all_study_names(open_storage(journal))
    if study.study_name not in names:
        raise ExerciseFailed(
            f"the journal file {journal} holds no study {study.study_name!r} (it holds "
            f"{names}): create the study with storage=tune.open_storage(journal)"
        )
    stored = optuna.load_study(study_name=study.study_name, storage=open_storage(journal))
    if len(stored.trials) != len(study.trials):
        raise ExerciseFailed("the study in the journal file is not the study you ran")
    for trial in (complete[0], complete[-1], study.best_trial):
        method, alpha = trial.params.get("method"), trial.params.get("alpha")
        if method not in METHODS or not ALPHA_RANGE[0] <= alpha <= ALPHA_RANGE[1]:
            raise ExerciseFailed(
                f"trial {trial.number} has params {trial.params}: the search space is method "
                f"in {METHODS} and alpha in {ALPHA_RANGE}"
            )
        expected = mean_error(method, alpha, TUNING_SEEDS)
        if not math.isclose(trial.value, expected, rel_tol=1e-9):
            raise ExerciseFailed(
                f"trial {trial.number} scored {trial.value:.6f}, the objective gives "
                f"{expected:.6f}: run the study with the objective checked above."
                + _diagnose(trial.value, _candidates(method, alpha))
            )
    return passed("study")


def _as_errors(values, name):
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise ExerciseFailed(f"{name} must be a list of numbers: {error}") from error
    if array.ndim != 1:
        raise ExerciseFailed(f"{name} must be a flat list of numbers, got shape {array.shape}")
    return array


@exercise("heldout_errors")
def check_heldout_errors(heldout_errors, study):
    """Test the winner's errors on the held-out seeds: one per seed of :data:`REPORT_SEEDS`."""
    got = _as_errors(heldout_errors, "heldout_errors")
    best = study.best_params
    expected = np.array([walk_error(best["method"], best["alpha"], s) for s in REPORT_SEEDS])
    tuning = np.array([walk_error(best["method"], best["alpha"], s) for s in TUNING_SEEDS])
    if len(got) == len(tuning) and np.allclose(got, tuning):
        raise ExerciseFailed(
            "these are the winner's errors on the tuning seeds, the seeds that chose it: "
            "judge it on REPORT_SEEDS, which no trial used"
        )
    if len(got) != len(expected):
        raise ExerciseFailed(
            f"expected one error per held-out seed ({len(expected)} seeds, REPORT_SEEDS), "
            f"got {len(got)}"
        )
    if not np.allclose(got, expected, rtol=1e-9):
        others = [t for t in study.trials if t.params and t.number != study.best_trial.number]
        for trial in others:
            p = trial.params
            if np.allclose(got, [walk_error(p["method"], p["alpha"], s) for s in REPORT_SEEDS]):
                raise ExerciseFailed(
                    f"these are trial {trial.number}'s errors, not the winner's: train "
                    "study.best_params on the held-out seeds"
                )
        raise ExerciseFailed(
            f"expected walk_error(method, alpha, seed) of study.best_params {best} for each "
            f"seed of REPORT_SEEDS, starting {expected[:3].round(6).tolist()}, got "
            f"{got[:3].round(6).tolist()}"
        )
    return passed("heldout_errors")


@exercise("expected_error")
def check_expected_error(expected_error, study, heldout_errors):
    """Test the number reported for the winner: its mean error on the held-out seeds."""
    if not isinstance(expected_error, int | float | np.floating) or isinstance(
        expected_error, bool
    ):
        raise ExerciseFailed(f"expected_error must be a number, got {expected_error!r}")
    got = float(expected_error)
    errors = _as_errors(heldout_errors, "heldout_errors")
    if math.isclose(got, study.best_value, rel_tol=1e-9):
        raise ExerciseFailed(
            "this is the best trial's own score, study.best_value: it won because its score "
            "was the lowest of many noisy ones, so it is optimistic (the winner's curse). "
            "Report its mean error on the held-out seeds"
        )
    mistakes = {
        "the best held-out seed: report the mean over all of them": float(errors.min()),
        "the median: the lab's score is the mean over the seeds": float(np.median(errors)),
    }
    if not math.isclose(got, float(errors.mean()), rel_tol=1e-9):
        raise ExerciseFailed(
            f"expected the mean of heldout_errors, {errors.mean():.6f}, got {got:.6f}."
            + _diagnose(got, mistakes)
        )
    return passed("expected_error")


def _reference_score(steps, budget):
    return float(np.median([budget if s is None else min(s, budget) for s in steps]))


_SCORE_CASES = (
    ([2_715, 5_362, 2_866], 20_000),
    ([2_459, None, None], 20_000),
    ([None, 3_000, 4_000, 5_000], 10_000),
    ([None, None, None], 5_000),
    ([1_200], 5_000),
)


@exercise("score_with_failures")
def check_score_with_failures(score_fn):
    """Test ``score_fn(steps, budget)``: the median, a failure (``None``) counted as ``budget``."""
    for steps, budget in _SCORE_CASES:
        try:
            got = score_fn(list(steps), budget)
        except NotImplementedError:
            raise
        except Exception as error:
            raise ExerciseFailed(
                f"score_with_failures raised {type(error).__name__}: {error} on "
                f"steps={list(steps)}, budget={budget}"
            ) from error
        expected = _reference_score(steps, budget)
        try:
            got = float(got)
        except (TypeError, ValueError):
            raise ExerciseFailed(f"score_with_failures must return a number, got {got!r}") from None
        if math.isclose(got, expected):
            continue
        solved = [s for s in steps if s is not None]
        filled = [budget if s is None else s for s in steps]
        mistakes = {
            "the failures were left out: a configuration could then look good by failing; "
            "count each failure (None) as the budget": float(np.median(solved))
            if solved
            else math.nan,
            "the mean was taken: the chapter's objective is the median over the seeds": float(
                np.mean(filled)
            ),
        }
        raise ExerciseFailed(
            f"on steps={list(steps)}, budget={budget}: expected {expected:g}, got {got:g}."
            + _diagnose(got, mistakes)
        )
    return passed("score_with_failures")


class WinnersCurseExplorer(LabWidget):
    """A widget: how much better the best of many noisy trials looks than it is.

    A made-up search, repeated many times: ``trials`` configurations whose true scores are
    spread with standard deviation ``spread``, each measured as the mean of ``seeds`` seeds,
    one seed's score off its configuration's truth by a normal noise of standard deviation 1.
    The plot shows, over the repeated searches, the winner's measured score (what the search
    reports) against its true score (what it does on new seeds); ``summary`` gives their mean
    gap, the winner's curse. Move the sliders and press "Run".

    Args:
        trials: the trials slider's starting value, 2 to 200.
        seeds: the seeds slider's starting value, 1 to 20.
        spread: the spread of the true scores between configurations, ``>= 0``.
        searches: searches repeated for the plot.
        seed: seed of the simulation.

    Attributes:
        trials, seeds: the sliders.
        run_button: the "Run" button.
        summary: HTML of the mean measured and true score of the winner.
        gap: the mean of measured minus true score of the winner, after the last run.
        widget: the whole explorer as one ipywidgets box.
    """

    def __init__(self, trials=40, seeds=3, spread=0.5, searches=2_000, seed=0):
        import ipywidgets as w

        check_range("trials", check_positive_int("trials", trials, minimum=2), 2, 200)
        check_range("seeds", check_positive_int("seeds", seeds), 1, 20)
        self.spread = check_range("spread", spread, 0.0, math.inf)
        self.searches = check_positive_int("searches", searches)
        self.seed = check_positive_int("seed", seed, minimum=0)
        self.trials = w.IntSlider(trials, min=2, max=200, step=2, description="trials")
        self.seeds = w.IntSlider(seeds, min=1, max=20, description="seeds")
        self.run_button = w.Button(description="Run")
        self.summary = w.HTML()
        self.output = w.Output()
        self.gap = math.nan
        self.run_button.on_click(lambda _button: self.run())
        self.widget = w.VBox(
            [w.HBox([self.trials, self.seeds, self.run_button]), self.summary, self.output]
        )
        self.run()

    def simulate(self, trials, seeds):
        """Measured and true score of the winner (lowest measured) of each repeated search."""
        rng = np.random.default_rng(self.seed)
        truth = rng.normal(0.0, self.spread, size=(self.searches, trials))
        measured = truth + rng.normal(0.0, 1.0 / math.sqrt(seeds), size=truth.shape)
        best = measured.argmin(axis=1)
        rows = np.arange(self.searches)
        return measured[rows, best], truth[rows, best]

    def run(self):
        """Simulate the searches for the sliders' values; redraw; return the mean gap."""
        from matplotlib.figure import Figure

        trials, seeds = int(self.trials.value), int(self.seeds.value)
        measured, true = self.simulate(trials, seeds)
        self.gap = float((measured - true).mean())
        fig = Figure(figsize=(6, 3))
        ax = fig.add_subplot()
        bins = np.linspace(min(measured.min(), true.min()), max(measured.max(), true.max()), 40)
        ax.hist(measured, bins=bins, alpha=0.6, label="the winner's own score")
        ax.hist(true, bins=bins, alpha=0.6, label="its true score (new seeds)")
        ax.set(xlabel="score (lower is better)", ylabel="searches",
               title=f"best of {trials} trials, {seeds} seed(s) each")  # fmt: skip
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        self.summary.value = (
            f"The winner's own score: <b>{measured.mean():.2f}</b> on average; on new seeds: "
            f"<b>{true.mean():.2f}</b>. It looks <b>{-self.gap:.2f}</b> better than it is."
        )
        self.show_figure(fig)
        return self.gap
