"""Exports of what a lab commanded (velocity CSV, JointTrajectory JSON) and their replays."""

import csv
import json

import numpy as np
import pytest

from anno_drake.arm.kinematics import jacobian
from anno_drake.labs import lab2_velocity, lab3_trajectory
from anno_drake.labs.export import (
    COURSE_COMMAND_RATE,
    CSV_HEADER,
    JOINT_NAMES,
    CommandedMotion,
    ExportCommanded,
    ExportError,
    JointTrajectoryReplay,
    MakeReplay,
    ReadJointTrajectoryJson,
    ReadVelocityCsv,
    VelocityStreamReplay,
)

RATE = COURSE_COMMAND_RATE
T = 1.0 / RATE
H = 1e-3  # the labs' plant step


def _Smooth(times):
    """A closed-form joint motion, at rest at both ends: q_j = A_j (1 - cos(pi t / D))."""
    amplitude = np.array([0.3, -0.2, 0.1, 0.4, -0.5, 0.25])
    duration = times[-1]
    phase = np.pi * times[:, None] / duration
    w = np.pi / duration
    return (amplitude * (1 - np.cos(phase)), amplitude * w * np.sin(phase),
            amplitude * w**2 * np.cos(phase), amplitude, w)


@pytest.fixture
def smooth_motion():
    steps = np.arange(0, 2001) * H  # 2 s at 1 ms
    q, v, a, amplitude, w = _Smooth(steps)
    return CommandedMotion(steps, q), (q, v, a, amplitude, w)


def test_velocity_csv_rows_integrate_to_the_commanded_positions(tmp_path, smooth_motion):
    commanded, (_, _, _, amplitude, w) = smooth_motion
    path = tmp_path / "lab.csv"
    ExportCommanded(commanded, velocity_csv=path, rate=RATE)
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    assert tuple(rows[0]) == CSV_HEADER == ("time",) + tuple(f"joint_{i}" for i in range(1, 7))
    times, velocities = ReadVelocityCsv(path)
    # A row every 1/300 s from 0 to the end (2 s: 600 intervals), the last one a stop.
    assert len(times) == 601
    np.testing.assert_allclose(times, np.arange(601) / RATE, atol=5e-10)
    assert np.all(velocities[-1] == 0.0)
    # Holding each row to the next reaches the closed-form positions at every row's time: the
    # reference between 1 ms steps is a straight line, off the curve by at most a h^2 / 8.
    reached = np.vstack([np.zeros(6), np.cumsum(velocities[:-1] * np.diff(times)[:, None],
                                                 axis=0)])
    exact = amplitude * (1 - np.cos(w * times[:, None]))
    bound = np.abs(amplitude).max() * w**2 * H**2 / 8
    assert np.abs(reached - exact).max() <= bound + 1e-14
    # Each row is the mean velocity over its interval: within a T / 2 of the velocity there.
    middle = times[:-1] + 0.5 * np.diff(times)
    np.testing.assert_allclose(velocities[:-1], amplitude * w * np.sin(w * middle[:, None]),
                               atol=np.abs(amplitude).max() * w**3 * T**2 / 24 + 2 * bound / T)


def test_joint_trajectory_json_is_shaped_like_the_ros_message(tmp_path, smooth_motion):
    commanded, (_, _, _, amplitude, w) = smooth_motion
    path = tmp_path / "lab.json"
    ExportCommanded(commanded, trajectory_json=path, rate=RATE)
    message = json.loads(path.read_text())
    assert message["joint_names"] == list(JOINT_NAMES) == [f"joint_{i}" for i in range(1, 7)]
    assert len(message["points"]) == 601
    for index, point in enumerate(message["points"]):
        assert set(point) == {"positions", "velocities", "accelerations", "time_from_start"}
        stamp = point["time_from_start"]
        assert isinstance(stamp["secs"], int) and isinstance(stamp["nsecs"], int)
        assert 0 <= stamp["nsecs"] < 1_000_000_000
        assert stamp["secs"] * 1_000_000_000 + stamp["nsecs"] == round(index / RATE * 1e9)
    times, q, v, a = ReadJointTrajectoryJson(path)
    t = times[:, None]
    # Against the closed form: positions to the cubic between steps (h^4 terms); velocities
    # to the central difference's h^2 q''' / 6 and the straight line between steps' h^2 / 8;
    # accelerations (the difference of the difference, over 2h each side) to h^2 q'''' / 3
    # and the line's h^2 / 8 (at rest at both ends).
    q_max = np.abs(amplitude).max()
    np.testing.assert_allclose(q, amplitude * (1 - np.cos(w * t)), atol=q_max * w**4 * H**4)
    np.testing.assert_allclose(v[1:-1], (amplitude * w * np.sin(w * t))[1:-1],
                               atol=q_max * w**3 * H**2 * (1 / 6 + 1 / 8) + 1e-12)
    np.testing.assert_allclose(a[1:-1], (amplitude * w**2 * np.cos(w * t))[1:-1],
                               atol=q_max * w**4 * H**2 * (1 / 3 + 1 / 8) + 1e-9)
    # At the two ends the differences are one-sided, second order: v is zero there (this
    # motion is at rest) to h^2 times the third derivative, a off by a few h times the fourth.
    np.testing.assert_allclose(v[[0, -1]], 0.0, atol=q_max * w**3 * H**2 + 1e-12)
    np.testing.assert_allclose(a[[0, -1]], (amplitude * w**2 * np.cos(w * t))[[0, -1]],
                               atol=4 * q_max * w**4 * H)


def test_replays_reproduce_closed_forms():
    # A velocity stream's integral: exact at and between rows, zero velocity after the last.
    times = np.array([0.0, 0.5, 1.0, 1.5])
    velocities = np.array([[1.0] * 6, [-2.0] * 6, [0.5] * 6, [7.0] * 6])
    replay = VelocityStreamReplay(times, velocities, start=np.full(6, 0.1))
    for time, expected in ((0.25, 0.35), (0.75, 0.1), (1.25, -0.275), (3.0, -0.15)):
        np.testing.assert_allclose(replay.PositionAt(time), np.full(6, expected), atol=1e-15)
    # A trajectory whose points sample one quintic is that quintic (the replay's quintic
    # through each pair of points is unique).
    coefficients = np.array([0.2, -0.3, 0.5, 0.7, -0.4, 0.1])
    points = np.linspace(0.0, 1.2, 5)

    def derivative(order, t):
        polynomial = np.polynomial.Polynomial(coefficients).deriv(order)
        return np.tile(polynomial(np.atleast_1d(t))[:, None], (1, 6))

    replay = JointTrajectoryReplay(points, derivative(0, points), derivative(1, points),
                                   derivative(2, points), role="trajectory")
    for t in np.linspace(0.0, 1.2, 37)[:-1]:
        np.testing.assert_allclose(replay.PositionAt(t), derivative(0, t)[0], atol=1e-14)
        np.testing.assert_allclose(replay._Evaluate(t, 2), derivative(2, t)[0], atol=1e-11)
    # From the last point on it holds the last position, at rest.
    np.testing.assert_allclose(replay.PositionAt(2.0), derivative(0, 1.2)[0], atol=1e-14)
    assert np.all(replay._Evaluate(2.0, 1) == 0.0) and np.all(replay._Evaluate(2.0, 2) == 0.0)


@pytest.mark.parametrize("text, message", [
    ("time,j1,j2,j3,j4,j5,j6\n0,0,0,0,0,0,0\n",
     "the header must be time,joint_1,joint_2,joint_3,joint_4,joint_5,joint_6"),
    ("time,joint_1,joint_2,joint_3,joint_4,joint_5,joint_6\n0,0,0,nan,0,0,0\n",
     "row 2, joint_3: 'nan' is not a finite number"),
    ("time,joint_1,joint_2,joint_3,joint_4,joint_5,joint_6\n0,0,0,0,0,0,0\n0,1,1,1,1,1,1\n",
     "row 3: time 0.0 does not come after the one before (0.0)"),
    ("time,joint_1,joint_2,joint_3,joint_4,joint_5,joint_6\n0,0,0,0,0,0\n",
     "row 2 has 6 values, not 7"),
    ("time,joint_1,joint_2,joint_3,joint_4,joint_5,joint_6\n0,0,0,x,0,0,0\n",
     "row 2, joint_3: 'x' is not a number"),
])
def test_a_bad_velocity_csv_is_one_line_naming_the_row(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ExportError) as error:
        MakeReplay(path, "controller")
    assert str(error.value) == f"{path}: {message}" or str(error.value).startswith(
        f"{path}: {message}")
    assert "\n" not in str(error.value)


def test_a_bad_joint_trajectory_is_one_line_naming_the_point(tmp_path):
    point = {"positions": [0.0] * 6, "velocities": [0.0] * 6, "accelerations": [0.0] * 6,
             "time_from_start": {"secs": 0, "nsecs": 0}}
    cases = [
        ({"joint_names": ["a"] * 6, "points": [point]}, "joint_names must be"),
        ({"joint_names": list(JOINT_NAMES), "points": [dict(point, velocities=[0.0] * 5)]},
         "point 1: velocities must list 6 numbers, got [0.0, 0.0, 0.0, 0.0, 0.0]"),
        ({"joint_names": list(JOINT_NAMES),
          "points": [point, dict(point, positions=[0, 0, "a", 0, 0, 0],
                                 time_from_start={"secs": 1, "nsecs": 0})]},
         "point 2, positions[2]: 'a' is not a number"),
        ({"joint_names": list(JOINT_NAMES), "points": [point, point]},
         "point 2: time 0.0 does not come after the one before (0.0)"),
    ]
    path = tmp_path / "bad.json"
    for message, expected in cases:
        path.write_text(json.dumps(message))
        with pytest.raises(ExportError, match=None) as error:
            MakeReplay(path, "trajectory")
        assert str(error.value).startswith(f"{path}: {expected}"), str(error.value)
    with pytest.raises(ExportError, match=r"bad\.txt: a replay plays a velocity stream"):
        MakeReplay(tmp_path / "bad.txt", "controller")


def _Lever(q) -> float:
    """The largest ee speed per unit joint speed over the logged poses (m/rad)."""
    return max(np.linalg.norm(jacobian(pose)[3:], 2) for pose in q[::50])


def _StreamBound(commanded: CommandedMotion, rate: float = RATE) -> float:
    """How far (rad, per joint) a velocity stream at `rate` can put the reference off the
    original: the straight line between rows is off a smooth motion by at most a T^2 / 8, a
    the largest joint acceleration (second differences of the reference), and the original
    reference, straight between plant steps, is off it by a h^2 / 8 at the rows' times and at
    the steps' on either side."""
    second = np.diff(commanded.positions, 2, axis=0) / H**2
    return float(np.abs(second).max()) * (1 / rate**2 + 2 * H**2) / 8


@pytest.fixture(scope="module")
def lab2_original(lab2_nominal):
    # RunLab2() (conftest.py, shared with test_lab2.py): its figures and "run" are the
    # closed-loop run's, the one a replay repeats.
    return lab2_nominal.results


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_lab2_replayed_gives_its_figures_back(tmp_path, lab2_original, suffix):
    path = tmp_path / f"lab2{suffix}"
    commanded = lab2_original["run"].commanded
    ExportCommanded(commanded, **{"velocity_csv" if suffix == ".csv" else "trajectory_json":
                                  path})
    replayed = lab2_velocity._measure(lab2_velocity.MakeLab2Diagram(
        controller=MakeReplay(path, "controller")))
    # At every row's time the replayed reference is the original's, and the arm ends at rest
    # after the last row: the stop agrees to rounding.
    assert replayed["stop_error"] == pytest.approx(lab2_original["stop_error"], abs=1e-13)
    assert lab2_original["stop_error"] <= 3e-10
    # Between rows the references differ by at most the stream's bound, and the ee by the
    # lever times that.
    bound = _StreamBound(commanded)
    difference = np.abs(replayed["run"].commanded.positions - commanded.positions).max()
    assert difference <= bound
    lever = _Lever(lab2_original["run"].q)
    assert replayed["max_path_deviation"] == pytest.approx(
        lab2_original["max_path_deviation"], abs=lever * np.sqrt(6) * bound)


@pytest.fixture(scope="module")
def lab3_original(lab3_nominal):
    # RunLab3() (conftest.py, shared with test_lab3.py).
    return lab3_nominal.results


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_lab3_replayed_gives_its_figures_back(tmp_path, lab3_original, suffix):
    path = tmp_path / f"lab3{suffix}"
    commanded = lab3_original["commanded"]
    ExportCommanded(commanded, **{"velocity_csv" if suffix == ".csv" else "trajectory_json":
                                  path})

    def replay(q_points):
        return MakeReplay(path, "trajectory", start=q_points[0])

    replayed = lab3_trajectory.RunLab3(source=replay)
    # The references differ by at most the stream's bound (the trajectory's quintics between
    # points come closer than the stream's straight lines), the via points by the lever
    # times that.
    bound = _StreamBound(commanded)
    difference = np.abs(replayed["commanded"].positions - commanded.positions).max()
    assert difference <= bound
    tolerance = _Lever(lab3_original["q"]) * np.sqrt(6) * bound
    for original, again in zip(lab3_original["waypoints"], replayed["waypoints"]):
        assert again["error"] == pytest.approx(original["error"], abs=tolerance)
        assert original["error"] <= 1e-7
    if suffix == ".json":
        # The quintics match the points' accelerations: the peaks stay the lab's.
        assert replayed["max_acceleration_ratio"] == pytest.approx(
            lab3_original["max_acceleration_ratio"], abs=1e-3)
        assert difference <= bound / 10


@pytest.mark.parametrize("arguments, message", [
    (["--export-rate", "0", "--export-velocity", "a.csv"],
     "argument --export-rate: '0' is not an export rate: it must be a number in (0, 10000] Hz"),
    (["--export-rate", "inf", "--export-velocity", "a.csv"],
     "argument --export-rate: 'inf' is not an export rate"),
    (["--export-velocity", "a.json"], "--export-velocity a.json: the file must end in .csv"),
    (["--export-trajectory", "a.csv"], "--export-trajectory a.csv: the file must end in .json"),
    (["--export-rate", "100"], "--export-rate 100 sets the exports' rate: give "
     "--export-velocity or --export-trajectory too"),
    (["--replay", "missing.csv"], "--replay missing.csv: no such file"),
    (["--replay", "lab.txt"], "--replay lab.txt: plays an exported velocity stream (.csv) or "
     "joint trajectory (.json)"),
    (["--export-velocity", "same.csv", "--json", "same.csv"],
     "--json and --export-velocity both name same.csv"),
])
def test_export_options_refused_in_one_line(tmp_path, monkeypatch, capsys, arguments, message):
    from lab_scripts import LoadScript

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_status:
        LoadScript("lab4_fixed_point").main(arguments)
    assert exit_status.value.code == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1, error


def test_lab3_script_exports_and_replays(capsys, lab3_script_run):
    from lab_scripts import LoadScript

    from anno_drake.labs.lab3_trajectory import SETTLE_TIME, MakeLab3Trajectory

    # The script's default run (conftest.py) exported what it commanded at 100 Hz beside its
    # figures; its motion is the built-in quintic's, from rest at 0 to a settled stop at the
    # last via time plus SETTLE_TIME, in whole plant steps.
    assert lab3_script_run.status == 0
    original, folder = lab3_script_run.data, lab3_script_run.folder
    csv_path, json_path = folder / "lab3.csv", folder / "lab3.json"
    duration = np.floor((original["via_times"][-1] + SETTLE_TIME) / H) * H
    times, _ = ReadVelocityCsv(csv_path)
    assert len(times) == int(duration * 100 + 1e-9) + 1
    np.testing.assert_allclose(times, np.arange(len(times)) / 100, atol=5e-10)
    assert len(ReadJointTrajectoryJson(json_path)[0]) == len(times)
    capsys.readouterr()
    figures = folder / "replayed.json"
    script = LoadScript("lab3_trajectory")
    assert script.main(["--replay", str(json_path), "--json", str(figures)]) == 0
    out = capsys.readouterr().out
    assert "trajectory: the replay of lab3.json replaces the built-in" in out
    replayed = json.loads(figures.read_text())
    assert replayed["trajectory_label"] == "your replay of lab3.json"
    # The stream's bound (`_StreamBound`) from the quintic's own peak acceleration, which the
    # reference follows (its second differences come within 1e-7 of it), and the lever over
    # the planned poses, which the arm tracks to 1e-8 rad.
    trajectory = MakeLab3Trajectory()
    bound = float(trajectory.peak_acceleration().max()) * (1 / 100**2 + 2 * H**2) / 8
    q_planned, _, _ = trajectory.value(np.arange(0.0, duration + H / 2, H))
    tolerance = _Lever(q_planned) * np.sqrt(6) * bound
    assert len(replayed["waypoints"]) == len(original["waypoints"]) == 3
    for before, again in zip(original["waypoints"], replayed["waypoints"]):
        assert again["error"] == pytest.approx(before["error"], abs=tolerance)


@pytest.fixture(scope="module")
def lab5_original():
    from anno_drake.bell.scenario import LoadLab5Scenario
    from anno_drake.labs.lab5_bell import RunLab5

    # 10 s instead of 100: the approach and the first strike (at about 8 s), the part of
    # the run every later swing repeats.
    scenario = LoadLab5Scenario()
    return scenario, RunLab5(scenario, duration=10.0)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_lab5_replayed_rings_the_same(tmp_path, lab5_original, suffix):
    from anno_drake.labs.lab5_bell import RunLab5

    scenario, original = lab5_original
    path = tmp_path / f"lab5{suffix}"
    commanded = original["commanded"]
    ExportCommanded(commanded, **{"velocity_csv" if suffix == ".csv" else "trajectory_json":
                                  path})
    replayed = RunLab5(scenario, duration=10.0, ringer=MakeReplay(path, "bell_ringer",
                                                                  time_step=2e-3))
    assert original["strikes"] == replayed["strikes"] == 1
    # Lab 5's plant steps at 2 ms: the stream's bound with h = 2 ms.
    second = np.diff(commanded.positions, 2, axis=0) / np.diff(commanded.times)[0]**2
    bound = float(np.abs(second).max()) * (T**2 + 2 * 2e-3**2) / 8
    difference = np.abs(replayed["commanded"].positions - commanded.positions).max()
    assert difference <= bound
    tolerance = _Lever(np.asarray(commanded.positions)) * np.sqrt(6) * bound
    assert replayed["strike_errors"][0] == pytest.approx(original["strike_errors"][0],
                                                         abs=tolerance)
    assert replayed["min_clearance"] == pytest.approx(original["min_clearance"], abs=tolerance)
    assert replayed["collisions"] == 0


def _Profile(name: str):
    from anno_drake.arm.scenario import LoadLabScenario
    from anno_drake.cli import RealismOverride

    return LoadLabScenario(overrides=[RealismOverride(name)])


# The ideal runs' exports, sent to the arm as the course's Gazebo moved it (its 100 Hz command
# stream with jitter, integrated at 300 Hz): a replay meets what the lab itself meets there, not
# the ideal figures. (One test a lab: each reads only its own lab's shared nominal run, which
# keeps the two runs' tests in two pytest-xdist groups.)


def test_a_lab3_export_replayed_under_course_gives_the_course_figures(tmp_path, lab3_original):
    course = _Profile("course")
    lab3_json = tmp_path / "lab3.json"
    ExportCommanded(lab3_original["commanded"], trajectory_json=lab3_json)

    def replay(q_points):
        return MakeReplay(lab3_json, "trajectory", start=q_points[0])

    lab3_course = lab3_trajectory.RunLab3(scenario=course)
    lab3_replayed = lab3_trajectory.RunLab3(scenario=course, source=replay)
    tolerance = _Lever(lab3_original["q"]) * np.sqrt(6) * _StreamBound(
        lab3_original["commanded"])
    errors = np.array([[entry["error"] for entry in run["waypoints"]]
                       for run in (lab3_original, lab3_course, lab3_replayed)])
    assert np.abs(errors[1] - errors[0]).max() > 10 * tolerance  # course is not ideal
    np.testing.assert_allclose(errors[2], errors[1], rtol=0, atol=tolerance)


def test_a_lab2_export_replayed_under_course_gives_the_course_figures(tmp_path, lab2_original):
    # Lab 2's closed loop corrects what the stream's sampling does; the trajectory replayed
    # with the lab's feedback gain does the same.
    course = _Profile("course")
    lab2_json = tmp_path / "lab2.json"
    ExportCommanded(lab2_original["run"].commanded, trajectory_json=lab2_json)
    lab2_course = lab2_velocity._measure(lab2_velocity.MakeLab2Diagram(scenario=course))
    lab2_replayed = lab2_velocity._measure(lab2_velocity.MakeLab2Diagram(
        scenario=course, controller=MakeReplay(lab2_json, "controller", gain=10.0)))
    tolerance = _Lever(lab2_original["run"].q) * np.sqrt(6) * _StreamBound(
        lab2_original["run"].commanded)
    assert abs(lab2_course["max_path_deviation"] - lab2_original["max_path_deviation"]) > (
        10 * tolerance)
    for key in ("stop_error", "max_path_deviation"):
        assert lab2_replayed[key] == pytest.approx(lab2_course[key], abs=tolerance)


def test_an_export_replayed_under_servo_gives_the_servo_figures(tmp_path, lab3_original):
    # Under the stiffer PID gains (servo_stiff): under the vendor's (servo) Lab 3's arm loses
    # its reference (1.8 rad tracking error, joint speeds 33 times the limit), so two runs
    # whose commands differ by 1e-8 rad part by centimetres and no tolerance follows from the
    # export rate; with gains that track, the replay gives the lab's figures back.
    servo = _Profile("servo_stiff")
    path = tmp_path / "lab3.json"
    ExportCommanded(lab3_original["commanded"], trajectory_json=path)
    live = lab3_trajectory.RunLab3(scenario=servo)
    again = lab3_trajectory.RunLab3(
        scenario=servo, source=lambda q_points: MakeReplay(path, "trajectory"))
    tolerance = _Lever(lab3_original["q"]) * np.sqrt(6) * _StreamBound(
        lab3_original["commanded"])
    errors = np.array([[entry["error"] for entry in run["waypoints"]]
                       for run in (lab3_original, live, again)])
    # The servos are not ideal: the replay is told from the ideal run at this tolerance.
    assert np.abs(errors[1] - errors[0]).max() > 3 * tolerance
    np.testing.assert_allclose(errors[2], errors[1], rtol=0, atol=tolerance)


def test_a_replay_and_a_replacement_of_the_same_role_are_refused(tmp_path, capsys):
    from lab_scripts import DIAGRAMS, LoadScript

    path = tmp_path / "lab2.csv"
    path.write_text(",".join(CSV_HEADER) + "\n0,0,0,0,0,0,0\n")
    spec = f"controller={DIAGRAMS.parent / 'examples' / 'seed_open_loop_controller.py'}"
    status = LoadScript("lab2_velocity").main(["--replay", str(path), "--use",
                                               f"{spec}:SeedController"])
    assert status == 2
    error = capsys.readouterr().err
    assert error == (f"error: --replay {path}: plays the controller, which --use replaces "
                     "too\n")
