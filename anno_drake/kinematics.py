"""Closed-form kinematics of the PROBOT Anno arm (numpy only).

The arm is described by the modified Denavit-Hartenberg table of SPEC.md (Craig's convention):
the transform from DH frame i-1 to DH frame i is Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i)
with theta_i = q_i + offset_i. The end-effector frame `ee` shares the origin of DH frame 6 and
is rotated from it by Rx(-pi/2).

Joints 4, 5 and 6 intersect at the wrist centre and there is no shoulder offset, so inverse
kinematics has a closed form with up to eight branches (shoulder front/back, elbow up/down,
wrist flip). Everything here works on stacks of poses, so that the single-pose functions and the
batch functions share one implementation.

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


def _as_joint_batch(q, name: str) -> np.ndarray:
    array = _as_float_array(q, name)
    if array.ndim != 2 or array.shape[1] != NUM_JOINTS:
        raise ValueError(f"{name} must have shape (N, {NUM_JOINTS}), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    return array


def _as_transform_batch(X, name: str) -> np.ndarray:
    array = _as_float_array(X, name)
    if array.ndim != 3 or array.shape[1:] != (4, 4):
        raise ValueError(f"{name} must have shape (N, 4, 4), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite")
    R = array[:, :3, :3]
    orthogonality = np.abs(np.einsum("nki,nkj->nij", R, R) - np.eye(3)).max(axis=(1, 2))
    determinant = np.linalg.det(R)
    bad = np.flatnonzero((orthogonality > 1e-6) | (determinant < 0))
    if bad.size:
        raise ValueError(
            f"{name}[{bad[0]}] does not hold a rotation matrix "
            f"(|R^T R - I| = {orthogonality[bad[0]]:.2e}, det = {determinant[bad[0]]:.3f})"
        )
    if np.abs(array[:, 3, :] - np.array([0.0, 0.0, 0.0, 1.0])).max() > 1e-12:
        raise ValueError(f"{name} must have [0, 0, 0, 1] as its last row")
    return array


def _as_transform(X, name: str = "X") -> np.ndarray:
    array = _as_float_array(X, name)
    if array.shape != (4, 4):
        raise ValueError(f"{name} must have shape (4, 4), got {array.shape}")
    return _as_transform_batch(array[None], name)[0]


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


def _transform_from_pose(pose) -> np.ndarray:
    """pose_to_transform without input checks, for the per-step paths."""
    x, y, z, roll, pitch, yaw = (float(value) for value in pose)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr, x],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr, y],
        [-sp, cp * sr, cp * cr, z],
        [0.0, 0.0, 0.0, 1.0],
    ])


def _pose_from_transform(X) -> np.ndarray:
    """transform_to_pose without input checks, for the per-step paths."""
    R = X[:3, :3] if isinstance(X, np.ndarray) else np.asarray(X)[:3, :3]
    r00, r01, r02 = float(R[0, 0]), float(R[0, 1]), float(R[0, 2])
    r10, r20, r21 = float(R[1, 0]), float(R[2, 0]), float(R[2, 1])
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
        r11 = float(R[1, 1])
        roll = math.atan2(sp * (cy * r01 + sy * r11) + cp * r21, -sy * r01 + cy * r11)
    return np.array([X[0, 3], X[1, 3], X[2, 3], roll, pitch, yaw], dtype=float)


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
    return _pose_from_transform(_as_transform(X, "X"))


def rotation_angle(R_a, R_b) -> float:
    """Returns the angle (rad, in [0, pi]) of the rotation R_a^T R_b."""
    R = np.asarray(R_a, dtype=float).T @ np.asarray(R_b, dtype=float)
    # The angle from the skew part is accurate near zero, the trace near pi: combine both.
    sine = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    cosine = 0.5 * (np.trace(R) - 1.0)
    return float(np.arctan2(sine, cosine))


def _rotation_angle_batch(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    R = np.einsum("...ki,...kj->...ij", R_a, R_b)
    skew = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    sine = 0.5 * np.linalg.norm(skew, axis=-1)
    cosine = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    return np.arctan2(sine, cosine)


# ---------------------------------------------------------------------------------------------
# Forward kinematics and the Jacobian.


def _dh_frames(q: np.ndarray) -> np.ndarray:
    """Returns the base-frame transforms of DH frames 1..6, shape (N, 6, 4, 4)."""
    theta = q + JOINT_OFFSETS
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(MDH_ALPHA), np.sin(MDH_ALPHA)
    # Round cos/sin of the constant alphas so that cos(pi/2) is exactly zero.
    ca = np.round(ca, 15)
    sa = np.round(sa, 15)
    n = q.shape[0]
    links = np.zeros((n, NUM_JOINTS, 4, 4))
    links[..., 0, 0] = ct
    links[..., 0, 1] = -st
    links[..., 0, 3] = MDH_A
    links[..., 1, 0] = st * ca
    links[..., 1, 1] = ct * ca
    links[..., 1, 2] = -sa
    links[..., 1, 3] = -sa * MDH_D
    links[..., 2, 0] = st * sa
    links[..., 2, 1] = ct * sa
    links[..., 2, 2] = ca
    links[..., 2, 3] = ca * MDH_D
    links[..., 3, 3] = 1.0
    frames = np.empty_like(links)
    frames[:, 0] = links[:, 0]
    for i in range(1, NUM_JOINTS):
        frames[:, i] = frames[:, i - 1] @ links[:, i]
    return frames


def fk_batch(q) -> np.ndarray:
    """Forward kinematics of a stack of joint vectors.

    Args:
        q: joint positions, shape (N, 6).

    Returns:
        X_BE, the transforms of the ee frame in the base frame, shape (N, 4, 4).
    """
    q = _as_joint_batch(q, "q")
    X = _dh_frames(q)[:, -1]
    X[:, :3, :3] = X[:, :3, :3] @ R_6EE
    return X


def fk(q) -> np.ndarray:
    """Forward kinematics: the (4, 4) transform X_BE of the ee frame in the base frame.

    Args:
        q: six joint positions (rad) in SPEC.md's convention.
    """
    return fk_batch(_as_array(q, (NUM_JOINTS,), "q")[None])[0]


def jacobian(q) -> np.ndarray:
    """Geometric Jacobian of the ee frame.

    Args:
        q: six joint positions (rad).

    Returns:
        J, shape (6, 6), with V = J qdot where V = [w; v] is the spatial velocity of the ee frame
        in the base frame: angular velocity, then the linear velocity of the ee origin (Drake's
        order).
    """
    q = _as_array(q, (NUM_JOINTS,), "q")
    frames = _dh_frames(q[None])[0]
    z = frames[:, :3, 2]
    p = frames[:, :3, 3]
    p_ee = p[-1]
    J = np.empty((6, NUM_JOINTS))
    J[:3] = z.T
    J[3:] = np.cross(z, p_ee - p).T
    return J


# ---------------------------------------------------------------------------------------------
# Inverse kinematics.


def _wrap_into_limits(q: np.ndarray, q_near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moves each angle by multiples of 2 pi into the limits, nearest to q_near.

    Args:
        q: angles, shape (N, B, 6).
        q_near: reference, shape (N, 6).

    Returns:
        (wrapped angles, in-limit mask per joint), both (N, B, 6).
    """
    shifts = 2.0 * np.pi * np.arange(-2, 3)
    candidates = q[..., None] + shifts  # (N, B, 6, 5)
    inside = (candidates >= POSITION_LOWER[:, None] - LIMIT_TOLERANCE) & (
        candidates <= POSITION_UPPER[:, None] + LIMIT_TOLERANCE
    )
    distance = np.abs(candidates - q_near[:, None, :, None])
    distance = np.where(inside, distance, np.inf)
    best = np.argmin(distance, axis=-1)
    wrapped = np.take_along_axis(candidates, best[..., None], axis=-1)[..., 0]
    ok = np.any(inside, axis=-1)
    # Where no representative is inside, report the one nearest the limits' middle.
    middle = 0.5 * (POSITION_LOWER + POSITION_UPPER)
    fallback = middle + np.remainder(q - middle + np.pi, 2 * np.pi) - np.pi
    return np.where(ok, wrapped, fallback), ok


def _ik_branches(X: np.ndarray, q_near: np.ndarray) -> dict:
    """Solves all eight branches for a stack of ee transforms.

    Args:
        X: ee transforms in the base frame, (N, 4, 4), already validated.
        q_near: reference joint vectors, (N, 6).

    Returns:
        A dict with "q" (N, 8, 6) wrapped solutions, "reachable" (N,), "reach_excess" (N,)
        metres beyond the workspace (<= 0 inside), "in_limits" (N, 8, 6), "fk_ok" (N, 8) and
        "valid" (N, 8).
    """
    n = X.shape[0]
    R_6 = X[:, :3, :3] @ R_6EE.T
    p_wrist = X[:, :3, 3] - TOOL_LENGTH * R_6[:, :, 2]
    xw, yw, zw = p_wrist[:, 0], p_wrist[:, 1], p_wrist[:, 2] - SHOULDER_HEIGHT

    # Shoulder: theta1 points the arm plane at the wrist, or away from it (2 branches).
    radius = np.hypot(xw, yw)
    theta1_front = np.where(
        radius > SHOULDER_SINGULAR_RADIUS, np.arctan2(yw, xw), q_near[:, 0] + JOINT_OFFSETS[0]
    )
    theta1 = np.stack([theta1_front, theta1_front + np.pi], axis=1)  # (N, 2)
    # Signed distance of the wrist along the arm plane's horizontal axis (exact for any theta1).
    u = np.cos(theta1) * xw[:, None] + np.sin(theta1) * yw[:, None]

    # Elbow: |p| = distance from the shoulder to the wrist decides sin(theta3).
    a2, d4 = UPPER_ARM_LENGTH, FOREARM_LENGTH
    distance = np.hypot(radius, zw)
    sine3 = (distance**2 - a2**2 - d4**2) / (2 * a2 * d4)
    reach_excess = np.maximum(distance - (a2 + d4), abs(a2 - d4) - distance)
    reachable = np.abs(sine3) <= 1.0 + REACH_TOLERANCE
    sine3 = np.clip(sine3, -1.0, 1.0)
    cosine3 = np.sqrt(1.0 - sine3**2)
    theta3 = np.stack(
        [np.arctan2(sine3, cosine3), np.arctan2(sine3, -cosine3)], axis=1
    )  # (N, 2)

    # Combine shoulder x elbow into (N, 4): index 2 * shoulder + elbow.
    theta1_4 = np.repeat(theta1, 2, axis=1)
    u_4 = np.repeat(u, 2, axis=1)
    theta3_4 = np.tile(theta3, (1, 2))
    px = a2 + d4 * np.sin(theta3_4)
    py = -d4 * np.cos(theta3_4)
    theta2_4 = np.arctan2(zw[:, None], u_4) - np.arctan2(py, px)

    # Wrist: M = R_03^T R_6 Rx(-pi/2) = Ry(-theta4) Rz(theta5) Ry(-theta6).
    c1, s1 = np.cos(theta1_4), np.sin(theta1_4)
    c23, s23 = np.cos(theta2_4 + theta3_4), np.sin(theta2_4 + theta3_4)
    # R_03 = Rz(theta1) Rx(pi/2) Rz(theta2 + theta3), written out.
    R_03 = np.empty((n, 4, 3, 3))
    R_03[..., 0, 0] = c1 * c23
    R_03[..., 0, 1] = -c1 * s23
    R_03[..., 0, 2] = s1
    R_03[..., 1, 0] = s1 * c23
    R_03[..., 1, 1] = -s1 * s23
    R_03[..., 1, 2] = -c1
    R_03[..., 2, 0] = s23
    R_03[..., 2, 1] = c23
    R_03[..., 2, 2] = 0.0
    R_x_minus = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    M = np.einsum("nbki,nkj->nbij", R_03, R_6 @ R_x_minus)  # (N, 4, 3, 3)

    cosine5 = np.clip(M[..., 1, 1], -1.0, 1.0)
    # |sin theta5| from the off-diagonal entries: sqrt(1 - cos^2) loses half the digits near 0.
    sine5_abs = np.hypot(M[..., 1, 0], M[..., 1, 2])
    theta5 = np.stack(
        [np.arctan2(sine5_abs, cosine5), np.arctan2(-sine5_abs, cosine5)], axis=2
    )  # (N, 4, 2)
    sign = np.array([1.0, -1.0])
    # Ry(a) Rz(b) Ry(c) has M[2,1] = sa sb and M[0,1] = -ca sb.
    regular_a = np.arctan2(sign * M[..., 2, 1, None], -sign * M[..., 0, 1, None])
    # Near the wrist singularity (joints 4 and 6 aligned) only a + c or a - c is defined: keep
    # joint 4 at q_near when that changes the pose by less than WRIST_SPLIT_TOLERANCE (the
    # error of doing so is |sin b| |a_near - a|).
    near_a = -(q_near[:, 3] + JOINT_OFFSETS[3])[:, None, None] * np.ones((1, 4, 2))
    split_error = sine5_abs[..., None] * np.abs(
        np.remainder(near_a - regular_a + np.pi, 2 * np.pi) - np.pi
    )
    angle_a = np.where(split_error < WRIST_SPLIT_TOLERANCE, near_a, regular_a)
    # Given a, c follows exactly from Ry(c) = Rz(-b) Ry(-a) M (row 0: N[0, 0], N[0, 2]).
    cb, sb = np.cos(theta5), np.sin(theta5)
    ca, sa = np.cos(angle_a), np.sin(angle_a)
    Ry_row0 = ca[..., None] * M[:, :, None, 0, :] - sa[..., None] * M[:, :, None, 2, :]
    N_row0 = cb[..., None] * Ry_row0 + sb[..., None] * M[:, :, None, 1, :]
    angle_c = np.arctan2(N_row0[..., 2], N_row0[..., 0])

    theta = np.empty((n, 4, 2, NUM_JOINTS))
    theta[..., 0] = theta1_4[..., None]
    theta[..., 1] = theta2_4[..., None]
    theta[..., 2] = theta3_4[..., None]
    theta[..., 3] = -angle_a
    theta[..., 4] = theta5
    theta[..., 5] = -angle_c
    q = theta.reshape(n, NUM_BRANCHES, NUM_JOINTS) - JOINT_OFFSETS
    q, in_limits = _wrap_into_limits(q, q_near)

    X_check = fk_batch(q.reshape(-1, NUM_JOINTS)).reshape(n, NUM_BRANCHES, 4, 4)
    position_error = np.linalg.norm(X_check[..., :3, 3] - X[:, None, :3, 3], axis=-1)
    angle_error = _rotation_angle_batch(X_check[..., :3, :3], X[:, None, :3, :3])
    fk_ok = (position_error <= FK_CHECK_TOLERANCE) & (angle_error <= FK_CHECK_TOLERANCE)
    fk_ok &= reachable[:, None]
    valid = fk_ok & np.all(in_limits, axis=-1)
    return {
        "q": q,
        "reachable": reachable,
        "reach_excess": reach_excess,
        "in_limits": in_limits,
        "fk_ok": fk_ok,
        "valid": valid,
    }


def ik_batch(X) -> tuple[np.ndarray, np.ndarray]:
    """Every closed-form IK branch for a stack of ee transforms.

    Args:
        X: transforms of the ee frame in the base frame, shape (N, 4, 4).

    Returns:
        (solutions, valid): solutions (N, 8, 6), each angle wrapped into the joint limits
        (nearest to q = 0 where several representatives fit), and valid (N, 8), true where the
        branch exists, lies within the joint limits and reproduces X through `fk`. Branches
        that coincide (elbow or wrist singularities) are both reported.
    """
    X = _as_transform_batch(X, "X")
    result = _ik_branches(X, np.zeros((X.shape[0], NUM_JOINTS)))
    return result["q"], result["valid"]


def _unique_sorted(q: np.ndarray, q_near: np.ndarray) -> np.ndarray:
    order = np.argsort(np.linalg.norm(q - q_near, axis=1), kind="stable")
    kept = []
    for candidate in q[order]:
        if all(np.max(np.abs(candidate - other)) > 1e-9 for other in kept):
            kept.append(candidate)
    return np.array(kept).reshape(-1, NUM_JOINTS)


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
    X = _as_transform(X, "X")
    q_near = (
        np.zeros(NUM_JOINTS) if q_near is None else _as_array(q_near, (NUM_JOINTS,), "q_near")
    )
    result = _ik_branches(X[None], q_near[None])
    return _unique_sorted(result["q"][0][result["valid"][0]], q_near)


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
    X = _as_transform(X, "X")
    q_near = _as_array(q_near, (NUM_JOINTS,), "q_near")
    result = _ik_branches(X[None], q_near[None])
    valid = result["valid"][0]
    if np.any(valid):
        return _unique_sorted(result["q"][0][valid], q_near)[0]
    raise UnreachablePoseError(_explain_failure(X, result))


def _explain_failure(X: np.ndarray, result: dict) -> str:
    position = np.array2string(X[:3, 3], precision=4)
    if not result["reachable"][0]:
        excess = result["reach_excess"][0]
        return (
            f"pose at {position} is out of reach: its wrist centre lies {excess:.4f} m outside "
            f"the arm's workspace (shoulder-to-wrist distance must be within "
            f"[{abs(UPPER_ARM_LENGTH - FOREARM_LENGTH):.4f}, "
            f"{UPPER_ARM_LENGTH + FOREARM_LENGTH:.4f}] m)"
        )
    violations = []
    for branch in range(NUM_BRANCHES):
        if not result["fk_ok"][0, branch]:
            continue
        for joint in np.flatnonzero(~result["in_limits"][0, branch]):
            value = result["q"][0, branch, joint]
            violations.append(
                f"branch {branch}: q{joint + 1} = {value:.4f} outside "
                f"[{POSITION_LOWER[joint]:.4f}, {POSITION_UPPER[joint]:.4f}]"
            )
    if not violations:
        return f"pose at {position}: no branch reproduces the pose to {FK_CHECK_TOLERANCE} m"
    return f"pose at {position}: every solution violates a joint limit: " + "; ".join(
        violations
    )
