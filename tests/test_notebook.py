"""The Lab 2 workbook runs from top to bottom, headless, and reports its controller truthfully.

`notebooks/lab2_your_controller.ipynb` is executed in a fresh kernel as a student would run
it (nbclient, the same cells in order, Meshcat started if it can be), with one cell added at
the end that prints what the run logged: which controller ran and the joints at the end. The
stop error the notebook printed is checked against the one computed here from those joints,
by Drake's plant and by the numpy FK.
"""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

from anno_drake.arm.kinematics import fk  # noqa: E402
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmControlPlant  # noqa: E402
from anno_drake.labs.lab2_velocity import HOME  # noqa: E402

NOTEBOOK = Path(__file__).resolve().parent.parent / "notebooks" / "lab2_your_controller.ipynb"
# Lab 2's line: 0.15 m along (1, 0, -1)/sqrt(2) from the ee at home.
LINE_LENGTH = 0.15
DIRECTION = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0)


def _Cell(notebook, tag: str):
    (cell,) = [cell for cell in notebook.cells if tag in cell.metadata.get("tags", [])]
    return cell


def _Printed(cell) -> str:
    return "".join(output.get("text", "") for output in cell.outputs
                   if output.output_type == "stream" and output.name == "stdout")


# The cell added at the end: the notebook's own run, read from its results and logs (the
# controller's label and the last logged joints, as JSON, whose floats read back exactly).
READBACK = """\
import json
print(json.dumps({"label": results["controller_label"],
                  "q_end": [float(value) for value in results["run"].q[-1]]}))
"""


@pytest.fixture(scope="module")
def executed():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    notebook.cells.append(nbformat.v4.new_code_cell(READBACK,
                                                    metadata={"tags": ["test-readback"]}))
    client = nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    return notebook


def test_the_notebook_prints_its_controllers_stop_error(executed):
    text = _Printed(_Cell(executed, "run-lab"))
    match = re.search(r"your controller's stop error: (\S+) m", text)
    assert match, text
    printed = float(match.group(1))

    logged = json.loads(_Printed(_Cell(executed, "test-readback")))
    # A replacement ran in the controller's place, not the built-in (the stop below tells
    # the two apart too).
    assert logged["label"] == "your controller"
    q_end = np.array(logged["q_end"])
    # Where the ee stopped, by Drake's plant at the last logged joints, and where it must stop.
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q_end)
    p_end = plant.CalcRelativeTransform(context, plant.world_frame(),
                                        plant.GetFrameByName(EE_FRAME_NAME)).translation()
    assert np.linalg.norm(p_end - fk(q_end)[:3, 3]) < 1e-12
    exact_stop = fk(HOME)[:3, 3] + LINE_LENGTH * DIRECTION
    np.testing.assert_allclose(exact_stop, [0.334966, 0.0, 0.347934], atol=5e-7)
    expected = float(np.linalg.norm(fk(q_end)[:3, 3] - exact_stop))

    assert printed == pytest.approx(expected, rel=1e-9)
    # The example pulls the ee back onto the line: its stop is within nanometres (measured
    # 2.7e-9 m), where the built-in controller's is 2.35e-11 m (test_lab2.py) and the open
    # loop's 1.2e-5 m.
    assert 1e-9 < expected < 1e-8
    # The lab's table, printed above it, shows the same figure.
    assert text.startswith("Lab 2") and f"{expected:.2e}" in text


def test_the_notebook_shows_its_plots_and_replay(executed):
    images = [output for output in _Cell(executed, "plots").outputs
              if "image/png" in output.get("data", {})]
    assert len(images) >= 3
    replay = _Cell(executed, "replay")
    meshcat_started = not _Printed(_Cell(executed, "meshcat")).startswith("no Meshcat")
    if meshcat_started:
        assert "replays the run" in _Printed(replay)
        assert any("text/html" in output.get("data", {}) for output in replay.outputs)


def test_the_committed_notebook_has_no_outputs():
    # What a student opens starts clean, and the file changes only where its cells do.
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(notebook)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    assert code and all(not cell.outputs and cell.execution_count is None for cell in code)
    assert "../docs/lab2-velocity.md" in notebook.cells[0].source
