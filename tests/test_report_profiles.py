"""The report's comparison of the labs under the realism profiles (anno_drake.viz.report):
built from small JSON files written here, then from one real run (Lab 1 under `course`), and
`make run`'s handling of the profile runs' exit statuses."""

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from lab_scripts import LoadScript

from anno_drake.viz import report
from anno_drake.viz.report import (
    ComparisonHeader,
    ComparisonParagraphs,
    ComparisonRows,
    MissingLines,
    ProfileFigures,
    ReportError,
    ServoResonance,
    WriteReport,
)

ROOT = Path(__file__).resolve().parent.parent


def _lab1(fk_error, ik_error, orientation=1e-10, **extra):
    fk = [{"position_error": fk_error * scale, "orientation_error": orientation}
          for scale in (1.0, 0.5, 0.25)]
    ik = [{"position_error": ik_error * scale, "orientation_error": orientation}
          for scale in (0.25, 1.0, 0.5)]
    return {"fk": fk, "ik": ik, **extra}


def _lab2(closed, open_loop, **extra):
    return {"stop_error": closed, "open_loop_stop_error": open_loop,
            "simulated_stop": [0.334966, 0.0, 0.347934], "max_path_deviation": 1e-7,
            "events": [], "safety_stopped": False, **extra}


def _lab3(error, speeds, acceleration=0.999, **extra):
    waypoints = [{"error": error * scale, "speed": speed}
                 for scale, speed in zip((0.5, 1.0, 0.75), list(speeds) + [0.0])]
    return {"waypoints": waypoints, "duration": 8.975,
            "max_acceleration_ratio": acceleration, **extra}


def _lab4(closed, open_loop, **extra):
    return {"max_drift": closed, "open_loop_max_drift": open_loop, "rotation_deg": 45.0,
            "events": [], "safety_stopped": False, **extra}


def _lab5(strikes, distance, acceleration=0.999, **extra):
    return {"strikes": strikes, "strike_bound": 13, "strike_errors": [distance / 2, distance],
            "cycle_time": 7.52, "min_clearance": 0.015, "monitor_range": 0.05,
            "least_clearance": 0.015, "collisions": 0, "collided_pairs": [],
            "max_velocity_ratio": 0.82, "max_acceleration_ratio": acceleration,
            "duration": 100.0, "events": [], "safety_stopped": False, **extra}


def _write(folder: Path, lab: str, profile: str, figures: dict) -> None:
    figures = dict(figures, realism=profile, seed=0)
    (folder / report.ProfileFile(lab, profile)).write_text(json.dumps(figures))


def _write_all(folder: Path, course_lab2_open=7e-5, servo_lab2=(0.13, 1.24e-2)) -> None:
    """Every lab under ideal, course and servo, with figures of the sizes the labs give."""
    runs = {
        "ideal": [_lab1(1e-15, 7e-12), _lab2(2.3e-11, 1.2e-5), _lab3(1e-8, [0.12, 0.13]),
                  _lab4(5.351e-6, 2.6e-4), _lab5(13, 1e-10)],
        "course": [_lab1(2e-15, 8e-12), _lab2(6.3e-11, course_lab2_open),
                   _lab3(3.2e-5, [0.12, 0.13], 7.8), _lab4(3.1e-5, 1.5e-3),
                   _lab5(13, 5.2e-6, 7.8)],
        "servo": [_lab1(1e-3, 2e-3), _lab2(*servo_lab2), _lab3(9.2e-2, [8.2, 4.3], 126),
                  _lab4(0.15, 1.13e-2), _lab5(13, 2.7e-4, 126)],
    }
    for profile, labs in runs.items():
        for lab, figures in zip(report.LAB_FILES, labs):
            _write(folder, lab, profile, figures)


def _row(rows, lab, metric):
    return next(row for row in rows if row[0] == lab and row[1] == metric)


def test_the_table_has_a_column_per_profile_and_the_figures_given(tmp_path):
    _write_all(tmp_path)
    figures = ProfileFigures(tmp_path)
    header = ComparisonHeader(figures)
    assert header == ["lab", "metric", "ideal", "course", "servo",
                      "the original report (Gazebo)"]
    rows = ComparisonRows(figures)
    assert all(len(row) == len(header) for row in rows)
    assert _row(rows, "Lab 2", "stop error, open loop (m)")[2:] == [
        "1.2e-05", "7.0e-05", "1.2e-02", "1.36e-02 (open loop; it reported 1e-04)"]
    assert _row(rows, "Lab 1", "largest FK position error (m)")[2:5] == [
        "1.0e-15", "2.0e-15", "1.0e-03"]
    # The original's IK figure by its own coordinates: target 1 is 1.1e-4 m from what it
    # lists as reached, so targets 2 and 3 (1.4e-4 and 1.5e-4) give the largest.
    assert _row(rows, "Lab 1", "largest IK position error (m)")[5].startswith("1.5e-04")
    assert _row(rows, "Lab 3", "ee speed through points 2/3 (m/s)")[2:] == [
        "0.12 / 0.13", "0.12 / 0.13", "8.2 / 4.3", "0.068 / 0.026"]
    assert _row(rows, "Lab 3", "largest via error (m)")[4] == "9.2e-02"
    assert _row(rows, "Lab 5", "strikes")[2:] == ["13", "13", "13", "10 (the bound 13)"]
    assert _row(rows, "Lab 5", "peak acceleration / limit")[2:5] == ["0.999", "7.8", "126"]
    assert _row(rows, "Lab 4", "how the run ended")[2:5] == ["finished"] * 3
    assert MissingLines(figures) == []
    text = WriteReport(tmp_path).read_text()
    assert ("| lab | metric | ideal | course | servo | the original report (Gazebo) |"
            in text)
    assert "| Lab 4 | largest drift, open loop (m) | 2.6e-04 | 1.5e-03 | 1.1e-02 |" in text


def test_a_missing_profile_file_is_a_line_in_the_report(tmp_path):
    _write_all(tmp_path)
    (tmp_path / "lab4_fixed_point_servo.json").unlink()
    (tmp_path / "lab5_bell_course.json").unlink()
    figures = ProfileFigures(tmp_path)
    rows = ComparisonRows(figures)
    assert _row(rows, "Lab 4", "largest drift, closed loop (m)")[2:5] == [
        "5.4e-06", "3.1e-05", "not run"]
    assert _row(rows, "Lab 5", "strikes")[3] == "not run"
    lines = MissingLines(figures)
    assert len(lines) == 2
    assert lines[0].startswith("Lab 4 was not run under servo: lab4_fixed_point_servo.json "
                               "is missing")
    assert "anno-drake lab4 --realism servo --json lab4_fixed_point_servo.json" in lines[0]
    paragraphs = ComparisonParagraphs(figures)
    assert "**Lab 5.** Not run under `course` (lab5_bell_course.json is missing)." in paragraphs
    text = WriteReport(tmp_path).read_text()
    assert "- Lab 5 was not run under course: lab5_bell_course.json is missing" in text
    # Nothing at all under the profiles: every cell says so, and the report is still written.
    empty = tmp_path / "empty"
    empty.mkdir()
    assert len(MissingLines(ProfileFigures(empty))) == 5 * 3
    assert "not run" in WriteReport(empty).read_text()


def test_a_profile_file_that_names_another_profile_is_refused(tmp_path):
    _write(tmp_path, "Lab 2", "course", _lab2(1e-10, 1e-5))
    path = tmp_path / "lab2_velocity_course.json"
    path.write_text(json.dumps(dict(json.loads(path.read_text()), realism="servo")))
    with pytest.raises(ReportError, match="lab2_velocity_course.json: the figures of Lab 2 "
                                          "under realism 'servo', but the file's name says "
                                          "'course'"):
        ProfileFigures(tmp_path)
    path.write_text(json.dumps({"stop_error": 1e-10, "realism": "course"}))
    with pytest.raises(ReportError, match="missing key 'open_loop_stop_error' for Lab 2"):
        ProfileFigures(tmp_path)
    path.write_text(json.dumps(dict(_lab2("small", 1e-5), realism="course")))
    with pytest.raises(ReportError, match="lab2_velocity_course.json: not the figures of Lab "
                                          "2: a value of the wrong kind"):
        ProfileFigures(tmp_path)
    # The script: one line naming the file, exit status 2, no report written.
    assert LoadScript("report").main(["--quiet", str(tmp_path)]) == 2
    assert not (tmp_path / "report.md").exists()


def test_the_sentence_follows_the_numbers(tmp_path):
    far, near = tmp_path / "far", tmp_path / "near"
    far.mkdir()
    near.mkdir()
    _write_all(far, course_lab2_open=7e-5)
    _write_all(near, course_lab2_open=1e-2)
    seed_error = float(np.linalg.norm(np.array([0.34861, -0.000002, 0.347941])
                                      - np.array([0.334966, 0.0, 0.347934])))
    far_text = next(p for p in ComparisonParagraphs(ProfileFigures(far))
                    if p.startswith("**Lab 2.**"))
    near_text = next(p for p in ComparisonParagraphs(ProfileFigures(near))
                     if p.startswith("**Lab 2.**"))
    assert f"{round(seed_error / 7e-5)} times smaller than the original's 1.36e-02 m" in far_text
    assert "does not come near the original" in far_text and "it printed its stop error" in far_text
    assert f"within 2x of the original's 1.36e-02 m ({1e-2 / seed_error:.2g} times it)" \
        in near_text
    assert "accounts for the original's figure" in near_text
    assert "does not come near" not in near_text
    # The course run against the ideal one: 6.3e-11 against 2.3e-11 m closed loop.
    assert f"6.3e-11 m off closed loop ({6.3 / 2.3:.2g} times the ideal's)" in far_text


def test_the_servo_finding_follows_the_runs(tmp_path):
    ringing, steady = tmp_path / "ringing", tmp_path / "steady"
    ringing.mkdir()
    steady.mkdir()
    _write_all(ringing, servo_lab2=(0.13, 1.24e-2))
    _write_all(steady, servo_lab2=(6.4e-5, 1.24e-2))
    ring = ComparisonParagraphs(ProfileFigures(ringing))
    calm = ComparisonParagraphs(ProfileFigures(steady))
    lab2 = next(p for p in ring if p.startswith("**Lab 2, PID servos.**"))
    assert "stops 1.3e-01 m off closed loop" in lab2 and "the loop rings" in lab2
    # Its open loop sags as the original's did: 1.24e-2 against 1.36e-2 m.
    assert "1.2e-02 m open loop (1,033 times the ideal's), within 2x of the original's " \
           "1.36e-02 m (0.91 times it)" in lab2
    assert "the feedback helps" in next(p for p in calm
                                        if p.startswith("**Lab 2, PID servos.**"))
    # Lab 3 rings on its speeds (8.2 m/s against the ideal's 0.13), Lab 4 on its drift.
    assert ring[-1].startswith("**Finding: the vendor's servo gains ring.** ")
    assert "Lab 2, Lab 3 and Lab 4 ring under them" in ring[-1]
    assert "Lab 3 and Lab 4 ring under them" in calm[-1]


def test_the_servo_resonance_against_its_transfer_function():
    resonance = ServoResonance("servo")
    # The figures docs/realism.md gives for the vendor's gains on the assumed masses.
    assert resonance.natural_frequency == pytest.approx(28.3, abs=0.1)
    assert resonance.damping_ratio == pytest.approx(0.14, abs=0.005)
    # The servo's response to its reference, (kd s + kp) / (I s^2 + kd s + kp), evaluated
    # at the natural frequency, and the loop's gain there with the integrated feedback K / s.
    inertia, kp, kd = resonance.inertia, resonance.kp, resonance.kd
    s = 1j * math.sqrt(kp / inertia)
    response = (kd * s + kp) / (inertia * s**2 + kd * s + kp)
    assert resonance.peak == pytest.approx(abs(response), rel=1e-12)
    assert resonance.loop_gain == pytest.approx(abs(resonance.gain / s * response), rel=1e-12)
    assert resonance.loop_gain > 1 > ServoResonance("servo_stiff").loop_gain


def test_a_stopped_run_is_shown_as_stopped(tmp_path):
    _write_all(tmp_path)
    events = [{"time": 1.0, "kind": "fault", "detail": "joint 2 locks"},
              {"time": 1.3, "kind": "joint_fault", "detail": "joint 2: ..."}]
    _write(tmp_path, "Lab 2", "servo", _lab2(0.15, 1e-2, events=events, safety_stopped=True))
    _write(tmp_path, "Lab 5", "servo", _lab5(12, 3e-4, collisions=4))
    _write(tmp_path, "Lab 5", "course", _lab5(13, 5e-6, events=[
        {"time": 9.6, "kind": "resync", "detail": "joint 1"}]))
    figures = ProfileFigures(tmp_path)
    rows = ComparisonRows(figures)
    assert _row(rows, "Lab 2", "how the run ended")[4] == "safety stop at 1.30 s (joint_fault)"
    assert _row(rows, "Lab 5", "how the run ended")[3:5] == [
        "finished, 1 re-sync", "collided (4 monitor samples)"]
    servo = next(p for p in ComparisonParagraphs(figures)
                 if p.startswith("**Lab 2, PID servos.**"))
    assert "The run under `servo`: safety stop at 1.30 s (joint_fault)." in servo


def test_servo_stiff_gets_a_column_when_its_runs_are_there(tmp_path):
    _write_all(tmp_path)
    assert "servo_stiff" not in ProfileFigures(tmp_path).profiles
    _write(tmp_path, "Lab 2", "servo_stiff", _lab2(6.4e-8, 3.6e-6))
    figures = ProfileFigures(tmp_path)
    assert ComparisonHeader(figures)[2:6] == ["ideal", "course", "servo", "servo_stiff"]
    assert _row(ComparisonRows(figures), "Lab 2", "stop error, closed loop (m)")[5] == "6.4e-08"
    assert len(MissingLines(figures)) == 4  # servo_stiff's other four labs
    paragraphs = ComparisonParagraphs(figures)
    lab2 = next(p for p in paragraphs if p.startswith("**Lab 2, PID servos.**"))
    assert "Under `servo_stiff` the arm stops 6.4e-08 m off closed loop" in lab2
    assert f"3.6e-06 m open loop ({1.2e-5 / 3.6e-6:.2g} times smaller than the ideal's)" in lab2
    assert "Under `servo_stiff` (p 2000, d 20)" in paragraphs[-1]


def test_lab1_under_course_into_the_report(tmp_path, capsys):
    # A real run, Lab 1 at its defaults (it is the fastest lab), under the course profile.
    path = tmp_path / "lab1_kinematics_course.json"
    assert LoadScript("lab1_kinematics").main(
        ["--quiet", "--realism", "course", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert data["realism"] == "course"
    # The figure the report shows, recomputed from the poses the run wrote.
    fk_error = max(float(np.linalg.norm(np.subtract(entry["simulated"][:3],
                                                    entry["computed"][:3])))
                   for entry in data["fk"])
    assert fk_error < 1e-12
    figures = ProfileFigures(tmp_path)
    rows = ComparisonRows(figures)
    fk_row = _row(rows, "Lab 1", "largest FK position error (m)")
    assert fk_row[2:5] == ["not run", f"{fk_error:.1e}", "not run"]
    assert _row(rows, "Lab 1", "how the run ended")[3] == "finished"
    lab1 = next(p for p in ComparisonParagraphs(figures) if p.startswith("**Lab 1.**"))
    assert "does not come near the original" in lab1
    assert LoadScript("report").main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "== the labs under the realism profiles" in out and f"{fk_error:.1e}" in out
    assert (tmp_path / "report.md").exists()


# --- make run and the profile runs' exit statuses --------------------------------------------

_FAKE_LAB = """\
import json, os, sys
args = sys.argv[1:]
profile = args[args.index("--realism") + 1] if "--realism" in args else "ideal"
with open(args[args.index("--json") + 1], "w") as file:
    json.dump({"realism": profile}, file)
sys.exit(int(os.environ.get("FAKE_STATUS_" + profile, "0")))
"""


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
@pytest.mark.parametrize("statuses, make_fails, written", [
    ({}, False, 6),
    ({"servo": 6}, False, 6),
    ({"course": 5}, False, 6),
    ({"course": 1}, True, 3),
    ({"servo": 2}, True, 5),
])
def test_make_run_goes_on_after_a_stop_and_fails_on_a_crash(tmp_path, statuses, make_fails,
                                                            written):
    # The Makefile's run target with two stand-in labs (each writes its JSON and exits with
    # the status given for its profile) and a stand-in report, so no Drake runs here.
    (tmp_path / "diagrams").mkdir()
    for name in ("lab1_a", "lab2_b"):
        (tmp_path / "diagrams" / f"{name}.py").write_text(_FAKE_LAB)
    (tmp_path / "diagrams" / "report.py").write_text("print('the report')\n")
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "python").symlink_to(sys.executable)
    # A profile's JSON from an earlier run, which make run removes before it runs its own.
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "lab1_a_servo_stiff.json").write_text("{}")
    env = dict(os.environ, **{f"FAKE_STATUS_{profile}": str(status)
                              for profile, status in statuses.items()})
    result = subprocess.run(
        ["make", "-s", "-f", str(ROOT / "Makefile"), "-o", ".venv/.installed", "run",
         f"BIN={bin_dir}"], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=60)
    assert (result.returncode != 0) == make_fails, result.stdout + result.stderr
    assert ("the report" in result.stdout) == (not make_fails)
    assert len(list((tmp_path / "results").glob("*.json"))) == written
    assert not (tmp_path / "results" / "lab1_a_servo_stiff.json").exists()
    if make_fails:
        profile, status = next(iter(statuses.items()))
        assert f"under --realism {profile} failed (exit status {status})" in result.stderr
    for status in statuses.values():
        if status in (5, 6):
            assert f"(exit status {status}): the report shows it" in result.stdout
