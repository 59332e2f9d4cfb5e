"""Cartesian references for the ee: a velocity and the pose it integrates to, as functions of time.

A reference is a chain of segments, each starting where the previous one ended:
- `LinearMove`: the ee origin along a fixed direction with a piecewise-linear speed profile,
  orientation fixed (Lab 2);
- `AxisRotation`: the ee turning about a fixed world axis through its origin, with a smooth
  (quintic, rest-to-rest) angle profile, position fixed (Lab 4);
- `ConeSweep`: the tool axis, tilted from its start, sweeping a cone about the vertical through
  the ee origin, position fixed (Lab 4).

Each gives the pose and the spatial velocity `V_WE = [w; v]` in closed form, so the velocity is
exactly the derivative of the pose. `CartesianReferenceSource`
(`anno_drake.systems.cartesian_reference_source`) is a reference as a system.
"""

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from anno_drake.arm.kinematics import pose_from_transform

# The segments below are evaluated at every control step: their small rotations are worked out
# in plain floats, where numpy's overhead per call would outweigh the arithmetic of 3 x 3
# matrices.


def _unit(vector) -> tuple[float, float, float]:
    x, y, z = (float(value) for value in vector)
    norm = math.sqrt(x * x + y * y + z * z)
    return x / norm, y / norm, z / norm


def _axis_rotation(axis, angle: float) -> tuple:
    """Rodrigues' formula for a unit axis, as rows of floats: cos I + sin [axis]x + (1 - cos)
    axis axis^T."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return ((c + x * x * C, x * y * C - z * s, x * z * C + y * s),
            (y * x * C + z * s, c + y * y * C, y * z * C - x * s),
            (z * x * C - y * s, z * y * C + x * s, c + z * z * C))


def _product(A, B) -> tuple:
    """A B for rows of floats."""
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = B
    return tuple((a0 * b00 + a1 * b10 + a2 * b20, a0 * b01 + a1 * b11 + a2 * b21,
                  a0 * b02 + a1 * b12 + a2 * b22) for a0, a1, a2 in A)


def _transposed(A) -> tuple:
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = A
    return (a00, a10, a20), (a01, a11, a21), (a02, a12, a22)


def _with_rotation(X_start: np.ndarray, R) -> np.ndarray:
    X = X_start.copy()
    X[:3, :3] = R
    return X


def _smooth_step(tau: float) -> tuple[float, float]:
    """Rest-to-rest quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 and ds/dtau, tau in [0, 1]."""
    tau = min(max(tau, 0.0), 1.0)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    return s, ds


class PiecewiseLinearSpeed:
    """A speed profile linear between knots, with its exact integral.

    Args:
        times: increasing knot times (s), starting at 0.
        speeds: speed at each knot (m/s).
    """

    def __init__(self, times: Sequence[float], speeds: Sequence[float]):
        self.times = np.asarray(times, dtype=float)
        self.speeds = np.asarray(speeds, dtype=float)
        if self.times.ndim != 1 or self.times.shape != self.speeds.shape or self.times.size < 2:
            raise ValueError("times and speeds must be 1-D of the same length >= 2")
        if self.times[0] != 0.0 or np.any(np.diff(self.times) <= 0):
            raise ValueError(f"times must start at 0 and increase, got {self.times}")
        segment = np.diff(self.times) * 0.5 * (self.speeds[1:] + self.speeds[:-1])
        self._distance_at_knots = np.concatenate([[0.0], np.cumsum(segment)]).tolist()
        self._times, self._speeds = self.times.tolist(), self.speeds.tolist()

    @property
    def duration(self) -> float:
        return self._times[-1]

    @property
    def distance(self) -> float:
        return self._distance_at_knots[-1]

    def evaluate(self, t: float) -> tuple[float, float]:
        """Returns (distance travelled, speed) at time t (held outside the knots)."""
        times, speeds = self._times, self._speeds
        t = min(max(float(t), 0.0), times[-1])
        i = min(bisect.bisect_right(times, t) - 1, len(times) - 2)
        dt = t - times[i]
        slope = (speeds[i + 1] - speeds[i]) / (times[i + 1] - times[i])
        speed = speeds[i] + slope * dt
        return self._distance_at_knots[i] + speeds[i] * dt + 0.5 * slope * dt**2, speed


@dataclass
class LinearMove:
    """The ee origin along `direction` (normalized here) with a speed profile."""

    direction: Sequence[float]
    profile: PiecewiseLinearSpeed

    @property
    def duration(self) -> float:
        return self.profile.duration

    def evaluate(self, tau: float, X_start: np.ndarray):
        direction = _unit(self.direction)
        distance, speed = self.profile.evaluate(tau)
        X = X_start.copy()
        X[:3, 3] += (distance * direction[0], distance * direction[1], distance * direction[2])
        return X, np.array([0.0, 0.0, 0.0, speed * direction[0], speed * direction[1],
                            speed * direction[2]])


@dataclass
class AxisRotation:
    """The ee turning by `angle` (rad) about a world `axis` through its origin in `duration` s."""

    axis: Sequence[float]
    angle: float
    duration: float

    def evaluate(self, tau: float, X_start: np.ndarray):
        axis = _unit(self.axis)
        s, ds = _smooth_step(tau / self.duration)
        R = _product(_axis_rotation(axis, self.angle * s), X_start[:3, :3].tolist())
        rate = self.angle * ds / self.duration
        return _with_rotation(X_start, R), np.array(
            [axis[0] * rate, axis[1] * rate, axis[2] * rate, 0.0, 0.0, 0.0])


@dataclass
class ConeSweep:
    """The tool, tilted by `tilt` about world x from a base orientation, swept `turns` times about
    the vertical: R(phi) = Rz(phi) Rx(tilt) Rz(-phi) R_base, phi rising smoothly to 2 pi turns.

    The segment must start tilted, at Rx(tilt) R_base (e.g. after an `AxisRotation` about x).
    """

    tilt: float
    duration: float
    turns: float = 1.0

    def evaluate(self, tau: float, X_start: np.ndarray):
        tilt_rotation = _axis_rotation((1.0, 0.0, 0.0), self.tilt)
        R_base = _product(_transposed(tilt_rotation), X_start[:3, :3].tolist())
        s, ds = _smooth_step(tau / self.duration)
        phi = 2.0 * math.pi * self.turns * s
        phi_rate = 2.0 * math.pi * self.turns * ds / self.duration
        Rz = _axis_rotation((0.0, 0.0, 1.0), phi)
        turned_tilt = _product(Rz, tilt_rotation)
        R = _product(_product(turned_tilt, _transposed(Rz)), R_base)
        # d/dt [Rz B Rz^T] (...)^T = phi' ([z]x - [Rz B z]x): w = phi' (z - Rz B z).
        tilted_z = (turned_tilt[0][2], turned_tilt[1][2], turned_tilt[2][2])
        return _with_rotation(X_start, R), np.array(
            [-phi_rate * tilted_z[0], -phi_rate * tilted_z[1], phi_rate * (1.0 - tilted_z[2]),
             0.0, 0.0, 0.0])


class CartesianReference:
    """A chain of segments from a start pose, evaluated at any time.

    Before `start_time` it holds the start pose; after the last segment, the final one, with
    zero velocity.
    """

    def __init__(self, X_start: np.ndarray, segments: Sequence, start_time: float = 0.0):
        if not segments:
            raise ValueError("a reference needs at least one segment")
        for index, segment in enumerate(segments):
            if not segment.duration > 0:
                raise ValueError(f"segments[{index}] has a non-positive duration")
        self.segments = list(segments)
        self.start_time = float(start_time)
        self._segment_starts = [np.asarray(X_start, dtype=float).copy()]
        self._segment_times = [self.start_time]
        for segment in self.segments:
            X_end, _ = segment.evaluate(segment.duration, self._segment_starts[-1])
            self._segment_starts.append(X_end)
            self._segment_times.append(self._segment_times[-1] + segment.duration)
        self._samples = {}

    @property
    def end_time(self) -> float:
        return self._segment_times[-1]

    @property
    def X_end(self) -> np.ndarray:
        return self._segment_starts[-1].copy()

    def Samples(self, period: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at every multiple of `period` from 0 to its end, and one more (the last
        two samples at or after the end, where it holds its final pose: an interpolation
        between them holds it too), computed once per period.

        Args:
            period: the sampling period (s), positive.

        Returns:
            (times (N,), poses (6, N) as `[x, y, z, roll, pitch, yaw]`, V_WE (6, N)), read-only;
            each time is `k * period`, as Drake computes a periodic event's times, and each
            sample is `evaluate`'s value there, to the bit.
        """
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive number (s), got {period!r}")
        period = float(period)
        if period not in self._samples:
            count = math.ceil(self.end_time / period) + 2
            times = np.arange(count) * period
            poses, velocities = np.empty((6, count)), np.empty((6, count))
            for index, time in enumerate(times.tolist()):
                X, V = self.evaluate(time)
                poses[:, index] = pose_from_transform(X)
                velocities[:, index] = V
            for array in (times, poses, velocities):
                array.flags.writeable = False
            self._samples[period] = (times, poses, velocities)
        return self._samples[period]

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Returns (X_WE (4, 4), V_WE (6,)) at time t."""
        if t <= self.start_time:
            return self._segment_starts[0].copy(), np.zeros(6)
        if t >= self.end_time:
            return self.X_end, np.zeros(6)
        index = bisect.bisect_right(self._segment_times, t) - 1
        return self.segments[index].evaluate(
            t - self._segment_times[index], self._segment_starts[index]
        )
