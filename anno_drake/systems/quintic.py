"""Quintic joint trajectories through via points, and their timing under motion limits.

Pure numpy. One segment is the polynomial q(t) = c0 + c1 t + ... + c5 t^5 on [0, T] that meets a
position, a velocity and an acceleration at both ends. A `QuinticTrajectory` chains such segments
through K via points for n joints at once; where the caller does not give the via velocities and
accelerations it picks the ones that minimise the integral of squared jerk over the whole path.
`time_quintic_trajectory` then chooses the segment durations, as short as it can find, that keep
every joint within its velocity and acceleration limits (by default the course's, docs/arm.md).

Derivation of the segment (used by `quintic_coefficients`). The start conditions give
c0 = q0, c1 = v0, c2 = a0 / 2 directly. What is left for c3, c4, c5 is the part of the end state
that the start state does not already explain:

    h  = q1 - (q0 + v0 T + a0 T^2 / 2)        (position)
    dv = (v1 - (v0 + a0 T)) T                 (velocity, times T)
    da = (a1 - a0) T^2                        (acceleration, times T^2)

With x_k = c_k T^k the three end conditions read
x3 + x4 + x5 = h,  3 x3 + 4 x4 + 5 x5 = dv,  6 x3 + 12 x4 + 20 x5 = da, whose solution is

    x3 = (20 h - 8 dv + da) / 2,  x4 = (-30 h + 14 dv - 2 da) / 2,  x5 = (12 h - 6 dv + da) / 2.

Rest to rest (v = a = 0 at both ends) this is q0 + (q1 - q0)(10 s^3 - 15 s^4 + 6 s^5), s = t / T,
whose peak speed is 15/8 |q1 - q0| / T (at s = 1/2) and peak acceleration
10 / sqrt(3) |q1 - q0| / T^2 (at s = (3 -+ sqrt(3)) / 6).
"""

import math

import numpy as np

from anno_drake.arm.limits import COURSE_ACCELERATION_LIMIT, COURSE_VELOCITY_LIMIT

# Peak speed and acceleration of a rest-to-rest quintic over a step dq in time T are
# REST_TO_REST_VELOCITY_FACTOR * dq / T and REST_TO_REST_ACCELERATION_FACTOR * dq / T^2, so the
# shortest such segment takes T = max(1.875 dq / v_max, sqrt(5.7735 dq / a_max)).
REST_TO_REST_VELOCITY_FACTOR = 15.0 / 8.0
REST_TO_REST_ACCELERATION_FACTOR = 10.0 / math.sqrt(3.0)

# The timing aims every binding peak at this fraction of its limit rather than at exactly 1, so
# that rounding in the polynomial roots and in rebuilding the trajectory from its via times can
# never push a peak over its limit. One part in 1e9 is far above both and far below anything
# that matters for the arm.
_TIMING_TARGET = 1.0 - 1e-9

# Roots whose imaginary part is this small (relative to their size) are double roots that
# rounding split into a complex pair: their real parts are still tried as candidate extrema.
# Trying an extra point inside the interval can only make a peak estimate better, never larger
# than the true peak, so this tolerance is generous on purpose.
_REAL_ROOT_TOLERANCE = 1e-6

# The timing never makes a segment shorter than this (seconds). A segment over a tiny step would
# otherwise shrink towards zero, and next to segments of seconds the jerk weights (which scale
# like T^-5) would differ by more than double precision can hold, so the via solve would lose
# the long segments' part. One millisecond is the course's physics step.
MIN_SEGMENT_DURATION = 1e-3

# Search effort of the timing: equalising converges in a few iterations when it converges at
# all, and the pattern search's steps (in the logarithm of a duration) go from 10 % down to
# 0.1 %, finer than anything the arm would notice.
_EQUALISE_ITERATIONS = 30
_PATTERN_FIRST_STEP = 0.1
_PATTERN_LAST_STEP = 1e-3


def _finite_array(value, name: str) -> np.ndarray:
    """Returns a float copy of `value`, raising ValueError naming `name` if it is not finite.

    A copy, so that a trajectory does not change when the caller later edits its arrays.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be numeric, got {value!r}") from error
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {value!r}")
    return array


def quintic_coefficients(q0, v0, a0, q1, v1, a1, T) -> np.ndarray:
    """Coefficients of the quintic segment that meets given end states at t = 0 and t = T.

    The segment is q(t) = sum_k c[..., k] t^k, k = 0..5, on [0, T], with q(0) = q0, q'(0) = v0,
    q''(0) = a0, q(T) = q1, q'(T) = v1, q''(T) = a1. All arguments are broadcast against each
    other, so one call handles many joints (and many segments) at once.

    Args:
        q0: start position(s).
        v0: start velocity(ies).
        a0: start acceleration(s).
        q1: end position(s).
        v1: end velocity(ies).
        a1: end acceleration(s).
        T: segment duration(s), each > 0.

    Returns:
        Array of shape broadcast(q0, ..., T).shape + (6,): c0..c5 along the last axis, in the
        units of t (not normalised time).

    Raises:
        ValueError: naming the argument that is not finite, when T is not positive, or when the
            arguments cannot be broadcast together.
    """
    arguments = {"q0": q0, "v0": v0, "a0": a0, "q1": q1, "v1": v1, "a1": a1, "T": T}
    arrays = {name: _finite_array(value, name) for name, value in arguments.items()}
    if np.any(arrays["T"] <= 0):
        raise ValueError(f"T must be positive, got {T!r}")
    try:
        q0, v0, a0, q1, v1, a1, T = np.broadcast_arrays(*arrays.values())
    except ValueError as error:
        shapes = ", ".join(f"{name} {array.shape}" for name, array in arrays.items())
        raise ValueError(f"arguments cannot be broadcast together: {shapes}") from error
    h = q1 - q0 - (v0 + 0.5 * a0 * T) * T
    dv = (v1 - v0 - a0 * T) * T
    da = (a1 - a0) * T * T
    c3 = (20.0 * h - 8.0 * dv + da) / (2.0 * T**3)
    c4 = (-30.0 * h + 14.0 * dv - 2.0 * da) / (2.0 * T**4)
    c5 = (12.0 * h - 6.0 * dv + da) / (2.0 * T**5)
    return np.stack([q0, v0, 0.5 * a0, c3, c4, c5], axis=-1)


def evaluate_quintic(coefficients, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity and acceleration of quintic segment(s) at time(s) t.

    The polynomial is evaluated as it is, also outside [0, T]: holding before and after a
    segment is the business of `QuinticTrajectory`.

    Args:
        coefficients: array (..., 6) of c0..c5, as from `quintic_coefficients`.
        t: time(s) since the segment's start, broadcastable against coefficients.shape[:-1];
            e.g. coefficients (n, 6) and t of shape (m, 1) give results of shape (m, n).

    Returns:
        (q, qd, qdd), each of shape broadcast(coefficients.shape[:-1], t.shape).

    Raises:
        ValueError: if the last axis of coefficients is not 6 or an input is not finite.
    """
    c = _finite_array(coefficients, "coefficients")
    t = _finite_array(t, "t")
    if c.ndim == 0 or c.shape[-1] != 6:
        raise ValueError(f"coefficients must have 6 entries in the last axis, got {c.shape}")
    # Horner's scheme on the polynomial and on its two derivatives.
    q = c[..., 5] * t + c[..., 4]
    qd = 5.0 * c[..., 5] * t + 4.0 * c[..., 4]
    qdd = 20.0 * c[..., 5] * t + 12.0 * c[..., 4]
    for k in (3, 2, 1, 0):
        q = q * t + c[..., k]
    for k in (3, 2, 1):
        qd = qd * t + k * c[..., k]
    for k in (3, 2):
        qdd = qdd * t + k * (k - 1) * c[..., k]
    # Copies, because broadcast views are read-only and would surprise a caller who edits them.
    return tuple(np.array(x) for x in np.broadcast_arrays(q, qd, qdd))


def _unit_jerk_form() -> np.ndarray:
    """The 6x6 matrix Q1 with integral_0^1 (q''')^2 dt = b^T Q1 b for a segment of duration 1.

    b = (q0, v0, a0, q1, v1, a1). The coefficients are linear in b (column i of M is the
    segment for b = e_i), the jerk 6 c3 + 24 c4 t + 60 c5 t^2 is linear in the coefficients, and
    integral_0^1 t^(i+k) dt = 1 / (i + k + 1) makes the square of a quadratic a Hilbert form.
    """
    identity = np.eye(6)
    coefficient_map = quintic_coefficients(*identity, 1.0).T  # c = coefficient_map @ b
    jerk_map = np.zeros((3, 6))
    jerk_map[0, 3], jerk_map[1, 4], jerk_map[2, 5] = 6.0, 24.0, 60.0
    hilbert = 1.0 / (np.arange(3)[:, None] + np.arange(3)[None, :] + 1.0)
    jerk_of_b = jerk_map @ coefficient_map
    return jerk_of_b.T @ hilbert @ jerk_of_b


_UNIT_JERK_FORM = _unit_jerk_form()


def _segment_jerk_forms(durations: np.ndarray) -> np.ndarray:
    """Matrices Q(T), (S, 6, 6), with integral_0^T (q''')^2 dt = b^T Q(T) b for each duration.

    In normalised time s = t / T the segment has end states (q, v T, a T^2) and its jerk is
    divided by T^3 while dt = T ds, hence Q(T) = S Q1 S / T^5 with S = diag(1, T, T^2, 1, T, T^2).
    """
    T = durations[:, None]
    scale = np.concatenate([np.ones_like(T), T, T * T] * 2, axis=1)
    return _UNIT_JERK_FORM * scale[:, :, None] * scale[:, None, :] / T[:, :, None] ** 5


def _minimum_jerk_vias(
    q_points: np.ndarray,
    durations: np.ndarray,
    velocities: np.ndarray | None,
    accelerations: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Via velocities and accelerations (K, n) minimising the total squared jerk of each joint.

    Unknowns per joint are z = (v_0, a_0, v_1, a_1, ..., v_{K-1}, a_{K-1}). The total jerk cost
    is the sum over segments of b_s^T Q(T_s) b_s, b_s = (q_s, v_s, a_s, q_{s+1}, v_{s+1}, a_{s+1}),
    which with the positions fixed is z^T A z + 2 z^T B dq + const, dq the steps
    q_{s+1} - q_s: a segment's jerk does not change when both its ends move by the same amount,
    so Q's q0 column is minus its q1 column, and working with the steps rather than the
    positions avoids cancelling huge terms when a segment is very short. A and B do not depend
    on the joint, so all joints share one matrix. The free unknowns are the interior velocities
    and accelerations, except those the caller fixed; the end ones are zero unless given. Setting
    the gradient to zero gives A_ff z_f = -(A_fx z_x + B_f dq). A_ff is positive definite:
    with every step and fixed value zero, zero cost means zero jerk, so each segment is a
    quadratic; the first starts with zero velocity and acceleration, so it is constant, and so
    then is the next, and so on.
    """
    num_points, num_joints = q_points.shape
    size = 2 * num_points
    system = np.zeros((size, size))
    coupling = np.zeros((size, num_points - 1))
    derivative_rows = [1, 2, 4, 5]  # v0, a0, v1, a1 within b
    forms = _segment_jerk_forms(durations)
    derivative_block = forms[:, derivative_rows][:, :, derivative_rows]
    position_column = forms[:, derivative_rows, 3]
    for s in range(num_points - 1):
        system[2 * s : 2 * s + 4, 2 * s : 2 * s + 4] += derivative_block[s]
        coupling[2 * s : 2 * s + 4, s] = position_column[s]

    z = np.zeros((size, num_joints))
    free = np.zeros(size, dtype=bool)
    free[2:-2] = True
    if velocities is not None:
        z[0::2] = velocities
        free[0::2] = False
    if accelerations is not None:
        z[1::2] = accelerations
        free[1::2] = False
    if np.any(free):
        fixed = ~free
        matrix = system[np.ix_(free, free)]
        rhs = -(system[np.ix_(free, fixed)] @ z[fixed] + coupling[free] @ np.diff(q_points, axis=0))
        # Durations that differ by orders of magnitude give entries that differ by many more
        # (Q scales like T^-5); a symmetric diagonal scaling keeps the solve accurate.
        scale = 1.0 / np.sqrt(np.diag(matrix))
        scaled = matrix * np.outer(scale, scale)
        z[free] = scale[:, None] * np.linalg.solve(scaled, scale[:, None] * rhs)
    return z[0::2].copy(), z[1::2].copy()


def _abs_max_on_unit_interval(polynomials: np.ndarray) -> np.ndarray:
    """Exact max of |p(s)| over s in [0, 1] for each row of ascending coefficients (N, d + 1).

    The maximum is at an end or where p' = 0, so those are the only candidates tried. The roots
    of p' come from the eigenvalues of its companion matrix, for all rows in one batch.
    """
    degree = polynomials.shape[1] - 1
    result = np.maximum(np.abs(polynomials[:, 0]), np.abs(polynomials.sum(axis=1)))
    if degree < 2:
        return result  # a linear p is extreme at the ends
    derivative = polynomials[:, 1:] * np.arange(1, degree + 1)
    # A leading coefficient that is rounding noise would put a root near infinity and spoil the
    # companion matrix; such rows (rare) drop it and go through np.roots one by one. Dropping
    # it changes p' on [0, 1] by less than 1e-12 of its size.
    size = np.abs(derivative).max(axis=1)
    regular = np.abs(derivative[:, -1]) > 1e-12 * size
    if np.any(regular):
        monic = derivative[regular, :-1] / derivative[regular, -1:]
        order = degree - 1
        companion = np.zeros((monic.shape[0], order, order))
        companion[:, 0, :] = -monic[:, ::-1]
        companion[:, np.arange(1, order), np.arange(order - 1)] = 1.0
        result[regular] = np.maximum(
            result[regular], _abs_max_at(polynomials[regular], np.linalg.eigvals(companion))
        )
    for row in np.flatnonzero(~regular):
        trimmed = np.where(np.abs(derivative[row]) > 1e-12 * size[row], derivative[row], 0.0)
        roots = np.roots(np.trim_zeros(trimmed[::-1], "f"))  # np.roots wants descending order
        if roots.size:
            result[row] = max(result[row], _abs_max_at(polynomials[row : row + 1], roots[None])[0])
    return result


def _abs_max_at(polynomials: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """Max of |p| over the (nearly) real roots in (0, 1) of each row; 0 where there are none."""
    nearly_real = np.abs(roots.imag) <= _REAL_ROOT_TOLERANCE * np.maximum(1.0, np.abs(roots))
    s = roots.real
    inside = nearly_real & (s > 0.0) & (s < 1.0)
    s = np.where(inside, s, 0.0)
    values = np.zeros_like(s)
    for k in range(polynomials.shape[1] - 1, -1, -1):
        values = values * s + polynomials[:, k : k + 1]
    return np.where(inside, np.abs(values), 0.0).max(axis=1)


class QuinticTrajectory:
    """Joint trajectory of quintic segments through via points, continuous up to acceleration.

    For K via points and n joints there are K - 1 segments per joint. Segment s runs from
    times[s] to times[s + 1] and meets the via positions, velocities and accelerations at both
    ends, so q, qd and qdd are continuous across via points.

    Via rule: velocities and accelerations not given by the caller are chosen, for each joint,
    to minimise the integral of squared jerk over the whole trajectory, with zero velocity and
    acceleration at the first and last points (unless given). This is a linear solve, and the
    rule is scale-free: stretching all durations by a factor k divides the chosen velocities by
    k and accelerations by k^2, so the shape of the path does not change.

    Before times[0] the trajectory holds the first point, after times[-1] the last point, both
    with zero velocity and acceleration.
    """

    def __init__(self, q_points, times, velocities=None, accelerations=None):
        """Builds the trajectory.

        Args:
            q_points: via positions, shape (K, n), K >= 2, n >= 1 joints.
            times: via times, shape (K,), strictly increasing.
            velocities: optional via velocities (K, n), used as given (end points included);
                when None they are chosen by the minimum-jerk rule with zero at both ends.
            accelerations: optional via accelerations (K, n), likewise.

        Raises:
            ValueError: naming the argument for non-finite values, wrong shapes, fewer than two
                points or times that do not strictly increase.
        """
        q_points = _finite_array(q_points, "q_points")
        if q_points.ndim != 2 or q_points.shape[0] < 2 or q_points.shape[1] < 1:
            raise ValueError(
                f"q_points must have shape (K, n) with K >= 2 points and n >= 1 joints, "
                f"got shape {q_points.shape}"
            )
        num_points = q_points.shape[0]
        times = _finite_array(times, "times")
        if times.shape != (num_points,):
            raise ValueError(
                f"times must have shape ({num_points},) to match q_points, got {times.shape}"
            )
        durations = np.diff(times)
        if np.any(durations <= 0):
            s = int(np.flatnonzero(durations <= 0)[0])
            raise ValueError(
                f"times must be strictly increasing, but times[{s}] = {times[s]!r} and "
                f"times[{s + 1}] = {times[s + 1]!r}"
            )
        given = {}
        for name, value in (("velocities", velocities), ("accelerations", accelerations)):
            if value is None:
                given[name] = None
                continue
            array = _finite_array(value, name)
            if array.shape != q_points.shape:
                raise ValueError(
                    f"{name} must have the shape of q_points {q_points.shape}, got {array.shape}"
                )
            given[name] = array
        self._times = times
        self._durations = durations
        self._q_points = q_points
        self._velocities, self._accelerations = _minimum_jerk_vias(
            q_points, durations, given["velocities"], given["accelerations"]
        )
        # Shape (K - 1, n, 6): segment, joint, coefficient.
        self._coefficients = quintic_coefficients(
            q_points[:-1],
            self._velocities[:-1],
            self._accelerations[:-1],
            q_points[1:],
            self._velocities[1:],
            self._accelerations[1:],
            durations[:, None],
        )
        self._segment_peaks_cache = None

    def num_joints(self) -> int:
        """Returns the number of joints n."""
        return self._q_points.shape[1]

    def start_time(self) -> float:
        """Returns the time of the first via point."""
        return float(self._times[0])

    def end_time(self) -> float:
        """Returns the time of the last via point."""
        return float(self._times[-1])

    def via_times(self) -> np.ndarray:
        """Returns a copy of the via times, shape (K,)."""
        return self._times.copy()

    def segment_durations(self) -> np.ndarray:
        """Returns the durations of the K - 1 segments, shape (K - 1,)."""
        return self._durations.copy()

    def via_positions(self) -> np.ndarray:
        """Returns a copy of the via positions, shape (K, n)."""
        return self._q_points.copy()

    def via_velocities(self) -> np.ndarray:
        """Returns the via velocities (given or chosen), shape (K, n)."""
        return self._velocities.copy()

    def via_accelerations(self) -> np.ndarray:
        """Returns the via accelerations (given or chosen), shape (K, n)."""
        return self._accelerations.copy()

    def coefficients(self) -> np.ndarray:
        """Returns the segment coefficients, shape (K - 1, n, 6), in each segment's local time."""
        return self._coefficients.copy()

    def value(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at time(s) t.

        At a via time the later segment is used (both agree there). Before the start the first
        point is held and after the end the last point, with zero velocity and acceleration.

        Args:
            t: a time or an array of times, any shape S.

        Returns:
            (q, qd, qdd), each of shape S + (n,).

        Raises:
            ValueError: if t is not finite.
        """
        t = _finite_array(t, "t")
        flat = t.reshape(-1)
        segment = np.clip(
            np.searchsorted(self._times, flat, side="right") - 1, 0, len(self._durations) - 1
        )
        local_time = flat - self._times[segment]
        q, qd, qdd = evaluate_quintic(self._coefficients[segment], local_time[:, None])
        before = flat < self._times[0]
        after = flat > self._times[-1]
        q[before], qd[before], qdd[before] = self._q_points[0], 0.0, 0.0
        q[after], qd[after], qdd[after] = self._q_points[-1], 0.0, 0.0
        shape = t.shape + (self.num_joints(),)
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def segment_peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact peak |qd| and |qdd| of every segment and joint.

        Found from the ends of each segment and the roots of qdd (for the speed) and of the jerk
        (for the acceleration) inside it.

        Returns:
            (peak_velocity, peak_acceleration), each of shape (K - 1, n).
        """
        if self._segment_peaks_cache is None:
            num_segments, num_joints, _ = self._coefficients.shape
            # In normalised time s = t / T the coefficients are c_k T^k; qd = p'(s) / T and
            # qdd = p''(s) / T^2, and their extrema over [0, 1] are well conditioned.
            T = self._durations[:, None, None]
            unit = self._coefficients * T ** np.arange(6)
            first = unit[..., 1:] * np.arange(1, 6)
            second = first[..., 1:] * np.arange(1, 5)
            peak_velocity = (
                _abs_max_on_unit_interval(first.reshape(-1, 5)).reshape(num_segments, num_joints)
                / self._durations[:, None]
            )
            peak_acceleration = (
                _abs_max_on_unit_interval(second.reshape(-1, 4)).reshape(num_segments, num_joints)
                / self._durations[:, None] ** 2
            )
            self._segment_peaks_cache = (peak_velocity, peak_acceleration)
        return tuple(x.copy() for x in self._segment_peaks_cache)

    def peak_velocity(self) -> np.ndarray:
        """Returns the exact peak |qd| of each joint over the whole trajectory, shape (n,)."""
        return self.segment_peaks()[0].max(axis=0)

    def peak_acceleration(self) -> np.ndarray:
        """Returns the exact peak |qdd| of each joint over the whole trajectory, shape (n,)."""
        return self.segment_peaks()[1].max(axis=0)

    def jerk_integral(self) -> np.ndarray:
        """Returns the integral of squared jerk over the trajectory for each joint, shape (n,).

        Computed exactly from the coefficients (the jerk of a segment is a quadratic in t).
        """
        c = self._coefficients
        jerk = np.stack([6.0 * c[..., 3], 24.0 * c[..., 4], 60.0 * c[..., 5]], axis=-1)
        # (j0 + j1 t + j2 t^2)^2 has coefficients that are sums of j_i j_k over i + k = m.
        square = np.zeros(c.shape[:-1] + (5,))
        for i in range(3):
            for k in range(3):
                square[..., i + k] += jerk[..., i] * jerk[..., k]
        T = self._durations[:, None, None]
        powers = np.arange(5)
        return (square * T ** (powers + 1) / (powers + 1)).sum(axis=(0, 2))


def _positive_limit(value, name: str, num_joints: int) -> np.ndarray:
    """Returns a limit broadcast to (num_joints,), raising ValueError unless all are > 0."""
    limit = _finite_array(value, name)
    if limit.shape not in ((), (num_joints,)):
        raise ValueError(
            f"{name} must be a scalar or have shape ({num_joints},) to match q_points, "
            f"got shape {limit.shape}"
        )
    limit = np.broadcast_to(limit, (num_joints,)).astype(float)
    if np.any(limit <= 0):
        j = int(np.flatnonzero(limit <= 0)[0])
        raise ValueError(f"{name}[{j}] must be positive, got {limit[j]!r}")
    return limit


def _segment_ratios(
    q_points: np.ndarray, durations: np.ndarray, velocity_limit, acceleration_limit
) -> np.ndarray:
    """For each segment, the factor by which all durations would have to stretch for it to fit.

    A stretch by k divides speeds by k and accelerations by k^2 (the via rule is scale-free), so
    a segment fits exactly after a stretch of max over joints of
    max(peak |qd| / v_max, sqrt(peak |qdd| / a_max)).
    """
    times = np.concatenate([[0.0], np.cumsum(durations)])
    peak_velocity, peak_acceleration = QuinticTrajectory(q_points, times).segment_peaks()
    ratio = np.maximum(
        peak_velocity / velocity_limit, np.sqrt(peak_acceleration / acceleration_limit)
    )
    return ratio.max(axis=1)


def _shortest_durations(
    q_points: np.ndarray, velocity_limit: np.ndarray, acceleration_limit: np.ndarray
) -> np.ndarray:
    """Segment durations of the minimum-jerk path through q_points that fit the limits.

    The cost of a candidate is its total time after stretching it uniformly to fit the limits
    exactly, which does not depend on the candidate's scale: only the proportions are searched,
    and every candidate kept is already stretched (up to rounding; the caller checks). The
    search is local, so it runs from two starts and keeps the better end.
    """

    def fitted(durations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        durations = np.maximum(durations, MIN_SEGMENT_DURATION)
        rho = _segment_ratios(q_points, durations, velocity_limit, acceleration_limit)
        return durations * rho.max(), rho

    steps = np.abs(np.diff(q_points, axis=0))
    rest_to_rest = np.maximum(
        REST_TO_REST_VELOCITY_FACTOR * steps / velocity_limit,
        np.sqrt(REST_TO_REST_ACCELERATION_FACTOR * steps / acceleration_limit),
    ).max(axis=1)
    if len(rest_to_rest) == 1:
        return fitted(rest_to_rest)[0]
    # The second start, in proportion to the time each segment would take at full speed, is
    # better where the path passes through its via points at speed.
    cruise = (steps / velocity_limit).max(axis=1)
    ends = [_pattern_search(fitted, _equalise(fitted, start)) for start in (rest_to_rest, cruise)]
    return min(ends, key=np.sum)


def _equalise(fitted, durations: np.ndarray) -> np.ndarray:
    """Moves each segment towards the duration at which its own peaks just fit.

    The square root and the clip damp the update, since a segment's peaks also depend on its
    neighbours' durations through the shared via velocities; and a segment whose peaks are set
    by its neighbours would be stretched for ever, which is why the shortest iterate is
    returned, not the last.
    """
    durations, rho = fitted(durations)
    best = durations
    for _ in range(_EQUALISE_ITERATIONS):
        if rho.max() / rho.min() - 1.0 < 1e-4:
            break
        durations, rho = fitted(durations / rho.max() * np.clip(np.sqrt(rho), 0.5, 2.0))
        if durations.sum() < best.sum():
            best = durations
    return best


def _pattern_search(fitted, best: np.ndarray) -> np.ndarray:
    """Shortens the total time by moving the logarithms of the durations one step at a time.

    The cost is a maximum of smooth functions, so at its kinks no single segment's change may
    help while moving time from one segment into another does: hence the pairwise directions as
    well as the single ones. The step halves when no direction helps.
    """
    count = len(best)
    identity = np.eye(count)
    directions = [sign * identity[i] for i in range(count) for sign in (1.0, -1.0)]
    for i in range(count - 1):
        directions += [identity[i] - identity[i + 1], identity[i + 1] - identity[i]]
    step = _PATTERN_FIRST_STEP
    while step >= _PATTERN_LAST_STEP:
        improved = False
        for direction in directions:
            candidate, _ = fitted(best * np.exp(step * direction))
            if candidate.sum() < best.sum() * (1.0 - 1e-12):
                best, improved = candidate, True
        if not improved:
            step *= 0.5
    return best


def time_quintic_trajectory(
    q_points,
    velocity_limit=COURSE_VELOCITY_LIMIT,
    acceleration_limit=COURSE_ACCELERATION_LIMIT,
    durations=None,
    start_time: float = 0.0,
) -> QuinticTrajectory:
    """A minimum-jerk quintic trajectory through via points, timed to fit the motion limits.

    When `durations` is None the segment durations are chosen as short as this scheme can find
    with every joint's peak |qd| <= velocity_limit and peak |qdd| <= acceleration_limit over the
    whole trajectory. The via velocities and accelerations follow the minimum-jerk rule of
    `QuinticTrajectory`, so the segments interact. Every candidate set of durations is judged
    by its total time after stretching it uniformly to fit the limits exactly (the via rule is
    scale-free, so a stretch by k divides every speed by k and every acceleration by k^2); the
    search is over the proportions. The scheme, which is deterministic:

    1. Start from each segment's rest-to-rest bound, the slowest joint's
       max(1.875 |dq| / v_max, sqrt(5.7735 |dq| / a_max)).
    2. Equalise: repeatedly stretch or shrink each segment towards the duration at which its
       own peaks would just fit, damped, keeping the shortest total seen.
    3. Pattern search on the log-durations: lengthen or shorten one segment, or move time
       between neighbouring segments, by a step that halves from 10 % to 0.1 % when nothing
       shortens the total.
    4. Do 1 to 3 again from a second start, durations in proportion to max |dq| / v_max (the
       search is local; this start does better where the path runs through its vias at speed),
       and keep the shorter.
    5. Stretch the result so that its binding peak sits 1e-9 below its limit, measured on the
       final trajectory itself, repeating until it does.

    The result has every peak <= its limit and the binding one tight (ratio 1 - 1e-9); on a
    three-point path its total time is within 0.1 % of a grid search over the split
    (tests/test_quintic.py). It is meant for planning before a run, not for every step. No
    segment is made shorter than about MIN_SEGMENT_DURATION.

    Two consecutive identical via points (no joint moves) are rejected when the durations are
    to be chosen: the segment between them has no shortest duration (the shorter it is, the
    closer the minimum-jerk path comes to stopping there, with a duration tending to zero).
    With `durations` given they are accepted, and the minimum-jerk path leaves the point and
    comes back to it within that segment. To stop at a point, end one trajectory there and start
    the next, or give `QuinticTrajectory` zero via velocities and accelerations there.

    Args:
        q_points: via positions, shape (K, n), K >= 2.
        velocity_limit: per-joint speed limit, shape (n,) or scalar, > 0 (default: the course's).
        acceleration_limit: per-joint acceleration limit, shape (n,) or scalar, > 0.
        durations: optional segment durations (K - 1,), each > 0, used as given (the limits are
            then not enforced).
        start_time: time of the first via point.

    Returns:
        The timed `QuinticTrajectory`, starting at start_time.

    Raises:
        ValueError: naming the argument for fewer than two points, wrong shapes, non-finite
            values, limits that are not positive, durations that are not positive, or identical
            consecutive points when durations is None.
    """
    q_points = _finite_array(q_points, "q_points")
    if q_points.ndim != 2 or q_points.shape[0] < 2 or q_points.shape[1] < 1:
        raise ValueError(
            f"q_points must have shape (K, n) with K >= 2 points and n >= 1 joints, "
            f"got shape {q_points.shape}"
        )
    num_segments = q_points.shape[0] - 1
    velocity_limit = _positive_limit(velocity_limit, "velocity_limit", q_points.shape[1])
    acceleration_limit = _positive_limit(
        acceleration_limit, "acceleration_limit", q_points.shape[1]
    )
    start_time = _finite_array(start_time, "start_time")
    if start_time.shape != ():
        raise ValueError(f"start_time must be a scalar, got shape {start_time.shape}")

    if durations is not None:
        durations = _finite_array(durations, "durations")
        if durations.shape != (num_segments,):
            raise ValueError(
                f"durations must have shape ({num_segments},) for {num_segments + 1} points, "
                f"got {durations.shape}"
            )
        if np.any(durations <= 0):
            s = int(np.flatnonzero(durations <= 0)[0])
            raise ValueError(f"durations[{s}] must be positive, got {durations[s]!r}")
        return _trajectory_from_durations(q_points, durations, float(start_time))

    steps = np.abs(np.diff(q_points, axis=0))
    still = np.flatnonzero(np.all(steps == 0.0, axis=1))
    if still.size:
        s = int(still[0])
        raise ValueError(
            f"q_points[{s}] and q_points[{s + 1}] are identical: no joint moves in segment {s}, "
            f"so it has no shortest duration; remove the repeated point or pass durations"
        )

    durations = _shortest_durations(q_points, velocity_limit, acceleration_limit)

    # Stretch so that the binding peak sits just below its limit. Rebuilding from via times
    # rounds the durations, and the via solve is not exactly scale-free in floating point, so
    # the peaks are measured on the trajectory itself and the stretch repeated if need be; the
    # tightest one that fits is kept.
    trajectory = _trajectory_from_durations(q_points, durations, float(start_time))
    factor = _fit_factor(trajectory, velocity_limit, acceleration_limit)
    best = None
    for _ in range(20):
        durations = durations * factor / _TIMING_TARGET
        trajectory = _trajectory_from_durations(q_points, durations, float(start_time))
        factor = _fit_factor(trajectory, velocity_limit, acceleration_limit)
        if _fits(trajectory, velocity_limit, acceleration_limit):
            if best is None or factor > best[0]:
                best = (factor, trajectory)
            if factor >= _TIMING_TARGET - 1e-6:
                break
    for _ in range(60):
        if best is not None:
            break
        # Not reached in practice; doubling every duration about halves the speeds and
        # quarters the accelerations, so this ends in a trajectory that fits.
        durations = durations * 2.0
        trajectory = _trajectory_from_durations(q_points, durations, float(start_time))
        if _fits(trajectory, velocity_limit, acceleration_limit):
            best = (None, trajectory)
    if best is None:
        raise RuntimeError(f"time_quintic_trajectory could not fit the limits for {q_points!r}")
    return best[1]


def _fits(
    trajectory: QuinticTrajectory, velocity_limit: np.ndarray, acceleration_limit: np.ndarray
) -> bool:
    """Whether every joint's peak |qd| and |qdd| is within its limit.

    Compared directly rather than through `_fit_factor`, whose square root could round an
    acceleration a hair over its limit down to exactly 1.
    """
    return bool(
        np.all(trajectory.peak_velocity() <= velocity_limit)
        and np.all(trajectory.peak_acceleration() <= acceleration_limit)
    )


def _fit_factor(
    trajectory: QuinticTrajectory, velocity_limit: np.ndarray, acceleration_limit: np.ndarray
) -> float:
    """The uniform stretch of time that would make the trajectory's binding peak just fit."""
    velocity_ratio = trajectory.peak_velocity() / velocity_limit
    acceleration_ratio = trajectory.peak_acceleration() / acceleration_limit
    return float(max(velocity_ratio.max(), np.sqrt(acceleration_ratio.max())))


def _trajectory_from_durations(
    q_points: np.ndarray, durations: np.ndarray, start_time: float
) -> QuinticTrajectory:
    """Builds the minimum-jerk trajectory with the given segment durations from start_time."""
    return QuinticTrajectory(q_points, start_time + np.concatenate([[0.0], np.cumsum(durations)]))
