"""Closed-form kinematics of the PROBOT Anno arm (numpy only).

The arm is described by the modified Denavit-Hartenberg table of docs/arm.md (Craig's convention):
the transform from DH frame i-1 to DH frame i is Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
with theta_i = q_i + offset_i. The end-effector frame `ee` shares the origin of DH frame 6 and
is rotated from it by Rx(-pi/2).

Joints 4, 5 and 6 intersect at the wrist centre and there is no shoulder offset, so inverse
kinematics has a closed form with up to eight branches (shoulder front/back, elbow up/down,
wrist flip). The forward kinematics and the IK algebra are written once, as arithmetic that
runs on Python floats for one pose (`fk`, `jacobian`, `ik_all`, `ik_nearest`) or on numpy
arrays with one entry per pose (`fk_batch`, `ik_batch`), so the single-pose and batch
functions share one implementation. (`benchmarks/` measures how fast each is.)

At the edges of the closed form:

- A target rotation need only be orthonormal to ROTATION_TOLERANCE (a float32 rotation is, to
  about 1e-7). One that is not orthonormal to rounding (EXACT_ROTATION_TOLERANCE) is replaced by
  the rotation nearest to it before solving, and every answer is checked against that rotation,
  so its fk reproduces the given one to about the given one's own defect.
- With the wrist centre on the base axis joint 1 is free. It is q_near's joint 1 when that is
  joint 1 of a solution within the limits; otherwise the value nearest to it that is (joint 5
  is the only joint this choice can move out of its limits).
- At the stretched elbow the two elbow branches are one solution (ELBOW_MERGE_COSINE).

Poses as 6-vectors are `[x, y, z, roll, pitch, yaw]` with R = Rz(yaw) Ry(pitch) Rx(roll).
"""

import math

import numpy as np

from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER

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
# A target's rotation part R is accepted when every entry of R^T R - I is within
# ROTATION_TOLERANCE (and det R > 0). Beyond EXACT_ROTATION_TOLERANCE it is not a rotation to
# rounding, and its entries contradict each other by more than the check could absorb: the IK
# solves for the nearest rotation instead. (Within it the nearest rotation differs from R by
# less than 1e-12, a thousandth of FK_CHECK_TOLERANCE, and R is used as given.)
ROTATION_TOLERANCE = 1e-6
EXACT_ROTATION_TOLERANCE = 1e-12
# The elbow's sin(theta3) comes from the squared shoulder-to-wrist distance, which rounding (the
# target's own included) leaves uncertain by tens of units in the last place: up to 2.3e-15 for
# poses that fk computes at exactly sin(theta3) = 1. There, at the stretched elbow,
# cos(theta3) = sqrt(1 - sin^2) is then only known to sqrt(2 * 2.3e-15) = 7e-8 (it jumps from 0
# to 1.5e-8 for a single unit): the two elbow branches, at +-cos(theta3), are one solution seen
# through rounding, and whether they come out equal or 1e-7 apart is chance. Below
# ELBOW_MERGE_COSINE (sin(theta3) within 2e-14 of 1, some ten times the rounding) they are
# merged, cos(theta3) = 0, which moves the wrist centre by at most
# A2 D4 cos^2 / (2 (A2 + D4)) = 2.3e-15 m.
ELBOW_MERGE_COSINE = 2e-7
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
    _check_finite_entries(array, name)
    return array


def _check_finite_entries(array: np.ndarray, name: str) -> None:
    """Raises ValueError naming the first entry (along the first axis) that is not finite."""
    if not np.all(np.isfinite(array)):
        index = int(np.flatnonzero(~np.isfinite(array.reshape(len(array), -1)).all(axis=1))[0])
        raise ValueError(f"{name} must be finite, got {name}[{index}] = {array[index].tolist()}")


def _as_transform_batch(X, name: str) -> np.ndarray:
    """Checks the shape and finiteness of a stack of transforms; `_check_transforms` checks the
    rotations and last rows (chunk by chunk, in `ik_batch`)."""
    array = _as_float_array(X, name)
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise ValueError(f"{name} must have shape (N, 4, 4), got {array.shape}")
    _check_finite_entries(array, name)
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


def _check_transforms(R, last_row, name: str, first_index: int = 0):
    """Raises ValueError unless the transforms hold rotations and a [0, 0, 0, 1] last row.

    Args:
        R: the rows of the transforms' rotation parts (3 x 3 entries), `last_row` their last
            rows (4 entries): floats, or arrays with one entry per transform.
        name: the argument's name for the message; `first_index` numbers array entries.

    Returns:
        (inexact, defects): where the rotations are accepted but not orthonormal to
        EXACT_ROTATION_TOLERANCE (a bool for floats; for arrays None when nowhere, else a bool
        array), and the six entries of R^T R - I that `_nearest_rotation` starts from.
    """
    defects, determinant = _rotation_defects(R)
    inexact = None
    if isinstance(determinant, float):
        # The common case by comparisons alone; the measures of the message otherwise.
        d0, d1, d2, d3, d4, d5 = defects
        exact = EXACT_ROTATION_TOLERANCE
        if not (-exact <= d0 <= exact and -exact <= d1 <= exact and -exact <= d2 <= exact
                and -exact <= d3 <= exact and -exact <= d4 <= exact and -exact <= d5 <= exact
                and determinant >= 0):
            orthogonality = max(map(abs, defects))
            # (Written so that a nan measure, of overflowing entries, fails.)
            if not (orthogonality <= ROTATION_TOLERANCE and determinant > 0):
                raise ValueError(
                    f"{name} does not hold a rotation matrix "
                    f"(|R^T R - I| = {orthogonality:.2e}, det = {determinant:.3f})"
                )
            inexact = True
        x, y, z, w = last_row
        if x == 0.0 and y == 0.0 and z == 0.0 and w == 1.0:
            return inexact, defects
        last_row_error = max(abs(x), abs(y), abs(z), abs(w - 1.0))
    else:
        # The common case from the extremes alone; the measures of the message otherwise.
        exact = EXACT_ROTATION_TOLERANCE
        if not (all(-exact <= defect.min() and defect.max() <= exact for defect in defects)
                and determinant.min() >= 0):
            # (fmax: a nan measure, of overflowing entries, must not hide an inf one.)
            orthogonality = np.fmax.reduce([np.abs(defect) for defect in defects])
            bad = np.flatnonzero(~((orthogonality <= ROTATION_TOLERANCE) & (determinant > 0)))
            if bad.size:
                index = bad[0]
                raise ValueError(
                    f"{name}[{first_index + index}] does not hold a rotation matrix "
                    f"(|R^T R - I| = {orthogonality[index]:.2e}, det = {determinant[index]:.3f})"
                )
            inexact = orthogonality > exact
            if not inexact.any():
                inexact = None
        x, y, z, w = last_row
        last_row_error = max(-x.min(), x.max(), -y.min(), y.max(), -z.min(), z.max(),
                             1.0 - w.min(), w.max() - 1.0)
    if not last_row_error <= 1e-12:
        raise ValueError(f"{name} must have [0, 0, 0, 1] as its last row")
    return inexact, defects


def _nearest_rotation(R, defects):
    """The rotation nearest to R (Frobenius norm) for R accepted by `_check_transforms`, rows
    of floats or arrays alike.

    Two steps of the Newton-Schulz iteration R <- R (3 I - R^T R) / 2 = R - R D / 2, with
    D = R^T R - I (its six distinct entries `defects`, then recomputed): it converges to the
    orthogonal factor of R's polar decomposition, the nearest orthogonal matrix, and a rotation
    since det R > 0. Each step squares the error (R = U (I + E): E -> -3 E^2 / 2), so from
    |E| <= 1.5 ROTATION_TOLERANCE two steps reach rounding.
    """
    for step in range(2):
        if step:
            defects, _ = _rotation_defects(R)
        d00, d11, d22, d01, d02, d12 = defects
        rows = []
        for x, y, z in R:
            rows.append((x - 0.5 * (x * d00 + y * d01 + z * d02),
                         y - 0.5 * (x * d01 + y * d11 + z * d12),
                         z - 0.5 * (x * d02 + y * d12 + z * d22)))
        R = tuple(rows)
    return R


def _as_transform(X, name: str = "X") -> tuple[np.ndarray, tuple, tuple, tuple]:
    """Checks one transform; returns it as an array, the rows of its rotation and its
    translation in floats, and the rows of the rotation the IK solves for (the nearest
    rotation where R is not one to rounding, else R itself)."""
    array = _as_float_array(X, name)
    if array.shape != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4), got {array.shape}")
    entries = array.ravel().tolist()
    if not _all_finite(entries):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    r00, r01, r02, x, r10, r11, r12, y, r20, r21, r22, z, *last_row = entries
    R = ((r00, r01, r02), (r10, r11, r12), (r20, r21, r22))
    inexact, defects = _check_transforms(R, last_row, name)
    return array, R, (x, y, z), _nearest_rotation(R, defects) if inexact else R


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


def rotation_rows(roll: float, pitch: float, yaw: float) -> list:
    """The rotation of a pose's angles as rows of floats, for code that runs at every step.

    No input checks and no numpy: a caller at every control step gets plain floats.

    Args:
        roll, pitch, yaw: the pose's angles (rad).

    Returns:
        R = Rz(yaw) Ry(pitch) Rx(roll) as three lists of three floats.
    """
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
    R = rotation_rows(roll, pitch, yaw)
    return np.array([[*R[0], x], [*R[1], y], [*R[2], z], [0.0, 0.0, 0.0, 1.0]])


def pose_from_transform(X) -> np.ndarray:
    """`transform_to_pose` without input checks, for code that runs at every step.

    Args:
        X: a (4, 4) or (3, 4) transform whose rotation is orthonormal (not checked).

    Returns:
        The pose `[x, y, z, roll, pitch, yaw]` (m, rad), with `transform_to_pose`'s angle
        conventions (pitch in [-pi/2, pi/2], yaw = 0 at gimbal lock).
    """
    return np.array(pose_from_rows(np.asarray(X, dtype=float)[:3].tolist()))


def pose_from_rows(rows) -> list:
    """`pose_from_transform` on plain floats, for code that runs at every step.

    Args:
        rows: the first three rows of a transform, each four floats (e.g. Drake's
            `RigidTransform.GetAsMatrix34().tolist()`); not checked.

    Returns:
        `[x, y, z, roll, pitch, yaw]` as a list of floats (m, rad).
    """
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
    return pose_from_transform(_as_transform(X, "X")[0])


def rotation_angle(R_a, R_b) -> float:
    """Returns the angle (rad, in [0, pi]) of the rotation R_a^T R_b."""
    R = np.asarray(R_a, dtype=float).T @ np.asarray(R_b, dtype=float)
    # The angle from the skew part is accurate near zero, the trace near pi: combine both.
    sine = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cosine = 0.5 * (np.trace(R) - 1.0)
    return float(np.arctan2(sine, cosine))


# ---------------------------------------------------------------------------------------------
# Floats or arrays: the two namespaces below supply the few operations of the kinematics that
# are not arithmetic. (On one pose numpy's per-call overhead would dominate the arithmetic.)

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
# Joints whose limits span less than a turn (by a margin beyond rounding): at most one
# representative of an angle lies within them.
_NARROW = [upper - lower < TWO_PI - 1e-6 for lower, upper in zip(_LOWER, _UPPER)]
# Below this distance from near (just under pi) an angle's shift towards near is 0.
_NO_SHIFT = 3.1415926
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

    @staticmethod
    def alternatives(*branch_points: tuple) -> tuple:
        """For each branch point its two alternatives (values in like tuples), to solve one
        after the other; `_ArrayMath.alternatives` stacks them instead."""
        return branch_points

    # (Conditional expressions: min and max would cost a call each.)
    @staticmethod
    def clip(value, lower, upper):
        return lower if value < lower else upper if value > upper else value

    @staticmethod
    def elbow(sine3: float) -> tuple[float, float]:
        """sin theta3 clipped to [-1, 1], and cos theta3 >= 0, 0 below ELBOW_MERGE_COSINE."""
        sine3 = -1.0 if sine3 < -1.0 else 1.0 if sine3 > 1.0 else sine3
        cosine3 = math.sqrt(1.0 - sine3 * sine3)
        return sine3, 0.0 if cosine3 < ELBOW_MERGE_COSINE else cosine3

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

    @staticmethod
    def where(condition, if_true, if_false):
        return _ArrayMath.where_each(condition, (if_true,), (if_false,))[0]

    @staticmethod
    def where_each(condition, if_true: tuple, if_false: tuple) -> tuple:
        # Most conditions here (singularities, zero lengths) hold nowhere or everywhere.
        if condition.all():
            chosen = if_true
        elif condition.any():
            return tuple(np.where(condition, true_value, false_value)
                         for true_value, false_value in zip(if_true, if_false))
        else:
            chosen = if_false
        values = []
        for value, true_value, false_value in zip(chosen, if_true, if_false):
            shape = np.broadcast(condition, true_value, false_value).shape
            values.append(value if np.shape(value) == shape else np.full(shape, value))
        return tuple(values)

    @staticmethod
    def alternatives(*branch_points: tuple) -> tuple:
        """For branch point k, given as its two alternatives (first, second), the two as one:
        each array of first stacked with its counterpart in second along a new leading axis,
        k axes before the poses' (with k axes of length 1 between). The arithmetic then solves
        both at once, and broadcasting combines the alternatives of different branch points
        into every pair (arrays of the poses only broadcast against them alike)."""

        def stack(one, other, axis):
            if isinstance(one, tuple):
                return tuple(stack(*pair, axis) for pair in zip(one, other))
            pair = np.empty((2,) + (1,) * axis + np.broadcast(one, other).shape)
            pair[0] = one
            pair[1] = other
            return pair

        return tuple((stack(first, second, axis),)
                     for axis, (first, second) in enumerate(branch_points))

    @staticmethod
    def cos_sin(angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """cos and sin from the half-angle tangent t, within a few ulp of 1: numpy's float64
        tan is vectorised (SIMD) where its cos and sin are not, so one tan is cheaper than
        both. (cos = 2 / (1 + t^2) - 1, sin = t 2 / (1 + t^2).)"""
        t = np.multiply(angle, 0.5)
        np.tan(t, out=t)
        double_scale = np.multiply(t, t)
        double_scale += 1.0
        np.divide(2.0, double_scale, out=double_scale)
        t *= double_scale
        double_scale -= 1.0
        return double_scale, t

    @staticmethod
    def clip(value, lower, upper):
        return np.minimum(np.maximum(value, lower), upper)

    @staticmethod
    def elbow(sine3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """sin theta3 clipped to [-1, 1], and cos theta3 >= 0, 0 below ELBOW_MERGE_COSINE."""
        sine3 = _ArrayMath.clip(sine3, -1.0, 1.0)
        cosine3 = np.sqrt(1.0 - sine3 * sine3)
        return sine3, _ArrayMath.where(cosine3 < ELBOW_MERGE_COSINE, 0.0, cosine3)

    @staticmethod
    def abs_angle(angle: np.ndarray) -> np.ndarray:
        """|angle| modulo 2 pi, in [0, pi]."""
        magnitude = np.abs(angle)
        if magnitude.max(initial=0.0) <= math.pi:
            return magnitude  # (the same: the multiple of 2 pi below is 0)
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
        if _NARROW[joint]:
            return _ArrayMath._wrap_narrow(q, joint)
        lower, upper = _LOWER[joint], _UPPER[joint]
        if np.ndim(near) == 0:
            near = _ScalarMath.clip(float(near), _NEAR_LOWER[joint], _NEAR_UPPER[joint])
            # Every q within the limits and less than pi from near: the shifts below are all
            # 0 and q is its own answer (the common case, from two reductions).
            if (q.min(initial=math.inf) >= max(lower, near - _NO_SHIFT)
                    and q.max(initial=-math.inf) <= min(upper, near + _NO_SHIFT)):
                return q, True
        else:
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

    @staticmethod
    def _wrap_narrow(q: np.ndarray, joint: int):
        """`wrap` for a joint whose limits span less than a turn: at most one representative
        lies within them, whatever near, and it is the one within pi of the limits' middle.
        The same shifts and sums as `wrap`'s (q + 2 pi k is q - 2 pi (-k) exactly), from the
        middle's shift alone."""
        lower, upper, middle = _LOWER[joint], _UPPER[joint], _MIDDLE[joint]
        if (q.min(initial=math.inf) >= middle - _NO_SHIFT
                and q.max(initial=-math.inf) <= middle + _NO_SHIFT):
            # Every q less than pi from the middle: k = 0 everywhere (q - 0 is q).
            inside = q >= lower
            inside &= q <= upper
            if inside.all():
                return q, True
            return np.where(inside, q, middle + (q - middle)), inside
        offset = q - middle
        turns = np.rint(offset * INV_TWO_PI)
        turns *= TWO_PI
        wrapped = q - turns
        inside = wrapped >= lower
        inside &= wrapped <= upper
        if inside.all():
            inside = True
        else:
            offset += middle
            offset -= turns
            wrapped = np.where(inside, wrapped, offset)
        if turns.max(initial=0.0) > 2.5 * TWO_PI or turns.min(initial=0.0) < -2.5 * TWO_PI:
            # (|k| > 2: the shift of wrap's candidates is at most 2.)
            inside = inside & (np.abs(turns) <= 2.5 * TWO_PI)
            wrapped = np.where(inside, wrapped, middle + (q - middle) - turns)
        return wrapped, inside


def _all_true(flags):
    result = flags[0]
    for flag in flags[1:]:
        result = result & flag
    return result


# ---------------------------------------------------------------------------------------------
# Forward kinematics and the Jacobian.


def _arm_terms(cos_sin_1, cos_sin_2, cos_sin_3, wrist_centre=True):
    """cos and sin of theta1 and theta23, theta2's, and the wrist centre (None unless
    `wrist_centre`), from (cos, sin) of q1, q2, q3: R_03 = Rz(theta1) Rx(pi/2) Rz(theta23)
    with theta2 = q2 + pi/2."""
    c1, s1 = cos_sin_1
    c2q, s2q = cos_sin_2
    c3, s3 = cos_sin_3
    c2, s2 = -s2q, c2q  # theta2 = q2 + pi/2, applied exactly
    c23 = c2 * c3 - s2 * s3
    s23 = s2 * c3 + c2 * s3
    if not wrist_centre:
        return c1, s1, c23, s23, c2, s2, None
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
        q: six joint positions (rad) in the course's convention (docs/arm.md).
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
    _, _, columns = pose_and_jacobian([float(angle) for angle in _as_vector(q, "q")])
    return np.array(columns).T


def pose_and_jacobian(q: list) -> tuple[tuple, tuple, list]:
    """The ee pose and the Jacobian's columns from one set of cosines and sines, on plain
    floats: what a controller needs at every sample, without numpy's per-call cost.

    Args:
        q: six joint positions (rad), a list of Python floats (not checked).

    Returns:
        (R, p, columns): the rows of R_WE, p_WE, and the Jacobian's six columns, each `(w; v)`
        as in `jacobian` (J is the transpose of `columns`).
    """
    cos_sin = [(math.cos(angle), math.sin(angle)) for angle in q]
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
    x, y, z = p
    columns = []
    for (zx, zy, zz), (px, py, pz) in joints:
        rx, ry, rz = x - px, y - py, z - pz
        columns.append((zx, zy, zz, zy * rz - zz * ry, zz * rx - zx * rz, zx * ry - zy * rx))
    return R, p, columns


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
        (reachable, distance, arms, reference, off_axis): reachable within REACH_TOLERANCE; the
        shoulder-to-wrist distance (see `_explain_failure`); for arm branch k = 2 shoulder +
        elbow, arms[k] =
        (three (wrapped angle, within limits) pairs, cos and sin of theta23, a, b) (see M
        below); what the wrist needs of q_near (see `_solve_wrist`). On arrays arms holds a
        single entry that stands for all four: its arrays have the axes (shoulder, elbow) before
        the poses' (see `_ArrayMath.alternatives`; length 1 where they do not depend on one);
        whether the wrist centre is off joint 1's axis (on it joint 1 is q_near's).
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
    reachable = abs(sine3) <= _SINE3_LIMIT
    # (At the stretched or folded elbow the two elbow branches are one: ELBOW_MERGE_COSINE.)
    sine3, cosine3 = math_.elbow(sine3)

    # The wrist seen from the shoulder in the upper arm's frame: (px, py), py = -+D4 cos3 for
    # the two elbows (so px and the length are theirs alike); the forearm's angle from the
    # shoulder-wrist line is delta = theta3 - atan2(py, px).
    px = _A2 + _D4 * sine3
    py = -_D4 * cosine3
    length = sqrt(px * px + py * py)
    nonzero_length = length > 0.0
    safe_length = where(nonzero_length, length, 1.0)
    sin_delta = (_A2 * sine3 + _D4) / safe_length

    # The wrist's rotation in DH frame 3 is M = R_03^T R_BE. With R_03 = Rz(theta1) Rx(pi/2)
    # Rz(theta23), rows 0 and 1 of M turn a_j = c1 R_0j + s1 R_1j and R_2j by theta23; row 2
    # is b_j = s1 R_0j - c1 R_1j. The back shoulder, theta1 + pi, changes the signs of c1, s1
    # and so of a, b and u.
    a = (c1 * r00 + s1 * r10, c1 * r01 + s1 * r11, c1 * r02 + s1 * r12)
    b = (s1 * r00 - c1 * r10, s1 * r01 - c1 * r11, s1 * r02 - c1 * r12)
    elbow_sides, shoulder_sides = math_.alternatives(
        ((cosine3, py), (-cosine3, -py)),
        ((theta1, u, a, b), (theta1 + math.pi, -u, (-a[0], -a[1], -a[2]), (-b[0], -b[1], -b[2]))),
    )
    elbows = []
    for cos3, elbow_py in elbow_sides:
        elbows.append((wrap(atan2(sine3, cos3), q3_near, 2), atan2(elbow_py, px),
                       where(nonzero_length, _A2 * cos3 / safe_length, 1.0)))

    sin_phi = zw / safe_rho
    arms = []
    for theta1_side, u_side, a_side, b_side in shoulder_sides:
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
    return reachable, distance, arms, reference, off_axis


def _solve_branches(R, p, q_near, math_):
    """All eight branches: `_solve_arms`, then `_solve_wrist` for each arm branch.

    Returns:
        (reachable, distance, branches): for branch b = 4 shoulder + 2 elbow + wrist,
        branches[b] = (six wrapped angles, six within-limits flags). Branches 2k and 2k + 1
        share their first three angles (the same objects). On arrays, branches[wrist] stands
        for the four arm branches (see `_solve_arms`).
    """
    reachable, distance, arms, reference, _ = _solve_arms(R, p, q_near, math_)
    branches = []
    for arm in arms:
        branches.extend(_solve_wrist(arm, R, reference, math_))
    return reachable, distance, branches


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
    # (Sums accumulated in place, here and in the check: on arrays one new array a sum rather
    # than one a term, which keeps more of them in the processor's cache. The same arithmetic
    # on floats.)
    (m00, m01, m02), (m10, m11, m12) = _turn_rows(c23, s23, (a0, a1, a2), (r20, r21, r22))
    cosine5 = math_.clip(m11, -1.0, 1.0)
    # |sin theta5| from the off-diagonal entries: sqrt(1 - cos^2) loses half the digits near 0.
    squares = m10 * m10
    squares += m12 * m12
    sine5 = sqrt(squares)
    squares = cosine5 * cosine5
    squares += sine5 * sine5
    norm5 = sqrt(squares)
    positive5 = norm5 > 0.0
    safe_norm5 = where(positive5, norm5, 1.0)
    cos5 = where(positive5, cosine5 / safe_norm5, 1.0)
    # Ry(a) Rz(b) Ry(c) has M[2,1] = sin a sin b and M[0,1] = -cos a sin b.
    squares = m01 * m01  # (m01 has the arm branches' shape, m21 only the shoulder's)
    squares += m21 * m21
    norm_a = sqrt(squares)
    safe_norm_a = where(norm_a > 0.0, norm_a, 1.0)
    theta5 = atan2(sine5, cosine5)  # and -theta5 = atan2(-sine5, cosine5), atan2 being odd
    return ((theta5, -theta5), (m01, m21, sine5, safe_norm_a),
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
    n00 = cos_a * m00
    n00 -= sin_a * m20
    n00 *= cos5
    n00 += sin5 * m10
    n02 = cos_a * m02
    n02 -= sin_a * m22
    n02 *= cos5
    n02 += sin5 * m12
    return math_.atan2(n02, n00)


# The check of a solution is its forward kinematics, evaluated in DH frame 3 so that a wrist
# pair shares the arm's part: R_q^T R_BE = A^T T with A = R_36 Rx(-pi/2) and T = R_03^T R_BE,
# and p_q - p_BE = R_03 (w + TOOL_LENGTH z6) with w = R_03^T (p_wrist - p_BE).

# FK_CHECK_TOLERANCE squared, and its tangent, for the check's comparisons.
_SQUARED_CHECK_TOLERANCE = FK_CHECK_TOLERANCE * FK_CHECK_TOLERANCE
_CHECK_TANGENT = math.tan(FK_CHECK_TOLERANCE)


def _arm_check_terms(cos_sin_1, cos_sin_2, cos_sin_3, R, p):
    """The columns of T = R_03^T R_BE and w = R_03^T (p_wrist - p_BE), from (cos, sin) of the
    arm angles q1, q2, q3.

    R_03^T = Rz(-theta23) Rx(-pi/2) Rz(-theta1): theta1 turns the rows of R_BE, and p_BE from
    the shoulder, once per shoulder branch; in DH frame 3 the wrist centre lies at
    (A2 c3, -A2 s3 - D4, 0) from the shoulder.
    """
    c1, s1, c23, s23, _, _, _ = _arm_terms(cos_sin_1, cos_sin_2, cos_sin_3, wrist_centre=False)
    c3, s3 = cos_sin_3
    T_columns = []
    for top, middle, bottom in zip(R[0], R[1], R[2]):  # column by column
        a = c1 * top
        a += s1 * middle
        t0, t1, t2 = c23 * a, c23 * bottom, s1 * top
        t0 += s23 * bottom
        t1 -= s23 * a
        t2 -= c1 * middle
        T_columns.append((t0, t1, t2))
    gz = p[2] - _H1
    horizontal = c1 * p[0]
    horizontal += s1 * p[1]
    w0, w1, w2 = c23 * horizontal, c23 * gz, c1 * p[1]
    w0 += s23 * gz
    w1 -= s23 * horizontal
    w2 -= s1 * p[0]
    return T_columns, (_A2 * c3 - w0, (-_A2 * s3 - _D4) - w1, w2)


def _turn_rows(c, s, a: tuple, b: tuple) -> tuple:
    """Two rows a and b (triples) turned in their plane: (c a + s b, c b - s a), entry by
    entry, the sums accumulated in place (see `_wrist_pair`)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    f0, f1, f2 = c * a0, c * a1, c * a2
    f0 += s * b0
    f1 += s * b1
    f2 += s * b2
    g0, g1, g2 = c * b0, c * b1, c * b2
    g0 -= s * a0
    g1 -= s * a1
    g2 -= s * a2
    return (f0, f1, f2), (g0, g1, g2)


def _wrist_check(cos_sin_4, cos_sin_5, cos_sin_6, T_columns, w, math_):
    """Whether the wrist angles complete the arm's part (T, w) to the pose, within
    FK_CHECK_TOLERANCE (m and rad), from (cos, sin) of q4, q5, q6.

    The rotation's error is the angle of P = A^T T = Rx(pi/2) R_36^T T, where R_36^T =
    Rz(-theta6) Rx(-pi/2) Rz(-theta5) Rx(pi/2) Rz(-theta4) Rx(-pi/2): T's rows turned by
    theta4 and then theta5 (the quarter turns only rename rows and change signs), and the last
    factor M = Rx(pi/2) Rz(-theta6) applied on the right instead (P' = Z M = M^T P M has the
    angle of P: the same trace, the skew part turned), where only the trace and the skew
    part are needed.
    """
    c4, s4 = cos_sin_4
    c5q, s5q = cos_sin_5  # of q5: theta5 = q5 - pi/2 has cos s5q and sin -c5q
    c6, s6 = cos_sin_6
    # Position: p_q - p_BE = R_03 (w + TOOL_LENGTH z6), z6 = (-c4 c5q, -s5q, -s4 c5q) in DH
    # frame 3.
    tool_c5 = _D6 * c5q
    ex, ey, ez = c4 * tool_c5, _D6 * s5q, s4 * tool_c5  # (their negatives)
    ex -= w[0]
    ey -= w[1]
    ez -= w[2]
    ex *= ex
    ex += ey * ey
    ex += ez * ez
    position_ok = ex <= _SQUARED_CHECK_TOLERANCE  # |p_q - p_BE| <= FK_CHECK_TOLERANCE
    # Rotation: Rz(-theta4) Rx(-pi/2) T has rows V0, V1, -T1; Rx(pi/2) of it (V0, T1, V1);
    # Rz(-theta5) of that (Y0, Y1, V1); Z = Rx(-pi/2) of that (Y0, V1, -Y1).
    (t00, t10, t20), (t01, t11, t21), (t02, t12, t22) = T_columns
    (v00, v01, v02), (v10, v11, v12) = _turn_rows(c4, s4, (t00, t01, t02), (t20, t21, t22))
    (y00, y01, y02), (y10, y11, y12) = _turn_rows(s5q, -c5q, (v00, v01, v02), (t10, t11, t12))
    # P' = Z M, M = [[c6, s6, 0], [0, 0, -1], [-s6, c6, 0]]: its trace and skew part (the
    # angle from the skew part is accurate near 0, from the trace near pi).
    first, second = y00, v10  # (in place: y00 + v12, v10 - y02)
    first += v12
    second -= y02
    trace = c6 * first
    trace += s6 * second
    trace += y11
    skew2 = c6 * second
    skew2 -= s6 * first
    skew0, skew1 = v11, y01  # (in place, as first and second)
    skew0 -= s6 * y10
    skew0 -= c6 * y12
    skew1 -= c6 * y10
    skew1 += s6 * y12
    # The angle's sine and cosine, both doubled: atan2(sine, cosine) <= FK_CHECK_TOLERANCE, as
    # the cosine is >= 0 and the (finite) sine at most the cosine times the tolerance's tangent.
    skew0 *= skew0
    skew0 += skew1 * skew1
    skew0 += skew2 * skew2
    sine = math_.sqrt(skew0)
    trace -= 1.0
    return (position_ok & (trace >= 0.0) & (sine <= trace * _CHECK_TANGENT)
            & (sine < math.inf))


def _reproduces(q, R, p) -> bool:
    """Whether fk(q) reproduces the pose (R, p) to FK_CHECK_TOLERANCE (floats)."""
    cos, sin = math.cos, math.sin
    q1, q2, q3, q4, q5, q6 = q
    T, w = _arm_check_terms((cos(q1), sin(q1)), (cos(q2), sin(q2)), (cos(q3), sin(q3)), R, p)
    return _wrist_check((cos(q4), sin(q4)), (cos(q5), sin(q5)), (cos(q6), sin(q6)), T, w,
                        _ScalarMath)


# ik_batch works through the poses in chunks of this many, so that its temporaries stay in the
# processor's cache.
_BATCH_CHUNK = 5000


def ik_batch(X, q_near=None) -> tuple[np.ndarray, np.ndarray]:
    """Every closed-form IK branch for a stack of ee transforms.

    Args:
        X: transforms of the ee frame in the base frame, shape (N, 4, 4). A rotation part that
            is not orthonormal to rounding (but to ROTATION_TOLERANCE) is replaced by the
            nearest rotation, as in `ik_all`.
        q_near: joint positions, shape (6,) for every pose or (N, 6) one per pose; default
            q = 0. As in `ik_all`: each angle's representative modulo 2 pi is the one nearest
            to it, and at the wrist and shoulder singularities joints 4 and 1 are taken from
            it (on the base axis joint 1 as `ik_all` chooses it).

    Returns:
        (solutions, valid): solutions (N, 8, 6), each angle wrapped into the joint limits,
        and valid (N, 8), true where the branch exists, lies within the joint limits and
        reproduces the (nearest) rotation and X's position through the forward kinematics.
        Branches that coincide (elbow or wrist singularities) are both reported.
    """
    X = _as_transform_batch(X, "X")
    count = X.shape[0]
    references = _as_reference_batch(q_near, count)
    # (Overflow and nan in the arithmetic of huge entries are flagged by the results: such
    # poses fail the rotation check or are out of reach.)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        solutions, valid = _solve_batch(X, references)
        # Where no front-shoulder branch (0 to 3) is valid the wrist centre may lie on the base
        # axis, joint 1 free and q_near's a bad choice: those poses again, one by one, as
        # ik_all. (A first sieve on the given rotations, which may differ from the nearest
        # ones by ROTATION_TOLERANCE.)
        # (valid's rows are 8 contiguous bools: the first 4 read as one 32-bit word.)
        none_valid = np.flatnonzero(valid.view(np.uint32)[:, 0] == 0)
        wrist = X[none_valid, :2, 3] + _D6 * X[none_valid, :2, 1]
        near_axis = np.hypot(wrist[:, 0], wrist[:, 1]) <= 1e-6
        for index in none_valid[near_axis].tolist():
            _, _, p, R = _as_transform(X[index], f"X[{index}]")
            reference = references[index].tolist() if isinstance(references, np.ndarray) \
                else references
            chosen = _moved_joint_1(R, p, reference, _solutions(R, p, reference, reference))
            if chosen is not None:
                solutions[index:index + 1], valid[index:index + 1] = _solve_batch(
                    X[index:index + 1], chosen[0]
                )
    return solutions, valid


def _as_reference_batch(q_near, count: int):
    """ik_batch's q_near: six floats (a list) for every pose, or an (count, 6) array."""
    if q_near is None:
        return [0.0] * NUM_JOINTS
    array = _as_float_array(q_near, "q_near")
    if array.shape == (NUM_JOINTS,):
        return _as_vector(array, "q_near")
    if array.shape != (count, NUM_JOINTS):
        raise ValueError(f"q_near must have shape ({NUM_JOINTS},) or ({count}, {NUM_JOINTS}) "
                         f"(one per pose), got {array.shape}")
    _check_finite_entries(array, "q_near")
    return array


def _solve_batch(X, references):
    """ik_batch's work, chunk by chunk, without the choice of a free joint 1.

    Returns:
        (solutions (N, 8, 6), valid (N, 8)).
    """
    count = X.shape[0]
    per_pose = isinstance(references, np.ndarray)
    solutions = np.empty((count, NUM_BRANCHES * NUM_JOINTS))
    valid = np.empty((count, NUM_BRANCHES), dtype=bool)
    # The chunks' solutions and valid flags, a row per angle and per branch (one buffer for
    # all chunks: a new one each time would cost its page faults).
    buffer = np.empty((NUM_BRANCHES * NUM_JOINTS, min(count, _BATCH_CHUNK)))
    flag_buffer = np.empty((NUM_BRANCHES, min(count, _BATCH_CHUNK)), dtype=bool)
    for start in range(0, count, _BATCH_CHUNK):
        stop = min(start + _BATCH_CHUNK, count)
        # One contiguous array per matrix entry: every operation below runs along the poses.
        entries = np.ascontiguousarray(X[start:stop].reshape(-1, 16).T)
        R = (entries[0:3], entries[4:7], entries[8:11])
        p = (entries[3], entries[7], entries[11])
        inexact, defects = _check_transforms(R, entries[12:16], "X", start)
        if inexact is not None:
            # The nearest rotations, where the given ones are not rotations to rounding.
            nearest = _nearest_rotation(R, defects)
            for row, nearest_row in zip(R, nearest):
                np.copyto(row, np.array(nearest_row), where=inexact)
        q_near = list(references[start:stop].T.copy()) if per_pose else references
        reachable, _, branches = _solve_branches(R, p, q_near, _ArrayMath)
        # Axes (shoulder, elbow, wrist, joint, pose) and (shoulder, elbow, wrist, pose): branch
        # b = 4 shoulder + 2 elbow + wrist, as the branches' arrays (shoulder, elbow, pose).
        columns = buffer[:, :stop - start]
        angle_rows = columns.reshape(2, 2, 2, NUM_JOINTS, stop - start)
        flags = flag_buffer[:, :stop - start]
        flag_rows = flags.reshape(2, 2, 2, stop - start)
        cos_sin = _ArrayMath.cos_sin
        # The arm's part of the check and of the flags, once for both wrist branches (whose
        # arm angles are the same arrays).
        q, inside = branches[0]
        T, w = _arm_check_terms(cos_sin(q[0]), cos_sin(q[1]), cos_sin(q[2]), R, p)
        arm_valid = reachable & _all_true(inside[:3])
        for wrist, (q, inside) in enumerate(branches):
            for joint, angles in enumerate(q):
                angle_rows[:, :, wrist, joint] = angles
            flag_rows[:, :, wrist] = arm_valid & _all_true(inside[3:]) & _wrist_check(
                cos_sin(q[3]), cos_sin(q[4]), cos_sin(q[5]), T, w, _ArrayMath
            )
        # (Pose by pose, branch by branch, joint by joint.)
        np.copyto(solutions[start:stop].reshape(stop - start, NUM_BRANCHES, NUM_JOINTS),
                  columns.reshape(NUM_BRANCHES, NUM_JOINTS, stop - start).transpose(2, 0, 1))
        valid[start:stop] = flags.T
    return solutions.reshape(count, NUM_BRANCHES, NUM_JOINTS), valid


def _check_one(X, q_near):
    """Checks the arguments of the one-pose functions.

    Returns:
        (rows of R_BE, p_BE, q_near as floats; q = 0 for None), R_BE the rotation the IK
        solves for (see `_as_transform`).
    """
    _, _, p, R = _as_transform(X, "X")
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


def _solutions(R, p, q_near, order_near) -> list:
    """The branches within the limits that reproduce (R, p), nearest to order_near first,
    coinciding ones (at singularities) once; q_near as in `_solve_arms`."""
    reachable, _, branches = _solve_branches(R, p, q_near, _ScalarMath)
    kept = []
    if reachable:
        for index in _by_distance(branches, order_near):
            q = branches[index][0]
            if _reproduces(q, R, p) and all(
                max(abs(a - b) for a, b in zip(q, other)) > 1e-9 for other in kept
            ):
                kept.append(q)
    return kept


def _all_solutions(R, p, q_near) -> list:
    """ik_all's solutions as lists of floats, joint 1 chosen by `_free_joint_1` where it is
    free and q_near's is not joint 1 of any solution (the back shoulder's, at q_near's + pi,
    may be)."""
    kept = _solutions(R, p, q_near, q_near)
    moved = _moved_joint_1(R, p, q_near, kept)
    return kept if moved is None else moved[1]


def _moved_joint_1(R, p, q_near, kept):
    """`_free_joint_1` where the wrist centre is on the base axis and q_near's joint 1 is not
    joint 1 of any of the solutions `kept` there; else None."""
    if not _on_base_axis(R, p):
        return None
    q1 = _ScalarMath.wrap(q_near[0], q_near[0], 0)[0]  # as `_solve_arms` has it
    if any(q[0] == q1 for q in kept):
        return None
    return _free_joint_1(R, p, q_near)


def _on_base_axis(R, p) -> bool:
    """Whether the wrist centre lies on joint 1's axis, as `_solve_arms` decides it."""
    xw = p[0] + _D6 * R[0][1]
    yw = p[1] + _D6 * R[1][1]
    return not math.sqrt(xw * xw + yw * yw) > SHOULDER_SINGULAR_RADIUS


# The largest theta5 (= q5 - pi/2) within joint 5's limits on each wrist branch (theta5 >= 0 on
# branch 0, q5 = pi/2 + theta5; <= 0 on branch 1, q5 = pi/2 - |theta5|), less a margin for the
# rounding of the arm's angles where the wrist centre is within SHOULDER_SINGULAR_RADIUS of the
# axis rather than on it (they then move by up to 1e-11).
_THETA5_MARGIN = 1e-9
_THETA5_BOUNDS = (float(POSITION_UPPER[4]) - math.pi / 2 - _THETA5_MARGIN,
                  math.pi / 2 - float(POSITION_LOWER[4]) - _THETA5_MARGIN)


def _free_joint_1(R, p, q_near):
    """With the wrist centre on the base axis, joint 1 is free; `_solve_arms` takes q_near's.
    Where that is joint 1 of no solution within the limits: the value nearest to q_near's
    that is.

    On the axis joints 2 and 3 do not depend on joint 1 and joints 4 and 6 always have a
    representative within their limits (they span a turn), so only joint 5 can rule a value
    out: cos theta5 = M[1][1] = c23 R_21 - s23 (c1 R_01 + s1 R_11) for the elbow's theta23, a
    sinusoid in theta1. Each wrist branch is within joint 5's limits where cos theta5 >=
    cos(bound), an arc of theta1; the nearest point of an arc to q_near's (not in it) is one
    of its ends. Every end is tried, nearest first, the front shoulder's two elbows standing
    for every branch (a back-shoulder branch at theta1 is a front-shoulder one at
    theta1 + pi).

    Returns:
        (q_near with joint 1 replaced, the solutions there as `_solutions` sorts them by
        q_near: those of the front shoulder have that joint 1, the back shoulder's joint 1 is
        pi away), or None when the wrist centre is off the axis or no joint 1 helps.
    """
    if not _on_base_axis(R, p):
        return None
    reachable, _, arms, _, _ = _solve_arms(R, p, q_near, _ScalarMath)
    if not reachable:
        return None
    r01, r11, r21 = R[0][1], R[1][1], R[2][1]
    amplitude = math.hypot(r01, r11)
    direction = math.atan2(r11, r01)
    candidates = []
    for (_, (_, inside2), (_, inside3)), c23, s23, _, _ in arms[:2]:
        scale = s23 * amplitude
        if not (inside2 and inside3) or scale == 0.0:
            continue
        for bound in _THETA5_BOUNDS:
            ratio = (c23 * r21 - math.cos(bound)) / scale
            if -1.0 <= ratio <= 1.0:
                spread = math.acos(ratio)
                for theta1 in (direction + spread, direction - spread):
                    q1, inside1 = _ScalarMath.wrap(theta1, q_near[0], 0)
                    if inside1:
                        candidates.append((abs(q1 - q_near[0]), q1))
    for _, q1 in sorted(candidates):
        reference = [q1, *q_near[1:]]
        kept = _solutions(R, p, reference, q_near)
        if any(q[0] == q1 for q in kept):
            return reference, kept
    return None


def ik_all(X, q_near=None) -> np.ndarray:
    """Every inverse-kinematics solution of an ee transform within the joint limits.

    Args:
        X: (4, 4) transform of the ee frame in the base frame. Its rotation part need only be
            orthonormal to ROTATION_TOLERANCE; one that is not orthonormal to rounding is
            replaced by the nearest rotation (polar decomposition), the target the solutions
            then reproduce.
        q_near: six joint positions used to pick each angle's representative modulo 2 pi, to fix
            joint 4 at a wrist singularity, and to sort the solutions; default q = 0 (home).
            With the wrist centre on the base axis joint 1 is free: it is q_near's where that
            is joint 1 of a solution within the limits, else the value nearest to q_near's
            that is (the back shoulder's solutions there have it turned by pi).

    Returns:
        Array (n, 6), n <= 8, sorted by Euclidean distance to q_near, each solution checked by
        `fk` to FK_CHECK_TOLERANCE, coinciding ones (at singularities) once. Empty (shape
        (0, 6)) when the pose is out of reach or no branch lies within the joint limits.
    """
    R, p, q_near = _check_one(X, q_near)
    return np.array(_all_solutions(R, p, q_near), dtype=float).reshape(-1, NUM_JOINTS)


def ik_nearest(X, q_near) -> np.ndarray:
    """The inverse-kinematics solution nearest to q_near: the first of `ik_all(X, q_near)`.

    Args:
        X: (4, 4) transform of the ee frame in the base frame (its rotation as in `ik_all`).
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
    reachable, distance, arms, reference, off_axis = _solve_arms(R, p, q_near, _ScalarMath)
    q = _nearest_within_limits(arms, q_near, R, reference) if reachable else None
    # (On the axis an answer with the back shoulder's joint 1, or none, leaves joint 1 to
    # ik_all's choice.)
    if q is not None and (off_axis or q[0] == arms[0][0][0][0]) and _reproduces(q, R, p):
        return np.array(q)
    if reachable:
        # The forward kinematics does not confirm the nearest branch (the pose is at the edge
        # of the workspace), or joint 1 is free: the first of ik_all.
        solutions = _all_solutions(R, p, q_near)
        if solutions:
            return np.array(solutions[0])
    branches = [branch for arm in arms for branch in _solve_wrist(arm, R, reference, _ScalarMath)]
    raise UnreachablePoseError(_explain_failure(R, p, reachable, distance, branches))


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


def _explain_failure(R, p, reachable, distance, branches) -> str:
    position = np.array2string(np.array(p), precision=4)
    if not reachable:
        # Metres beyond the workspace (<= 0 inside).
        reach_excess = max(distance - _REACH_MAX, _REACH_MIN - distance)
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
    free = (" (the wrist centre is on joint 1's axis, and no value of joint 1 brings every "
            "joint within its limits)" if _on_base_axis(R, p) else "")
    return f"pose at {position}: every solution violates a joint limit{free}: " + "; ".join(
        violations
    )
