"""The velocity labs' reference as C++ TrajectorySources: the reference's own values at the
samples, close to them between, and the Python source where the angles cannot be
interpolated."""

import math

import numpy as np
import pytest

from anno_drake.arm.kinematics import fk, pose_from_transform
from anno_drake.labs.lab2_velocity import MakeLab2Reference
from anno_drake.labs.lab4_fixed_point import MakeLab4Reference
from anno_drake.systems.cartesian_reference import AxisRotation, CartesianReference
from anno_drake.systems.cartesian_reference_source import (
    CartesianReferenceSource,
    MakeSampledReferenceSource,
)

PERIOD = 1e-3


def _outputs(source, context, time):
    context.SetTime(time)
    return (source.GetOutputPort("X_WE").Eval(context).copy(),
            source.GetOutputPort("V_WE").Eval(context).copy())


def _exact(reference, time):
    X, V = reference.evaluate(time)
    return pose_from_transform(X), V


@pytest.mark.parametrize("make_reference", [MakeLab2Reference, MakeLab4Reference])
def test_samples_are_the_reference_to_the_bit(make_reference):
    reference = make_reference()
    source = MakeSampledReferenceSource(reference, PERIOD)
    assert not isinstance(source, CartesianReferenceSource)
    context = source.CreateDefaultContext()
    count = math.ceil(reference.end_time / PERIOD)
    # Every sample time a controller at the period reads (k * period, as Drake's periodic
    # events compute it), including the knots and the end; a spread of 400 of them.
    for k in sorted({0, 1, 4000, 7000, 12000, count - 1, count,
                     *np.random.default_rng(2).integers(0, count, 400).tolist()}):
        time = k * PERIOD
        pose, V = _outputs(source, context, time)
        exact_pose, exact_V = _exact(reference, time)
        np.testing.assert_array_equal(pose, exact_pose)
        np.testing.assert_array_equal(V, exact_V)


@pytest.mark.parametrize("make_reference", [MakeLab2Reference, MakeLab4Reference])
def test_between_samples_and_after_the_end(make_reference):
    reference = make_reference()
    source = MakeSampledReferenceSource(reference, PERIOD)
    context = source.CreateDefaultContext()
    worst_pose = worst_V = 0.0
    for time in np.random.default_rng(4).uniform(0.0, reference.end_time, 400):
        pose, V = _outputs(source, context, time)
        exact_pose, exact_V = _exact(reference, time)
        worst_pose = max(worst_pose, np.abs(pose - exact_pose).max())
        worst_V = max(worst_V, np.abs(V - exact_V).max())
    # The pose is a cubic Hermite with the exact rates, off by O(h^4) (measured 1.9e-14 on
    # Lab 4, rounding on Lab 2). The velocity is linear between samples: exact on Lab 2's
    # piecewise-linear profile, off by at most h^2 / 8 times its second derivative on Lab 4's
    # quintics (measured 3.7e-7 rad/s).
    assert worst_pose <= 1e-13
    assert worst_V <= 1e-15 if make_reference is MakeLab2Reference else worst_V <= 5e-7
    # After the end: the final pose, at rest (as the reference itself).
    for time in (reference.end_time + 1e-4, reference.end_time + 0.7, reference.end_time + 50):
        pose, V = _outputs(source, context, time)
        np.testing.assert_array_equal(pose, pose_from_transform(reference.X_end))
        np.testing.assert_array_equal(V, np.zeros(6))


def test_a_wrapping_angle_is_left_to_the_python_source():
    # Yawing a whole turn about the vertical: yaw wraps from pi to -pi on the way, which no
    # interpolation between the samples on either side may cross.
    reference = CartesianReference(fk(np.zeros(6)), [AxisRotation((0, 0, 1), 2 * np.pi, 2.0)])
    source = MakeSampledReferenceSource(reference, PERIOD)
    assert isinstance(source, CartesianReferenceSource)


@pytest.mark.parametrize("period", [0.0, -1e-3, math.nan, math.inf, "1ms"])
def test_bad_period_is_one_line(period):
    with pytest.raises(ValueError, match="period must be a positive number"):
        MakeSampledReferenceSource(MakeLab2Reference(), period)
