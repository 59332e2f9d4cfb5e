"""Tests of `anno_drake.arm.kinematics` against independent computations.

The oracles are: the course's figures (Lab 1's FK groups, Lab 5's IK solutions; docs/), a
reference forward kinematics written here straight from the MDH table of docs/arm.md as a product of
elementary transforms, Drake's MultibodyPlant of `models/anno.sdf`, central finite differences,
and closed forms (Rodrigues' formula, the Frobenius distance of rotations).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.multibody.tree import JacobianWrtVariable

from anno_drake.arm.kinematics import (
    UnreachablePoseError,
    fk,
    fk_batch,
    ik_all,
    ik_batch,
    ik_nearest,
    jacobian,
    pose_to_transform,
    rotation_angle,
    transform_to_pose,
)
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmControlPlant

PI = np.pi
POSE_TOLERANCE = 1e-9  # metres and radians
# kinematics.py accepts a branch when its own error measure is <= 1e-9; the measures here are
# computed differently, so they may disagree by rounding (seen: 1.00000001e-9).
POSE_CHECK_TOLERANCE = POSE_TOLERANCE + 1e-15
JOINT_MATCH_TOLERANCE = 1e-7  # radians, per joint
LIMIT_SLACK = 1e-12

HYPOTHESIS_SETTINGS = settings(max_examples=100, deadline=None)

# ---------------------------------------------------------------------------------------------
# Independent helpers.

# docs/arm.md: (alpha_{i-1}, a_{i-1}, d_i) and the joint offsets.
REFERENCE_MDH = [
    (0.0, 0.0, 0.284),
    (PI / 2, 0.0, 0.0),
    (0.0, 0.225, 0.0),
    (PI / 2, 0.0, 0.2289),
    (-PI / 2, 0.0, 0.0),
    (PI / 2, 0.0, 0.055),
]
REFERENCE_OFFSETS = [0.0, PI / 2, 0.0, 0.0, -PI / 2, 0.0]


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _homogeneous(rotation=None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    X = np.eye(4)
    if rotation is not None:
        X[:3, :3] = rotation
    X[:3, 3] = translation
    return X


def _reference_dh_frames(q) -> list[np.ndarray]:
    """DH frames 1..6 in the base frame: products of Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    X = np.eye(4)
    frames = []
    for (alpha, a, d), q_i, offset in zip(REFERENCE_MDH, q, REFERENCE_OFFSETS, strict=True):
        X = (
            X
            @ _homogeneous(_rot_x(alpha))
            @ _homogeneous(translation=(a, 0.0, 0.0))
            @ _homogeneous(_rot_z(q_i + offset))
            @ _homogeneous(translation=(0.0, 0.0, d))
        )
        frames.append(X)
    return frames


def _reference_fk(q) -> np.ndarray:
    """X_BE as docs/arm.md gives it: the ee frame is DH frame 6 turned by Rx(-pi/2)."""
    return _reference_dh_frames(q)[-1] @ _homogeneous(_rot_x(-PI / 2))


def _reference_wrist_centre(q) -> np.ndarray:
    """Origin of DH frame 4, where the axes of joints 4, 5 and 6 meet."""
    return _reference_dh_frames(q)[3][:3, 3]


def _rotation_distance(R_a, R_b) -> np.ndarray:
    """Angle of R_a^T R_b from the Frobenius distance: |R_a - R_b|_F = sqrt(8) sin(angle / 2)."""
    difference = np.linalg.norm(np.asarray(R_a) - np.asarray(R_b), axis=(-2, -1))
    return 2.0 * np.arcsin(np.minimum(difference / np.sqrt(8.0), 1.0))


def _rotation_vector(R: np.ndarray) -> np.ndarray:
    """The log of a rotation matrix as a rotation vector (angle < pi)."""
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    sine = np.linalg.norm(vee)
    angle = np.arctan2(sine, (np.trace(R) - 1.0) / 2.0)
    if sine == 0.0:
        return np.zeros(3)
    return vee * (angle / sine)


def _axis_angle(axis, angle: float) -> np.ndarray:
    """Rodrigues' formula."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _wrap(angle):
    """Angles into [-pi, pi)."""
    return np.remainder(np.asarray(angle) + PI, 2 * PI) - PI


def _random_joint_vectors(rng: np.random.Generator, count: int) -> np.ndarray:
    return rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))


def _assert_reproduces(X_expected: np.ndarray, solutions: np.ndarray) -> None:
    """Every row of `solutions` is finite, within the limits and has fk = X_expected."""
    solutions = np.asarray(solutions)
    assert solutions.ndim == 2 and solutions.shape[1] == 6
    assert np.all(np.isfinite(solutions))
    assert np.all(solutions >= POSITION_LOWER - LIMIT_SLACK)
    assert np.all(solutions <= POSITION_UPPER + LIMIT_SLACK)
    X = np.array([_reference_fk(q) for q in solutions]).reshape(-1, 4, 4)
    position_error = np.linalg.norm(X[:, :3, 3] - X_expected[:3, 3], axis=1)
    angle_error = _rotation_distance(X[:, :3, :3], X_expected[:3, :3])
    assert np.all(position_error <= POSE_CHECK_TOLERANCE), position_error
    assert np.all(angle_error <= POSE_CHECK_TOLERANCE), angle_error


def _joint_distance(solutions: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Largest per-joint difference, modulo 2 pi.

    Modulo 2 pi because joints 1, 4 and 6 span 6.2832 > 2 pi: a q within 1.5e-5 of +-3.1416 has
    a second representative inside the limits, and ik_batch reports the one nearest 0. (For
    joints 2, 3 and 5 the limits span less than 2 pi, so there this is an exact comparison.)
    """
    return np.max(np.abs(_wrap(np.asarray(solutions) - q)), axis=-1)


@pytest.fixture(scope="module")
def drake_arm():
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    return plant, context, plant.GetFrameByName(EE_FRAME_NAME)


# ---------------------------------------------------------------------------------------------
# 1. Lab 1's FK figures and the home pose.


def test_reference_fk_is_the_spec_table():
    """The reference itself: at q = 0 the ee is at the course's home, tool down."""
    X = _reference_fk(np.zeros(6))
    np.testing.assert_allclose(X[:3, 3], [0.2289, 0.0, 0.454], atol=1e-15)
    np.testing.assert_allclose(X[:3, :3], _rot_x(PI / 2), atol=1e-15)


@pytest.mark.parametrize(
    "q, expected",
    [
        ([0.322, -0.855, -0.021, 0.0, 0.877, 0.322], (0.300121, 0.100124, 0.200812)),
        # The seed prints z = -0.272; the sign is its typo (docs/lab1-kinematics.md).
        ([-0.322, -0.636, -0.011, 0.0, 0.647, -0.322], (0.300029, -0.100093, 0.272028)),
    ],
)
def test_fk_lab1_groups_2_and_3(q, expected):
    np.testing.assert_allclose(fk(q)[:3, 3], expected, rtol=0, atol=2e-5)
    np.testing.assert_allclose(fk(q), _reference_fk(q), rtol=0, atol=1e-14)


def test_fk_lab1_group_1():
    q = [0.927, -0.687, -0.396, 0.0, 1.083, 0.927]
    p = fk(q)[:3, 3]
    assert p[0] == pytest.approx(0.150047, abs=2e-5)
    assert p[2] == pytest.approx(0.200760, abs=2e-5)
    # The course prints y = 0.199994, but its own MDH table gives 0.1999402 (see the reference
    # below) and the seed's simulated y was 0.199922, consistent with 0.19994: the printed
    # figure has two digits transposed. So y is checked against 0.199940.
    assert p[1] == pytest.approx(0.199940, abs=2e-5)
    assert _reference_fk(q)[1, 3] == pytest.approx(0.1999402, abs=1e-7)
    np.testing.assert_allclose(fk(q), _reference_fk(q), rtol=0, atol=1e-14)


def test_fk_home():
    X = fk(np.zeros(6))
    np.testing.assert_allclose(X[:3, 3], [0.2289, 0.0, 0.454], rtol=0, atol=1e-15)
    np.testing.assert_allclose(X[:3, :3], _rot_x(PI / 2), rtol=0, atol=1e-15)
    np.testing.assert_allclose(X[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(transform_to_pose(X)[3:], [PI / 2, 0.0, 0.0], atol=1e-15)


# ---------------------------------------------------------------------------------------------
# 2. fk against Drake's plant of models/anno.sdf.


def test_fk_equals_drake_plant_and_reference(drake_arm):
    plant, context, ee_frame = drake_arm
    rng = np.random.default_rng(20240601)
    q_all = _random_joint_vectors(rng, 1000)
    for q in q_all:
        plant.SetPositions(context, q)
        X_drake = plant.CalcRelativeTransform(context, plant.world_frame(), ee_frame)
        X = fk(q)
        assert np.linalg.norm(X[:3, 3] - X_drake.translation()) <= 1e-9
        assert _rotation_distance(X[:3, :3], X_drake.rotation().matrix()) <= 1e-9
        np.testing.assert_allclose(X, _reference_fk(q), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(X[3], [0.0, 0.0, 0.0, 1.0])


def test_fk_batch_equals_fk():
    rng = np.random.default_rng(7)
    q_all = _random_joint_vectors(rng, 1000)
    X_batch = fk_batch(q_all)
    assert X_batch.shape == (1000, 4, 4)
    np.testing.assert_allclose(X_batch, np.array([fk(q) for q in q_all]), rtol=0, atol=1e-15)
    assert fk_batch(np.zeros((0, 6))).shape == (0, 4, 4)


# ---------------------------------------------------------------------------------------------
# 3. IK round trips.


def test_ik_batch_round_trip_10000():
    rng = np.random.default_rng(12345)
    q_all = _random_joint_vectors(rng, 10_000)
    X_all = fk_batch(q_all)
    solutions, valid = ik_batch(X_all)
    assert solutions.shape == (10_000, 8, 6) and valid.shape == (10_000, 8)
    assert np.all(np.isfinite(solutions))
    assert np.all(valid.any(axis=1))

    # Every valid solution is within the limits and reproduces the pose.
    rows, branches = np.nonzero(valid)
    q_valid = solutions[rows, branches]
    assert np.all(q_valid >= POSITION_LOWER - LIMIT_SLACK)
    assert np.all(q_valid <= POSITION_UPPER + LIMIT_SLACK)
    X_check = fk_batch(q_valid)
    position_error = np.linalg.norm(X_check[:, :3, 3] - X_all[rows, :3, 3], axis=1)
    angle_error = _rotation_distance(X_check[:, :3, :3], X_all[rows, :3, :3])
    assert position_error.max() <= POSE_CHECK_TOLERANCE
    assert angle_error.max() <= POSE_CHECK_TOLERANCE
    # Representatives modulo 2 pi are the ones nearest q = 0 (joints 1, 4, 6 in [-pi, pi]).
    assert np.all(np.abs(q_valid[:, [0, 3, 5]]) <= PI + LIMIT_SLACK)

    # The generating q is among the valid solutions.
    distance = np.where(valid, _joint_distance(solutions, q_all[:, None, :]), np.inf)
    assert distance.min(axis=1).max() <= JOINT_MATCH_TOLERANCE

    # Completeness: a branch reported invalid that reproduces the pose (here to 1e-10, well
    # inside the library's 1e-9, so that rounding cannot decide) must have some joint with no
    # representative (modulo 2 pi) inside the limits.
    X_branches = fk_batch(solutions.reshape(-1, 6)).reshape(10_000, 8, 4, 4)
    reproduces = (
        np.linalg.norm(X_branches[..., :3, 3] - X_all[:, None, :3, 3], axis=-1) <= 1e-10
    ) & (_rotation_distance(X_branches[..., :3, :3], X_all[:, None, :3, :3]) <= 1e-10)
    shifts = 2 * PI * np.arange(-2, 3)
    candidates = solutions[..., None] + shifts
    representable = np.any(
        (candidates >= POSITION_LOWER[:, None]) & (candidates <= POSITION_UPPER[:, None]),
        axis=-1,
    ).all(axis=-1)
    assert not np.any(reproduces & representable & ~valid)


def test_ik_all_round_trip_and_agrees_with_ik_batch():
    rng = np.random.default_rng(99)
    q_all = _random_joint_vectors(rng, 300)
    X_all = fk_batch(q_all)
    batch_solutions, batch_valid = ik_batch(X_all)
    for q, X, rows, valid in zip(q_all, X_all, batch_solutions, batch_valid, strict=True):
        solutions = ik_all(X)
        assert 1 <= len(solutions) <= 8
        _assert_reproduces(X, solutions)
        assert _joint_distance(solutions, q).min() <= JOINT_MATCH_TOLERANCE
        # Sorted by distance to q_near (default 0), no duplicates.
        norms = np.linalg.norm(solutions, axis=1)
        assert np.all(np.diff(norms) >= -1e-12)
        pairwise = np.abs(solutions[:, None] - solutions[None]).max(axis=-1)
        assert np.all(pairwise[~np.eye(len(solutions), dtype=bool)] > 1e-9)
        # Same set as ik_batch's valid rows, up to duplicates.
        batch = rows[valid]
        to_batch = np.abs(solutions[:, None] - batch[None]).max(axis=-1)
        assert np.all(to_batch.min(axis=1) <= 1e-12)
        assert np.all(to_batch.min(axis=0) <= 1e-9)

        # With q_near = the generating q, that q comes first.
        nearest_first = ik_all(X, q_near=q)
        _assert_reproduces(X, nearest_first)
        assert np.abs(nearest_first[0] - q).max() <= JOINT_MATCH_TOLERANCE
        assert np.abs(ik_nearest(X, q) - q).max() <= JOINT_MATCH_TOLERANCE


joint_vectors = st.tuples(
    *[
        st.floats(float(low), float(high), allow_nan=False)
        for low, high in zip(POSITION_LOWER, POSITION_UPPER, strict=True)
    ]
)


@HYPOTHESIS_SETTINGS
@given(joint_vectors)
def test_ik_round_trip_property(q):
    q = np.array(q)
    X = fk(q)
    solutions = ik_all(X, q_near=q)
    _assert_reproduces(X, solutions)
    assert np.abs(solutions[0] - q).max() <= JOINT_MATCH_TOLERANCE


# ---------------------------------------------------------------------------------------------
# 4. The Jacobian.


def test_jacobian_equals_finite_differences():
    rng = np.random.default_rng(3)
    step = 1e-6
    for q in _random_joint_vectors(rng, 50):
        J = jacobian(q)
        J_numeric = np.empty((6, 6))
        for i in range(6):
            X_plus = fk(q + step * np.eye(6)[i])
            X_minus = fk(q - step * np.eye(6)[i])
            # Spatial angular velocity: R(q + h e_i) R(q - h e_i)^T = exp(2 h [w_i]).
            J_numeric[:3, i] = _rotation_vector(X_plus[:3, :3] @ X_minus[:3, :3].T) / (2 * step)
            J_numeric[3:, i] = (X_plus[:3, 3] - X_minus[:3, 3]) / (2 * step)
        np.testing.assert_allclose(J, J_numeric, rtol=0, atol=1e-7)


def test_jacobian_equals_drake(drake_arm):
    plant, context, ee_frame = drake_arm
    world = plant.world_frame()
    rng = np.random.default_rng(4)
    for q in _random_joint_vectors(rng, 300):
        plant.SetPositions(context, q)
        J_drake = plant.CalcJacobianSpatialVelocity(
            context, JacobianWrtVariable.kV, ee_frame, np.zeros(3), world, world
        )
        np.testing.assert_allclose(jacobian(q), J_drake, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# 5. Singularities.

# theta5 = q5 - pi/2 = 0: the axes of joints 4 and 6 line up.
WRIST_SINGULAR_Q5 = PI / 2


def _wrist_singular_joint_vectors(delta: float, count: int = 40) -> np.ndarray:
    q_all = _random_joint_vectors(np.random.default_rng(5), count)
    q_all[:, 4] = WRIST_SINGULAR_Q5 + delta
    return q_all


@pytest.mark.parametrize("delta", [0.0, 1e-9, -1e-9])
@pytest.mark.parametrize("near_generating_q", [True, False])
def test_wrist_singularity_solutions_reproduce_pose(delta, near_generating_q):
    for q in _wrist_singular_joint_vectors(delta):
        X = fk(q)
        solutions = ik_all(X, q_near=q if near_generating_q else None)
        _assert_reproduces(X, solutions)
        _, valid = ik_batch(X[None])
        assert valid.shape == (1, 8)


@pytest.mark.parametrize("delta", [0.0, 1e-9, -1e-9, 1e-8])
def test_wrist_singularity_matches_generating_q(delta):
    for q in _wrist_singular_joint_vectors(delta):
        X = fk(q)
        solutions = ik_all(X, q_near=q)
        _assert_reproduces(X, solutions)
        assert len(solutions) >= 1
        best = solutions[np.argmin(np.abs(solutions - q).max(axis=1))]
        assert np.abs(best - q).max() <= JOINT_MATCH_TOLERANCE
        # Joint 4 is taken from q_near (here the generating q).
        assert best[3] == pytest.approx(q[3], abs=1e-12)


@pytest.mark.parametrize("delta", [1e-8, 1e-7, 5e-7])
def test_near_wrist_singularity_keeps_the_arm_branch(delta):
    # q_near = 0 is far from the generating q4: joints 1, 2, 3 and 5 must still be found.
    for q in _wrist_singular_joint_vectors(delta):
        X = fk(q)
        solutions = ik_all(X)
        _assert_reproduces(X, solutions)
        assert len(solutions) >= 1
        arm_distance = _joint_distance(solutions[:, [0, 1, 2, 4]], q[[0, 1, 2, 4]])
        assert arm_distance.min() <= JOINT_MATCH_TOLERANCE


def _shoulder_singular_q2(q3: float) -> float:
    """Joint 2 that puts the wrist centre on the base z axis (q1 = 0), by Newton on x."""
    q2 = 0.5
    for _ in range(50):
        x = _reference_wrist_centre([0.0, q2, q3, 0.0, 0.0, 0.0])[0]
        step = 1e-7
        slope = (
            _reference_wrist_centre([0.0, q2 + step, q3, 0.0, 0.0, 0.0])[0]
            - _reference_wrist_centre([0.0, q2 - step, q3, 0.0, 0.0, 0.0])[0]
        ) / (2 * step)
        q2 -= x / slope
    return q2


@pytest.mark.parametrize("q3", [0.0, 0.5, 1.0])
@pytest.mark.parametrize("q1", [0.0, 0.7])
def test_shoulder_singularity(q1, q3):
    q = np.array([q1, _shoulder_singular_q2(q3), q3, 0.4, 1.0, 0.2])
    assert np.all(q >= POSITION_LOWER) and np.all(q <= POSITION_UPPER)
    assert np.hypot(*_reference_wrist_centre(q)[:2]) <= 1e-15
    X = fk(q)
    # On the axis joint 1 is free: with q_near = q it is taken from q_near.
    solutions = ik_all(X, q_near=q)
    _assert_reproduces(X, solutions)
    assert np.abs(solutions[0] - q).max() <= JOINT_MATCH_TOLERANCE
    _assert_reproduces(X, ik_all(X))
    assert len(ik_all(X)) >= 1


@pytest.mark.parametrize("offset", [1e-12, 1e-9, 1e-6])
def test_near_shoulder_singularity(offset):
    # The wrist centre a hair off the z axis: joint 1 is ill-conditioned, but every solution
    # must still reproduce the pose.
    q = np.array([0.7, _shoulder_singular_q2(0.5) + offset, 0.5, 0.4, 1.0, 0.2])
    X = fk(q)
    for q_near in (q, None):
        solutions = ik_all(X, q_near=q_near)
        assert len(solutions) >= 1
        _assert_reproduces(X, solutions)


@pytest.mark.parametrize("delta", [0.0, 1e-9, -1e-9])
def test_elbow_singularity(delta):
    # theta3 = q3 = pi/2: the forearm continues the upper arm (fully stretched, sin theta3 = 1).
    # The folded singularity, q3 = -pi/2, is outside joint 3's limits.
    q_all = _random_joint_vectors(np.random.default_rng(6), 40)
    q_all[:, 2] = PI / 2 + delta
    for q in q_all:
        X = fk(q)
        solutions = ik_all(X, q_near=q)
        assert len(solutions) >= 1
        _assert_reproduces(X, solutions)
        # cos(theta3) = sqrt(1 - sin^2) limits the accuracy of q3 to about 1.5e-8 here.
        assert np.abs(solutions[0] - q).max() <= JOINT_MATCH_TOLERANCE


# ---------------------------------------------------------------------------------------------
# 6. ik_nearest and its errors.


def _nearest_distance(batch_solutions: np.ndarray, valid: np.ndarray, q_near: np.ndarray):
    """Smallest Euclidean distance from q_near to any solution, over every 2 pi shift."""
    shifts = 2 * PI * np.arange(-2, 3)
    candidates = batch_solutions[valid][..., None] + shifts  # (n, 6, 5)
    inside = (candidates >= POSITION_LOWER[:, None] - LIMIT_SLACK) & (
        candidates <= POSITION_UPPER[:, None] + LIMIT_SLACK
    )
    per_joint = np.where(inside, np.abs(candidates - q_near[:, None]), np.inf).min(axis=-1)
    return np.sqrt((per_joint**2).sum(axis=-1)).min()


def test_ik_nearest_is_nearest():
    rng = np.random.default_rng(8)
    q_all = _random_joint_vectors(rng, 200)
    q_near_all = _random_joint_vectors(rng, 200)
    X_all = fk_batch(q_all)
    batch_solutions, batch_valid = ik_batch(X_all)
    for X, q_near, rows, valid in zip(X_all, q_near_all, batch_solutions, batch_valid, strict=True):
        q = ik_nearest(X, q_near)
        _assert_reproduces(X, q[None])
        assert np.linalg.norm(q - q_near) == pytest.approx(
            _nearest_distance(rows, valid, q_near), abs=1e-9
        )
        np.testing.assert_allclose(q, ik_all(X, q_near=q_near)[0], rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    "position",
    [
        (1.0, 0.0, 0.3),  # far beyond a2 + d4 + tool
        (0.0, -0.055, 0.284),  # wrist centre at the shoulder, inside |a2 - d4| = 3.9 mm
    ],
)
def test_ik_nearest_out_of_reach(position):
    # With R_ee = I the tool axis (DH z6) is -y, so the wrist centre is the ee origin + 0.055 y.
    X = _homogeneous(np.eye(3), position)
    with pytest.raises(UnreachablePoseError, match="out of reach"):
        ik_nearest(X, np.zeros(6))
    assert issubclass(UnreachablePoseError, ValueError)
    assert ik_all(X).shape == (0, 6)
    assert not ik_batch(X[None])[1].any()


def test_ik_nearest_every_branch_violates_a_limit():
    # How this pose was found: the elbow angle alone decides sin(theta3), so every branch has
    # q3 or pi - q3 (modulo 2 pi). For q3 = -1.5 neither -1.5 nor pi + 1.5 = 4.64 (or 4.64 -
    # 2 pi = -1.64) lies in joint 3's limits [-0.6981, 3.8397]: the pose fk(q) is reachable,
    # its branches exist (they reproduce it), and every one of them violates joint 3's limit.
    q = np.array([0.3, -0.2, -1.5, 0.4, 1.0, 0.2])
    X = fk(q)
    solutions, valid = ik_batch(X[None])
    assert not valid.any()
    X_branches = fk_batch(solutions[0])
    assert np.max(np.linalg.norm(X_branches[:, :3, 3] - X[:3, 3], axis=1)) <= POSE_TOLERANCE
    assert np.max(_rotation_distance(X_branches[:, :3, :3], X[:3, :3])) <= POSE_TOLERANCE
    assert ik_all(X).shape == (0, 6)
    with pytest.raises(UnreachablePoseError, match="joint limit") as error:
        ik_nearest(X, np.zeros(6))
    assert "q3" in str(error.value)
    assert "out of reach" not in str(error.value)


# ---------------------------------------------------------------------------------------------
# 7. Poses and rotations.

coordinates = st.floats(-1.0, 1.0, allow_nan=False)
angles = st.floats(-PI, PI, allow_nan=False)


@HYPOTHESIS_SETTINGS
@given(
    coordinates, coordinates, coordinates, angles, st.floats(-PI / 2 + 1e-3, PI / 2 - 1e-3), angles
)
def test_pose_round_trip_away_from_gimbal_lock(x, y, z, roll, pitch, yaw):
    pose = np.array([x, y, z, roll, pitch, yaw])
    X = pose_to_transform(pose)
    np.testing.assert_allclose(
        X[:3, :3], _rot_z(yaw) @ _rot_y(pitch) @ _rot_x(roll), rtol=0, atol=1e-15
    )
    np.testing.assert_array_equal(X[:3, 3], pose[:3])
    np.testing.assert_array_equal(X[3], [0.0, 0.0, 0.0, 1.0])
    back = transform_to_pose(X)
    np.testing.assert_array_equal(back[:3], pose[:3])
    assert -PI / 2 <= back[4] <= PI / 2
    # Roll and yaw of +-pi are the same angle.
    np.testing.assert_allclose(_wrap(back[3:] - pose[3:]), 0.0, atol=1e-9)


@HYPOTHESIS_SETTINGS
@given(angles, st.one_of(st.sampled_from([-PI / 2, PI / 2]), st.floats(-PI / 2, PI / 2)), angles)
def test_transform_round_trip_including_gimbal_lock(roll, pitch, yaw):
    X = pose_to_transform([0.1, -0.2, 0.3, roll, pitch, yaw])
    np.testing.assert_allclose(pose_to_transform(transform_to_pose(X)), X, rtol=0, atol=1e-12)


@pytest.mark.parametrize("pitch", [PI / 2, -PI / 2])
def test_transform_round_trip_at_gimbal_lock(pitch):
    for roll in np.linspace(-3.0, 3.0, 7):
        for yaw in np.linspace(-3.0, 3.0, 7):
            X = pose_to_transform([0.0, 0.0, 0.0, roll, pitch, yaw])
            pose = transform_to_pose(X)
            assert pose[4] == pytest.approx(pitch, abs=1e-12)
            np.testing.assert_allclose(pose_to_transform(pose), X, rtol=0, atol=1e-12)


@pytest.mark.parametrize("offset", [1e-11, 1e-10, 1e-9])
def test_transform_round_trip_near_gimbal_lock_with_rounding(offset):
    rng = np.random.default_rng(9)
    for sign in (1.0, -1.0):
        for roll, yaw in rng.uniform(-PI, PI, size=(50, 2)):
            R = _rot_z(yaw) @ _rot_y(sign * (PI / 2 - offset)) @ _rot_x(roll)
            # Rotate there and back: R itself, with the rounding errors of a computed pose.
            Q = _axis_angle(rng.normal(size=3), rng.uniform(0, PI))
            X = _homogeneous(Q.T @ (Q @ R))
            np.testing.assert_allclose(
                pose_to_transform(transform_to_pose(X)), X, rtol=0, atol=1e-12
            )


def test_rotation_angle_known_angles():
    rng = np.random.default_rng(10)
    assert rotation_angle(np.eye(3), _rot_z(0.3)) == pytest.approx(0.3, abs=1e-15)
    assert rotation_angle(np.eye(3), np.eye(3)) == 0.0
    for angle in (1e-9, 0.7, 2.5, 3.1, PI):
        R_a = _axis_angle(rng.normal(size=3), rng.uniform(0, PI))
        R_b = R_a @ _axis_angle(rng.normal(size=3), angle)
        assert rotation_angle(R_a, R_b) == pytest.approx(angle, abs=1e-12, rel=1e-7)
        assert rotation_angle(R_b, R_a) == pytest.approx(angle, abs=1e-12, rel=1e-7)


# ---------------------------------------------------------------------------------------------
# 8. Bad inputs.

X_HOME = _reference_fk(np.zeros(6))


def _with(array, index, value):
    array = np.array(array, dtype=float)
    array[index] = value
    return array


def _bad_rotations():
    scaled = X_HOME.copy()
    scaled[:3, :3] *= 2.0
    reflected = X_HOME.copy()
    reflected[:3, 0] *= -1.0
    sheared = X_HOME.copy()
    sheared[0, 1] += 0.1
    bad_last_row = _with(X_HOME, (3, 0), 0.5)
    return [scaled, reflected, sheared, bad_last_row]


BAD_Q = [
    np.zeros(5),
    np.zeros(7),
    np.zeros((1, 6)),
    _with(np.zeros(6), 2, np.nan),
    _with(np.zeros(6), 0, np.inf),
    _with(np.zeros(6), 5, -np.inf),
]
BAD_X = [
    np.eye(3),
    np.eye(4)[None],
    _with(X_HOME, (0, 3), np.nan),
    _with(X_HOME, (1, 1), np.inf),
    *_bad_rotations(),
]
BAD_POSE = [
    np.zeros(5),
    np.zeros(7),
    np.zeros((6, 1)),
    _with(np.zeros(6), 4, np.nan),
    _with(np.zeros(6), 1, np.inf),
]


@pytest.mark.parametrize("q", BAD_Q)
@pytest.mark.parametrize("function", [fk, jacobian])
def test_bad_q(function, q):
    with pytest.raises(ValueError, match=r"\bq\b"):
        function(q)


@pytest.mark.parametrize(
    "q",
    [np.zeros(6), np.zeros((3, 5)), np.zeros((2, 3, 6)), _with(np.zeros((3, 6)), (1, 2), np.nan)],
)
def test_bad_q_batch(q):
    with pytest.raises(ValueError, match=r"\bq\b"):
        fk_batch(q)


@pytest.mark.parametrize("X", BAD_X)
@pytest.mark.parametrize(
    "function",
    [
        ik_all,
        lambda X: ik_nearest(X, np.zeros(6)),
        transform_to_pose,
        lambda X: ik_batch(np.asarray(X)[None]),
    ],
    ids=["ik_all", "ik_nearest", "transform_to_pose", "ik_batch"],
)
def test_bad_X(function, X):
    with pytest.raises(ValueError, match=r"\bX\b") as error:
        function(X)
    assert not isinstance(error.value, UnreachablePoseError)


def test_bad_X_batch_names_the_entry():
    X = np.stack([X_HOME, _bad_rotations()[0]])
    with pytest.raises(ValueError, match=r"X\[1\]"):
        ik_batch(X)
    with pytest.raises(ValueError, match=r"\bX\b"):
        ik_batch(X_HOME)


@pytest.mark.parametrize("pose", BAD_POSE)
def test_bad_pose(pose):
    with pytest.raises(ValueError, match=r"\bpose\b"):
        pose_to_transform(pose)


@pytest.mark.parametrize("q_near", BAD_Q[:2] + BAD_Q[3:])
@pytest.mark.parametrize("function", [ik_all, ik_nearest], ids=["ik_all", "ik_nearest"])
def test_bad_q_near(function, q_near):
    with pytest.raises(ValueError, match=r"\bq_near\b") as error:
        function(X_HOME, q_near)
    assert not isinstance(error.value, UnreachablePoseError)


@pytest.mark.parametrize(
    "function, argument, name",
    [
        (fk_batch, [[0.0] * 6, [0.0] * 5], "q"),
        (ik_batch, [X_HOME.tolist(), np.eye(3).tolist()], "X"),
        (ik_all, [[1, 0, 0, 0], [0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "X"),
        (transform_to_pose, "not a transform", "X"),
    ],
    ids=["fk_batch", "ik_batch", "ik_all", "transform_to_pose"],
)
def test_ragged_or_non_numeric_arguments_are_named(function, argument, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        function(argument)


# ---------------------------------------------------------------------------------------------
# 9. Lab 5's IK facts (docs/lab5-bell.md).


@pytest.mark.parametrize(
    "position, expected",
    [
        # Waypoint B.
        ((0.26, 0.15, 0.08), [0.5234, -1.2835, 0.0904, 0.0, 1.1927, 0.5234]),
        # The bell.
        ((0.28, -0.24, 0.08), [-0.7085, -1.4472, 0.5651, 0.0, 0.8826, -0.7085]),
    ],
    ids=["B", "bell"],
)
def test_spec_tool_down_ik(position, expected):
    # Tool down with roll = 1.57 (not pi/2): the 8e-4 rad tilt makes q4 about -1e-3 to -2e-3
    # instead of 0 and moves q6 by as much, hence the 2e-3 tolerance.
    X = pose_to_transform([*position, 1.57, 0.0, 0.0])
    solutions = ik_all(X)
    _assert_reproduces(X, solutions)
    assert np.abs(solutions - np.array(expected)).max(axis=1).min() <= 2e-3
    np.testing.assert_allclose(ik_nearest(X, np.zeros(6)), expected, rtol=0, atol=2e-3)
