"""Closed-form kinematics of the PROBOT Anno arm (numpy only).

The arm is described by the modified Denavit-Hartenberg table of SPEC.md (Craig's convention):
the transform from DH frame i-1 to DH frame i is Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
with theta_i = q_i + offset_i. The end-effector frame `ee` shares the origin of DH frame 6 and
is rotated from it by Rx(-pi/2).

Joints 4, 5 and 6 intersect at the wrist centre and there is no shoulder offset, so inverse
kinematics has a closed form with up to eight branches (shoulder front/back, elbow up/down,
wrist flip). The forward kinematics and the IK algebra are written once, as arithmetic that
runs on Python floats for one pose (`fk`, `jacobian`, `ik_all`, `ik_nearest`: tens of
microseconds) or on numpy arrays with one entry per pose (`fk_batch`, `ik_batch`: about a
microsecond a pose), so the single-pose and batch functions share one implementation.

Poses as 6-vectors are `[x, y, z, roll, pitch, yaw]` with R = Rz(yaw) Ry(pitch) Rx(roll).
"""

import math

import numpy as np

from anno_drake.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER

# Modified DH table: alpha_{i-1}, a_{i-1}, d_i, and the joint offsets (theta_i = q_i + offset_i).
MDH_ALPHA = np.array([0.0, np.pi / 2, 0.0, np.pi / 2, -np.pi / 2, np.pi / 2])
MDH_A = np.array([0.0, 0.0, 0.225, 0.0, 0.0, 0.0])
MDH_D = np.array([0.284, 0.0, 0.0, 0.2289, 0.0, 0.055])
JOINT_OFFSETS = np.array([0.0, np.pi / 2, 0.0, 0.0, -np.pi / 2, 0.0])

SHOULDER_HEIGHT = MDH_D[0]
UPPER_ARM_LENGTH = MDH_A[2]
FOREARM_LENGTH = MDH_D[3]
TOOL_LENGTH = MDH_D[5]

# Rotation from DH frame 6 to the ee frame, Rx(-pi/2).
R_6EE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

# Tolerances. A solution is kept when fk reproduces the target to FK_CHECK_TOLERANCE (metres for
# the position, radians for the orientation). Near the wrist singularity joint 4 is taken from
# q_near where that moves the ee orientation by less than WRIST_SPLIT_TOLERANCE (rad).
FK_CHECK_TOLERANCE = 1e-9
REACH_TOLERANCE = 1e-12
WRIST_SPLIT_TOLERANCE = 1e-11
SHOULDER_SINGULAR_RADIUS = 1e-12
LIMIT_TOLERANCE = 1e-12

NUM_BRANCHES = 8


class UnreachablePoseError(ValueError):
    """The requested ee pose has no inverse-kinematics solution within the joint limits."""


# ---------------------------------------------------------------------------------------------
# Input checking.


def _as_float_array(value, name: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be numeric, got {value!r}") from error


def _as_array(value, shape: tuple, name: str) -> np.ndarray:
    array = _as_float_array(value, name)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


def _all_finite(values: list) -> bool:
    """Whether every float of the list is finite. A finite sum implies it (an inf or a nan
    among the terms makes the sum inf or nan); only when the sum is not (it may overflow) are
    the values tested one by one."""
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def _as_vector(value, name: str) -> list:
    """Checks six finite numbers; returns them as floats."""
    array = _as_float_array(value, name)
    if array.shape != (NUM_JOINTS,):
        raise ValueError(f"{name} must have shape ({NUM_JOINTS},), got {array.shape}")
    values = array.tolist()
    if not _all_finite(values):
        raise ValueError(f"{name} must be finite, got {values}")
    return values


def _as_joint_batch(q, name: str) -> np.ndarray:
    array = _as_float_array(q, name)
    if array.ndim != 2 or array.shape[1] != NUM_JOINTS:
        raise ValueError(f"{name} must have shape (N, {NUM_JOINTS}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _as_transform_batch(X, name: str) -> np.ndarray:
    """Checks the shape and finiteness of a stack of transforms; `_check_transforms` checks the
    rotations and last rows (chunk by chunk, in `ik_batch`)."""
    array = _as_float_array(X, name)
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise ValueError(f"{name} must have shape (N, 4, 4), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _rotation_defects(R):
    """(the six entries of R^T R - I that can differ, det R) for rotation rows R (floats or
    arrays alike)."""
    (a, b, c), (d, e, f), (g, h, i) = R
    defects = (
        a * a + d * d + g * g - 1.0, b * b + e * e + h * h - 1.0,
        c * c + f * f + i * i - 1.0, a * b + d * e + g * h,
        a * c + d * f + g * i, b * c + e * f + h * i,
    )
    determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return defects, determinant


def _check_transforms(R, last_row, name: str, first_index: int = 0) -> None:
    """Raises ValueError unless the transforms hold rotations and a [0, 0, 0, 1] last row.

    Args:
        R: the rows of the transforms' rotation parts (3 x 3 entries), `last_row` their last
            rows (4 entries): floats, or arrays with one entry per transform.
        name: the argument's name for the message; `first_index` numbers array entries.
    """
    defects, determinant = _rotation_defects(R)
    if isinstance(determinant, float):
        # The common case by comparisons alone; the measures of the message otherwise.
        d0, d1, d2, d3, d4, d5 = defects
        if not (-1e-6 <= d0 <= 1e-6 and -1e-6 <= d1 <= 1e-6 and -1e-6 <= d2 <= 1e-6
                and -1e-6 <= d3 <= 1e-6 and -1e-6 <= d4 <= 1e-6 and -1e-6 <= d5 <= 1e-6
                and determinant >= 0):
            orthogonality = max(map(abs, defects))
            if orthogonality > 1e-6 or determinant < 0:
                raise ValueError(
                    f"{name} does not hold a rotation matrix "
                    f"(|R^T R - I| = {orthogonality:.2e}, det = {determinant:.3f})"
                )
        x, y, z, w = last_row
        if x == 0.0 and y == 0.0 and z == 0.0 and w == 1.0:
            return
        last_row_error = max(abs(x), abs(y), abs(z), abs(w - 1.0))
    else:
        orthogonality = np.maximum.reduce([np.abs(defect) for defect in defects])
        bad = np.flatnonzero((orthogonality > 1e-6) | (determinant < 0))
        if bad.size:
            index = bad[0]
            raise ValueError(
                f"{name}[{first_index + index}] does not hold a rotation matrix "
                f"(|R^T R - I| = {orthogonality[index]:.2e}, det = {determinant[index]:.3f})"
            )
        x, y, z, w = last_row
        last_row_error = max(np.abs(x).max(), np.abs(y).max(), np.abs(z).max(),
                             np.abs(w - 1.0).max())
    if last_row_error > 1e-12:
        raise ValueError(f"{name} must have [0, 0, 0, 1] as its last row")


def _as_transform(X, name: str = "X") -> tuple[np.ndarray, tuple, tuple]:
    """Checks one transform; returns it as an array, and as the rows of its rotation and its
    translation in floats."""
    array = _as_float_array(X, name)
    if array.shape != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4), got {array.shape}")
    entries = array.ravel().tolist()
    if not _all_finite(entries):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    r00, r01, r02, x, r10, r11, r12, y, r20, r21, r22, z, *last_row = entries
    R = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
    _check_transforms(R, last_row, name)
    return array, R, (x, y, z)


# ---------------------------------------------------------------------------------------------
# Rotations and poses.


def rotation_rpy(roll, pitch, yaw) -> np.ndarray:
    """Returns Rz(yaw) Ry(pitch) Rx(roll) for scalars or arrays (shape (..., 3, 3))."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cy, sy = np.cos(yaw), np.sin(yaw)
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
            np.stack([-sp, cp * sr, cp * cr], axis=-1),
        ],
        axis=-2,
    )


def _rotation_rows(roll: float, pitch: float, yaw: float) -> list:
    """Rz(yaw) Ry(pitch) Rx(roll) as rows of floats, for the per-step paths."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def _transform_from_pose(pose) -> np.ndarray:
    """pose_to_transform without input checks, for the per-step paths."""
    x, y, z, roll, pitch, yaw = (float(value) for value in pose)
    R = _rotation_rows(roll, pitch, yaw)
    return np.array([[*R[0], x], [*R[1], y], [*R[2], z], [0.0, 0.0, 0.0, 1.0]])


def _pose_from_transform(X) -> np.ndarray:
    """transform_to_pose without input checks, for the per-step paths."""
    return np.array(_pose_from_rows(np.asarray(X, dtype=float)[:3].tolist()))


def _pose_from_rows(rows) -> list:
    """`_pose_from_transform` of the first three rows of a transform, as lists of floats."""
    (r00, r01, r02, x), (r10, r11, _, y), (r20, r21, _, z) = rows
    horizontal = math.hypot(r00, r10)
    pitch = math.atan2(-r20, horizontal)
    if horizontal < 1e-12:
        # Gimbal lock: only roll + yaw (pitch = -pi/2) or roll - yaw (+pi/2) is defined.
        yaw = 0.0
        roll = math.atan2(-r01, -r02) if pitch < 0 else math.atan2(r01, r02)
    else:
        # Roll from Rx(roll) = Ry(pitch)^T Rz(yaw)^T R, consistent with this yaw: reading it
        # from r21 and r22 alone loses roll - yaw near gimbal lock.
        yaw = math.atan2(r10, r00)
        cp, sp = math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        roll = math.atan2(sp * (cy * r01 + sy * r11) + cp * r21, -sy * r01 + cy * r11)
    return [x, y, z, roll, pitch, yaw]


def pose_to_transform(pose) -> np.ndarray:
    """Converts a pose vector `[x, y, z, roll, pitch, yaw]` to a 4x4 homogeneous transform.

    Args:
        pose: six numbers; R = Rz(yaw) Ry(pitch) Rx(roll).

    Returns:
        The (4, 4) transform.
    """
    return _transform_from_pose(_as_array(pose, (6,), "pose"))


def transform_to_pose(X) -> np.ndarray:
    """Converts a 4x4 transform to `[x, y, z, roll, pitch, yaw]` (R = Rz(yaw) Ry(pitch) Rx(roll)).

    Pitch is returned in [-pi/2, pi/2]. At pitch = +-pi/2 (gimbal lock) roll and yaw are not
    unique; this returns yaw = 0 there. Compare orientations with `rotation_angle`, not by
    subtracting these angles.
    """
    return _pose_from_transform(_as_transform(X, "X")[0])


def rotation_angle(R_a, R_b) -> float:
    """Returns the angle (rad, in [0, pi]) of the rotation R_a^T R_b."""
    R = np.asarray(R_a, dtype=float).T @ np.asarray(R_b, dtype=float)
    # The angle from the skew part is accurate near zero, the trace near pi: combine both.
    sine = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cosine = 0.5 * (np.trace(R) - 1.0)
    return float(np.arctan2(sine, cosine))


# ---------------------------------------------------------------------------------------------
# Floats or arrays: the two namespaces below supply the few operations of the kinematics that
# are not arithmetic. (numpy on one pose would cost a microsecond per operation.)

TWO_PI = 2.0 * math.pi
INV_TWO_PI = 1.0 / TWO_PI
# Joint limits with the tolerance applied, and their middles (for out-of-limit angles).
_LOWER = (POSITION_LOWER - LIMIT_TOLERANCE).tolist()
_UPPER = (POSITION_UPPER + LIMIT_TOLERANCE).tolist()
_MIDDLE = (0.5 * (POSITION_LOWER + POSITION_UPPER)).tolist()
# `wrap` clamps a reference angle to these before it chooses the representative nearest to it:
# beyond them the nearest representative within the limits is the same.
_NEAR_LOWER = [lower - math.pi for lower in _LOWER]
_NEAR_UPPER = [upper + math.pi for upper in _UPPER]
# The MDH constants as floats, so that the one-pose paths stay in Python arithmetic.
_H1 = float(SHOULDER_HEIGHT)
_A2 = float(UPPER_ARM_LENGTH)
_D4 = float(FOREARM_LENGTH)
_D6 = float(TOOL_LENGTH)
_Q2_OFFSET = float(JOINT_OFFSETS[1])
_Q5_OFFSET = float(JOINT_OFFSETS[4])


class _ScalarMath:
    """The operations that are not arithmetic, on Python floats."""

    atan2 = staticmethod(math.atan2)
    sqrt = staticmethod(math.sqrt)
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)

    @staticmethod
    def cos_sin(angle: float) -> tuple[float, float]:
        return math.cos(angle), math.sin(angle)

    @staticmethod
    def where(condition, if_true, if_false):
        return if_true if condition else if_false

    @staticmethod
    def where_each(condition, if_true: tuple, if_false: tuple) -> tuple:
        """`where` applied to tuples of values alike, entry by entry."""
        return if_true if condition else if_false

    # (Conditional expressions: min and max would cost a call each.)
    @staticmethod
    def clip(value, lower, upper):
        return lower if value < lower else upper if value > upper else value

    @staticmethod
    def maximum(a, b):
        return b if b > a else a

    @staticmethod
    def abs_angle(angle: float) -> float:
        """|angle| modulo 2 pi, in [0, pi]."""
        return abs(math.remainder(angle, TWO_PI))

    @staticmethod
    def wrap(q: float, near: float, joint: int) -> tuple[float, bool]:
        """See `_ArrayMath.wrap`: the same arithmetic, with a shortcut for the common case."""
        lower, upper = _LOWER[joint], _UPPER[joint]
        if lower <= q <= upper:
            difference = near - q
            if -3.0 < difference < 3.0:
                # Shift 0: q itself is the representative nearest to near. (Clamping near would
                # not change this: a near it moves is more than pi from every q within the
                # limits.)
                return q, True
            if -9.0 < difference < 9.0 and q + TWO_PI > upper and q - TWO_PI < lower:
                # q is the only representative within the limits; near (clamped, no farther)
                # is less than 1.5 turns away, so below the shift is -1, 0 or 1 and then 0.
                return q + 0.0, True
        near_lower, near_upper = _NEAR_LOWER[joint], _NEAR_UPPER[joint]
        near = near_lower if near < near_lower else near_upper if near > near_upper else near
        shift = round((near - q) * INV_TWO_PI)
        wrapped = q + TWO_PI * shift
        if wrapped < lower:
            shift += 1
            wrapped = q + TWO_PI * shift
        elif wrapped > upper:
            shift -= 1
            wrapped = q + TWO_PI * shift
        if lower <= wrapped <= upper and -2 <= shift <= 2:
            return wrapped, True
        middle = _MIDDLE[joint]
        return middle + math.remainder(q - middle, TWO_PI), False


class _ArrayMath:
    """The same operations on numpy arrays."""

    atan2 = staticmethod(np.arctan2)
    sqrt = staticmethod(np.sqrt)
    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)
    maximum = staticmethod(np.maximum)

    @staticmethod
    def where(condition, if_true, if_false):
        # Most conditions here (singularities, zero lengths) hold nowhere or everywhere.
        if condition.any() and not condition.all():
            return np.where(condition, if_true, if_false)
        chosen = if_true if condition.any() else if_false
        if np.shape(chosen) != condition.shape:
            chosen = np.full(condition.shape, chosen)
        return chosen

    @staticmethod
    def where_each(condition, if_true: tuple, if_false: tuple) -> tuple:
        return tuple(_ArrayMath.where(condition, true_value, false_value)
                     for true_value, false_value in zip(if_true, if_false))

    @staticmethod
    def cos_sin(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """cos and sin from the half-angle tangent, within a few ulp: numpy's float64 tan is
        vectorised (SIMD) where its cos and sin are not, which makes this 3 to 4 times
        faster than calling both."""
        t = np.tan(0.5 * angle)
        t_squared = t * t
        scale = 1.0 / (1.0 + t_squared)
        return (1.0 - t_squared) * scale, 2.0 * t * scale

    @staticmethod
    def clip(value, lower, upper):
        return np.minimum(np.maximum(value, lower), upper)

    @staticmethod
    def abs_angle(angle: np.ndarray) -> np.ndarray:
        """|angle| modulo 2 pi, in [0, pi]."""
        return np.abs(angle - TWO_PI * np.rint(angle * INV_TWO_PI))

    @staticmethod
    def wrap(q: np.ndarray, near, joint: int):
        """Moves joint angles by multiples of 2 pi into the joint's limits, nearest to `near`.

        Of the representatives q + 2 pi k, k = -2 ... 2, within the limits (with
        LIMIT_TOLERANCE) the one nearest to `near` (clamped here to within pi of the limits);
        where there is none, the one nearest the limits' middle, flagged false.

        Returns:
            (wrapped angles, within limits: an array, or True when all are).
        """
        lower, upper = _LOWER[joint], _UPPER[joint]
        near = _ArrayMath.clip(near, _NEAR_LOWER[joint], _NEAR_UPPER[joint])
        shift = np.rint((near - q) * INV_TWO_PI)
        # (The tests below skip the work that most calls do not need.)
        wrapped = q + TWO_PI * shift if shift.any() else q
        below, above = wrapped < lower, wrapped > upper
        inside = True
        if below.any() or above.any():
            # The nearest representative may lie just outside while the next one is inside.
            shift += below
            shift -= above
            wrapped = q + TWO_PI * shift
            inside = (wrapped >= lower) & (wrapped <= upper)
        if shift.max(initial=0.0) > 2.0 or shift.min(initial=0.0) < -2.0:
            inside = inside & (np.abs(shift) <= 2.0)
        if inside is not True and not inside.all():
            middle = _MIDDLE[joint]
            offset = q - middle
            wrapped = np.where(inside, wrapped,
                               middle + offset - TWO_PI * np.rint(offset * INV_TWO_PI))
        return wrapped, inside


def _all_true(flags):
    result = flags[0]
    for flag in flags[1:]:
        result = result & flag
    return result


# ---------------------------------------------------------------------------------------------
# Forward kinematics and the Jacobian.


def _arm_terms(cos_sin_1, cos_sin_2, cos_sin_3):
    """cos and sin of theta1 and theta23, theta2's, and the wrist centre, from (cos, sin) of
    q1, q2, q3: R_03 = Rz(theta1) Rx(pi/2) Rz(theta23) with theta2 = q2 + pi/2."""
    c1, s1 = cos_sin_1
    c2q, s2q = cos_sin_2
    c3, s3 = cos_sin_3
    c2, s2 = -s2q, c2q  # theta2 = q2 + pi/2, applied exactly
    c23 = c2 * c3 - s2 * s3
    s23 = s2 * c3 + c2 * s3
    reach = _A2 * c2 + _D4 * s23  # the wrist centre's distance from the base axis
    wrist = (c1 * reach, s1 * reach, _H1 + _A2 * s2 - _D4 * c23)
    return c1, s1, c23, s23, c2, s2, wrist


def _wrist_columns(cos_sin_4, cos_sin_5, cos_sin_6):
    """The columns of R_36 = Rx(pi/2) Rz(theta4) Rx(-pi/2) Rz(theta5) Rx(pi/2) Rz(theta6),
    from (cos, sin) of q4, q5, q6 (theta5 = q5 - pi/2)."""
    c4, s4 = cos_sin_4
    c5q, s5q = cos_sin_5
    c6, s6 = cos_sin_6
    c5, s5 = s5q, -c5q  # theta5 = q5 - pi/2, applied exactly
    c4c5 = c4 * c5
    s4c5 = s4 * c5
    return (
        (c4c5 * c6 - s4 * s6, s5 * c6, s4c5 * c6 + c4 * s6),
        (-c4c5 * s6 - s4 * c6, -s5 * s6, c4 * c6 - s4c5 * s6),
        (c4 * s5, -c5, s4 * s5),
    )


def _fk_terms(q, math_):
    """Forward kinematics of six joint angles (floats or arrays alike).

    Returns:
        (R, p): the rows of R_BE (3 x 3 entries) and p_BE (3 entries).
    """
    cos_sin = math_.cos_sin
    return _fk_from_cos_sin((cos_sin(q[0]), cos_sin(q[1]), cos_sin(q[2]), cos_sin(q[3]),
                             cos_sin(q[4]), cos_sin(q[5])))


def _fk_from_cos_sin(cos_sin):
    """`_fk_terms` from the (cos, sin) pairs of the six joint angles."""
    c1, s1, c23, s23, _, _, wrist = _arm_terms(cos_sin[0], cos_sin[1], cos_sin[2])
    (a0, b0, e0), (a1, b1, e1), (a2, b2, e2) = _wrist_columns(
        cos_sin[3], cos_sin[4], cos_sin[5]
    )
    # R_06 = R_03 R_36, a column (x6, y6, z6) at a time: R_03 turns (a, b) by theta23 in the
    # arm plane, then the plane by theta1.
    plane0, plane1, plane2 = c23 * a0 - s23 * b0, c23 * a1 - s23 * b1, c23 * a2 - s23 * b2
    x6 = (c1 * plane0 + s1 * e0, s1 * plane0 - c1 * e0, s23 * a0 + c23 * b0)
    y6 = (c1 * plane1 + s1 * e1, s1 * plane1 - c1 * e1, s23 * a1 + c23 * b1)
    z6 = (c1 * plane2 + s1 * e2, s1 * plane2 - c1 * e2, s23 * a2 + c23 * b2)
    # The flange is TOOL_LENGTH beyond the wrist centre on z6; the ee frame is DH frame 6 turned
    # by Rx(-pi/2): its axes are x6, -z6, y6.
    p = (wrist[0] + _D6 * z6[0], wrist[1] + _D6 * z6[1], wrist[2] + _D6 * z6[2])
    R = ((x6[0], -z6[0], y6[0]), (x6[1], -z6[1], y6[1]), (x6[2], -z6[2], y6[2]))
    return R, p


class _PreciseArrayMath(_ArrayMath):
    """numpy's own cos and sin, for fk_batch (whose results the tests compare with fk's)."""

    @staticmethod
    def cos_sin(angle):
        return np.cos(angle), np.sin(angle)


def fk_batch(q) -> np.ndarray:
    """Forward kinematics of a stack of joint vectors.

    Args:
        q: joint positions, shape (N, 6).

    Returns:
        X_BE, the transforms of the ee frame in the base frame, shape (N, 4, 4).
    """
    q = _as_joint_batch(q, "q")
    R, p = _fk_terms(q.T, _PreciseArrayMath)
    X = np.empty((q.shape[0], 4, 4))
    for i in range(3):
        for j in range(3):
            X[:, i, j] = R[i][j]
        X[:, i, 3] = p[i]
    X[:, 3] = [0.0, 0.0, 0.0, 1.0]
    return X


def fk(q) -> np.ndarray:
    """Forward kinematics: the (4, 4) transform X_BE of the ee frame in the base frame.

    Args:
        q: six joint positions (rad) in SPEC.md's convention.
    """
    R, p = _fk_terms(_as_vector(q, "q"), _ScalarMath)
    return np.array([[*R[0], p[0]], [*R[1], p[1]], [*R[2], p[2]], [0.0, 0.0, 0.0, 1.0]])


def jacobian(q) -> np.ndarray:
    """Geometric Jacobian of the ee frame.

    Args:
        q: six joint positions (rad).

    Returns:
        J, shape (6, 6), with V = J qdot where V = [w; v] is the spatial velocity of the ee frame
        in the base frame: angular velocity, then the linear velocity of the ee origin (Drake's
        order).
    """
    cos_sin = [(math.cos(v), math.sin(v)) for v in _as_vector(q, "q")]
    R, p = _fk_from_cos_sin(cos_sin)
    c1, s1, c23, s23, c2, s2, wrist = _arm_terms(cos_sin[0], cos_sin[1], cos_sin[2])
    c4, s4 = cos_sin[3]
    shoulder = (0.0, 0.0, _H1)
    elbow = (_A2 * c1 * c2, _A2 * s1 * c2, _H1 + _A2 * s2)
    joints = (  # (axis, a point on it) of joints 1 ... 6
        ((0.0, 0.0, 1.0), shoulder),
        ((s1, -c1, 0.0), shoulder),
        ((s1, -c1, 0.0), elbow),
        ((c1 * s23, s1 * s23, -c23), wrist),
        ((c4 * s1 - s4 * c1 * c23, -c4 * c1 - s4 * s1 * c23, -s4 * s23), wrist),
        ((-R[0][1], -R[1][1], -R[2][1]), p),  # DH z6 is the ee's -y
    )
    J = np.empty((6, NUM_JOINTS))
    for i, ((zx, zy, zz), (px, py, pz)) in enumerate(joints):
        rx, ry, rz = p[0] - px, p[1] - py, p[2] - pz
        J[:, i] = (zx, zy, zz, zy * rz - zz * ry, zz * rx - zx * rz, zx * ry - zy * rx)
    return J


# ---------------------------------------------------------------------------------------------
# Inverse kinematics.

# The arm's lengths as the IK uses them, computed once.
_A2_SQUARED = _A2**2
_D4_SQUARED = _D4**2
_ARM_PRODUCT = 2 * _A2 * _D4
# The shoulder-to-wrist distances of the workspace, and the largest |sin theta3| accepted.
_REACH_MAX = _A2 + _D4
_REACH_MIN = abs(_A2 - _D4)
_SINE3_LIMIT = 1.0 + REACH_TOLERANCE


def _solve_arms(R, p, q_near, math_):
    """The closed-form IK of the shoulder and elbow: four arm branches (floats or arrays).

    Args:
        R: rows of R_BE (3 x 3 entries); p: p_BE (3 entries).
        q_near: six reference angles (floats): each angle's representative modulo 2 pi is
            the one nearest to it, and at the shoulder and wrist singularities joints 1 and 4
            are taken from it.
        math_: `_ScalarMath` or `_ArrayMath`.

    Returns:
        (reachable, reach_excess, arms, reference): reachable within REACH_TOLERANCE; metres
        beyond the workspace (<= 0 inside); for arm branch k = 2 shoulder + elbow, arms[k] =
        (three (wrapped angle, within limits) pairs, cos and sin of theta23, a, b) (see M
        below); what the wrist needs of q_near (see `_solve_wrist`).
    """
    sqrt, atan2, where, wrap = math_.sqrt, math_.atan2, math_.where, math_.wrap
    (r00, r01, r02), (r10, r11, r12), _ = R
    q1_near, q2_near, q3_near, q4_near, q5_near, q6_near = q_near
    # Wrist centre: back from the ee origin along the tool axis (DH z6 is the ee's -y).
    xw = p[0] + _D6 * r01
    yw = p[1] + _D6 * r11
    zw = p[2] + _D6 * R[2][1] - _H1

    # Shoulder: theta1 points the arm plane at the wrist, or away from it (+ pi). On the base
    # axis it is free: q_near's is kept.
    radius = sqrt(xw * xw + yw * yw)
    off_axis = radius > SHOULDER_SINGULAR_RADIUS
    safe_radius = where(off_axis, radius, 1.0)
    theta1, c1, s1 = math_.where_each(
        off_axis, (atan2(yw, xw), xw / safe_radius, yw / safe_radius),
        (q1_near, math_.cos(q1_near), math_.sin(q1_near)),
    )
    # The wrist in the arm plane: u along its horizontal axis (+-radius), zw up; the line
    # from the shoulder to it has length rho and elevation phi = atan2(zw, u). (Zero lengths
    # fall back to the cosine and sine of atan2(0, 0) = 0, here and below: such poses are out
    # of reach.)
    u = c1 * xw + s1 * yw
    rho = sqrt(u * u + zw * zw)
    nonzero_rho = rho > 0.0
    safe_rho = where(nonzero_rho, rho, 1.0)

    # Elbow: the shoulder-wrist distance decides sin(theta3).
    distance = sqrt(radius * radius + zw * zw)
    sine3 = (distance * distance - _A2_SQUARED - _D4_SQUARED) / _ARM_PRODUCT
    reach_excess = math_.maximum(distance - _REACH_MAX, _REACH_MIN - distance)
    reachable = abs(sine3) <= _SINE3_LIMIT
    sine3 = math_.clip(sine3, -1.0, 1.0)
    cosine3 = sqrt(1.0 - sine3 * sine3)

    # The wrist seen from the shoulder in the upper arm's frame: (px, py), py = -+D4 cos3 for
    # the two elbows (so px and the length are theirs alike); the forearm's angle from the
    # shoulder-wrist line is delta = theta3 - atan2(py, px).
    px = _A2 + _D4 * sine3
    py = -_D4 * cosine3
    length = sqrt(px * px + py * py)
    nonzero_length = length > 0.0
    safe_length = where(nonzero_length, length, 1.0)
    sin_delta = (_A2 * sine3 + _D4) / safe_length
    elbows = []
    for cos3, elbow_py in ((cosine3, py), (-cosine3, -py)):
        elbows.append((wrap(atan2(sine3, cos3), q3_near, 2), atan2(elbow_py, px),
                       where(nonzero_length, _A2 * cos3 / safe_length, 1.0)))

    # The wrist's rotation in DH frame 3 is M = R_03^T R_BE. With R_03 = Rz(theta1) Rx(pi/2)
    # Rz(theta23), rows 0 and 1 of M turn a_j = c1 R_0j + s1 R_1j and R_2j by theta23; row 2
    # is b_j = s1 R_0j - c1 R_1j. The back shoulder, theta1 + pi, changes the signs of c1, s1
    # and so of a, b and u.
    a = (c1 * r00 + s1 * r10, c1 * r01 + s1 * r11, c1 * r02 + s1 * r12)
    b = (s1 * r00 - c1 * r10, s1 * r01 - c1 * r11, s1 * r02 - c1 * r12)
    sin_phi = zw / safe_rho
    arms = []
    for theta1_side, u_side, a_side, b_side in (
        (theta1, u, a, b),
        (theta1 + math.pi, -u, (-a[0], -a[1], -a[2]), (-b[0], -b[1], -b[2])),
    ):
        q1 = wrap(theta1_side, q1_near, 0)
        phi = atan2(zw, u_side)
        cos_phi = where(nonzero_rho, u_side / safe_rho, 1.0)
        for q3, psi, cos_delta in elbows:
            q2 = wrap(phi - psi - _Q2_OFFSET, q2_near, 1)
            # theta23 = theta2 + theta3 = phi + delta.
            c23 = cos_phi * cos_delta - sin_phi * sin_delta
            s23 = sin_phi * cos_delta + cos_phi * sin_delta
            arms.append(((q1, q2, q3), c23, s23, a_side, b_side))
    # What the wrist needs of q_near: joint 4's angle as a = -theta4, with its cosine and
    # sine, and the references of joints 4 to 6.
    near_a = -q4_near
    reference = (near_a, math_.cos(near_a), math_.sin(near_a), q4_near, q5_near, q6_near)
    return reachable, reach_excess, arms, reference


def _solve_branches(R, p, q_near, math_):
    """All eight branches: `_solve_arms`, then `_solve_wrist` for each arm branch.

    Returns:
        (reachable, reach_excess, branches): for branch b = 4 shoulder + 2 elbow + wrist,
        branches[b] = (six wrapped angles, six within-limits flags). Branches 2k and 2k + 1
        share their first three angles (the same objects).
    """
    reachable, reach_excess, arms, reference = _solve_arms(R, p, q_near, math_)
    branches = []
    for arm in arms:
        branches.extend(_solve_wrist(arm, R, reference, math_))
    return reachable, reach_excess, branches


def _solve_wrist(arm, R, reference, math_):
    """The two wrist branches of one arm branch (an entry of `_solve_arms`'s arms): b and -b,
    with a and c turned by pi (see `_wrist_pair`).

    Args:
        reference: q_near's part (`_solve_arms`): a = -q4_near, its cosine and sine, and the
            references of joints 4, 5 and 6.

    Returns:
        Two (six wrapped angles, six within-limits flags).
    """
    wrap = math_.wrap
    theta5, a_terms, c_terms = _wrist_pair(arm, R, math_)
    (q1, inside1), (q2, inside2), (q3, inside3) = arm[0]
    near4, near5, near6 = reference[3:]
    branches = []
    for flip in (0, 1):
        angle_a, cos_a, sin_a = _wrist_a(a_terms, flip, reference, math_)
        q4, inside4 = wrap(-angle_a, near4, 3)
        q5, inside5 = wrap(theta5[flip] - _Q5_OFFSET, near5, 4)
        q6, inside6 = wrap(-_wrist_c(c_terms, flip, cos_a, sin_a, math_), near6, 5)
        branches.append(((q1, q2, q3, q4, q5, q6),
                         (inside1, inside2, inside3, inside4, inside5, inside6)))
    return branches


# The wrist in three steps, so that ik_nearest can stop after any of them: `_wrist_pair` gives
# theta5 of both wrist branches, `_wrist_a` then theta4 of one, `_wrist_c` its theta6.


def _wrist_pair(arm, R, math_):
    """The wrist's rotation of one arm branch, M = R_03^T R_BE = Ry(a) Rz(b) Ry(c) with
    theta4 = -a, theta5 = b, theta6 = -c, and b of its two wrist branches.

    Returns:
        ((theta5 of wrist branch 0, of branch 1), the terms of M `_wrist_a` needs, those
        `_wrist_c` needs).
    """
    sqrt, atan2, where = math_.sqrt, math_.atan2, math_.where
    _, c23, s23, (a0, a1, a2), (m20, m21, m22) = arm
    r20, r21, r22 = R[2]
    m00, m01, m02 = c23 * a0 + s23 * r20, c23 * a1 + s23 * r21, c23 * a2 + s23 * r22
    m10, m11, m12 = c23 * r20 - s23 * a0, c23 * r21 - s23 * a1, c23 * r22 - s23 * a2
    cosine5 = math_.clip(m11, -1.0, 1.0)
    # |sin theta5| from the off-diagonal entries: sqrt(1 - cos^2) loses half the digits near 0.
    sine5 = sqrt(m10 * m10 + m12 * m12)
    norm5 = sqrt(cosine5 * cosine5 + sine5 * sine5)
    positive5 = norm5 > 0.0
    safe_norm5 = where(positive5, norm5, 1.0)
    cos5 = where(positive5, cosine5 / safe_norm5, 1.0)
    # Ry(a) Rz(b) Ry(c) has M[2,1] = sin a sin b and M[0,1] = -cos a sin b.
    norm_a = sqrt(m21 * m21 + m01 * m01)
    safe_norm_a = where(norm_a > 0.0, norm_a, 1.0)
    return ((atan2(sine5, cosine5), atan2(-sine5, cosine5)), (m01, m21, sine5, safe_norm_a),
            (m00, m02, m10, m12, m20, m22, sine5, safe_norm5, cos5))


def _wrist_a(a_terms, flip, reference, math_):
    """(a, cos a, sin a) of wrist branch `flip` (0 or 1) from `_wrist_pair`'s a-terms."""
    m01, m21, sine5, safe_norm_a = a_terms
    near_a, cos_near_a, sin_near_a = reference[:3]
    y_a, x_a = (m21, -m01) if flip == 0 else (-m21, m01)
    regular_a = math_.atan2(y_a, x_a)
    # Near the wrist singularity (joints 4 and 6 aligned) only a + c or a - c is defined: keep
    # joint 4 at q_near where that changes the pose by less than WRIST_SPLIT_TOLERANCE (the
    # error of doing so is |sin b| |a_near - a|).
    use_near = sine5 * math_.abs_angle(near_a - regular_a) < WRIST_SPLIT_TOLERANCE
    return math_.where_each(use_near, (near_a, cos_near_a, sin_near_a),
                            (regular_a, x_a / safe_norm_a, y_a / safe_norm_a))


def _wrist_c(c_terms, flip, cos_a, sin_a, math_):
    """c of wrist branch `flip` given its a (cosine and sine), from `_wrist_pair`'s c-terms:
    exactly, from Ry(c) = Rz(-b) Ry(-a) M (its row 0)."""
    m00, m02, m10, m12, m20, m22, sine5, safe_norm5, cos5 = c_terms
    sin5 = (sine5 if flip == 0 else -sine5) / safe_norm5
    n00 = cos5 * (cos_a * m00 - sin_a * m20) + sin5 * m10
    n02 = cos5 * (cos_a * m02 - sin_a * m22) + sin5 * m12
    return math_.atan2(n02, n00)


# The check of a solution is its forward kinematics, evaluated in DH frame 3 so that a wrist
# pair shares the arm's part: R_q^T R_BE = A^T T with A = R_36 Rx(-pi/2) and T = R_03^T R_BE,
# and p_q - p_BE = R_03 (w + TOOL_LENGTH z6) with w = R_03^T (p_wrist - p_BE).


def _arm_check_terms(cos_sin_1, cos_sin_2, cos_sin_3, R, p):
    """The columns of T = R_03^T R_BE and w = R_03^T (p_wrist - p_BE), from (cos, sin) of the
    arm angles q1, q2, q3."""
    c1, s1, c23, s23, _, _, wrist = _arm_terms(cos_sin_1, cos_sin_2, cos_sin_3)
    T_columns = []
    for top, middle, bottom in zip(R[0], R[1], R[2]):  # column by column
        a = c1 * top + s1 * middle
        T_columns.append((c23 * a + s23 * bottom, c23 * bottom - s23 * a, s1 * top - c1 * middle))
    gx, gy, gz = wrist[0] - p[0], wrist[1] - p[1], wrist[2] - p[2]
    horizontal = c1 * gx + s1 * gy
    w = (c23 * horizontal + s23 * gz, c23 * gz - s23 * horizontal, s1 * gx - c1 * gy)
    return T_columns, w


def _wrist_check(cos_sin_4, cos_sin_5, cos_sin_6, T_columns, w, math_):
    """Whether the wrist angles complete the arm's part (T, w) to the pose, within
    FK_CHECK_TOLERANCE (m and rad), from (cos, sin) of q4, q5, q6."""
    (x0, x1, x2), (y0, y1, y2), (z0, z1, z2) = _wrist_columns(cos_sin_4, cos_sin_5, cos_sin_6)
    ex, ey, ez = w[0] + _D6 * z0, w[1] + _D6 * z1, w[2] + _D6 * z2
    position_error = math_.sqrt(ex * ex + ey * ey + ez * ez)
    # P = A^T T, A's columns being x, -z, y (P_ij = A_i . T_j): the angle of P from its skew
    # part (accurate near 0) and its trace (near pi).
    (t00, t10, t20), (t01, t11, t21), (t02, t12, t22) = T_columns
    skew0 = y0 * t01 + y1 * t11 + y2 * t21 + z0 * t02 + z1 * t12 + z2 * t22
    skew1 = x0 * t02 + x1 * t12 + x2 * t22 - y0 * t00 - y1 * t10 - y2 * t20
    skew2 = z0 * t00 + z1 * t10 + z2 * t20 + x0 * t01 + x1 * t11 + x2 * t21
    trace = (x0 * t00 + x1 * t10 + x2 * t20 - z0 * t01 - z1 * t11 - z2 * t21
             + y0 * t02 + y1 * t12 + y2 * t22)
    sine = 0.5 * math_.sqrt(skew0 * skew0 + skew1 * skew1 + skew2 * skew2)
    angle_error = math_.atan2(sine, 0.5 * (trace - 1.0))
    return (position_error <= FK_CHECK_TOLERANCE) & (angle_error <= FK_CHECK_TOLERANCE)


def _reproduces(q, R, p) -> bool:
    """Whether fk(q) reproduces the pose (R, p) to FK_CHECK_TOLERANCE (floats)."""
    cos, sin = math.cos, math.sin
    q1, q2, q3, q4, q5, q6 = q
    T, w = _arm_check_terms((cos(q1), sin(q1)), (cos(q2), sin(q2)), (cos(q3), sin(q3)), R, p)
    return _wrist_check((cos(q4), sin(q4)), (cos(q5), sin(q5)), (cos(q6), sin(q6)), T, w,
                        _ScalarMath)


# ik_batch works through the poses in chunks of this many, so that its temporaries stay in the
# processor's cache.
_BATCH_CHUNK = 8192


def ik_batch(X) -> tuple[np.ndarray, np.ndarray]:
    """Every closed-form IK branch for a stack of ee transforms.

    Args:
        X: transforms of the ee frame in the base frame, shape (N, 4, 4).

    Returns:
        (solutions, valid): solutions (N, 8, 6), each angle wrapped into the joint limits
        (nearest to q = 0 where several representatives fit), and valid (N, 8), true where the
        branch exists, lies within the joint limits and reproduces X through the forward
        kinematics. Branches that coincide (elbow or wrist singularities) are both reported.
    """
    X = _as_transform_batch(X, "X")
    count = X.shape[0]
    solutions = np.empty((count, NUM_BRANCHES * NUM_JOINTS))
    valid = np.empty((count, NUM_BRANCHES), dtype=bool)
    q_near = [0.0] * NUM_JOINTS
    for start in range(0, count, _BATCH_CHUNK):
        stop = min(start + _BATCH_CHUNK, count)
        # One contiguous array per matrix entry: every operation below runs along the poses.
        entries = np.ascontiguousarray(X[start:stop].reshape(-1, 16).T)
        R = (entries[0:3], entries[4:7], entries[8:11])
        p = (entries[3], entries[7], entries[11])
        _check_transforms(R, entries[12:16], "X", start)
        reachable, _, branches = _solve_branches(R, p, q_near, _ArrayMath)
        columns = np.empty((NUM_BRANCHES * NUM_JOINTS, stop - start))
        cos_sin = _ArrayMath.cos_sin
        for index, (q, inside) in enumerate(branches):
            columns[NUM_JOINTS * index:NUM_JOINTS * (index + 1)] = q
            if index % 2 == 0:
                T, w = _arm_check_terms(cos_sin(q[0]), cos_sin(q[1]), cos_sin(q[2]), R, p)
            valid[start:stop, index] = reachable & _all_true(inside) & _wrist_check(
                cos_sin(q[3]), cos_sin(q[4]), cos_sin(q[5]), T, w, _ArrayMath
            )
        solutions[start:stop] = columns.T
    return solutions.reshape(count, NUM_BRANCHES, NUM_JOINTS), valid


def _check_one(X, q_near):
    """Checks the arguments of the one-pose functions.

    Returns:
        (rows of R_BE, p_BE, q_near as floats; q = 0 for None).
    """
    _, R, p = _as_transform(X, "X")
    q_near = [0.0] * NUM_JOINTS if q_near is None else _as_vector(q_near, "q_near")
    return R, p, q_near


def _distance(q, q_near) -> float:
    """Euclidean distance of six angles (the one both ik_all and ik_nearest sort by)."""
    d1, d2, d3 = q[0] - q_near[0], q[1] - q_near[1], q[2] - q_near[2]
    d4, d5, d6 = q[3] - q_near[3], q[4] - q_near[4], q[5] - q_near[5]
    return math.sqrt(d1 * d1 + d2 * d2 + d3 * d3 + d4 * d4 + d5 * d5 + d6 * d6)


def _by_distance(branches, q_near) -> list:
    """Indices of the branches within the limits, nearest to q_near first (Euclidean; ties in
    branch order)."""
    distances = [(_distance(q, q_near), index)
                 for index, (q, inside) in enumerate(branches) if all(inside)]
    distances.sort()
    return [index for _, index in distances]


def ik_all(X, q_near=None) -> np.ndarray:
    """Every inverse-kinematics solution of an ee transform within the joint limits.

    Args:
        X: (4, 4) transform of the ee frame in the base frame.
        q_near: six joint positions used to pick each angle's representative modulo 2 pi, to fix
            joint 4 at a wrist singularity, and to sort the solutions; default q = 0 (home).

    Returns:
        Array (n, 6), n <= 8, sorted by Euclidean distance to q_near, each solution checked by
        `fk`. Empty (shape (0, 6)) when the pose is out of reach or every branch violates a limit.
    """
    R, p, q_near = _check_one(X, q_near)
    reachable, _, branches = _solve_branches(R, p, q_near, _ScalarMath)
    kept = []
    if reachable:
        for index in _by_distance(branches, q_near):
            q = branches[index][0]
            # Coinciding branches (at singularities) are reported once.
            if _reproduces(q, R, p) and all(
                max(abs(a - b) for a, b in zip(q, other)) > 1e-9 for other in kept
            ):
                kept.append(q)
    return np.array(kept, dtype=float).reshape(-1, NUM_JOINTS)


def ik_nearest(X, q_near) -> np.ndarray:
    """The inverse-kinematics solution nearest to q_near.

    Args:
        X: (4, 4) transform of the ee frame in the base frame.
        q_near: six joint positions, usually the arm's current ones.

    Returns:
        Six joint positions within the limits.

    Raises:
        UnreachablePoseError: when no branch exists within the limits; the message says how far
            the pose is out of reach, or which joint limits every branch violates.
    """
    if q_near is None:
        raise ValueError("q_near must be six joint positions, got None")
    R, p, q_near = _check_one(X, q_near)
    reachable, reach_excess, arms, reference = _solve_arms(R, p, q_near, _ScalarMath)
    q = _nearest_within_limits(arms, q_near, R, reference) if reachable else None
    if q is not None and _reproduces(q, R, p):
        return np.array(q)
    branches = [branch for arm in arms for branch in _solve_wrist(arm, R, reference, _ScalarMath)]
    if q is not None:
        # The forward kinematics does not confirm the nearest branch (R is a rotation only to
        # 1e-6, or the pose is at the edge of the workspace): the nearest it confirms, as ik_all.
        for index in _by_distance(branches, q_near):
            if _reproduces(branches[index][0], R, p):
                return np.array(branches[index][0])
    raise UnreachablePoseError(_explain_failure(R, p, reachable, reach_excess, branches))


def _nearest_within_limits(arms, q_near, R, reference):
    """The branch within the limits nearest to q_near (Euclidean; ties: the lower branch
    index, as `_by_distance`), or None; not checked by the forward kinematics.

    The arm branches are taken nearest first and the wrist's angles one at a time (theta5,
    theta4, theta6), each branch dropped as soon as the angles so far put it farther from q_near
    than the best one yet: the squares summed so far, in `_distance`'s order, never exceed its
    sum.
    """
    wrap = _ScalarMath.wrap
    sqrt = math.sqrt
    n1, n2, n3, n4, n5, n6 = q_near
    arm_order = []
    for k, arm in enumerate(arms):
        (q1, inside1), (q2, inside2), (q3, inside3) = arm[0]
        if inside1 and inside2 and inside3:
            d1, d2, d3 = q1 - n1, q2 - n2, q3 - n3
            squares = d1 * d1 + d2 * d2 + d3 * d3
            arm_order.append((sqrt(squares), k, squares))
    arm_order.sort()
    best = None
    best_distance = math.inf
    for arm_distance, k, arm_squares in arm_order:
        if arm_distance > best_distance:
            break  # so are the arm branches after this one
        theta5, a_terms, c_terms = _wrist_pair(arms[k], R, _ScalarMath)
        flips = []
        for flip in (0, 1):
            q5, inside5 = wrap(theta5[flip] - _Q5_OFFSET, n5, 4)
            if inside5:
                d5 = q5 - n5
                flips.append((arm_squares + d5 * d5, flip, q5, d5))
        if len(flips) == 2 and flips[1][0] < flips[0][0]:
            flips.reverse()  # the nearer first: it may rule the other out
        for bound, flip, q5, d5 in flips:
            if sqrt(bound) > best_distance:
                continue
            angle_a, cos_a, sin_a = _wrist_a(a_terms, flip, reference, _ScalarMath)
            q4, inside4 = wrap(-angle_a, n4, 3)
            if not inside4:
                continue
            d4 = q4 - n4
            squares = arm_squares + d4 * d4 + d5 * d5
            if sqrt(squares) > best_distance:
                continue
            q6, inside6 = wrap(-_wrist_c(c_terms, flip, cos_a, sin_a, _ScalarMath), n6, 5)
            if not inside6:
                continue
            d6 = q6 - n6
            distance = sqrt(squares + d6 * d6)  # = _distance(q, q_near)
            index = 2 * k + flip
            if best is None or (distance, index) < (best_distance, best[0]):
                (q1, _), (q2, _), (q3, _) = arms[k][0]
                best, best_distance = (index, (q1, q2, q3, q4, q5, q6)), distance
    return None if best is None else best[1]


def _explain_failure(R, p, reachable, reach_excess, branches) -> str:
    position = np.array2string(np.array(p), precision=4)
    if not reachable:
        return (
            f"pose at {position} is out of reach: its wrist centre lies {reach_excess:.4f} m "
            f"outside the arm's workspace (shoulder-to-wrist distance must be within "
            f"[{_REACH_MIN:.4f}, {_REACH_MAX:.4f}] m)"
        )
    violations = []
    for index, (q, inside) in enumerate(branches):
        if not _reproduces(q, R, p):
            continue
        for joint in range(NUM_JOINTS):
            if not inside[joint]:
                violations.append(
                    f"branch {index}: q{joint + 1} = {q[joint]:.4f} outside "
                    f"[{POSITION_LOWER[joint]:.4f}, {POSITION_UPPER[joint]:.4f}]"
                )
    if not violations:
        return f"pose at {position}: no branch reproduces the pose to {FK_CHECK_TOLERANCE} m"
    return f"pose at {position}: every solution violates a joint limit: " + "; ".join(
        violations
    )
