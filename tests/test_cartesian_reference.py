"""Cartesian references: velocity = derivative of the pose; the profiles integrate right."""

import numpy as np
import pytest

from anno_drake.arm.kinematics import fk, pose_to_transform
from anno_drake.labs.lab2_velocity import THEORETICAL_STOP, MakeLab2Reference
from anno_drake.labs.lab4_fixed_point import MakeLab4Reference
from anno_drake.systems.cartesian_reference import (
    AxisRotation,
    CartesianReference,
    ConeSweep,
    LinearMove,
    PiecewiseLinearSpeed,
)
from anno_drake.systems.cartesian_reference_source import CartesianReferenceSource


def _finite_difference_velocity(reference, t, h=1e-6):
    X_plus, _ = reference.evaluate(t + h)
    X_minus, _ = reference.evaluate(t - h)
    v = (X_plus[:3, 3] - X_minus[:3, 3]) / (2 * h)
    W = (X_plus[:3, :3] - X_minus[:3, :3]) / (2 * h) @ reference.evaluate(t)[0][:3, :3].T
    w = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    return np.concatenate([w, v])


@pytest.mark.parametrize("make_reference", [MakeLab2Reference, MakeLab4Reference])
def test_velocity_is_derivative_of_pose(make_reference):
    reference = make_reference()
    for t in np.linspace(0.013, reference.end_time - 0.013, 97):
        _, V = reference.evaluate(t)
        np.testing.assert_allclose(V, _finite_difference_velocity(reference, t), atol=2e-7)


def test_lab2_line_ends_at_spec_stop():
    reference = MakeLab2Reference()
    X_end, V_end = reference.evaluate(100.0)
    np.testing.assert_allclose(X_end[:3, 3], THEORETICAL_STOP, atol=5e-7)
    np.testing.assert_array_equal(V_end, np.zeros(6))
    np.testing.assert_allclose(X_end[:3, :3], fk(np.zeros(6))[:3, :3], atol=1e-15)
    # Lab 2's speed profile (docs/lab2-velocity.md): 0.005 t until 4 s, then 0.02 until 7 s,
    # then down to 0 at 12 s.
    for t, speed in [(2.0, 0.01), (5.5, 0.02), (9.5, 0.01)]:
        np.testing.assert_allclose(np.linalg.norm(reference.evaluate(t)[1][3:]), speed)


def test_lab4_keeps_position_and_turns_45_degrees():
    reference = MakeLab4Reference()
    start = fk(np.zeros(6))
    angles = []
    for t in np.linspace(0, reference.end_time, 500):
        X, V = reference.evaluate(t)
        np.testing.assert_allclose(X[:3, 3], start[:3, 3], atol=1e-15)
        assert np.all(V[3:] == 0)
        cosine = (np.trace(start[:3, :3].T @ X[:3, :3]) - 1) / 2
        angles.append(np.degrees(np.arccos(np.clip(cosine, -1, 1))))
    assert max(angles) == pytest.approx(45.0, abs=0.05)
    np.testing.assert_allclose(reference.X_end, start, atol=1e-12)


def test_cone_keeps_the_tilt():
    start = fk(np.zeros(6))
    reference = CartesianReference(
        start, [AxisRotation((1, 0, 0), 0.5, 1.0), ConeSweep(0.5, 4.0)]
    )
    tool_down = start[:3, :3] @ np.array([0.0, 1.0, 0.0])  # the ee's y axis is the tool axis
    for t in np.linspace(1.0, 5.0, 50):
        X, _ = reference.evaluate(t)
        tool = X[:3, :3] @ np.array([0.0, 1.0, 0.0])
        assert np.degrees(np.arccos(tool @ tool_down)) == pytest.approx(np.degrees(0.5))


def test_piecewise_speed_integral():
    profile = PiecewiseLinearSpeed([0, 1, 3], [0, 2, 2])
    assert profile.distance == pytest.approx(1 + 4)
    assert profile.evaluate(0.5) == pytest.approx((0.25, 1.0))
    assert profile.evaluate(10.0) == pytest.approx((5.0, 2.0))


def test_source_outputs_match_reference():
    reference = MakeLab2Reference()
    source = CartesianReferenceSource(reference)
    context = source.CreateDefaultContext()
    context.SetTime(5.0)
    X, V = reference.evaluate(5.0)
    np.testing.assert_allclose(source.GetOutputPort("V_WE").Eval(context), V)
    np.testing.assert_allclose(pose_to_transform(source.GetOutputPort("X_WE").Eval(context)), X,
                               atol=1e-15)


def test_bad_inputs():
    with pytest.raises(ValueError, match="increase"):
        PiecewiseLinearSpeed([0, 2, 1], [0, 1, 0])
    with pytest.raises(ValueError, match="segment"):
        CartesianReference(np.eye(4), [])
    with pytest.raises(ValueError, match="segments\\[0\\]"):
        CartesianReference(np.eye(4), [AxisRotation((0, 0, 1), 1.0, 0.0)])
    assert LinearMove  # the line segment is exercised through the Lab 2 reference
