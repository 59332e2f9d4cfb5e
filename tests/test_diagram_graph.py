"""The lab's block diagram drawn by Graphviz (`--diagram FILE.svg`).

Needs Graphviz's `dot` (Debian's `graphviz`, which `.ci/run` installs): without it the tests
that draw fail under CI and are skipped elsewhere.
"""

import os
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from anno_drake.labs.lab1_kinematics import MakeLab1Diagram
from anno_drake.labs.lab2_velocity import MakeLab2Diagram
from anno_drake.viz import diagram_graph
from anno_drake.viz.diagram_graph import (
    CombinedGraphviz,
    DiagramGraphError,
    DiagramGraphProblem,
    DiagramGraphRecorder,
    RenderGraphviz,
)

SVG_NAMESPACE = "{http://www.w3.org/2000/svg}"


@pytest.fixture
def dot():
    if diagram_graph.DotProgram() is None:
        message = "Graphviz's dot is not installed (.ci/run installs Debian's graphviz)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def _texts(svg_path) -> list[str]:
    """The text labels of an SVG drawn by dot (it parses as XML: a real SVG, not an error)."""
    root = ElementTree.parse(svg_path).getroot()
    assert root.tag == SVG_NAMESPACE + "svg"
    return [element.text.strip() for element in root.iter(SVG_NAMESPACE + "text")
            if element.text and element.text.strip()]


def _observe(recorder, diagram) -> None:
    # What a SimulationProgress does at the start of each simulation.
    recorder.Begin(Simulator(diagram), 0.0)


def test_lab2_graph_names_its_systems_and_ports(tmp_path, dot):
    recorder = DiagramGraphRecorder()
    first, open_loop = MakeLab2Diagram(), MakeLab2Diagram(gain=0.0)
    _observe(recorder, first.diagram)
    _observe(recorder, open_loop.diagram)
    # The open-loop run has the same name and wiring: it is drawn once.
    assert recorder.diagrams == [first.diagram]
    path = recorder.Write(tmp_path / "lab2.svg")
    texts = _texts(path)
    for system in ("station", "reference", "controller", "log_state"):
        assert f"name={system}" in texts, system
    for port in ("arm.velocity", "arm.state_estimated", "V_WE_desired", "X_WE_desired",
                 "arm_state", "velocity_command"):
        assert port in texts, port
    assert texts.count("name=lab2") == 1
    # The station is one block (depth 1): its plant is not drawn.
    assert "name=plant" not in texts
    # As many wires as the diagram has connections (each an SVG group of class "edge").
    edges = [group for group in ElementTree.parse(path).getroot().iter(SVG_NAMESPACE + "g")
             if group.get("class") == "edge"]
    assert len(edges) == len(first.diagram.connection_map())


def test_lab1_graph_shows_both_diagrams(tmp_path, dot):
    recorder = DiagramGraphRecorder()
    joints, pose = MakeLab1Diagram("joints"), MakeLab1Diagram("pose")
    for lab in (joints, pose, joints):
        _observe(recorder, lab.diagram)
    texts = _texts(recorder.Write(tmp_path / "lab1.svg"))
    assert texts.count("name=lab1_joints") == 1 and texts.count("name=lab1_pose") == 1
    assert "name=ik" in texts and "position_command" in texts
    assert texts.count("name=station") == 2


def test_png_by_suffix(tmp_path, dot):
    path = RenderGraphviz(CombinedGraphviz([MakeLab2Diagram().diagram]), tmp_path / "lab2.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert oct(path.stat().st_mode & 0o044) != "0o0"  # readable as the user's other outputs


def test_problems_found_before_a_run(tmp_path, monkeypatch):
    problem = DiagramGraphProblem(tmp_path / "lab.txt")
    assert problem == (f"--diagram {tmp_path / 'lab.txt'}: expected a file ending in .svg, "
                       ".png, .pdf, got .txt")
    assert "got no suffix" in DiagramGraphProblem(tmp_path / "lab")
    monkeypatch.setattr(diagram_graph, "DotProgram", lambda: None)
    problem = DiagramGraphProblem(tmp_path / "lab.svg")
    assert "'dot' program is not installed" in problem and "apt-get install graphviz" in problem
    assert "\n" not in problem
    with pytest.raises(DiagramGraphError, match="not installed"):
        RenderGraphviz("digraph {}", tmp_path / "lab.svg")
    assert not (tmp_path / "lab.svg").exists()


def test_dot_failing_is_one_line_and_leaves_nothing(tmp_path, dot):
    with pytest.raises(DiagramGraphError) as raised:
        RenderGraphviz("digraph { this is not dot", tmp_path / "bad.svg")
    message = str(raised.value)
    assert message.startswith(f"diagram {tmp_path / 'bad.svg'}: Graphviz's dot failed: ")
    assert "\n" not in message
    assert list(tmp_path.iterdir()) == []


def test_nothing_simulated(tmp_path):
    with pytest.raises(DiagramGraphError, match="nothing was simulated"):
        DiagramGraphRecorder().Write(tmp_path / "lab.svg")
    with pytest.raises(ValueError, match="no diagram"):
        CombinedGraphviz([])


def test_combined_graph_is_one_graph():
    text = CombinedGraphviz([MakeLab1Diagram("joints").diagram,
                             MakeLab1Diagram("pose").diagram])
    assert text.startswith("digraph lab {") and text.count("digraph") == 1
    assert text.count("{") == text.count("}")
    assert np.sum([line.startswith("rankdir") for line in text.splitlines()]) == 2
