"""Cartesian references for the ee: a velocity and the pose it integrates to, as functions of time.

A reference is a chain of segments, each starting where the previous one ended:
- `LinearMove`: the ee origin along a fixed direction with a piecewise-linear speed profile,
  orientation fixed (Lab 2);
- `AxisRotation`: the ee turning about a fixed world axis through its origin, with a smooth
  (quintic, rest-to-rest) angle profile, position fixed (Lab 4);
- `ConeSweep`: the tool axis, tilted from its start, sweeping a cone about the vertical through
  the ee origin, position fixed (Lab 4).

Each gives the pose and the spatial velocity `V_WE = [w; v]` in closed form, so the velocity is
exactly the derivative of the pose.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from anno_drake.kinematics import _pose_from_transform


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' formula for a unit axis."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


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
        self._distance_at_knots = np.concatenate([[0.0], np.cumsum(segment)])

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def distance(self) -> float:
        return float(self._distance_at_knots[-1])

    def evaluate(self, t: float) -> tuple[float, float]:
        """Returns (distance travelled, speed) at time t (held outside the knots)."""
        t = min(max(t, 0.0), self.duration)
        i = min(int(np.searchsorted(self.times, t, side="right")) - 1, self.times.size - 2)
        dt = t - self.times[i]
        slope = (self.speeds[i + 1] - self.speeds[i]) / (self.times[i + 1] - self.times[i])
        speed = self.speeds[i] + slope * dt
        return self._distance_at_knots[i] + self.speeds[i] * dt + 0.5 * slope * dt**2, speed


@dataclass
class LinearMove:
    """The ee origin along `direction` (normalized here) with a speed profile."""

    direction: Sequence[float]
    profile: PiecewiseLinearSpeed

    @property
    def duration(self) -> float:
        return self.profile.duration

    def evaluate(self, tau: float, X_start: np.ndarray):
        direction = np.asarray(self.direction, dtype=float)
        direction = direction / np.linalg.norm(direction)
        distance, speed = self.profile.evaluate(tau)
        X = X_start.copy()
        X[:3, 3] += distance * direction
        return X, np.concatenate([np.zeros(3), speed * direction])


@dataclass
class AxisRotation:
    """The ee turning by `angle` (rad) about a world `axis` through its origin in `duration` s."""

    axis: Sequence[float]
    angle: float
    duration: float

    def evaluate(self, tau: float, X_start: np.ndarray):
        axis = np.asarray(self.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        s, ds = _smooth_step(tau / self.duration)
        X = X_start.copy()
        X[:3, :3] = _axis_rotation(axis, self.angle * s) @ X_start[:3, :3]
        return X, np.concatenate([axis * self.angle * ds / self.duration, np.zeros(3)])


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
        tilt_rotation = _axis_rotation(np.array([1.0, 0.0, 0.0]), self.tilt)
        R_base = tilt_rotation.T @ X_start[:3, :3]
        s, ds = _smooth_step(tau / self.duration)
        phi = 2.0 * np.pi * self.turns * s
        phi_rate = 2.0 * np.pi * self.turns * ds / self.duration
        z = np.array([0.0, 0.0, 1.0])
        Rz = _axis_rotation(z, phi)
        X = X_start.copy()
        X[:3, :3] = Rz @ tilt_rotation @ Rz.T @ R_base
        # d/dt [Rz B Rz^T] (...)^T = phi' ([z]x - [Rz B z]x): w = phi' (z - Rz B z).
        w = phi_rate * (z - Rz @ tilt_rotation @ z)
        return X, np.concatenate([w, np.zeros(3)])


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

    @property
    def end_time(self) -> float:
        return self._segment_times[-1]

    @property
    def X_end(self) -> np.ndarray:
        return self._segment_starts[-1].copy()

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Returns (X_WE (4, 4), V_WE (6,)) at time t."""
        if t <= self.start_time:
            return self._segment_starts[0].copy(), np.zeros(6)
        if t >= self.end_time:
            return self.X_end, np.zeros(6)
        index = int(np.searchsorted(self._segment_times, t, side="right")) - 1
        return self.segments[index].evaluate(
            t - self._segment_times[index], self._segment_starts[index]
        )


class CartesianReferenceSource(LeafSystem):
    """A `CartesianReference` as a system of time alone.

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
            self._last_value = (_pose_from_transform(X), V)
            self._last_time = time
        return self._last_value

    def _CalcVelocity(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time())[1])

    def _CalcPose(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time())[0])
