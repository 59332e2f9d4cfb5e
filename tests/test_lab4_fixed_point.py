"""Lab 4 about a fixed point of the user's choice, checked reachable before the run."""

import numpy as np
import pytest

from anno_drake.arm.kinematics import fk, ik_nearest, jacobian, rotation_angle
from anno_drake.common.yaml_config import ScenarioError
from anno_drake.labs import lab4_fixed_point
from anno_drake.labs.lab4_fixed_point import (
    FIXED_POINT,
    HOME,
    CheckLab4Reachable,
    Lab4StartPositions,
    LoadLab4Scenario,
    MakeLab4Reference,
    RunLab4,
    ScenarioFixedPoint,
)
from anno_drake.labs.velocity import MakeVelocityControlDiagram
from anno_drake.systems.cartesian_reference import CartesianReference


def test_the_default_is_home_unchanged():
    assert np.array_equal(Lab4StartPositions(), HOME)
    X_start = MakeLab4Reference().evaluate(0.0)[0]
    assert np.array_equal(X_start, fk(HOME))
    np.testing.assert_allclose(X_start[:3, 3], FIXED_POINT, atol=1e-12)


@pytest.mark.parametrize("point", [None, (0.3, 0.1, 0.3)])
def test_the_reach_check_gives_the_joint_speeds_of_the_jacobian(point):
    reference = MakeLab4Reference(point)
    q_start = Lab4StartPositions(point)
    peak = CheckLab4Reachable(reference, q_start)
    # Independently: qdot = J(q)^-1 V along the reference, q from the IK at each sample.
    q, speeds = q_start, []
    for time in np.arange(0.0, reference.end_time, 0.05):
        X, V = reference.evaluate(time)
        q = ik_nearest(X, q)
        speeds.append(np.abs(np.linalg.solve(jacobian(q), V)).max())
    # (the check's differences over 5 ms against the exact rates every 50 ms)
    assert peak == pytest.approx(max(speeds), rel=2e-2)


def test_a_point_out_of_reach_is_one_line_naming_it_and_the_first_time():
    point = (0.15, 0.1, 0.35)
    with pytest.raises(ValueError) as error:
        RunLab4(fixed_point=point)
    message = str(error.value)
    assert message.startswith("fixed point (0.15, 0.1, 0.35): the motion is out of reach at "
                              "t = 17.835 s: ") and "\n" not in message
    assert "every solution violates a joint limit" in message
    # Independently: the pose there has no solution within the limits, 5 ms before it has.
    reference, q = MakeLab4Reference(point), Lab4StartPositions(point)
    for time in np.arange(0.005, 17.8301, 0.005):
        q = ik_nearest(reference.evaluate(time)[0], q)
    with pytest.raises(ValueError):
        ik_nearest(reference.evaluate(17.835)[0], q)
    # A start out of the workspace, a joint that would have to spin, and a bad point.
    with pytest.raises(ValueError, match=r"^fixed point \(0.5, 0, 0.3\): the start is out of "
                                         r"reach: .*outside the arm's workspace"):
        RunLab4(fixed_point=(0.5, 0.0, 0.3))
    with pytest.raises(ValueError, match=r"^fixed point \(0.1, 0, 0.454\): the motion is out of "
                                         r"reach at t = 7.165 s: joint 1 would have to turn at "
                                         r"628 rad/s, over its limit of 3 rad/s"):
        RunLab4(fixed_point=(0.1, 0.0, 0.454))
    with pytest.raises(ValueError, match=r"^fixed point \[nan, 0.0, 0.3\]: expected three "
                                         r"finite numbers x y z \(m\)$"):
        RunLab4(fixed_point=[float("nan"), 0.0, 0.3])


def test_the_tool_turns_about_the_chosen_point():
    point = np.array([0.3, 0.1, 0.3])
    q_start = Lab4StartPositions(point)
    X_start = fk(q_start)
    np.testing.assert_allclose(X_start[:3, 3], point, atol=1e-12)
    assert rotation_angle(X_start[:3, :3], fk(HOME)[:3, :3]) < 1e-9
    # The lab's diagram turns about the point's reference.
    reference = MakeLab4Reference(point)
    assert lab4_fixed_point.MakeLab4Diagram(fixed_point=point).reference is reference
    np.testing.assert_array_equal(reference.evaluate(0.0)[0][:3, 3], point)
    # One closed-loop run (the lab's measurement without its open-loop repeat) of the
    # reference's first two segments only, 45 degrees about x and back (5 s of its 23: the
    # whole run, which test_lab4.py checks at home, drifts 9.4e-6 m about this point).
    short = CartesianReference(reference.evaluate(0.0)[0], reference.segments[:2])
    lab = MakeVelocityControlDiagram(short, name="lab4")
    figures = lab4_fixed_point._measure(lab, fixed_point=point)
    # Measured 3.9e-6 m: the course asks for at least 40 degrees.
    assert figures["max_drift"] <= 1e-5
    assert figures["rotation_deg"] >= 40.0
    assert figures["final_orientation_error"] <= 1e-8
    drift = np.linalg.norm(figures["run"].X_WE[:, :3, 3] - point, axis=1)
    assert drift.max() == pytest.approx(figures["max_drift"], abs=1e-15)


def test_the_scenario_holds_the_fixed_point():
    assert LoadLab4Scenario().fixed_point == FIXED_POINT.tolist()
    assert ScenarioFixedPoint(LoadLab4Scenario()) is None  # home: the lab as before
    scenario = LoadLab4Scenario(data="{fixed_point: [0.15, 0.1, 0.35]}")
    assert ScenarioFixedPoint(scenario) == [0.15, 0.1, 0.35]
    # The run takes it (and refuses it here, before anything is simulated).
    with pytest.raises(ValueError, match=r"^fixed point \(0.15, 0.1, 0.35\): the motion is "
                                         r"out of reach at t = 17.835 s"):
        RunLab4(scenario=scenario)
    for text, message in (("{fixed_point: [0.1, 0.2]}", "fixed_point must be three finite "
                           "numbers [x, y, z] (m), got [0.1, 0.2]"),
                          ("{fixed_point: [0.1, .nan, 0.3]}", "fixed_point must be three "
                           "finite numbers")):
        with pytest.raises(ScenarioError) as error:
            LoadLab4Scenario(data=text)
        assert str(error.value).startswith(message)
