"""The viewing options: progress in chunks, plots, JSON through the scripts, and a recorded
replay drawn by a real headless browser.

The browser is Debian's Chromium (`.ci/run` installs it when it is missing). Without it the
replay test fails under CI and is skipped elsewhere.
"""

import contextlib
import io
import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from lab_scripts import LoadScript
from pydrake.systems.analysis import Simulator

from anno_drake.arm.kinematics import fk
from anno_drake.arm.station import SetArmPositions
from anno_drake.cli import LabSession
from anno_drake.harness import progress as progress_module
from anno_drake.harness.progress import SimulationObserver, SimulationProgress
from anno_drake.labs import lab2_velocity, lab4_fixed_point
from anno_drake.labs.lab1_kinematics import RunLab1
from anno_drake.labs.lab2_velocity import HOME, MakeLab2Diagram
from anno_drake.labs.velocity import MeasureClosedAndOpenLoop, SimulateVelocityLab
from anno_drake.viz import diagram_graph
from anno_drake.viz.lab_visuals import Lab1Visuals
from anno_drake.viz.recording import (
    CAMERA_FIELD_OF_VIEW,
    DrawGround,
    RealtimePacing,
    StartMeshcat,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--disable-quic", "--hide-scrollbars"]
WINDOW = (800, 600)


def _script(name: str):
    return LoadScript(name)


def _check_png(path: Path) -> None:
    assert path.exists(), path
    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 300 and image.shape[1] > 300, path
    # Not empty: a plot has lines and text, not one colour.
    assert float(np.std(image[..., :3])) > 0.02, path


# --- progress ----------------------------------------------------------------------------------

class _Terminal(io.StringIO):
    def isatty(self):
        return True


class _Counter(SimulationObserver):
    def __init__(self):
        self.begins, self.samples = [], []

    def Begin(self, simulator, time_offset):
        self.begins.append(time_offset)

    def Sample(self, context, time_offset):
        self.samples.append(time_offset + context.get_time())


def _lab2_simulator():
    lab = MakeLab2Diagram()
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), np.zeros(6))
    return lab, context, Simulator(lab.diagram, context)


def test_chunked_advance_changes_nothing():
    # 1.5 s of Lab 2 (the first part of its speed ramp) is enough to compare the logs.
    lab, context, simulator = _lab2_simulator()
    simulator.AdvanceTo(1.5)
    plain = lab.loggers["state"].FindLog(context).data().copy()
    lab, context, simulator = _lab2_simulator()
    counter = _Counter()
    SimulationProgress(stream=io.StringIO(), chunk=0.1, observers=[counter]).AdvanceTo(
        simulator, 1.5)
    np.testing.assert_array_equal(lab.loggers["state"].FindLog(context).data(), plain)
    assert counter.begins == [0.0]
    np.testing.assert_allclose(counter.samples, np.arange(16) * 0.1, atol=1e-12)


def test_status_line_only_on_a_terminal(monkeypatch):
    # Shown from the first chunk here (normally only after a second of wall time).
    monkeypatch.setattr(progress_module, "SHOW_AFTER", 0.0)
    for stream, shown in ((io.StringIO(), False), (_Terminal(), True)):
        _, _, simulator = _lab2_simulator()
        progress = SimulationProgress(stream=stream, chunk=0.25)
        assert progress.shows_line == shown
        progress.AdvanceTo(simulator, 0.5)
        progress.Finish()
        text = stream.getvalue()
        if shown:
            assert "t = 0.5 / 0.5 s simulated" in text and text.startswith("\r")
            assert text.endswith("\r")  # cleared at the end
        else:
            assert text == ""


def test_open_and_closed_loop_runs_are_labelled_apart(monkeypatch):
    # Each run advanced 0.3 s (what is checked is the status line, not the figures).
    monkeypatch.setattr(progress_module, "SHOW_AFTER", 0.0)
    terminal = _Terminal()
    progress = SimulationProgress(stream=terminal, chunk=0.1)
    labels = []

    def measure(lab, progress):
        before = len(terminal.getvalue())
        SimulateVelocityLab(lab, HOME, 0.3, progress)
        drawn = {line.split(": [")[0] for line in terminal.getvalue()[before:].split("\r")
                 if ": [" in line}
        labels.append(drawn)
        return {}

    MeasureClosedAndOpenLoop(MakeLab2Diagram, measure, 1.0, progress=progress)
    # One label for each run's whole line, and different ones.
    assert [len(drawn) for drawn in labels] == [1, 1]
    closed, open_loop = labels[0].pop(), labels[1].pop()
    assert closed.startswith("lab2, ") and closed.endswith("closed loop (K = 1)"), closed
    assert open_loop == "lab2, open loop (K = 0)"
    # After the pair the line names simulations by their diagrams again.
    _, _, simulator = _lab2_simulator()
    before = len(terminal.getvalue())
    progress.AdvanceTo(simulator, 0.1)
    assert terminal.getvalue()[before:].lstrip("\r").startswith("lab2: [")


def _lab2_simulator_drawn(meshcat):
    lab = MakeLab2Diagram(meshcat=meshcat)
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), np.zeros(6))
    return lab, context, Simulator(lab.diagram, context)


def test_realtime_pacing_waits_and_changes_nothing():
    # 0.4 s of Lab 2 drawn in Meshcat, paced to real time, takes at least 0.4 s of wall time,
    # with the same logs as unpaced.
    lab, context, simulator = _lab2_simulator()
    simulator.AdvanceTo(0.4)
    plain = lab.loggers["state"].FindLog(context).data().copy()
    lab, context, simulator = _lab2_simulator_drawn(StartMeshcat())
    progress = SimulationProgress(stream=io.StringIO(), observers=[RealtimePacing(1.0)])
    start = time.perf_counter()
    progress.AdvanceTo(simulator, 0.4)
    assert time.perf_counter() - start >= 0.4 * 0.98
    assert simulator.get_target_realtime_rate() == 1.0
    np.testing.assert_array_equal(lab.loggers["state"].FindLog(context).data(), plain)
    # A simulation that draws nothing (Lab 2's open-loop run) is not held back.
    _, _, undrawn = _lab2_simulator()
    progress.AdvanceTo(undrawn, 0.1)
    assert undrawn.get_target_realtime_rate() == 0.0
    with pytest.raises(ValueError, match="finite number >= 0, got -1"):
        RealtimePacing(-1.0)


@pytest.mark.parametrize("argv, rate", [
    (["--meshcat"], 1.0),
    (["--meshcat", "--realtime", "0"], 0.0),
    (["--meshcat", "--realtime", "2.5"], 2.5),
    (["--record", "replay.html"], None),  # nobody watches: as fast as possible
])
def test_live_view_is_paced_to_real_time_by_default(argv, rate, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = _script("lab1_kinematics")
    args = module.MakeLabArgumentParser(module.__doc__).parse_args(["--quiet", *argv])
    session = LabSession(args, stream=io.StringIO())
    pacing = [item for item in session.progress.observers if isinstance(item, RealtimePacing)]
    assert [item.rate for item in pacing] == ([] if rate is None else [rate])


@pytest.mark.parametrize("argv, message", [
    (["--meshcat", "--realtime", "-1"],
     "argument --realtime: '-1' is not a rate: it must be a finite number >= 0"),
    (["--meshcat", "--realtime", "inf"], "argument --realtime: 'inf' is not a rate"),
    (["--meshcat", "--realtime", "nan"], "argument --realtime: 'nan' is not a rate"),
    (["--meshcat", "--realtime", "fast"], "argument --realtime: expected a rate"),
    (["--realtime", "2"], "--realtime 2 paces the live view: give --meshcat too"),
    (["--diagram", "lab.dot"], "--diagram lab.dot: expected a file ending in .svg, .png, .pdf"),
    (["--diagram", "lab.svg", "--record", "lab.svg"],
     "--record and --diagram both name lab.svg"),
])
def test_viewing_options_refused_in_one_line(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    module = _script("lab1_kinematics")
    with pytest.raises(SystemExit) as stopped:
        module.MakeLabArgumentParser(module.__doc__).parse_args(argv)
    assert stopped.value.code == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1, error
    assert list(tmp_path.iterdir()) == []


def test_diagram_without_dot_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(diagram_graph, "DotProgram", lambda: None)
    module = _script("lab1_kinematics")
    with pytest.raises(SystemExit) as stopped:
        module.main(["--quiet", "--diagram", str(tmp_path / "lab1.svg")])
    assert stopped.value.code == 2
    error = capsys.readouterr().err
    assert "Graphviz's 'dot' program is not installed" in error and "graphviz" in error
    assert error.count("\n") == 1


def test_timeline_lays_simulations_end_to_end():
    counter = _Counter()
    progress = SimulationProgress(stream=io.StringIO(), chunk=0.2, observers=[counter])
    for _ in range(2):
        _, _, simulator = _lab2_simulator()
        progress.AdvanceTo(simulator, 0.4)
    assert counter.begins == [0.0, pytest.approx(0.4)]
    assert counter.samples[-1] == pytest.approx(0.8)


# --- scripts: JSON, plots, replays ---------------------------------------------------------------

@pytest.fixture(scope="module")
def lab1_outputs(tmp_path_factory):
    """Lab 1 through the session the script uses, each command held 0.5 s instead of 2 s: the
    tests check what is drawn and written, not how far the arm settles (test_lab1.py does)."""
    folder = tmp_path_factory.mktemp("lab1")
    module = _script("lab1_kinematics")
    parser = module.MakeLabArgumentParser(module.__doc__)
    argv = ["--quiet", "--json", str(folder / "lab1.json"), "--plots", str(folder / "plots"),
            "--record", str(folder / "lab1.html")]
    if diagram_graph.DotProgram() is not None:
        argv += ["--diagram", str(folder / "lab1.svg")]
    args = parser.parse_args(argv)
    session = LabSession(args, trace_period=module.TRACE_PERIOD)
    results = RunLab1(settle_time=0.5, meshcat=session.meshcat, progress=session.progress)
    visuals = Lab1Visuals(results, session.trace)
    assert session.Finish(results, module.Report(results), results, lambda: visuals) == 0
    return folder, visuals


def test_lab1_outputs(lab1_outputs):
    folder, _ = lab1_outputs
    data = json.loads((folder / "lab1.json").read_text())
    assert set(data) == {"fk", "ik", "realism", "seed"}
    assert all(set(entry) == {"q", "computed", "simulated", "position_error",
                              "orientation_error"} for entry in data["fk"])
    assert all(set(entry) == {"target", "q", "solutions", "simulated", "position_error",
                              "orientation_error"} for entry in data["ik"])
    for name in ("lab1_joints", "lab1_ee_path", "lab1_errors"):
        _check_png(folder / "plots" / f"{name}.png")
    if diagram_graph.DotProgram() is not None:
        # The script's --diagram: both of Lab 1's diagrams (test_diagram_graph.py checks more).
        svg = (folder / "lab1.svg").read_text()
        assert svg.lstrip().startswith("<?xml") and "<svg" in svg
        for name in ("name=lab1_joints", "name=lab1_pose", "name=ik", "name=station"):
            assert name in svg, name
    html = (folder / "lab1.html").read_text()
    assert html.lstrip().lower().startswith("<!doctype html") or "<html" in html[:2000].lower()
    assert "meshcat" in html.lower()


def _check_script_outputs(name: str, status: int, data: dict, folder: Path) -> None:
    assert status == 0
    # The velocity labs' shared main adds what the safety stop saw to every lab's own keys.
    velocity_lab = name in ("lab2_velocity", "lab4_fixed_point")
    shared = {"events", "safety_stopped"} if velocity_lab else set()
    assert set(data) == set(_script(name).JSON_KEYS) | shared
    assert (folder / f"{name}.html").stat().st_size > 100_000


def _run_script(name: str, folder: Path, extra=()) -> tuple[dict, Path]:
    argv = ["--quiet", "--json", str(folder / f"{name}.json"), "--plots", str(folder),
            "--record", str(folder / f"{name}.html"), *extra]
    status = _script(name).main(argv)
    data = json.loads((folder / f"{name}.json").read_text()) if status == 0 else None
    _check_script_outputs(name, status, data, folder)
    return data, folder


@contextlib.contextmanager
def _shortened(module, cached_reference, **constants):
    """`module`'s constants set to `constants` inside the block. The lab makes its reference
    from them once per process (`cached_reference`, a functools cache), so the cache is emptied
    on entry, for this run to use them, and on exit, for no later run to see them."""
    cached_reference.cache_clear()
    try:
        with pytest.MonkeyPatch.context() as patch:
            for name, value in constants.items():
                patch.setattr(module, name, value)
            yield
    finally:
        cached_reference.cache_clear()


def test_lab2_script(tmp_path):
    # The line is shortened to 1.5 s (same shape): this checks the script's outputs; the lab's
    # figures are checked on the full run in test_lab2.py.
    speed = lab2_velocity.PiecewiseLinearSpeed(times=[0.0, 0.5, 1.0, 1.5],
                                               speeds=[0.0, 0.02, 0.02, 0.0])
    with _shortened(lab2_velocity, lab2_velocity.MakeLab2Reference, SPEED_PROFILE=speed,
                    SETTLE_TIME=0.2):
        data, folder = _run_script("lab2_velocity", tmp_path)
    assert len(data["simulated_stop"]) == 3
    # The shortened line ran: the arm stopped its 0.02 m along from home (the full line's
    # 0.15 m would be 0.13 m off).
    shortened_stop = fk(HOME)[:3, 3] + speed.distance * lab2_velocity.DIRECTION
    np.testing.assert_allclose(data["simulated_stop"], shortened_stop, rtol=0, atol=1e-6)
    for name in ("lab2_joints", "lab2_ee_path", "lab2_errors"):
        _check_png(folder / f"{name}.png")


def test_lab4_script(tmp_path):
    # Each turn shortened to 0.8 s and the cone to 4 s (joint speeds stay under 2 rad/s), for
    # the same reason as Lab 2's.
    with _shortened(lab4_fixed_point, lab4_fixed_point._Lab4Reference, TILT_DURATION=0.8,
                    CONE_DURATION=4.0, SETTLE_TIME=0.2):
        assert lab4_fixed_point.MakeLab4Reference().end_time == pytest.approx(6 * 0.8 + 4.0)
        data, folder = _run_script("lab4_fixed_point", tmp_path)
    assert data["rotation_deg"] > 40.0
    for name in ("lab4_joints", "lab4_ee_path", "lab4_tool_path", "lab4_errors"):
        _check_png(folder / f"{name}.png")


def test_lab3_script(lab3_script_run):
    # The script's default run with every output (conftest.py, shared with
    # test_lab_scripts_use.py).
    data, folder = lab3_script_run.data, lab3_script_run.folder
    _check_script_outputs("lab3_trajectory", lab3_script_run.status, data, folder)
    assert len(data["waypoints"]) == 3
    assert all(set(entry) >= {"target", "reached", "error", "speed"}
               for entry in data["waypoints"])
    for name in ("lab3_joints", "lab3_ee_path", "lab3_errors"):
        _check_png(folder / f"{name}.png")


def test_lab5_script(lab5_script_run):
    # 10 s instead of 100 (conftest.py, shared with test_lab_scripts_use.py and test_sweep.py):
    # one strike is enough to draw every plot; the 100 s run is checked in test_lab5.py.
    data, folder = lab5_script_run.data, lab5_script_run.folder
    _check_script_outputs("lab5_bell", lab5_script_run.status, data, folder)
    assert data["strikes"] == 1 and data["duration"] == 10.0
    for name in ("lab5_joints", "lab5_ee_path", "lab5_errors", "lab5_clearance",
                 "lab5_strikes"):
        _check_png(folder / f"{name}.png")


def test_report_reads_the_json(tmp_path):
    from anno_drake.viz.report import HEADER, ReportRows, WriteReport

    (tmp_path / "lab4_fixed_point.json").write_text(json.dumps(
        {"max_drift": 1e-4, "rotation_deg": 45.0, "final_orientation_error": 0.0,
         "open_loop_max_drift": 1e-3}))
    rows = ReportRows(tmp_path)
    assert all(len(row) == len(HEADER) for row in rows)
    lab4 = [row for row in rows if row[0] == "Lab 4"]
    assert lab4[0][2] == "1.00e-04" and lab4[0][3] == "2.14e-02"
    assert any("not run" in row[1] for row in rows if row[0] == "Lab 5")
    text = WriteReport(tmp_path).read_text()
    assert "| lab | metric | this simulation | seed | other report |" in text


def test_report_shows_the_plots_and_the_seeds_own_ik_figure(tmp_path):
    from anno_drake.viz.report import ReportRows, SeedIk1Distance, WriteReport

    entry = {"position_error": 1e-13, "orientation_error": 1e-10}
    (tmp_path / "lab1_kinematics.json").write_text(json.dumps({"fk": [entry] * 3,
                                                               "ik": [entry] * 3}))
    (tmp_path / "lab1.html").write_text("<html></html>")
    plots_folder = tmp_path / "plots"
    plots_folder.mkdir()
    for name in ("lab1_errors", "lab1_joints", "lab5_strikes", "lab5_joints"):
        (plots_folder / f"{name}.png").write_bytes(PNG_SIGNATURE)
    # The seed's target 1 is (0.2, 0.2, 0.2007) and it lists (0.199957, 0.199950, 0.200793) as
    # reached: sqrt(43^2 + 50^2 + 93^2) um.
    assert SeedIk1Distance() == pytest.approx(1e-6 * np.sqrt(43**2 + 50**2 + 93**2), rel=1e-9)
    ik_row = [row for row in ReportRows(tmp_path) if row[1].startswith("IK reached")][0]
    assert ik_row[3] == "1.1e-03 (its coordinates give 1.1e-04) / 1.4e-04 / 1.5e-04"
    text = WriteReport(tmp_path).read_text()
    # Images in the page, lab by lab, joints first; no bare links to them.
    images = [line for line in text.splitlines() if line.startswith("![")]
    assert images == ["![plots/lab1_joints.png](plots/lab1_joints.png)",
                      "![plots/lab1_errors.png](plots/lab1_errors.png)",
                      "![plots/lab5_joints.png](plots/lab5_joints.png)",
                      "![plots/lab5_strikes.png](plots/lab5_strikes.png)"]
    assert "### Lab 1" in text and "### Lab 5" in text
    assert "- [plots/" not in text and "- [lab1.html](lab1.html)" in text
    assert "SPEC" not in text
    # Written elsewhere, the paths still lead to the files.
    elsewhere = WriteReport(tmp_path, tmp_path / "out" / "report.md").read_text()
    assert "![plots/lab1_joints.png](../plots/lab1_joints.png)" in elsewhere
    assert "- [lab1.html](../lab1.html)" in elsewhere


# --- what the plots show ------------------------------------------------------------------------

def _horizontal_lines(ax) -> list[float]:
    """The y of every horizontal line drawn across an axes (the limits)."""
    values = []
    for line in ax.get_lines():
        x, y = line.get_xdata(), np.asarray(line.get_ydata(), dtype=float)
        if len(y) == 2 and y[0] == y[1] and tuple(x) == (0, 1):
            values.append(float(y[0]))
    return values


def _joint_figure(times, q, v, **names):
    from anno_drake.arm.limits import (
        COURSE_ACCELERATION_LIMIT,
        COURSE_VELOCITY_LIMIT,
        HARDWARE_VELOCITY_LIMIT,
    )
    from anno_drake.viz import plots
    from anno_drake.viz.lab_visuals import INTERFACE_ACCELERATION_LIMIT

    return plots.JointMotionFigure(
        times, q, v, HARDWARE_VELOCITY_LIMIT, INTERFACE_ACCELERATION_LIMIT, "test",
        reference_velocity_limit=COURSE_VELOCITY_LIMIT,
        reference_acceleration_limit=COURSE_ACCELERATION_LIMIT,
        velocity_limit_name="arm limit", acceleration_limit_name="interface limit", **names)


def test_joint_plot_is_scaled_to_the_motion():
    import matplotlib.pyplot as plt

    from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER

    # Lab 2's joint 2 goes 0 -> -0.55 rad (of a range +-2.0), joint 5 up to 3.0 (its upper
    # limit 3.927 is near), the others stand still.
    times = np.linspace(0.0, 10.0, 1001)
    shape = 0.5 - 0.5 * np.cos(np.pi * times / 10.0)
    q = np.zeros((len(times), 6))
    q[:, 1], q[:, 4] = -0.55 * shape, 3.0 * shape
    v = np.gradient(q, times, axis=0)
    figure = _joint_figure(times, q, v)
    axes = figure.axes
    joint2, joint5, joint1 = axes[1], axes[4], axes[0]
    low, high = joint2.get_ylim()
    assert -0.65 < low < -0.55 and 0.0 < high < 0.05, (low, high)
    assert _horizontal_lines(joint2) == []  # +-2.0071 is far: not drawn
    assert POSITION_UPPER[4] in _horizontal_lines(joint5)
    assert joint5.get_ylim()[1] > POSITION_UPPER[4]
    # A joint that does not move is a flat line in a small axis, not noise blown up.
    assert joint1.get_ylim()[1] - joint1.get_ylim()[0] < 0.02
    assert f"limits [{POSITION_LOWER[1]:.2f}, {POSITION_UPPER[1]:.2f}]" in joint2.get_title()
    # The velocity row: 0.086 rad/s peak, far below both limits.
    speed = float(np.abs(v[:, 1]).max())
    title = axes[6 + 1].get_title()
    assert f"{speed / 3.0:.3f} x arm limit" in title
    assert f"{speed / 0.6981:.3f} x course limit" in title
    assert _horizontal_lines(axes[6 + 1]) == []
    plt.close(figure)


def test_joint_plot_says_which_limit_a_ratio_is_against():
    import matplotlib.pyplot as plt

    # Lab 1's slews: joint 1 accelerates at the position interface's 60 rad/s^2 for 0.05 s.
    times = np.arange(0.0, 0.2, 1e-3)
    v = np.zeros((len(times), 6))
    v[:, 0] = 60.0 * np.clip(times - 0.05, 0.0, 0.05)
    q = np.cumsum(v, axis=0) * 1e-3
    figure = _joint_figure(times, q, v)
    title = figure.axes[12].get_title()
    assert "1.000 x interface limit" in title
    assert f"{60.0 / 0.3491:.3f} x course limit" in title
    assert "peak 60" in title
    # The motion is 0..60: +60 is drawn, and the course's +-0.35 (near zero), but not -60.
    assert sorted(_horizontal_lines(figure.axes[12])) == [-0.3491, 0.3491, 60.0]
    plt.close(figure)


def test_lab5_path_legend_names_the_scene():
    import matplotlib.pyplot as plt

    from anno_drake.viz import plots

    path = np.array([[0.23, 0.0, 0.45], [0.26, 0.15, 0.08], [0.28, -0.24, 0.08]])
    figure = plots.EePathFigure(
        path, "test", markers=[plots.Marker("B", path[1], color="tab:blue", marker="s")],
        start_label="start = A",
        solids=[plots.Cylinder(np.array([0.27, 0.0, 0.11]), 0.03, 0.22,
                               label="obstacle (the bottle)"),
                plots.Ball(path[2], 0.015, label="bell")])
    legend = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    assert legend == ["simulated ee", "start = A", "B", "obstacle (the bottle)", "bell"]
    plt.close(figure)


def _surface_points(shape, count: int = 16) -> np.ndarray:
    """Points on the surface of a cylinder, capsule or box in its own frame (axis z)."""
    from pydrake.geometry import Box, Capsule, Cylinder

    angle = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    if isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
        grid = np.array(np.meshgrid(*[np.linspace(-1.0, 1.0, 5)] * 3)).reshape(3, -1).T
        return (grid[np.abs(grid).max(axis=1) == 1.0]) * half
    radius, length = shape.radius(), shape.length()
    points = [[radius * np.cos(a), radius * np.sin(a), z] for a in angle
              for z in np.linspace(-0.5 * length, 0.5 * length, 5)]
    if isinstance(shape, Cylinder):
        points += [[r * np.cos(a), r * np.sin(a), sign * 0.5 * length] for a in angle
                   for r in (0.0, 0.5 * radius) for sign in (-1.0, 1.0)]
    elif isinstance(shape, Capsule):
        for polar in np.linspace(0.0, 0.5 * np.pi, 5):
            for sign in (-1.0, 1.0):
                points += [[radius * np.sin(polar) * np.cos(a), radius * np.sin(polar)
                            * np.sin(a), sign * (0.5 * length + radius * np.cos(polar))]
                           for a in angle]
    else:
        raise AssertionError(f"a visual of an unexpected shape: {type(shape).__name__}")
    return np.array(points)


def test_arm_visuals_lie_within_its_collision_geometry():
    """What the replay draws never reaches beyond what SceneGraph checks for contact."""
    from pydrake.geometry import Role
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from anno_drake.arm.station import ARM_MODEL_NAME, AddAnnoArm

    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    AddAnnoArm(plant)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    query = scene_graph.get_query_output_port().Eval(
        scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(
        plant.GetModelInstanceByName(ARM_MODEL_NAME))]
    rng = np.random.default_rng(3)
    # Home and two poses within the joint limits: the visuals move with their links.
    from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER

    for q in [np.zeros(6)] + [rng.uniform(0.8 * POSITION_LOWER, 0.8 * POSITION_UPPER)
                               for _ in range(2)]:
        plant.SetPositions(plant_context, q)
        query = scene_graph.get_query_output_port().Eval(
            scene_graph.GetMyContextFromRoot(context))
        visuals = 0
        for body in bodies:
            X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
            frame = plant.GetBodyFrameIdOrThrow(body.index())
            for geometry in inspector.GetGeometries(frame, Role.kIllustration):
                X_BG = inspector.GetPoseInFrame(geometry)
                points = _surface_points(inspector.GetShape(geometry))
                for p_GQ in points:
                    p_WQ = (X_WB @ X_BG) @ p_GQ
                    distances = [d.distance for d in query.ComputeSignedDistanceToPoint(
                        p_WQ, threshold=0.05)]
                    # Inside or on the surface of some collision shape (0.1 mm for rounding
                    # where a visual touches its box's face).
                    assert distances and min(distances) <= 1e-4, (
                        body.name(), inspector.GetName(geometry), p_WQ, min(distances or [1]))
                visuals += 1
        assert visuals == 12  # every visual of anno.sdf was checked


def test_ground_replaces_meshcat_grid():
    from anno_drake.viz.recording import GROUND_PATH, SetGroundHeight

    meshcat = StartMeshcat()
    assert meshcat._GetPackedObject(f"{GROUND_PATH}/floor") == b""
    DrawGround(meshcat)
    assert meshcat._GetPackedObject(f"{GROUND_PATH}/floor") != b""
    assert meshcat._GetPackedObject(f"{GROUND_PATH}/lines") != b""
    assert b"visible" in meshcat._GetPackedProperty("/Grid", "visible")
    before = meshcat._GetPackedTransform(GROUND_PATH)
    SetGroundHeight(meshcat, -0.05)
    assert meshcat._GetPackedTransform(GROUND_PATH) != before


# --- the replay in a real browser -----------------------------------------------------------------

def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _screenshot(chromium: str, html: Path, png: Path, profile: Path) -> np.ndarray:
    # Headless Chromium takes 10-40 s here, but once, on a machine running four jobs on its two
    # cores, it never exited; a run that hangs gets one more try, in a fresh profile.
    for attempt in range(2):
        command = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}-{attempt}",
                   f"--window-size={WINDOW[0]},{WINDOW[1]}", "--virtual-time-budget=3000",
                   f"--screenshot={png}", html.as_uri()]
        try:
            subprocess.run(command, check=True, timeout=150, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
            break
        except subprocess.TimeoutExpired:
            if attempt:
                raise
    return matplotlib.image.imread(png)[..., :3]


def _project(points, camera, target) -> np.ndarray:
    """Pixels (column, row) of world points in Meshcat's perspective camera, which looks from
    `camera` at `target` with +z up, 75 degrees of vertical field of view."""
    forward = (target - camera) / np.linalg.norm(target - camera)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    relative = np.asarray(points, dtype=float) - camera
    depth = relative @ forward
    tangent = np.tan(0.5 * CAMERA_FIELD_OF_VIEW)
    aspect = WINDOW[0] / WINDOW[1]
    x = (relative @ right) / (depth * tangent * aspect)
    y = (relative @ up) / (depth * tangent)
    return np.stack([(x + 1) / 2 * WINDOW[0], (1 - y) / 2 * WINDOW[1]], axis=1)


def _page(chromium, tmp_path, name, camera, target, ground: bool) -> np.ndarray:
    """A screenshot of an empty Meshcat scene through the replay's camera, with or without
    the ground the lab sessions lay (Meshcat's own grid hidden either way)."""
    meshcat = StartMeshcat()
    if ground:
        DrawGround(meshcat)
    else:
        meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetCameraPose(camera, target)
    (tmp_path / f"{name}.html").write_text(meshcat.StaticHtml())
    return _screenshot(chromium, tmp_path / f"{name}.html", tmp_path / f"{name}.png",
                       tmp_path / f"profile-{name}")


def _patch(image, column, row, half: int = 6) -> np.ndarray:
    return image[row - half:row + half + 1, column - half:column + half + 1]


def test_replay_draws_the_arm_on_the_ground_in_a_browser(lab1_outputs, tmp_path):
    chromium = _chromium()
    if chromium is None:
        message = "Debian's chromium is not installed (.ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    folder, visuals = lab1_outputs
    camera, target = visuals.camera
    replay = _screenshot(chromium, folder / "lab1.html", tmp_path / "replay.png",
                         tmp_path / "profile-replay")
    # The same camera on the ground alone, and on nothing at all.
    ground = _page(chromium, tmp_path, "ground", camera, target, ground=True)
    bare = _page(chromium, tmp_path, "bare", camera, target, ground=False)
    assert replay.shape == ground.shape == bare.shape == (WINDOW[1], WINDOW[0], 3)
    difference = np.abs(replay - ground).mean(axis=2)
    # Where the arm stands whatever its joints do: the base, the shoulder column and housing.
    for column, row in _project([[0.0, 0.0, 0.065], [0.0, 0.0, 0.2], [0.0, 0.0, 0.3]],
                                camera, target).round().astype(int):
        assert 20 <= column < WINDOW[0] - 20 and 20 <= row < WINDOW[1] - 20
        patch = _patch(difference, column, row)
        assert float(patch.mean()) > 0.08, (column, row, float(patch.mean()))
    # The ground lies at the base's height: points of the plane z = 0 in front of and beside
    # the arm (towards the camera, clear of it and of the targets) are drawn on the floor in
    # the replay, not on the background.
    floor_points = _project([[-0.25, -0.2, 0.0], [0.1, -0.22, 0.0], [0.35, -0.15, 0.0],
                             [0.55, -0.05, 0.0]], camera, target).round().astype(int)
    inside = [(column, row) for column, row in floor_points
              if 20 <= column < WINDOW[0] - 20 and 20 <= row < WINDOW[1] - 20]
    assert len(inside) >= 3, floor_points
    for column, row in inside:
        on_floor = float(np.abs(_patch(replay, column, row) - _patch(bare, column, row)).mean())
        assert on_floor > 0.04, (column, row, on_floor)
        assert float(_patch(difference, column, row).mean()) < 0.03, (column, row)
    # Far from the arm (the bottom left and top left corners) the replay is the ground page:
    # the floor is there, and no band of Meshcat's grid floats near the horizon.
    assert float(difference[-60:, :60].mean()) < 0.03
    assert float(difference[:200, :200].mean()) < 0.02
