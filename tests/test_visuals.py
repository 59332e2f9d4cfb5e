"""The viewing options: progress in chunks, plots, JSON through the scripts, and a recorded
replay drawn by a real headless browser.

The browser is Debian's Chromium (`.ci/run` installs it when it is missing). Without it the
replay test fails under CI and is skipped elsewhere.
"""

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
from anno_drake.viz.recording import CAMERA_FIELD_OF_VIEW, RealtimePacing, StartMeshcat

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

    MeasureClosedAndOpenLoop(MakeLab2Diagram, measure, 1.0, progress=progress)
    assert labels == [{"lab2, closed loop (K = 1)"}, {"lab2, open loop (K = 0)"}]
    # After the pair the line names simulations by their diagrams again.
    _, _, simulator = _lab2_simulator()
    before = len(terminal.getvalue())
    progress.AdvanceTo(simulator, 0.1)
    assert terminal.getvalue()[before:].lstrip("\r").startswith("lab2: [")


def test_realtime_pacing_waits_and_changes_nothing():
    # 0.4 s of Lab 2 paced to real time takes at least 0.4 s of wall time, with the same logs.
    lab, context, simulator = _lab2_simulator()
    simulator.AdvanceTo(0.4)
    plain = lab.loggers["state"].FindLog(context).data().copy()
    lab, context, simulator = _lab2_simulator()
    progress = SimulationProgress(stream=io.StringIO(), observers=[RealtimePacing(1.0)])
    start = time.perf_counter()
    progress.AdvanceTo(simulator, 0.4)
    assert time.perf_counter() - start >= 0.4 * 0.98
    assert simulator.get_target_realtime_rate() == 1.0
    np.testing.assert_array_equal(lab.loggers["state"].FindLog(context).data(), plain)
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
    assert set(data) == {"fk", "ik"}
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


def _run_script(name: str, folder: Path, extra=()) -> tuple[dict, Path]:
    module = _script(name)
    argv = ["--quiet", "--json", str(folder / f"{name}.json"), "--plots", str(folder),
            "--record", str(folder / f"{name}.html"), *extra]
    assert module.main(argv) == 0
    data = json.loads((folder / f"{name}.json").read_text())
    assert set(data) == set(module.JSON_KEYS)
    assert (folder / f"{name}.html").stat().st_size > 100_000
    return data, folder


def test_lab2_script(tmp_path, monkeypatch):
    # The line is shortened to 1.5 s (same shape): this checks the script's outputs; the lab's
    # figures are checked on the full run in test_lab2.py.
    monkeypatch.setattr(lab2_velocity, "SPEED_PROFILE", lab2_velocity.PiecewiseLinearSpeed(
        times=[0.0, 0.5, 1.0, 1.5], speeds=[0.0, 0.02, 0.02, 0.0]))
    monkeypatch.setattr(lab2_velocity, "SETTLE_TIME", 0.2)
    data, folder = _run_script("lab2_velocity", tmp_path)
    assert len(data["simulated_stop"]) == 3
    for name in ("lab2_joints", "lab2_ee_path", "lab2_errors"):
        _check_png(folder / f"{name}.png")


def test_lab4_script(tmp_path, monkeypatch):
    # Each turn shortened to 0.8 s and the cone to 4 s (joint speeds stay under 2 rad/s), for
    # the same reason as Lab 2's.
    monkeypatch.setattr(lab4_fixed_point, "TILT_DURATION", 0.8)
    monkeypatch.setattr(lab4_fixed_point, "CONE_DURATION", 4.0)
    monkeypatch.setattr(lab4_fixed_point, "SETTLE_TIME", 0.2)
    data, folder = _run_script("lab4_fixed_point", tmp_path)
    assert data["rotation_deg"] > 40.0
    for name in ("lab4_joints", "lab4_ee_path", "lab4_tool_path", "lab4_errors"):
        _check_png(folder / f"{name}.png")


def test_lab3_script(tmp_path):
    data, folder = _run_script("lab3_trajectory", tmp_path)
    assert len(data["waypoints"]) == 3
    assert all(set(entry) >= {"target", "reached", "error", "speed"}
               for entry in data["waypoints"])
    for name in ("lab3_joints", "lab3_ee_path", "lab3_errors"):
        _check_png(folder / f"{name}.png")


def test_lab5_script(tmp_path):
    # 10 s instead of 100: one strike is enough to draw every plot; the 100 s run is checked
    # in test_lab5.py.
    data, folder = _run_script("lab5_bell", tmp_path, ["--duration", "10"])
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


# --- the replay in a real browser -----------------------------------------------------------------

def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _screenshot(chromium: str, html: Path, png: Path, profile: Path) -> np.ndarray:
    command = [chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}",
               f"--window-size={WINDOW[0]},{WINDOW[1]}", "--virtual-time-budget=3000",
               f"--screenshot={png}", html.as_uri()]
    subprocess.run(command, check=True, timeout=180, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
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


def test_replay_draws_the_arm_in_a_browser(lab1_outputs, tmp_path):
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
    # The same camera on an empty Meshcat scene: the background, grid and axes without the arm.
    empty = StartMeshcat()
    empty.SetCameraPose(camera, target)
    (tmp_path / "empty.html").write_text(empty.StaticHtml())
    background = _screenshot(chromium, tmp_path / "empty.html", tmp_path / "empty.png",
                             tmp_path / "profile-empty")
    assert replay.shape == background.shape == (WINDOW[1], WINDOW[0], 3)
    difference = np.abs(replay - background).mean(axis=2)
    # Where the arm stands whatever its joints do: the base box and the shoulder column.
    for column, row in _project([[0.0, 0.0, 0.065], [0.0, 0.0, 0.2], [0.0, 0.0, 0.3]],
                                camera, target).round().astype(int):
        assert 20 <= column < WINDOW[0] - 20 and 20 <= row < WINDOW[1] - 20
        patch = difference[row - 6:row + 7, column - 6:column + 7]
        assert float(patch.mean()) > 0.08, (column, row, float(patch.mean()))
    # Far from the arm (the bottom left corner) the two pages are the same scene.
    assert float(difference[-60:, :60].mean()) < 0.03
