"""The training loops' progress bar: a run that stops early ends its bar as done, saying why."""

import io

import pytest
import tqdm.notebook

from tutorial_lib import _progress
from tutorial_lib._progress import progress_bar


def lines(stream):
    """What a terminal shows of tqdm's output: each redraw starts with a carriage return."""
    return [line for line in stream.getvalue().replace("\n", "\r").split("\r") if line]


def test_a_bar_that_stops_early_for_a_reason_ends_full_and_says_it(monkeypatch):
    out = io.StringIO()
    monkeypatch.setattr("sys.stderr", out)
    with progress_bar(400, "DQN", stopped_early=lambda: "solved at episode 158") as bar:
        bar.update(158)
    last = lines(out)[-1]
    assert last.startswith("DQN: 100%") and "158/158" in last
    assert "solved at episode 158" in last


def test_a_bar_stopped_by_an_error_stays_unfinished(monkeypatch):
    out = io.StringIO()
    monkeypatch.setattr("sys.stderr", out)
    with pytest.raises(KeyboardInterrupt):
        with progress_bar(400, "DQN", stopped_early=lambda: "solved at episode 158") as bar:
            bar.update(158)
            raise KeyboardInterrupt
    last = lines(out)[-1]
    assert "158/400" in last and "solved" not in last


def test_a_finished_bar_or_one_without_a_reason_is_left_as_it_is(monkeypatch):
    out = io.StringIO()
    monkeypatch.setattr("sys.stderr", out)

    def never_asked():
        raise AssertionError("a bar that reached its total has no reason to give")

    with progress_bar(5, "full", stopped_early=never_asked) as bar:
        bar.update(5)
    with progress_bar(400, "no reason", stopped_early=lambda: None) as bar:
        bar.update(10)
    shown = lines(out)
    assert any(line.startswith("full: 100%") and "5/5" in line for line in shown)
    assert "10/400" in shown[-1]


def test_a_disabled_bar_prints_nothing(monkeypatch):
    out = io.StringIO()
    monkeypatch.setattr("sys.stderr", out)
    with progress_bar(400, "DQN", enabled=False, stopped_early=lambda: "solved") as bar:
        bar.update(3)
    assert out.getvalue() == ""


def test_in_a_notebook_the_widget_ends_green_and_full(monkeypatch):
    # In a kernel tqdm.auto is tqdm.notebook's widget bar; it turns red ("danger") when
    # closed short of its total, which is what a solved run's bar looked like.
    monkeypatch.setattr(_progress, "tqdm", tqdm.notebook.tqdm)
    with progress_bar(400, "DQN", stopped_early=lambda: "solved at episode 158") as bar:
        bar.update(158)
    _, widget_bar, text = bar.container.children
    text = text.value.replace("\u2007", " ")  # tqdm pads the HTML with figure spaces
    assert widget_bar.bar_style == "success"
    assert widget_bar.value == widget_bar.max == 158
    assert "158/158" in text and "solved at episode 158" in text
    with pytest.raises(KeyboardInterrupt):
        with progress_bar(400, "DQN", stopped_early=lambda: "solved") as bar:
            bar.update(158)
            raise KeyboardInterrupt
    assert bar.container.children[1].bar_style == "danger"
