"""Lab 5 scenes checked at load: B and the bell clear of the obstacle, the table and the arm's
base, a strike tolerance that fits the scene, and each scene's own strike bound."""

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pytest

from anno_drake.kinematics import fk
from anno_drake.lab5_scene import MakeLab5Geometry
from anno_drake.scenario import (
    Lab5Scenario,
    LoadLab5Scenario,
    ScenarioError,
    ScenarioJointTargets,
    ScenarioStrikeBound,
)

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
    spec = importlib.util.spec_from_file_location("lab5_script_checks", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
    # SPEC.md: joint 2's approach and joint 1's swing, at their acceleration limits.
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
