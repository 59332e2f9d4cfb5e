"""Lab 3 simulated headlessly, and the quintic trajectory source."""

import numpy as np
import pytest

from anno_drake.arm.kinematics import fk, jacobian
from anno_drake.arm.limits import COURSE_ACCELERATION_LIMIT, COURSE_VELOCITY_LIMIT
from anno_drake.labs.lab3_trajectory import (
    WAYPOINTS,
    Lab3JointWaypoints,
    MakeLab3Trajectory,
)
from anno_drake.systems.quintic_source import QuinticTrajectorySource


@pytest.fixture(scope="module")
def results(lab3_nominal):
    # RunLab3(), simulated once for the test process (conftest.py) and shared with
    # test_export.py and the effort-limit test in test_realism.py.
    return lab3_nominal.results


@pytest.fixture(scope="module")
def trajectory():
    # Timing the trajectory to the limits takes about a second: built once for the tests below.
    return MakeLab3Trajectory()


def test_via_points_reached_at_speed(results):
    points = results["waypoints"]
    assert len(points) == 3
    for entry in points:
        # The README: via errors about 1e-8 m (measured 1.2e-8, 4.6e-9 and 1.9e-9 m).
        assert entry["error"] <= 1e-7
        np.testing.assert_allclose(entry["reached"], entry["target"][:3], rtol=0, atol=1e-7)
    # The README: 0.12 and 0.13 m/s through points 2 and 3. Against the planned ee speed there,
    # |J(q) qdot| of the trajectory itself: measured within 1e-5 m/s (the plant's velocity is
    # the mean over a step, read on either side of the via time).
    trajectory = results["trajectory"]
    for entry, claimed in zip(points[:2], (0.12, 0.13), strict=True):
        q, qd, _ = trajectory.value(entry["time"])
        planned = np.linalg.norm((jacobian(q) @ qd)[3:])
        assert entry["speed"] == pytest.approx(planned, abs=1e-4)
        assert entry["speed"] == pytest.approx(claimed, abs=0.005)
    # At rest at the last point: measured 4e-8 m/s.
    assert points[2]["speed"] <= 4e-7


def test_simulated_motion_within_course_limits(results):
    assert results["max_velocity_ratio"] <= 1.0
    assert results["max_acceleration_ratio"] <= 1.0
    # The README: peak velocity and acceleration 0.88 and 0.999 of the limits, the planned
    # ones. Simulated against planned, measured 5e-8 and 2e-7 apart (the simulated
    # acceleration is a difference of step velocities).
    assert results["max_velocity_ratio"] == pytest.approx(results["planned_velocity_ratio"],
                                                          abs=2e-6)
    assert results["max_acceleration_ratio"] == pytest.approx(
        results["planned_acceleration_ratio"], abs=2e-6)
    assert results["planned_velocity_ratio"] == pytest.approx(0.88, abs=0.005)
    # Timed to be fast: the binding limit is reached to the timing's own margin.
    assert results["planned_acceleration_ratio"] == pytest.approx(0.999, abs=1e-4)


def test_joint_waypoints_are_one_branch():
    q_points = Lab3JointWaypoints()
    for q, pose in zip(q_points, WAYPOINTS, strict=True):
        np.testing.assert_allclose(fk(q)[:3, 3], pose[:3], atol=1e-12)
    # Consecutive solutions are the nearest ones: no joint swings by more than pi.
    assert np.abs(np.diff(q_points, axis=0)).max() < np.pi


def test_trajectory_passes_waypoints_with_nonzero_velocity(trajectory):
    q_points = Lab3JointWaypoints()
    for index, t in enumerate(trajectory.via_times()):
        q, qd, _ = trajectory.value(t)
        np.testing.assert_allclose(q, q_points[index], atol=1e-12)
        if index in (1, 2):
            assert np.linalg.norm(qd) > 0.05
    assert np.all(trajectory.peak_velocity() <= COURSE_VELOCITY_LIMIT)
    assert np.all(trajectory.peak_acceleration() <= COURSE_ACCELERATION_LIMIT)


def test_source_outputs_are_the_trajectory(trajectory):
    source = QuinticTrajectorySource(trajectory)
    context = source.CreateDefaultContext()
    for t in [0.0, 1.3, trajectory.via_times()[2], trajectory.end_time() + 5.0]:
        context.SetTime(t)
        q, qd, qdd = trajectory.value(t)
        np.testing.assert_array_equal(source.GetOutputPort("state").Eval(context),
                                      np.concatenate([q, qd]))
        np.testing.assert_array_equal(source.GetOutputPort("acceleration").Eval(context), qdd)
    # After the end: the last point, at rest.
    context.SetTime(trajectory.end_time() + 5.0)
    np.testing.assert_array_equal(source.GetOutputPort("state").Eval(context)[6:], 0.0)


def test_unreachable_waypoint_names_it():
    bad = WAYPOINTS.copy()
    bad[2, :3] = [0.9, 0.0, 0.2]
    with pytest.raises(ValueError, match="waypoint 3"):
        Lab3JointWaypoints(bad)
