"""Lab 5 scenes checked at load: B and the bell clear of the obstacle, the table and the arm's
base, a strike tolerance that fits the scene, and each scene's own strike bound."""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from lab_scripts import LoadScript

from anno_drake.arm.kinematics import fk
from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import (
    LoadLab5Scenario,
    ScenarioError,
    ScenarioJointTargets,
    ScenarioStrikeBound,
)
from anno_drake.bell.scene import MakeLab5Geometry

SCRIPT = Path(__file__).resolve().parent.parent / "diagrams" / "lab5_bell.py"

# The scenes of issue 12 whose B or bell pose itself is the problem, each with the field its
# error must name and what it must say.
POSE_CASES = {
    "obstacle 3.5 cm from the bell": (
        "obstacle: {center: [0.28, -0.205, 0.11]}",
        r"^bell\.center: at the bell the arm is -0\.\d{4} m from the obstacle \(in penetration\)"
        r", less than clearance_margin 0\.01$"),
    "B and the bell 8.8 cm apart, the obstacle between": (
        "waypoint_b: [0.28, -0.152, 0.08]\nobstacle: {center: [0.28, -0.196, 0.11], "
        "radius: 0.02}",
        r"^waypoint_b: at B the arm is -0\.\d{4} m from the obstacle"),
    "B at z = 0.008": (
        "waypoint_b: [0.26, 0.15, 0.008]",
        r"^waypoint_b: at B the arm is 0\.0080 m from the table, less than clearance_margin "
        r"0\.01$"),
    "clearance_margin 0.2": (
        "clearance_margin: 0.2",
        r"^obstacle\.center: the obstacle is 0\.0900 m from the arm's base, less than "
        r"clearance_margin 0\.2$"),
    "bell inside the base box": (
        "bell: {center: [0.1, 0.0, 0.08]}",
        r"^bell\.center \[0\.1, 0\.0, 0\.08\] is inside the arm's base \(0\.3 x 0\.3 x 0\.13 m "
        r"about the origin\), closer than clearance_margin 0\.01$"),
}


def _script():
    return LoadScript(SCRIPT.name)


@pytest.mark.parametrize("case", POSE_CASES)
def test_pose_problems_are_named_at_load(case):
    text, message = POSE_CASES[case]
    with pytest.raises(ScenarioError, match=message):
        LoadLab5Scenario(data=text)


def test_script_refuses_them_with_exit_2(tmp_path, capsys):
    script = _script()
    for index, (case, (text, message)) in enumerate(POSE_CASES.items()):
        path = tmp_path / f"case{index}.yaml"
        path.write_text(text + "\n")
        assert script.main(["--scenario", str(path), "--quiet"]) == 2, case
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1, (case, lines)
        # The script prefixes the file's name to the loader's message.
        prefix = f"error: {path}: "
        assert lines[0].startswith(prefix), lines[0]
        assert re.match(message, lines[0][len(prefix):]), lines[0]


def test_script_process_exits_2(tmp_path):
    # The script as a user runs it, one case (the others through main() above, faster).
    import subprocess
    import sys

    path = tmp_path / "low_b.yaml"
    path.write_text("waypoint_b: [0.26, 0.15, 0.008]\n")
    done = subprocess.run([sys.executable, str(SCRIPT), "--scenario", str(path), "--quiet"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip() == (f"error: {path}: waypoint_b: at B the arm is 0.0080 m from "
                                   "the table, less than clearance_margin 0.01")


def _flange_lowest_z(q) -> float:
    """The lowest point of the flange, a disc of radius 0.019 and 0.013 thick whose outer face
    is at the ee origin, on the axis -y of the ee frame (closed form from fk)."""
    X_WE = fk(q)
    p, axis = X_WE[:3, 3], -X_WE[:3, 1]
    rim = 0.019 * math.sqrt(max(0.0, 1.0 - axis[2] ** 2))
    return min(p[2], p[2] - 0.013 * axis[2]) - rim


def test_table_clearance_is_the_flange_height():
    # Tool down at B: the flange's rim is the lowest part of the arm, SceneGraph's figure must be
    # its height above the table.
    lowest = {}
    for z in (0.008, 0.03):
        scenario = Lab5Scenario(waypoint_b=[0.26, 0.15, z])
        q_b = ScenarioJointTargets(scenario)["B"]
        clearances = MakeLab5Geometry(scenario).SceneClearances(q_b, max_distance=0.3)
        lowest[z] = _flange_lowest_z(q_b)
        assert clearances["table"] == pytest.approx(lowest[z], abs=1e-9)
    with pytest.raises(ScenarioError, match=f"{lowest[0.008]:.4f} m from the table"):
        LoadLab5Scenario(data="waypoint_b: [0.26, 0.15, 0.008]")
    LoadLab5Scenario(data="waypoint_b: [0.26, 0.15, 0.03]")


def test_obstacle_under_the_bell_measured_to_the_flange():
    # A short obstacle just below the bell: the flange's rim is the nearest part, above the
    # obstacle's top (0.074) by its lowest point's height minus 0.074.
    text = "obstacle: {center: [0.30, -0.24, 0.037], radius: 0.03, height: 0.074}"
    q_bell = ScenarioJointTargets(Lab5Scenario())["bell"]
    expected = _flange_lowest_z(q_bell) - 0.074
    assert 0.0 < expected < 0.01
    with pytest.raises(ScenarioError,
                       match=rf"^bell\.center: at the bell the arm is {expected:.4f} m from the "
                             r"obstacle, less than clearance_margin 0\.01$"):
        LoadLab5Scenario(data=text)
    # With a margin below that gap the same scene loads.
    LoadLab5Scenario(data=text + f"\nclearance_margin: {expected - 1e-4:.6f}")


def test_base_is_checked():
    # The point within the margin of the base box: 0.005 m beside its side face.
    with pytest.raises(ScenarioError, match=r"bell\.center \[0\.155, -0\.1, 0\.08\] is 0\.0050 m "
                                            r"from the arm's base"):
        LoadLab5Scenario(data="bell: {center: [0.155, -0.1, 0.08]}")
    # The point 0.015 m beside it, clear by the margin, but the wrist (0.075 x 0.11 across,
    # below the base's top) is not: the links are measured against the base too.
    with pytest.raises(ScenarioError, match=r"^waypoint_b: at B the arm is -0\.\d{4} m from the "
                                            r"arm's base \(in penetration\)"):
        LoadLab5Scenario(data="waypoint_b: [0.165, 0.0, 0.08]")


def test_default_scene_clearances_at_b_and_the_bell():
    # The default scene passes, by the figures SceneGraph gives (independent of the loader).
    scenario = LoadLab5Scenario()
    targets = ScenarioJointTargets(scenario)
    geometry = MakeLab5Geometry(scenario, base_pairs=True)
    for key in ("B", "bell"):
        clearances = geometry.SceneClearances(targets[key], max_distance=0.3)
        assert min(clearances.values()) > 0.04, (key, clearances)
        # SceneGraph measures a cylinder against a box by an iterative (GJK) search: at the bell
        # it reads 7e-6 m high, at B exact; 1e-5 is that, not a margin for the check.
        assert clearances["table"] == pytest.approx(_flange_lowest_z(targets[key]), abs=1e-5)
    # Without base pairs the base reads as out of range.
    plain = MakeLab5Geometry(scenario).SceneClearances(targets["B"], max_distance=0.3)
    assert plain["base"] == 0.3


def test_strike_tolerance_bounded_by_the_scene():
    with pytest.raises(ScenarioError, match=r"^strike_tolerance 10 m is too wide: it must be at "
                                            r"most 0\.02 m and less than half the distance from B"
                                            r" to the bell \(0\.1953 m\)$"):
        LoadLab5Scenario(data="strike_tolerance: 10")
    assert LoadLab5Scenario(data="strike_tolerance: 0.02").strike_tolerance == 0.02
    with pytest.raises(ScenarioError, match="strike_tolerance 0.0201 m is too wide"):
        LoadLab5Scenario(data="strike_tolerance: 0.0201")
    # B 0.03 m from the bell: the zones would touch at a tolerance of 0.015.
    near = "waypoint_b: [0.28, -0.21, 0.08]\n"
    assert LoadLab5Scenario(data=near + "strike_tolerance: 0.0149").strike_tolerance == 0.0149
    with pytest.raises(ScenarioError, match=r"half the distance from B to the bell \(0\.0150 m\)"):
        LoadLab5Scenario(data=near + "strike_tolerance: 0.015")


def _bang_bang(distance, v_max, a_max):
    if distance <= v_max**2 / a_max:
        return 2.0 * math.sqrt(distance / a_max)
    return distance / v_max + v_max / a_max


def test_default_strike_bound_is_specs():
    bound = ScenarioStrikeBound(LoadLab5Scenario())
    # docs/lab5-bell.md: joint 2's approach and joint 1's swing, at their acceleration limits.
    assert bound.approach == pytest.approx(2 * math.sqrt(1.2835 / 0.2618), abs=2e-3)
    assert bound.swing == pytest.approx(2 * math.sqrt(1.2319 / 0.3491), abs=2e-3)
    assert bound.first_strike == pytest.approx(8.185, abs=3e-3)
    assert (bound.strikes, bound.binding_joint_approach, bound.binding_joint_swing) == (13, 2, 1)
    assert ScenarioStrikeBound(LoadLab5Scenario(), duration=8.0).strikes == 0


def test_strike_bound_where_the_velocity_limit_binds():
    scenario = LoadLab5Scenario(data="limits: {velocity: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]}\n"
                                     "duration: 60")
    targets = ScenarioJointTargets(scenario)
    velocity, acceleration = scenario.limits.validated("limits")
    swing = max(_bang_bang(abs(b - c), v, a) for b, c, v, a in
                zip(targets["B"], targets["bell"], velocity, acceleration))
    approach = max(_bang_bang(abs(a_ - b), v, a) for a_, b, v, a in
                   zip(targets["A"], targets["B"], velocity, acceleration))
    bound = ScenarioStrikeBound(scenario)
    # Joint 1's swing of 1.23 rad at 0.3 rad/s: a trapezoid, slower than the triangle.
    assert swing > 2 * math.sqrt(abs(targets["B"][0] - targets["bell"][0]) / acceleration[0])
    assert bound.swing == pytest.approx(swing, rel=1e-12)
    assert bound.approach == pytest.approx(approach, rel=1e-12)
    assert bound.strikes == math.floor((60 - approach - swing) / (2 * swing)) + 1


def test_free_tool_yaw_keeps_joint_6_still():
    # The bound takes joint 6 still (its fastest choice); prescribing a yaw makes it move.
    free = ScenarioStrikeBound(LoadLab5Scenario())
    fixed = LoadLab5Scenario(data="free_tool_yaw: false\ntool_rpy_at_bell: [1.57, 0.0, 2.5]")
    targets = ScenarioJointTargets(fixed)
    assert abs(targets["bell"][5] - targets["B"][5]) > 1.0
    assert ScenarioStrikeBound(fixed).swing >= free.swing
    assert np.isfinite(ScenarioStrikeBound(fixed).swing)


def _monitor_run(scenario, stages, period=0.01):
    """Samples a CollisionMonitor on the Lab 5 station's geometry with the arm held at each q of
    `stages` [(q, samples)], one after the other; returns the monitor's status."""
    from pydrake.systems.analysis import Simulator

    from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
    from anno_drake.bell.monitor import CollisionMonitor, CollisionMonitorConfig
    from anno_drake.bell.scene import AddLab5Scene

    ids = []
    station = MakeArmStation(StationConfig(interface="velocity"),
                             add_scene=lambda plant, parser: ids.append(
                                 AddLab5Scene(plant, parser, scenario)))
    monitor = CollisionMonitor(ids[0], CollisionMonitorConfig(max_distance=0.05, period=period))
    station_context = station.CreateDefaultContext()
    monitor_context = monitor.CreateDefaultContext()
    simulator = Simulator(monitor, monitor_context)
    taken = 0
    for q, samples in stages:
        SetArmPositions(station, station_context, q)
        monitor.GetInputPort("query_object").FixValue(
            monitor_context, station.GetOutputPort("query_object").Eval(station_context))
        taken += samples
        # Samples at 0, period, ...: stop half a period after the last one of this stage.
        simulator.AdvanceTo((taken - 0.5) * period)
    return monitor.Status(monitor_context)


def test_monitor_names_the_pair_in_the_table():
    from anno_drake.arm.kinematics import ik_nearest, pose_to_transform

    scenario = Lab5Scenario()
    q_b = ScenarioJointTargets(scenario)["B"]
    # B lowered below the table by 2 and 4 mm: only the flange goes in (the wrist is 10 mm
    # above the ee origin).
    low = {z: ik_nearest(pose_to_transform([0.26, 0.15, z, 1.57, 0.0, 0.0]), q_b)
           for z in (-0.002, -0.004)}
    status = _monitor_run(scenario, [(q_b, 2), (low[-0.002], 3), (low[-0.004], 2),
                                     (low[-0.002], 1)])
    assert status.samples == 8
    (pair,) = status.collided_pairs
    assert pair.names == ("link6", "table")
    assert pair.first_time == pytest.approx(0.02, abs=1e-12)
    assert pair.samples == 6 == len(status.penetrations)
    # Depth: the flange's lowest point below the table (closed form; SceneGraph's cylinder
    # distance is iterative, to about 1e-5 m).
    assert pair.max_depth == pytest.approx(-_flange_lowest_z(low[-0.004]), abs=1e-5)
    assert status.least_clearance == status.min_table_clearance == pytest.approx(
        -pair.max_depth, abs=1e-15)
    # The obstacle, within the range at these poses, is not mixed into the table's figure.
    geometry = MakeLab5Geometry(scenario)
    obstacle = min(geometry.Clearances(q)[0] for q in (q_b, *low.values()))
    assert 0.0 < obstacle < 0.05
    assert status.min_clearance == pytest.approx(obstacle, abs=1e-12)


def test_monitor_names_the_obstacle_pairs():
    scenario = Lab5Scenario()
    targets = ScenarioJointTargets(scenario)
    # Halfway along the straight joint path from B to the bell the arm is in the bottle.
    q_inside = 0.5 * (targets["B"] + targets["bell"])
    status = _monitor_run(scenario, [(q_inside, 1)])
    names = {pair.names for pair in status.collided_pairs}
    assert names and all(b == "obstacle" and a.startswith("link") for a, b in names), names
    assert status.least_clearance == status.min_clearance < 0.0
    assert max(pair.max_depth for pair in status.collided_pairs) == pytest.approx(
        -status.min_clearance, abs=1e-15)


def test_run_too_short_is_a_value_error():
    from anno_drake.labs.lab5_bell import CheckLab5Duration, RunLab5

    for duration, message in ((1e-9, r"duration 1e-09 s is shorter than two plant steps "
                                      r"\(0\.004 s\)"),
                              (math.inf, "duration must be a positive number of seconds, got inf"),
                              (0.0, "got 0.0"), (1e9, "at most 3600 s, got 1e\\+09")):
        with pytest.raises(ValueError, match=message):
            RunLab5(Lab5Scenario(), duration=duration)  # refused before planning
    assert CheckLab5Duration(0.004, time_step=0.002) == 0.004
    with pytest.raises(ValueError, match=r"\(0\.002 s\)"):
        CheckLab5Duration(0.0015, time_step=0.001)


def test_peak_ratios_of_a_single_sample():
    from anno_drake.labs.lab5_bell import peak_ratios

    state = np.zeros((12, 1))
    state[6, 0] = 0.3927
    velocity, acceleration = peak_ratios(np.array([0.0]), state, Lab5Scenario())
    assert (velocity, acceleration) == (pytest.approx(0.5), 0.0)


class _IntoTheTable:
    """A bell ringer that drives the arm to a pose 2 cm below the table, off to the side away
    from the obstacle (velocity by a clipped proportional law)."""

    def __new__(cls, **_):
        from pydrake.systems.framework import LeafSystem

        from anno_drake.arm.kinematics import ik_nearest, pose_to_transform

        q_target = ik_nearest(pose_to_transform([0.0, -0.36, -0.02, 1.57, 0.0, -1.5708]),
                              np.zeros(6))

        class IntoTheTable(LeafSystem):
            def __init__(self):
                super().__init__()
                self.DeclareVectorInputPort("ee_pose", 6)
                self._state = self.DeclareVectorInputPort("arm_state", 12)
                self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

            def _Calc(self, context, output):
                q = self._state.Eval(context)[:6]
                output.SetFromVector(np.clip(2.0 * (q_target - q), -0.8, 0.8))

        return IntoTheTable()


def test_run_into_the_table_reports_the_pair():
    from anno_drake.labs.lab5_bell import RunLab5

    script = _script()
    from anno_drake.bell.safety import SafetyConfig

    # 6 s: enough to reach the table and stay in it for a while; the full 100 s would only add
    # more samples of the same pair. The safety stop is off: it would stop the arm before the
    # contact (tests/test_safety.py), and this test is about how a contact is recorded.
    results = RunLab5(Lab5Scenario(), duration=6.0, ringer=_IntoTheTable,
                      safety=SafetyConfig(enabled=False))
    assert results["collisions"] > 50
    pairs = {tuple(pair["pair"]): pair for pair in results["collided_pairs"]}
    assert ("link6", "table") in pairs
    assert sum(pair["samples"] for pair in pairs.values()) >= results["collisions"]
    deepest = max(pair["max_depth"] for pair in pairs.values())
    assert results["least_clearance"] == results["min_table_clearance"] == -deepest
    # Planted at y = -0.36, the arm stays beyond the monitor's range from the obstacle.
    assert results["min_clearance_is_lower_bound"] is True
    assert results["min_clearance"] == results["monitor_range"]
    assert results["strikes"] == results["strike_bound"] == 0  # 6 s < the first strike, 8.19 s
    assert results["on_schedule"] is None
    report = script.Report(results)
    assert "collided pairs (arm part - scene part):" in report
    assert "link6 - table: first at" in report
    assert f"(the scene's bound: {results['strike_bound']})" in report
    # The JSON's figures are plain JSON (no inf or NaN).
    json.dumps({key: results[key] for key in script.JSON_KEYS}, allow_nan=False)


def test_default_scene_rings_its_own_bound():
    from anno_drake.labs.lab5_bell import RunLab5

    # 20 s instead of 100: two strikes (8.19 s and 15.7 s) show the count against the bound
    # for this duration; the 100 s run is checked in test_lab5.py.
    results = RunLab5(LoadLab5Scenario(), duration=20.0)
    bound = ScenarioStrikeBound(LoadLab5Scenario(), duration=20.0)
    assert results["strike_bound"] == bound.strikes == results["strikes"] == 2
    assert results["strike_bound_first_strike"] == bound.first_strike
    assert (results["swing_bound"], results["approach_bound"]) == (bound.swing, bound.approach)
    assert results["on_schedule"] is True
    assert results["collisions"] == 0 and results["collided_pairs"] == []
    # The arm passes within the monitor's range of the obstacle: the figure is a measurement.
    assert results["min_clearance_is_lower_bound"] is False
    assert 0.010 <= results["min_clearance"] < results["monitor_range"]
    assert results["least_clearance"] == min(results["min_clearance"],
                                             results["min_table_clearance"])


def test_report_row_uses_the_scenes_bound(tmp_path):
    from anno_drake.viz.report import ReportRows

    figures = {"strikes": 7, "strike_bound": 8, "duration": 60.0, "strike_errors": [1e-11],
               "cycle_time": 8.0, "min_clearance": 0.05, "monitor_range": 0.05,
               "least_clearance": -0.003, "collisions": 4,
               "collided_pairs": [{"pair": ["link5", "obstacle"], "first_time": 12.345,
                                   "max_depth": 0.003, "samples": 4}]}
    (tmp_path / "lab5_bell.json").write_text(json.dumps(figures))
    rows = [row[1:] for row in ReportRows(tmp_path) if row[0] == "Lab 5"]
    assert rows[0][:3] == ["strikes in 60 s (at most 8 in this scene under its limits)", "7",
                           "10 (default scene, at most 13)"]
    assert ["least clearance to the obstacle (m)", ">= 0.050", "-", "-"] in rows
    assert ["least clearance, every monitored pair (m)", "-0.0030", "-", "-"] in rows
    assert ["collided: link5 - obstacle (first at 12.35 s)", "deepest 0.0030 m", "-",
            "-"] in rows


def test_start_pose_over_the_obstacle():
    # A 5 mm above the bottle's top (0.22), tool down: the flange's rim is the nearest part.
    pose = [0.27, 0.0, 0.225, 1.57, 0.0, 0.0]
    q_a = ScenarioJointTargets(Lab5Scenario(start_pose=pose))["A"]
    expected = _flange_lowest_z(q_a) - 0.22
    assert 0.0 < expected < 0.01
    with pytest.raises(ScenarioError, match=rf"^start_pose: at A the arm is {expected:.4f} m "
                                            r"from the obstacle, less than clearance_margin"):
        LoadLab5Scenario(data=f"start_pose: {pose}")
