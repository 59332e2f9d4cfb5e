"""The closed-form IK at the edges of its domain, against independent computations.

- Rotations that are rotations only to float32 rounding: the answers against the nearest
  rotation computed by SVD (the polar factor) and against the given matrix, fk by Drake's plant.
- The wrist centre on the base axis (joint 1 free): every pose built from joint positions
  within the limits must solve, and joint 1 must be the nearest value for which a solution
  exists, found here by scanning joint 1 with a feasibility test from the geometry alone
  (sin q5 is the cosine of the angle between the forearm and the tool axes).
- The stretched elbow: the number of solutions must not depend on rounding.
- Bad input: one-line errors that name the argument.
"""

import warnings

import numpy as np
import pytest

from anno_drake.arm import kinematics
from anno_drake.arm.kinematics import (
    ROTATION_TOLERANCE,
    UnreachablePoseError,
    fk_batch,
    ik_all,
    ik_batch,
    ik_nearest,
)
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmControlPlant

PI = np.pi
LIMIT_SLACK = 1e-12
CHECK_TOLERANCE = 1e-9 + 1e-15  # the IK's own fk check, and rounding between the measures

# The modified DH table of docs/arm.md, written out again: (alpha_{i-1}, a_{i-1}, d_i), offsets.
MDH = [(0.0, 0.0, 0.284), (PI / 2, 0.0, 0.0), (0.0, 0.225, 0.0), (PI / 2, 0.0, 0.2289),
       (-PI / 2, 0.0, 0.0), (PI / 2, 0.0, 0.055)]
OFFSETS = [0.0, PI / 2, 0.0, 0.0, -PI / 2, 0.0]


def _dh_frames(q) -> list[np.ndarray]:
    """DH frames 1 ... 6 in the base frame, as products of Rx(alpha) Tx(a) Rz(theta) Tz(d)."""
    X, frames = np.eye(4), []
    for (alpha, a, d), angle, offset in zip(MDH, q, OFFSETS, strict=True):
        ca, sa = np.cos(alpha), np.sin(alpha)
        ct, st = np.cos(angle + offset), np.sin(angle + offset)
        step = np.array([[ct, -st, 0.0, a], [ca * st, ca * ct, -sa, -sa * d],
                         [sa * st, sa * ct, ca, ca * d], [0.0, 0.0, 0.0, 1.0]])
        X = X @ step
        frames.append(X)
    return frames


@pytest.fixture(scope="module")
def drake_fk():
    """fk by Drake's plant of models/anno.sdf: q -> X_BE."""
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    world, ee = plant.world_frame(), plant.GetFrameByName(EE_FRAME_NAME)

    def fk(q) -> np.ndarray:
        plant.SetPositions(context, q)
        return plant.CalcRelativeTransform(context, world, ee).GetAsMatrix4()

    return fk


def _reference_fk(q) -> np.ndarray:
    """X_BE: the ee frame is DH frame 6 turned by Rx(-pi/2)."""
    return _dh_frames(q)[-1] @ np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0],
                                         [0.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


def _polar_rotation(M: np.ndarray) -> np.ndarray:
    """The rotation nearest to M (Frobenius), by SVD: U V^T (det > 0 for the M used here)."""
    U, _, Vt = np.linalg.svd(M)
    return U @ Vt


def _angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle of R_a^T R_b for rotations, from the Frobenius distance sqrt(8) sin(angle / 2)."""
    return 2.0 * np.arcsin(min(np.linalg.norm(R_a - R_b) / np.sqrt(8.0), 1.0))


def _within_limits(q) -> bool:
    q = np.asarray(q)
    return bool(np.all(q >= POSITION_LOWER - LIMIT_SLACK)
                and np.all(q <= POSITION_UPPER + LIMIT_SLACK))


# ---------------------------------------------------------------------------------------------
# 1. Rotations rounded to float32.


def _float32_poses(count: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))
    return q, fk_batch(q).astype(np.float32).astype(float)


def test_float32_rotations_solve_and_reproduce_the_target_to_its_rounding(drake_fk):
    q_all, X_all = _float32_poses(200, seed=1)
    defects = [np.abs(X[:3, :3].T @ X[:3, :3] - np.eye(3)).max() for X in X_all]
    # Not rotations to rounding, but accepted as rotations (the case this is about).
    assert min(defects) > 1e-12 and max(defects) < ROTATION_TOLERANCE
    for X, q, q_near in zip(X_all, q_all, [np.zeros(6), None] * 100, strict=True):
        answer = ik_nearest(X, q if q_near is None else q_near)
        assert _within_limits(answer)
        X_answer = drake_fk(answer)
        R_nearest = _polar_rotation(X[:3, :3])
        # The position as given, the rotation the nearest one to the given matrix ...
        assert np.linalg.norm(X_answer[:3, 3] - X[:3, 3]) <= CHECK_TOLERANCE
        assert _angle(X_answer[:3, :3], R_nearest) <= 2e-9
        # ... so the answer is as close to the float32 matrix as any rotation can be (within
        # the check), which is its rounding, below 1e-6.
        rounding = np.linalg.norm(R_nearest - X[:3, :3])
        assert rounding <= 1e-6
        assert np.linalg.norm(X_answer[:3, :3] - X[:3, :3]) <= rounding + 3e-9


def test_float32_rotations_in_ik_all_and_ik_batch():
    _, X_all = _float32_poses(200, seed=2)
    solutions, valid = ik_batch(X_all)
    assert valid.any(axis=1).all()
    for X, rows, flags in zip(X_all, solutions, valid, strict=True):
        R_nearest = _polar_rotation(X[:3, :3])
        every = ik_all(X)
        # The same solutions: every one of ik_all a valid batch row and the reverse.
        difference = np.abs(every[:, None] - rows[flags][None]).max(axis=-1)
        assert difference.min(axis=1).max() <= 1e-9 and difference.min(axis=0).max() <= 1e-9
        for q in every:
            X_q = _reference_fk(q)
            assert np.linalg.norm(X_q[:3, 3] - X[:3, 3]) <= CHECK_TOLERANCE
            assert _angle(X_q[:3, :3], R_nearest) <= 2e-9


def test_nearest_rotation_is_the_polar_factor():
    # Random rotations disturbed by random matrices, up to 2.5e-7 an entry (defects up to the
    # accepted 1e-6): the two Newton-Schulz steps must reach the SVD's polar factor to the
    # SVD's own rounding (its U V^T is orthonormal to 2e-15 only; one step would leave 2e-13)
    # and be orthonormal to rounding.
    rng = np.random.default_rng(3)
    q = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(300, 6))
    R_all = fk_batch(q)[:, :3, :3] + rng.uniform(-1, 1, (300, 3, 3)) * rng.choice(
        [1e-11, 1e-9, 1e-7, 2.5e-7], (300, 1, 1)
    )
    for R in R_all:
        rows = tuple(tuple(row) for row in R.tolist())
        inexact, defects = kinematics._check_transforms(rows, [0.0, 0.0, 0.0, 1.0], "X")
        assert inexact
        nearest = np.array(kinematics._nearest_rotation(rows, defects))
        assert np.abs(nearest - _polar_rotation(R)).max() <= 1e-14
        assert np.abs(nearest.T @ nearest - np.eye(3)).max() <= 1e-15
    # The same on arrays, entry by entry.
    columns = tuple(tuple(R_all[:, i, j] for j in range(3)) for i in range(3))
    inexact, defects = kinematics._check_transforms(
        columns, (np.zeros(300), np.zeros(300), np.zeros(300), np.ones(300)), "X"
    )
    assert inexact.all()
    nearest = np.array(kinematics._nearest_rotation(columns, defects)).transpose(2, 0, 1)
    assert np.abs(nearest - np.array([_polar_rotation(R) for R in R_all])).max() <= 1e-14


def test_exact_rotations_are_used_as_given():
    # Rotations fk computes are rotations to rounding: solved as they are, so the answers are
    # those of the rotation itself (the check against the nearest rotation would find the same).
    rng = np.random.default_rng(4)
    X_all = fk_batch(rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(200, 6)))
    for X in X_all:
        rows = tuple(tuple(row) for row in X[:3, :3].tolist())
        inexact, _ = kinematics._check_transforms(rows, [0.0, 0.0, 0.0, 1.0], "X")
        assert not inexact
    columns = tuple(tuple(X_all[:, i, j] for j in range(3)) for i in range(3))
    inexact, _ = kinematics._check_transforms(columns, tuple(X_all[:, 3].T), "X")
    assert inexact is None


@pytest.mark.parametrize("scale, accepted", [(0.9, True), (1.1, False)])
def test_the_rotation_tolerance_is_where_the_check_says(scale, accepted):
    # One entry moved so that |R^T R - I| is just below or just above the tolerance: below it
    # the pose solves (against the nearest rotation), above it the error names the defect.
    X = fk_batch(np.array([[0.3, -0.2, 0.5, 0.4, 1.0, 0.2]]))[0]
    X[0, 0] += scale * ROTATION_TOLERANCE / (2 * X[0, 0])  # (R^T R)_00 - 1 = 2 R_00 dR_00
    defect = np.abs(X[:3, :3].T @ X[:3, :3] - np.eye(3)).max()
    assert defect == pytest.approx(scale * ROTATION_TOLERANCE, rel=1e-3)
    calls = [ik_all, lambda X: ik_nearest(X, np.zeros(6)), lambda X: ik_batch(X[None])]
    for call in calls:
        if accepted:
            call(X)
        else:
            with pytest.raises(ValueError, match=r"X(\[0\])? does not hold a rotation matrix "
                                                 r"\(\|R\^T R - I\| = 1\.10e-06"):
                call(X)
    if accepted:
        q = ik_nearest(X, np.zeros(6))
        assert _angle(_reference_fk(q)[:3, :3], _polar_rotation(X[:3, :3])) <= 2e-9


# ---------------------------------------------------------------------------------------------
# 2. The wrist centre on the base axis: joint 1 free.

A2, D4 = 0.225, 0.2289


def _on_axis_q2(q3: np.ndarray) -> np.ndarray:
    """Joint 2 that puts the wrist centre on the base axis for these q3, by Newton on its
    distance from the axis, -A2 sin q2 + D4 cos(q2 + q3) (the upper arm at q2 + pi/2)."""
    q2 = np.zeros_like(q3)
    for _ in range(30):
        value = -A2 * np.sin(q2) + D4 * np.cos(q2 + q3)
        slope = -A2 * np.cos(q2) - D4 * np.sin(q2 + q3)
        q2 -= value / slope
    return q2


def _on_axis_joint_vectors(rng: np.random.Generator, count: int) -> np.ndarray:
    """Joint vectors within the limits with the wrist centre on the base axis; half of them
    with q5 within 0.05 rad of a limit, where many values of joint 1 put it outside."""
    q = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))
    half = count // 2
    near_limit = np.where(rng.random(half) < 0.5, POSITION_LOWER[4] + rng.uniform(0, 0.05, half),
                          POSITION_UPPER[4] - rng.uniform(0, 0.05, half))
    q[:half, 4] = near_limit
    q[:, 1] = _on_axis_q2(q[:, 2])
    assert np.all((q[:, 1] >= POSITION_LOWER[1]) & (q[:, 1] <= POSITION_UPPER[1]))
    return q


def _joint_1_room(q, X):
    """A function of the cosines and sines of joint-1 values: how far each is from admitting
    no solution within the limits (>= 0 where it admits one), from geometry.

    On the axis the two elbows are (q2, q3) and (-q2, pi - q3), whatever joint 1. Turning joint 1
    turns the forearm axis z4 about the base z axis, and sin q5 = z4 . z6 with z6 the tool axis
    (DH frame 6's z, the ee's -y). The two wrist solutions are q5 = asin(s) and pi - asin(s):
    one is within joint 5's limits [-0.7854, 3.9270] exactly when s >= sin(3.9270); the room
    is s - sin(3.9270). Joints 4 and 6 span a whole turn.
    """
    z6 = -X[:3, 1]
    terms = []  # of s = a cos(q1) + b sin(q1) + c, one (a, b, c) an elbow within the limits
    for q2, q3 in ((q[1], q[2]), (-q[1], PI - q[2])):
        if (POSITION_LOWER[1] <= q2 <= POSITION_UPPER[1]
                and POSITION_LOWER[2] <= q3 <= POSITION_UPPER[2]):
            z4 = _dh_frames([0.0, q2, q3, 0.0, 0.0, 0.0])[3][:3, 2]
            terms.append((z4[0] * z6[0] + z4[1] * z6[1], z4[0] * z6[1] - z4[1] * z6[0],
                          z4[2] * z6[2]))

    def room(cos_q1: np.ndarray, sin_q1: np.ndarray) -> np.ndarray:
        sines = [a * cos_q1 + b * sin_q1 + c for a, b, c in terms]
        return np.max(sines, axis=0) - np.sin(POSITION_UPPER[4])

    return room


def test_on_axis_every_pose_solves_with_the_nearest_joint_1(drake_fk):
    rng = np.random.default_rng(21)
    count = 2000
    q_all = _on_axis_joint_vectors(rng, count)
    X_all = fk_batch(q_all)
    wrist = X_all[:, :3, 3] + 0.055 * X_all[:, :3, 1]
    assert np.hypot(wrist[:, 0], wrist[:, 1]).max() <= 1e-15
    # References: q = 0; anywhere within the limits; a third with joint 1 where the scan
    # below finds no solution (where there is such a joint 1).
    q_near_all = np.zeros((count, 6))
    q_near_all[1::3] = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=q_near_all[1::3].shape)
    grid = np.linspace(-PI, PI, 4_001)
    step = grid[1] - grid[0]
    cos_sin_grid = (np.cos(grid), np.sin(grid))
    moved = 0
    for index, (q, X, q_near) in enumerate(zip(q_all, X_all, q_near_all, strict=True)):
        room = _joint_1_room(q, X)
        feasible = room(*cos_sin_grid) >= 0.0
        if index % 3 == 2 and not feasible.all():
            q_near[0] = rng.choice(grid[~feasible])
        # A solution exists (q itself): each function must find one.
        answer = ik_nearest(X, q_near)
        assert _within_limits(answer)
        X_answer = drake_fk(answer)
        assert np.linalg.norm(X_answer[:3, 3] - X[:3, 3]) <= CHECK_TOLERANCE
        assert _angle(X_answer[:3, :3], X[:3, :3]) <= 2e-9
        every = ik_all(X, q_near=q_near)
        np.testing.assert_array_equal(answer, every[0])
        # Joint 1 of the solutions against the scan: none nearer to q_near's than the nearest
        # feasible value, and one that near. (Distances within the limits, which the joint
        # cannot pass: from 3 to -3 is 6 rad, not 0.28.)
        nearest_gap = np.abs(grid[feasible] - q_near[0]).min()
        solution_gaps = np.abs(every[:, 0] - q_near[0])
        assert solution_gaps.min() <= nearest_gap + step
        assert solution_gaps.min() >= nearest_gap - step
        # Kept where it admits a solution, by a margin beyond the rounding of either side.
        room_near = room(np.cos(q_near[0]), np.sin(q_near[0]))
        if room_near > 1e-9:
            assert solution_gaps.min() == 0.0
        elif room_near < -1e-9:
            assert solution_gaps.min() > 0.0
            moved += 1
    # Both kinds, in numbers (with q_near = 0 about 7 poses in 2,000 of uniform q need a move).
    assert 100 < moved < count - 100
    # ik_batch with q_near, per pose and one for all, finds them too.
    for q_near in (q_near_all, np.zeros(6)):
        solutions, valid = ik_batch(X_all, q_near=q_near)
        assert valid.any(axis=1).all()
        X_valid = fk_batch(solutions[valid])
        X_target = np.repeat(X_all, valid.sum(axis=1), axis=0)
        assert np.linalg.norm(X_valid[:, :3, 3] - X_target[:, :3, 3], axis=1).max() <= 1e-9


def test_on_axis_ik_batch_uses_the_joint_1_of_ik_all():
    rng = np.random.default_rng(22)
    q_all = _on_axis_joint_vectors(rng, 400)
    X_all = fk_batch(q_all)
    q_near_all = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(400, 6))
    solutions, valid = ik_batch(X_all, q_near=q_near_all)
    for X, q_near, rows, flags in zip(X_all, q_near_all, solutions, valid, strict=True):
        every = ik_all(X, q_near=q_near)
        batch = rows[flags]
        difference = np.abs(np.remainder(every[:, None] - batch[None] + PI, 2 * PI) - PI)
        assert difference.max(axis=-1).min(axis=1).max() <= 1e-9
        assert difference.max(axis=-1).min(axis=0).max() <= 1e-9


def test_on_axis_with_no_joint_1_that_helps():
    # The arm straight up (q2 = 0, q3 = pi/2): the forearm lies along the base axis, so joint 1
    # only turns it about itself (which joint 4 takes up) and q5 is the same for every joint 1.
    # At q5 = 4.3 both wrist solutions (4.3 and pi - 4.3) are outside joint 5's limits.
    X = _reference_fk([0.3, 0.0, PI / 2, 0.4, 4.3, 0.2])
    assert ik_all(X).shape == (0, 6)
    assert not ik_batch(X[None])[1].any()
    with pytest.raises(UnreachablePoseError, match="joint 1's axis") as error:
        ik_nearest(X, np.zeros(6))
    assert "\n" not in str(error.value)
    assert "q5 = 4.3000" in str(error.value)


# ---------------------------------------------------------------------------------------------
# 3. The stretched elbow.


def _stretched_joint_vectors(rng: np.random.Generator, count: int) -> np.ndarray:
    """Joint vectors 0.01 rad or more inside the limits (joint 2 within 1.5 of 0), so that
    every branch near q3 = pi/2 is within the limits on both elbows."""
    q = rng.uniform(POSITION_LOWER + 0.01, POSITION_UPPER - 0.01, size=(count, 6))
    q[:, 1] = rng.uniform(-1.5, 1.5, count)
    return q


@pytest.mark.parametrize("delta", [1e-12, -1e-12, 1e-10, -1e-10, 1e-8, -1e-8, 1.5e-7, -1.5e-7])
def test_stretched_elbow_branches_are_one_solution(delta):
    # The elbow bent by delta from straight (q3 = pi/2 + delta): closer to straight than
    # rounding can tell, so the two elbow branches are one, whatever the rounding made of the
    # pose. The count is that of the exactly straight arm (4 here: both shoulders, both
    # wrists), the elbow straight, and fk of the answers reproduces the pose to what straightening
    # the elbow moves the wrist centre, A2 D4 (1 - cos delta) / (A2 + D4) <= 1.3e-15 m (plus
    # rounding), the rotation to rounding.
    rng = np.random.default_rng(31)
    q_all = _stretched_joint_vectors(rng, 150)
    for q in q_all:
        straight = q.copy()
        straight[2] = PI / 2
        q[2] = PI / 2 + delta
        X = _reference_fk(q)
        solutions = ik_all(X)
        assert len(solutions) == len(ik_all(_reference_fk(straight))) == 4
        assert np.all(solutions[:, 2] == PI / 2)
        for solution in solutions:
            X_solution = _reference_fk(solution)
            assert np.linalg.norm(X_solution[:3, 3] - X[:3, 3]) <= 3e-15
            assert _angle(X_solution[:3, :3], X[:3, :3]) <= 3e-15
    # ik_batch reports both elbow branches (b and b + 2), equal.
    X_all = fk_batch(q_all)
    solutions, valid = ik_batch(X_all)
    for shoulder in (0, 4):
        for wrist in (0, 1):
            np.testing.assert_array_equal(solutions[:, shoulder + wrist],
                                          solutions[:, shoulder + 2 + wrist])
            np.testing.assert_array_equal(valid[:, shoulder + wrist],
                                          valid[:, shoulder + 2 + wrist])


@pytest.mark.parametrize("delta", [1e-6, -1e-6, 1e-5])
def test_bent_elbow_branches_stay_apart(delta):
    # Bent by more than rounding can hide: two elbow branches, pi/2 + delta and pi/2 - delta,
    # and twice the count of the straight arm. (|q3 - pi/2| = cos theta3 from sqrt(1 - sin^2),
    # to about the rounding of sin theta3 divided by delta: 3e-15 / delta.)
    rng = np.random.default_rng(32)
    for q in _stretched_joint_vectors(rng, 150):
        q[2] = PI / 2 + delta
        X = _reference_fk(q)
        solutions = ik_all(X)
        assert len(solutions) == 8
        np.testing.assert_allclose(np.abs(solutions[:, 2] - PI / 2), abs(delta), rtol=0,
                                   atol=3e-15 / abs(delta))
        for solution in solutions:
            assert np.linalg.norm(_reference_fk(solution)[:3, 3] - X[:3, 3]) <= 1e-14


def test_stretched_elbow_counts_are_consistent_over_many_poses():
    # The case: 2,000 poses fk makes at q3 = pi/2 gave 4 or 8 solutions by rounding.
    rng = np.random.default_rng(33)
    q_all = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(2000, 6))
    q_all[:, 2] = PI / 2
    X_all = fk_batch(q_all)
    solutions, valid = ik_batch(X_all)
    # Both elbow branches valid or neither, and equal.
    np.testing.assert_array_equal(valid[:, [0, 1, 4, 5]], valid[:, [2, 3, 6, 7]])
    np.testing.assert_array_equal(solutions[:, [0, 1, 4, 5]], solutions[:, [2, 3, 6, 7]])
    counts = np.array([len(ik_all(X)) for X in X_all])
    assert counts.max() <= 4
    # ik_all counts each pair once: its count is half ik_batch's valid branches.
    np.testing.assert_array_equal(2 * counts, valid.sum(axis=1))


# ---------------------------------------------------------------------------------------------
# 4. Bad input: one line, naming the value.

X_GOOD = _reference_fk([0.3, -0.2, 0.5, 0.4, 1.0, 0.2])


def _changed(index, value, X=X_GOOD):
    X = np.array(X, dtype=float)
    X[index] = value
    return X


def _overflowing():
    # Entries so large that R^T R overflows (inf - inf = nan among its entries).
    X = np.eye(4)
    X[:2, :2] = [[1e200, 1e200], [-1e200, 1e200]]
    return X


def _reflection():
    X = X_GOOD.copy()
    X[:3, 0] *= -1.0
    return X


BAD_TRANSFORMS = [
    (_changed((0, 3), np.nan), r"X(\[0\])? must be finite"),
    (_changed((2, 2), -np.inf), r"X(\[0\])? must be finite"),
    (_reflection(), r"X(\[0\])? does not hold a rotation matrix .*det = -1\.000"),
    (_overflowing(), r"X(\[0\])? does not hold a rotation matrix \(\|R\^T R - I\| = inf"),
    (_changed((3, 2), 1e-9), r"X must have \[0, 0, 0, 1\] as its last row"),
]


@pytest.mark.parametrize("X, message", BAD_TRANSFORMS,
                         ids=["nan", "inf", "reflection", "overflow", "last row"])
@pytest.mark.parametrize("function", ["ik_all", "ik_nearest", "ik_batch", "transform_to_pose"])
def test_bad_transforms_give_one_line(function, X, message):
    call = {
        "ik_all": ik_all,
        "ik_nearest": lambda X: ik_nearest(X, np.zeros(6)),
        "ik_batch": lambda X: ik_batch(X[None]),
        "transform_to_pose": kinematics.transform_to_pose,
    }[function]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy warnings beside the error
        with pytest.raises(ValueError, match=message) as error:
            call(X)
    assert "\n" not in str(error.value)
    assert not isinstance(error.value, UnreachablePoseError)


def test_non_finite_batch_entries_are_named():
    X = fk_batch(np.zeros((4, 6)))
    X[2, 1, 3] = np.nan
    with pytest.raises(ValueError, match=r"X must be finite, got X\[2\] = \[\[.*nan") as error:
        ik_batch(X)
    assert "\n" not in str(error.value)
    q = np.zeros((3, 6))
    q[1, 4] = -np.inf
    with pytest.raises(ValueError, match=r"q must be finite, got q\[1\] = \[0\.0, .*-inf"):
        fk_batch(q)


@pytest.mark.parametrize("shape", [(3, 3), (4, 4, 1), (16,)])
def test_wrong_shapes_give_one_line(shape):
    for call, name in ((ik_all, r"X must have shape \(4, 4\)"),
                       (lambda X: ik_nearest(X, np.zeros(6)), r"X must have shape \(4, 4\)"),
                       (ik_batch, r"X must have shape \(N, 4, 4\)")):
        with pytest.raises(ValueError, match=name + f", got {shape}".replace("(", r"\(")
                           .replace(")", r"\)")) as error:
            call(np.zeros(shape))
        assert "\n" not in str(error.value)


def test_huge_positions_are_out_of_reach_without_warnings():
    X = _changed((slice(0, 3), 3), 1e300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not ik_batch(X[None])[1].any()
        assert ik_all(X).shape == (0, 6)
        with pytest.raises(UnreachablePoseError, match="out of reach") as error:
            ik_nearest(X, np.zeros(6))
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(
    "q_near, message",
    [
        (np.zeros(5), r"q_near must have shape \(6,\) or \(3, 6\) \(one per pose\), got \(5,\)"),
        (np.zeros((2, 6)), r"got \(2, 6\)"),
        (np.zeros((3, 6, 1)), r"got \(3, 6, 1\)"),
        (_changed((1, 4), np.nan, np.zeros((3, 6))), r"q_near must be finite, got q_near\[1\]"),
        (_changed(2, np.inf, np.zeros(6)), r"q_near must be finite"),
        ("home", r"q_near must be numeric, got 'home'"),
    ],
)
def test_bad_batch_references_give_one_line(q_near, message):
    with pytest.raises(ValueError, match=message) as error:
        ik_batch(np.stack([X_GOOD] * 3), q_near=q_near)
    assert "\n" not in str(error.value)


# ---------------------------------------------------------------------------------------------
# 5. ik_batch's q_near.


def test_ik_batch_reference_means_what_it_means_in_ik_all():
    # Random poses and poses at the wrist singularity (joint 4 from q_near) and at joint 1's
    # limits (two representatives), with a reference each: ik_batch's valid branches are
    # ik_all's solutions for that reference, the same representatives.
    rng = np.random.default_rng(41)
    q_all = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(300, 6))
    q_all[:100, 4] = PI / 2  # wrist singular
    q_all[100:150, 0] = rng.choice([-PI, PI], 50)
    X_all = fk_batch(q_all)
    q_near_all = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(300, 6))
    solutions, valid = ik_batch(X_all, q_near=q_near_all)
    for X, q_near, rows, flags in zip(X_all, q_near_all, solutions, valid, strict=True):
        every = ik_all(X, q_near=q_near)
        difference = np.abs(every[:, None] - rows[flags][None]).max(axis=-1)
        # (1e-6: at the wrist singularity q4 and q6 are ill-conditioned between the paths.)
        assert difference.min(axis=1).max() <= 1e-6
        assert difference.min(axis=0).max() <= 1e-6
    # One reference for all is the same as that reference for each, bit for bit; none is q = 0.
    for q_near in (q_near_all[0], np.zeros(6)):
        np.testing.assert_array_equal(ik_batch(X_all, q_near=q_near)[0],
                                      ik_batch(X_all, q_near=np.tile(q_near, (300, 1)))[0])
    np.testing.assert_array_equal(ik_batch(X_all)[0], ik_batch(X_all, q_near=np.zeros(6))[0])
    # At the wrist singularity joint 4 follows the reference.
    assert np.any(np.abs(solutions[:100, :, 3] - q_near_all[:100, None, 3]) < 1e-12)
