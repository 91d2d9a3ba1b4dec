"""The explorers' plots are images, whatever the user imported: checked in a real kernel.

Each cell below runs in a fresh IPython kernel (nbclient) with nothing imported before it
but the explorer; in particular not pyplot, whose import registers IPython's figure
formatter. A ``Figure`` displayed without that formatter shows as its text repr,
``<Figure size 600x300 with 1 Axes>``, where the plot should be (JupyterLab, Notebook 7
and the built book alike). nbclient keeps what each ``ipywidgets.Output`` captured in the
notebook's widget state, which is what is read here.
"""

import nbformat
import pytest
import zmq
from nbclient import NotebookClient


class RearmingClient(NotebookClient):
    """A NotebookClient that never misses a reply that came in just before it sent on shell.

    jupyter_client's Session.send writes to the asyncio shell socket through a plain shadow
    socket, behind pyzmq's back. When nbclient's stand-in for the Output widget sends its state
    back (a comm_msg on shell) just after the cell's execute_reply arrived, that send consumes
    the socket's wake-up, and the reply sits unseen until the cell's timeout runs out (300 s,
    then the test passes). Reading EVENTS through the asyncio socket after each send re-arms it.
    """

    async def async_start_new_kernel_client(self):
        kc = await super().async_start_new_kernel_client()
        channel = kc.shell_channel
        send = channel.send

        def send_and_rearm(msg):
            send(msg)
            channel.socket.get(zmq.EVENTS)  # pyzmq: schedules the wake-up the send consumed

        channel.send = send_and_rearm
        return kc


CELLS = {
    "the schedule explorer": (
        "from tutorial_lib.exercises.qtable import ScheduleExplorer\n"
        "explorer = ScheduleExplorer(episodes=50)\n"
        "explorer.floor.value = 0.1  # one redraw from a control\n"
        "explorer"
    ),
    "the swing's controller explorer": (
        "from tutorial_lib.exercises.swing import ControllerExplorer\n"
        "explorer = ControllerExplorer(seed=0)\n"
        "explorer.run()\n"
        "explorer"
    ),
    "the cliff explorer": (
        "from tutorial_lib.exercises.tabular import CliffExplorer\n"
        "explorer = CliffExplorer(n_runs=5, episodes=100)\n"
        "explorer.epsilon.value = 0.2\n"
        "explorer.run()\n"
        "explorer"
    ),
    "the interval explorer": (
        "import numpy as np\n"
        "from tutorial_lib.exercises.reliable import IntervalExplorer\n"
        "explorer = IntervalExplorer(np.arange(1.0, 41.0).reshape(2, 20), ['a', 'b'])\n"
        "explorer.seeds.value = 5  # one redraw from a control\n"
        "explorer"
    ),
    "the exploration explorer": (
        "from tutorial_lib.exercises.transfer import ExplorationExplorer\n"
        "explorer = ExplorationExplorer()\n"
        "explorer.steps.value = 10_000  # one redraw from a control\n"
        "explorer"
    ),
    "the DQN training widget": (
        "from tutorial_lib.exercises.dqn_study import TrainingWidget\n"
        "widget = TrainingWidget(update_every=5)\n"
        "widget.episodes.value = 10\n"
        "widget.run()\n"
        "widget"
    ),
}


def captured_outputs(source):
    """Every output the cell's ``Output`` widgets captured, after running it alone."""
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source)])
    RearmingClient(nb, timeout=300, kernel_name="python3", store_widget_state=True).execute()
    [cell] = nb.cells
    errors = [o for o in cell.outputs if o.output_type == "error"]
    assert not errors, errors
    states = nb.metadata["widgets"]["application/vnd.jupyter.widget-state+json"]["state"]
    outputs = [
        output
        for model in states.values()
        if model["model_name"] == "OutputModel"
        for output in model["state"].get("outputs", [])
    ]
    assert outputs, "no Output widget captured anything"
    return outputs


@pytest.mark.parametrize("source", CELLS.values(), ids=CELLS.keys())
def test_an_explorer_shows_its_plot_as_a_png_image(source):
    outputs = captured_outputs(source)
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert images, [o.get("data", {}).keys() for o in outputs]
    for image in images:
        assert image["data"]["image/png"].startswith("iVBORw0KGgo")  # base64 of a PNG header
    texts = [o.get("data", {}).get("text/plain", "") for o in outputs]
    assert not [t for t in texts if t.startswith("<Figure")], texts


def test_a_passed_check_shows_its_message_once():
    # the check prints its message and returns it; the returned value is not shown again
    nb = nbformat.v4.new_notebook(
        cells=[nbformat.v4.new_code_cell("from tutorial_lib.exercises import passed\npassed('x')")]
    )
    NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    [cell] = nb.cells
    shown = [o.get("text") or o.get("data", {}).get("text/plain") for o in cell.outputs]
    assert shown == ["Correct: x passes every check.\n"]
