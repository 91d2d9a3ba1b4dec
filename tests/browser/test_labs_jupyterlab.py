"""Work through every lab in a real JupyterLab, in headless Chromium, as a student would.

The test starts JupyterLab (the book's environment, ``teaching/jupyter_lab_config.py``: the
settings ``make lab`` uses, nothing fetched online) on a free port with a token, on copies
of the labs in a temporary folder, so running them writes nothing into ``notebooks/``. It is
a real server with real kernels, stopped at the end. For each lab in ``notebooks/`` it opens
the notebook, runs all cells from the Run menu and checks what the page then shows:

* every code cell ran (its prompt holds an execution count) and the kernel is idle;
* no output holds a traceback or an error;
* every widget rendered: no "Error displaying widget", no error widget;
* every figure is an image that loaded (no ``<Figure size ...>`` text where a plot should be);
* no progress bar ended red (unfinished), as a run that stopped because it solved once did;

then it uses one widget of the lab (:data:`INTERACTIONS`: moves a slider, clicks a button)
and sees its output change. It opens the Q-table lab in Jupyter Notebook 7 too, and checks
that its explorer's plot is an image there as well. Last, it opens one lab's student copy (made by nbgrader, as
``make labs`` makes them), runs it, and checks that the first unanswered exercise says "not
answered yet" rather than showing a traceback.

A screenshot of each lab after its run is saved in ``_build/screenshots/labs/``.
"""

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from chromium import start_chromium, stop_chromium, wait_for
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys

REPO = Path(__file__).resolve().parents[2]
LABS = sorted((REPO / "notebooks").glob("*_lab.ipynb"))
CONFIG = REPO / "teaching" / "jupyter_lab_config.py"
SCREENSHOTS = REPO / "_build" / "screenshots" / "labs"
STUDENT_LAB = "01_gym_setup_lab"  # the lab whose student copy is opened

sys.path.insert(0, str(REPO / "teaching"))
import release_labs  # noqa: E402

SERVER_START_S = 90  # a cold start on two busy cores
RUN_ALL_S = 240  # the slowest lab runs in about 20 s under nbmake


def topic(lab):
    """``02_qtable_lab`` -> ``qtable``: the key of a lab's interaction."""
    return re.fullmatch(r"\d+_(.+)_lab", Path(lab).stem).group(1)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LabServer:
    """A JupyterLab server on ``root``, started in its own process group."""

    def __init__(self, root, scratch):
        self.root, self.port, self.token = Path(root), free_port(), secrets.token_hex(16)
        settings = scratch / "settings" / "@jupyterlab" / "notebook-extension"
        settings.mkdir(parents=True)
        # every cell in the page (JupyterLab otherwise leaves far-away cells out of it)
        (settings / "tracker.jupyterlab-settings").write_text(json.dumps({"windowingMode": "none"}))
        # Jupyter's own folders in scratch space, so no user configuration or kernel spec of
        # this machine's user is read; the kernel is this environment's python3.
        env = {k: v for k, v in os.environ.items() if not k.startswith(("JUPYTER", "MPLBACKEND"))}
        for name in ("JUPYTER_CONFIG_DIR", "JUPYTER_DATA_DIR", "JUPYTER_RUNTIME_DIR", "IPYTHONDIR"):
            env[name] = str(scratch / name.lower())
        command = [
            sys.executable, "-m", "jupyterlab", "--no-browser", f"--config={CONFIG}",
            f"--ServerApp.root_dir={self.root}", f"--port={self.port}",
            "--ServerApp.port_retries=0", f"--IdentityProvider.token={self.token}",
            f"--LabApp.user_settings_dir={scratch / 'settings'}",
            f"--LabApp.workspaces_dir={scratch / 'workspaces'}",
        ]  # fmt: skip
        if os.geteuid() == 0:
            command.append("--allow-root")
        self.log_path = scratch / "jupyterlab.log"
        with open(self.log_path, "w") as log:
            self.process = subprocess.Popen(
                command, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
            )
        self.url = f"http://127.0.0.1:{self.port}"
        self._wait_until_up()

    def log(self):
        return self.log_path.read_text()[-4000:]

    def _wait_until_up(self):
        deadline = time.monotonic() + SERVER_START_S
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                pytest.fail(f"JupyterLab exited with {self.process.returncode}:\n{self.log()}")
            try:
                with urllib.request.urlopen(f"{self.url}/api/status?token={self.token}", timeout=5):
                    return
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.5)
        self.stop()
        pytest.fail(f"JupyterLab did not answer within {SERVER_START_S} s:\n{self.log()}")

    def notebook_url(self, path, front_end="lab"):
        if front_end == "notebook 7":
            return f"{self.url}/notebooks/{path}?token={self.token}"
        # reset: a fresh workspace, not every notebook opened so far reopened beside it
        return f"{self.url}/lab/tree/{path}?reset&token={self.token}"

    def api(self, method, path):
        request = urllib.request.Request(f"{self.url}/api/{path}?token={self.token}", method=method)
        with urllib.request.urlopen(request, timeout=30) as answer:
            body = answer.read()
        return json.loads(body) if body else None

    def shut_down_kernels(self):
        """End every notebook's session and kernel (a lab's kernel is done once it is tested)."""
        for session in self.api("GET", "sessions"):
            self.api("DELETE", f"sessions/{session['id']}")

    def stop(self):
        """Stop the server and its kernels (SIGTERM to the group, then SIGKILL)."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGTERM)
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.process.pid, signal.SIGKILL)  # kernels still running, if any
        except ProcessLookupError:
            pass
        self.process.wait()


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("labs")
    for lab in LABS:
        shutil.copy(lab, root / lab.name)
    course = release_labs.write_course(
        tmp_path_factory.mktemp("course"), [REPO / "notebooks" / f"{STUDENT_LAB}.ipynb"]
    )
    copy = release_labs.generate(course, STUDENT_LAB, database=False)
    (root / "student").mkdir()
    shutil.copy(copy, root / "student" / copy.name)
    lab_server = LabServer(root, tmp_path_factory.mktemp("jupyter"))
    yield lab_server
    lab_server.stop()


@pytest.fixture(scope="module")
def browser():
    chromium, profile = start_chromium(window_size="1400,1000")
    yield chromium
    stop_chromium(chromium, profile)


def code_cells_in(path):
    return sum(cell["cell_type"] == "code" for cell in json.loads(path.read_text())["cells"])


def open_notebook(browser, server, path, front_end="lab"):
    """Open ``path`` (relative to the server's root) and wait for its kernel to be idle."""
    browser.get(server.notebook_url(path, front_end))
    ready = wait_for(browser, """
        const panel = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden)');
        const kernel = panel && panel.querySelector('.jp-KernelName, .jp-Toolbar-kernelName');
        const status = panel && panel.querySelector('.jp-Notebook-ExecutionIndicator');
        return kernel && /Python/.test(kernel.textContent) && status
            && status.dataset.status === 'idle';""", 120)  # fmt: skip
    assert ready, f"{path}: the notebook or its kernel did not come up\n{server.log()}"


def run_all_cells(browser):
    """Run > Run All Cells, from the menu, as a student would; wait until the run has begun."""
    for _attempt in range(3):  # a click while JupyterLab is still laying out may be lost
        [menu] = [e for e in browser.find_elements(By.CSS_SELECTOR, ".lm-MenuBar-item")
                  if e.text == "Run"]  # fmt: skip
        menu.click()
        item = wait_for(browser, """
            return document.querySelector('.lm-Menu-item[data-command="runmenu:run-all"]');""",
            10)  # fmt: skip
        assert item is not None, "the Run menu has no 'Run All Cells'"
        item.click()
        if wait_for(browser, RUN_BEGUN, 15):
            return
    raise AssertionError("Run All Cells did not start a run")


# Whether a code cell of the open notebook is running, queued or has run.
RUN_BEGUN = """
    const panel = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden)');
    return panel && [...panel.querySelectorAll('.jp-CodeCell .jp-InputPrompt')]
        .some(p => p.textContent.trim() !== '[ ]:');"""


# The prompts of the open notebook's code cells once nothing runs or waits any more.
PROMPTS_WHEN_IDLE = """
    const panel = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden)');
    const indicator = panel && panel.querySelector('.jp-Notebook-ExecutionIndicator');
    if (!indicator) return false;
    const status = indicator.dataset.status;
    const prompts = [...panel.querySelectorAll('.jp-CodeCell .jp-InputPrompt')]
        .map(p => p.textContent.trim());
    const busy = prompts.some(p => p === '[*]:');
    return status === 'idle' && !busy && prompts;"""

# What the open notebook's outputs show, for the checks.
OUTPUTS = """
    const panel = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden)');
    const outputs = [...panel.querySelectorAll('.jp-OutputArea-output')];
    const text = o => o.textContent.replace(/\\u2007/g, ' ');
    return {
        errors: outputs.filter(o => o.dataset.mimeType === 'application/vnd.jupyter.stderr'
                                    && /Traceback|\\w+Error\\b/.test(text(o))).map(text),
        figure_texts: outputs.map(text).filter(t => /<Figure size/.test(t)),
        widget_errors: [...panel.querySelectorAll('.jupyter-widgets-error-widget')].length
                       + outputs.filter(o => /Error displaying widget/.test(text(o))).length,
        widgets: panel.querySelectorAll('.jp-OutputArea-output .jupyter-widgets').length,
        images: [...panel.querySelectorAll('.jp-OutputArea-output img')]
                    .map(i => i.complete && i.naturalWidth > 0),
        red_bars: panel.querySelectorAll('.progress-bar-danger, .widget-progress .bar-danger,'
                                         + ' [class*="progress"][class*="danger"]').length,
    };"""


def outputs(browser):
    return browser.execute_script(OUTPUTS)


def wait_until_idle(browser, what, timeout=RUN_ALL_S):
    prompts = wait_for(browser, PROMPTS_WHEN_IDLE, timeout)
    assert prompts, f"{what}: still running after {timeout} s"
    return prompts


# --- one widget per lab: what to do with it, and what should change ------------------------


def widget_of_cell(browser, source_start):
    """The rendered widget of the code cell whose source starts with ``source_start``."""
    for cell in browser.find_elements(By.CSS_SELECTOR, ".jp-CodeCell"):
        source = cell.find_element(By.CSS_SELECTOR, ".jp-InputArea-editor").text
        if source.startswith(source_start):
            widgets = cell.find_elements(By.CSS_SELECTOR, ".jp-OutputArea-output .jupyter-widgets")
            assert widgets, f"the cell {source_start!r} shows no widget"
            return cell
    raise AssertionError(f"no code cell starts with {source_start!r}")


def slider(cell, label):
    for element in cell.find_elements(By.CSS_SELECTOR, ".widget-slider"):
        if element.find_element(By.CSS_SELECTOR, ".widget-label").text == label:
            return element
    raise AssertionError(f"no slider {label!r}")


def press_on_slider(cell, label, key):
    """Focus the slider's handle and press ``key``, as a keyboard user moves it."""
    handle = slider(cell, label).find_element(By.CSS_SELECTOR, ".noUi-handle")
    handle.click()
    handle.send_keys(key)


def readout(cell, label):
    return slider(cell, label).find_element(By.CSS_SELECTOR, ".widget-readout").text


def button(cell, text):
    [found] = [b for b in cell.find_elements(By.CSS_SELECTOR, "button") if b.text == text]
    return found


def _read_all(cell, css, prop):
    """``prop`` of every element under ``cell`` matching ``css``, read in one script: a widget
    that redraws replaces its image between a find and a read, which made a stale reference."""
    script = (
        "return Array.from(arguments[0].querySelectorAll(arguments[1])).map(e => e[arguments[2]]);"
    )
    return cell.parent.execute_script(script, cell, css, prop)


def images_of(cell):
    return _read_all(cell, "img", "src")


def html_of(cell, css=".widget-html-content"):
    return _read_all(cell, css, "innerHTML")


def changed(browser, before, now, what, timeout=60):
    """Wait until ``now()`` differs from ``before``; return it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        after = now()
        if after != before:
            return after
        time.sleep(0.2)
    raise AssertionError(f"{what}: nothing changed within {timeout} s")


def gym_setup(browser):
    """The episode player: the frame slider one frame back shows another frame."""
    cell = widget_of_cell(browser, "player = EpisodePlayer")
    before = (readout(cell, "frame"), images_of(cell))
    press_on_slider(cell, "frame", Keys.ARROW_LEFT)
    return before, changed(browser, before, lambda: (readout(cell, "frame"), images_of(cell)),
                           "the episode player's frame")  # fmt: skip


def qtable(browser):
    """The schedule explorer: raising the floor redraws the curve and its summary."""
    cell = widget_of_cell(browser, "explorer = ScheduleExplorer")
    before = (readout(cell, "floor"), images_of(cell), html_of(cell))
    press_on_slider(cell, "floor", Keys.ARROW_RIGHT)
    after = changed(browser, before,
                    lambda: (readout(cell, "floor"), images_of(cell), html_of(cell)),
                    "the schedule explorer")  # fmt: skip
    # the plot too, not only the readout
    after = changed(browser, before[1], lambda: images_of(cell), "the schedule's plot")
    return before, after


def bellman(browser):
    """The Bellman stepper: 'one update' changes the Q-table and explains the update."""
    cell = widget_of_cell(browser, "mdp = corridor")
    before = html_of(cell)
    button(cell, "one update").click()
    return before, changed(browser, before, lambda: html_of(cell), "the Bellman stepper")


def dqn(browser):
    """The training widget: 10 episodes fewer, Train, and it trains and plots the shorter run."""
    cell = widget_of_cell(browser, "widget = TrainingWidget")
    before = (readout(cell, "episodes"), images_of(cell))
    press_on_slider(cell, "episodes", Keys.ARROW_LEFT)  # 40 -> 30 (the slider's step is 10)
    assert readout(cell, "episodes") == "30"
    button(cell, "Train").click()
    done = changed(browser, False, lambda: "done: 30 episodes" in cell.text, "the training", 120)
    assert done
    return before, (readout(cell, "episodes"), images_of(cell))


def swing(browser):
    """The controller explorer: another phase, 'Run 60 s', and the swing's result changes."""
    cell = widget_of_cell(browser, "explorer = ControllerExplorer")
    before = (readout(cell, "phase (deg)"), html_of(cell), images_of(cell))
    press_on_slider(cell, "phase (deg)", Keys.ARROW_RIGHT)
    button(cell, "Run 60 s").click()
    # the run's own result, not only the slider: its label and its plot
    changed(browser, before[1], lambda: html_of(cell), "the controller explorer's result")
    after = changed(browser, before[2], lambda: images_of(cell), "the swing's plot")
    return before, (readout(cell, "phase (deg)"), html_of(cell), after)


def tabular(browser):
    """The cliff explorer: epsilon one step up, Run, and both methods learn and plot again."""
    cell = widget_of_cell(browser, "explorer = CliffExplorer")
    before = (readout(cell, "epsilon"), html_of(cell), images_of(cell))
    press_on_slider(cell, "epsilon", Keys.ARROW_RIGHT)  # 0.10 -> 0.15
    button(cell, "Run").click()
    changed(browser, before[1], lambda: html_of(cell), "the cliff explorer's summary")
    after = changed(browser, before[2], lambda: images_of(cell), "the cliff's plot")
    assert readout(cell, "epsilon") == "0.15"
    return before, (readout(cell, "epsilon"), html_of(cell), after)


def reliable(browser):
    """The interval explorer: one seed fewer redraws the runs and the interval's summary."""
    cell = widget_of_cell(browser, "explorer = IntervalExplorer")
    before = (readout(cell, "seeds"), html_of(cell), images_of(cell))
    press_on_slider(cell, "seeds", Keys.ARROW_LEFT)  # 20 -> 19 (the slider's step is 1)
    changed(browser, before[1], lambda: html_of(cell), "the interval explorer's summary")
    after = changed(browser, before[2], lambda: images_of(cell), "the interval's plot")
    assert readout(cell, "seeds") == str(int(before[0]) - 1)
    assert any("of 19 seeds" in html for html in html_of(cell)), html_of(cell)
    return before, (readout(cell, "seeds"), html_of(cell), after)


def tuning(browser):
    """The winner's-curse explorer: more trials, Run, and the simulated searches change."""
    cell = widget_of_cell(browser, "explorer = WinnersCurseExplorer")
    before = (readout(cell, "trials"), html_of(cell), images_of(cell))
    press_on_slider(cell, "trials", Keys.ARROW_RIGHT)  # 40 -> 42 (the slider's step is 2)
    button(cell, "Run").click()
    changed(browser, before[1], lambda: html_of(cell), "the explorer's summary")
    after = changed(browser, before[2], lambda: images_of(cell), "the explorer's plot")
    assert readout(cell, "trials") == "42"
    return before, (readout(cell, "trials"), html_of(cell), after)


def transfer(browser):
    """The exploration explorer: 500 steps more lasts one Acrobot episode more."""
    cell = widget_of_cell(browser, "explorer = ExplorationExplorer")
    before = (readout(cell, "steps"), html_of(cell), images_of(cell))
    press_on_slider(cell, "steps", Keys.ARROW_RIGHT)  # 3000 -> 3500 (the slider's step is 500)
    changed(browser, before[1], lambda: html_of(cell), "the exploration explorer's summary")
    after = changed(browser, before[2], lambda: images_of(cell), "the exploration plot")
    assert readout(cell, "steps") == "3500"
    assert any("7 Acrobot episodes" in html for html in html_of(cell)), html_of(cell)
    return before, (readout(cell, "steps"), html_of(cell), after)


#: Each lab's widget and what using it should change, by the lab's topic.
INTERACTIONS = {
    f.__name__: f
    for f in (gym_setup, qtable, bellman, tabular, dqn, reliable, swing, tuning, transfer)
}


@pytest.mark.parametrize("lab", LABS, ids=topic)
def test_lab_runs_and_its_widget_answers_in_jupyterlab(lab, server, browser):
    assert topic(lab) in INTERACTIONS, (
        f"{lab.name}: add the use of one of its widgets to INTERACTIONS"
    )
    start = time.monotonic()
    open_notebook(browser, server, lab.name)
    run_all_cells(browser)
    prompts = wait_until_idle(browser, lab.name)
    seconds = time.monotonic() - start
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    browser.save_screenshot(str(SCREENSHOTS / f"{lab.stem}.png"))

    assert len(prompts) == code_cells_in(lab)
    unrun = [i for i, p in enumerate(prompts) if not re.fullmatch(r"\[\d+\]:", p)]
    assert not unrun, f"code cells {unrun} did not run: {prompts}"
    seen = outputs(browser)
    assert not seen["errors"], seen["errors"]
    assert seen["widget_errors"] == 0
    assert seen["widgets"] > 0, "no widget rendered"
    assert not seen["figure_texts"], seen["figure_texts"]
    assert all(seen["images"]), seen["images"]  # every image loaded (the Bellman lab has none)
    assert seen["red_bars"] == 0
    print(f"{lab.name}: {len(prompts)} cells ran in {seconds:.0f} s; {seen['widgets']} widget "
          f"elements, {len(seen['images'])} images")  # fmt: skip

    before, after = INTERACTIONS[topic(lab)](browser)
    assert after != before
    seen = outputs(browser)
    assert not seen["errors"] and seen["widget_errors"] == 0 and not seen["figure_texts"]
    server.shut_down_kernels()


def test_the_schedule_explorer_draws_its_plot_as_an_image_in_notebook_7(server, browser):
    # Jupyter Notebook 7, served by the same server: the lab where a plot once showed as text
    [lab] = [lab for lab in LABS if topic(lab) == "qtable"]
    open_notebook(browser, server, lab.name, front_end="notebook 7")
    run_all_cells(browser)
    wait_until_idle(browser, lab.name)
    seen = outputs(browser)
    assert not seen["errors"] and seen["widget_errors"] == 0
    assert not seen["figure_texts"], seen["figure_texts"]
    cell = widget_of_cell(browser, "explorer = ScheduleExplorer")
    assert images_of(cell) and all(seen["images"])
    server.shut_down_kernels()


def test_a_student_copy_says_an_exercise_is_not_answered_yet(server, browser):
    path = f"student/{STUDENT_LAB}.ipynb"
    open_notebook(browser, server, path)
    run_all_cells(browser)
    wait_until_idle(browser, path)  # Run All stops at the first check, which fails
    texts = browser.execute_script("""
        const panel = document.querySelector('.jp-NotebookPanel:not(.lm-mod-hidden)');
        return [...panel.querySelectorAll('.jp-OutputArea-output')].map(o => o.textContent);""")  # fmt: skip
    answered = [t for t in texts if "not answered yet" in t]
    assert answered, texts
    assert answered[0].startswith("NotAnswered: episode_length is not answered yet")
    for text in texts:
        assert "Traceback" not in text and "NotImplementedError" not in text, text
