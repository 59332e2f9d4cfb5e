"""A `CartesianReference` as a system of time (Labs 2 and 4): sampled into Drake's C++
`TrajectorySource`s (`MakeSampledReferenceSource`, what the labs use), or evaluated in Python at
every call (`CartesianReferenceSource`)."""

import weakref

import numpy as np
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    System,
)
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from anno_drake.arm.kinematics import pose_from_transform
from anno_drake.systems.cartesian_reference import CartesianReference

# Sampling is refused (the Python source is the fallback) where the pose's pitch comes this close
# to +-pi/2 (cos pitch below it), since the roll and yaw rates are undefined there ...
GIMBAL_LOCK_COSINE = 1e-6
# ... or where an angle jumps by more than this (rad) between two samples (a wrap of +-pi), since
# no interpolation between such samples stays near the pose.
LARGEST_ANGLE_STEP = 1.0


class CartesianReferenceSource(LeafSystem):
    """A `CartesianReference` as a system of time alone, evaluated in Python at every call.

    Ports:
        output `V_WE`: reference spatial velocity `[w; v]` of the ee in the world (rad/s, m/s).
        output `X_WE`: the reference pose `[x, y, z, roll, pitch, yaw]` (m, rad).
    """

    def __init__(self, reference: CartesianReference):
        super().__init__()
        self._reference = reference
        # Both outputs come from one evaluation; the reference is a pure function of time, so
        # remembering the last time's result is safe across contexts.
        self._last_time = None
        self._last_value = None
        self.DeclareVectorOutputPort("V_WE", 6, self._CalcVelocity,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("X_WE", 6, self._CalcPose,
                                     prerequisites_of_calc={self.time_ticket()})

    @property
    def reference(self) -> CartesianReference:
        return self._reference

    def _Evaluate(self, time: float):
        if time != self._last_time:
            X, V = self._reference.evaluate(time)
            self._last_value = (pose_from_transform(X), V)
            self._last_time = time
        return self._last_value

    def _CalcVelocity(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time())[1])

    def _CalcPose(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time())[0])


def PoseRates(poses: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """The time derivatives of poses `[x, y, z, roll, pitch, yaw]` (6, N) moving at V_WE =
    `[w; v]` (6, N), with R = Rz(yaw) Ry(pitch) Rx(roll) and w in the world frame:
    w = roll' Rz Ry x + pitch' Rz y + yaw' z, solved for the three rates (undefined where
    cos(pitch) = 0)."""
    _, pitch, yaw = poses[3:]
    wx, wy, wz = velocities[:3]
    cos_yaw, sin_yaw = np.cos(yaw), np.sin(yaw)
    roll_rate = (cos_yaw * wx + sin_yaw * wy) / np.cos(pitch)
    pitch_rate = -sin_yaw * wx + cos_yaw * wy
    yaw_rate = wz + np.sin(pitch) * roll_rate
    return np.vstack([velocities[3:], roll_rate, pitch_rate, yaw_rate])


class _SampledReference(Diagram):
    """Two TrajectorySources, the velocity and the pose, as one system with the ports of
    `CartesianReferenceSource`."""

    def __init__(self, reference: CartesianReference, velocity: PiecewisePolynomial,
                 pose: PiecewisePolynomial, period: float):
        super().__init__()
        builder = DiagramBuilder()
        V_source = builder.AddNamedSystem("V_WE_samples", TrajectorySource(velocity))
        X_source = builder.AddNamedSystem("X_WE_samples", TrajectorySource(pose))
        builder.ExportOutput(V_source.get_output_port(), "V_WE")
        builder.ExportOutput(X_source.get_output_port(), "X_WE")
        builder.BuildInto(self)
        self._reference = reference
        self._period = float(period)

    @property
    def reference(self) -> CartesianReference:
        return self._reference

    @property
    def period(self) -> float:
        """The sampling period (s)."""
        return self._period


def MakeSampledReferenceSource(reference: CartesianReference, period: float) -> System:
    """The reference as Drake's C++ systems: its samples every `period` (s) played by
    TrajectorySources, so that no Python runs when the lab reads it.

    At each multiple of `period` (a controller sampling at that period reads it there) the
    outputs are the reference's own values, to the bit; between samples the pose is the cubic
    Hermite through the neighbouring samples with their exact rates (off by O(period^4)), the
    velocity the straight line between them (O(period^2)); after the end both hold the final
    sample, as the reference does. Where the pose's angles cannot be interpolated (pitch at
    +-pi/2, a wrap of an angle between samples) it is the Python `CartesianReferenceSource`.

    Args:
        reference: the reference.
        period: the sampling period (s), positive: the lab's plant step.

    Returns:
        A system with outputs `V_WE` and `X_WE`, as `CartesianReferenceSource`'s.
    """
    trajectories = _SampledTrajectories(reference, period)
    if trajectories is None:
        return CartesianReferenceSource(reference)
    return _SampledReference(reference, *trajectories, period)


# reference -> {period: (velocity, pose) trajectories, or None where they cannot be made}: a
# lab's closed- and open-loop runs share their reference, and sample it once.
_TRAJECTORIES = weakref.WeakKeyDictionary()


def _SampledTrajectories(reference: CartesianReference, period: float):
    by_period = _TRAJECTORIES.setdefault(reference, {})
    if period not in by_period:
        times, poses, velocities = reference.Samples(period)
        if (np.min(np.abs(np.cos(poses[4]))) < GIMBAL_LOCK_COSINE
                or np.max(np.abs(np.diff(poses[3:], axis=1))) > LARGEST_ANGLE_STEP):
            by_period[period] = None
        else:
            by_period[period] = (
                PiecewisePolynomial.FirstOrderHold(times, velocities),
                PiecewisePolynomial.CubicHermite(times, poses, PoseRates(poses, velocities)))
    return by_period[period]
