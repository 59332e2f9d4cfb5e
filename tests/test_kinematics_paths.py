"""The two evaluation paths of `anno_drake.arm.kinematics` against each other and against a
candidate search: one pose on Python floats (`ik_all`, `ik_nearest`), many on numpy arrays
(`ik_batch`), processed in chunks; `ik_nearest` solves only the branches that can be nearest,
a wrist angle at a time, and confirms only the nearest by the forward kinematics.
"""

import numpy as np
import pytest

from anno_drake.arm import kinematics
from anno_drake.arm.kinematics import UnreachablePoseError, fk_batch, ik_all, ik_batch, ik_nearest
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER

PI = np.pi
LIMIT_TOLERANCE = 1e-12


def _candidate_wrap(q: float, q_near: float, joint: int) -> tuple[float, bool]:
    """The representative q + 2 pi k, k = -2 ... 2, within the joint's limits nearest to
    q_near, by trying every k; (nan, False) if there is none."""
    lower = POSITION_LOWER[joint] - LIMIT_TOLERANCE
    upper = POSITION_UPPER[joint] + LIMIT_TOLERANCE
    inside = [q + 2 * PI * k for k in range(-2, 3) if lower <= q + 2 * PI * k <= upper]
    if not inside:
        return float("nan"), False
    return min(inside, key=lambda candidate: abs(candidate - q_near)), True


def _clamped(q_near: float, joint: int) -> float:
    return kinematics._ScalarMath.clip(q_near, kinematics._NEAR_LOWER[joint],
                                       kinematics._NEAR_UPPER[joint])


@pytest.mark.parametrize("joint", range(6))
def test_wrap_matches_a_candidate_search(joint):
    rng = np.random.default_rng(joint)
    q = rng.uniform(-8.0, 8.0, size=2000)
    q_near = np.concatenate([rng.uniform(POSITION_LOWER[joint], POSITION_UPPER[joint], 1000),
                             rng.uniform(-30.0, 30.0, 1000)])
    near = np.array([_clamped(value, joint) for value in q_near])
    array_wrapped, array_inside = kinematics._ArrayMath.wrap(q, near, joint)
    array_inside = np.broadcast_to(array_inside, q.shape)
    for i in range(q.size):
        expected, expected_inside = _candidate_wrap(q[i], q_near[i], joint)
        wrapped, inside = kinematics._ScalarMath.wrap(float(q[i]), float(near[i]), joint)
        assert inside == expected_inside == array_inside[i]
        if inside:
            assert wrapped == pytest.approx(expected, abs=1e-14)
            assert wrapped == array_wrapped[i]  # the same arithmetic
        else:  # the representative nearest the limits' middle
            middle = 0.5 * (POSITION_LOWER[joint] + POSITION_UPPER[joint])
            assert abs(wrapped - middle) <= PI + 1e-12
            assert array_wrapped[i] == pytest.approx(wrapped, abs=1e-12)


def _hard_joint_vectors(rng: np.random.Generator, count: int) -> np.ndarray:
    """Random joint vectors, a quarter each at or near the wrist and elbow singularities and
    at the joint-limit boundaries of joints 1, 4 and 6 (where two representatives fit)."""
    q = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))
    quarter = count // 4
    q[:quarter, 4] = PI / 2 + rng.choice([0.0, 1e-12, -1e-9, 1e-8, 1e-6], quarter)
    q[quarter:2 * quarter, 2] = PI / 2 + rng.choice([0.0, 1e-10, -1e-8], quarter)
    q[2 * quarter:3 * quarter, [0, 3, 5]] = rng.choice([-PI, PI, 3.1416], (quarter, 3))
    return q


def test_ik_all_agrees_with_ik_batch_on_hard_poses():
    rng = np.random.default_rng(11)
    q_all = _hard_joint_vectors(rng, 400)
    X_all = fk_batch(q_all)
    batch_solutions, batch_valid = ik_batch(X_all)
    for X, rows, valid in zip(X_all, batch_solutions, batch_valid, strict=True):
        solutions = ik_all(X)
        batch = rows[valid]
        assert len(solutions) >= 1 and len(batch) >= 1
        # Every solution is a valid batch row and every valid batch row is one of the
        # solutions (up to the duplicates ik_all drops), modulo 2 pi at the limits of joints
        # 1, 4 and 6; near the singularities q4 and q6 are ill-conditioned, hence 1e-6.
        difference = np.abs(solutions[:, None] - batch[None])
        difference = np.minimum(difference, np.abs(difference - 2 * PI)).max(axis=-1)
        assert difference.min(axis=1).max() <= 1e-6
        assert difference.min(axis=0).max() <= 1e-6


def test_ik_nearest_is_the_first_of_ik_all_for_any_reference():
    # ik_nearest solves a wrist pair only while its arm angles alone are no farther from
    # q_near than the best branch so far; ik_all solves and sorts every branch.
    rng = np.random.default_rng(12)
    q_all = _hard_joint_vectors(rng, 400)
    q_near_all = np.concatenate([
        q_all[:100] + rng.normal(scale=0.01, size=(100, 6)),
        rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(200, 6)),
        rng.uniform(-20.0, 20.0, size=(100, 6)),
    ])
    for q, q_near in zip(q_all, q_near_all, strict=True):
        X = kinematics.fk(q)
        np.testing.assert_array_equal(ik_nearest(X, q_near), ik_all(X, q_near=q_near)[0])


def _edge_transforms(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(joint vectors, shape (count, 6); ee transforms, fk of them): a sixth of them as
    `_hard_joint_vectors`, a sixth at joint limits, a sixth with the wrist centre on or next to
    the base axis, a sixth moved radially to or past the edge of the workspace, and a sixth
    with a rotation that is one only to 3e-9 or 1e-8 (accepted as one, and solved for the
    rotation nearest to it)."""
    sixth = count // 6
    q = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))
    q[:sixth] = _hard_joint_vectors(rng, sixth)
    at_limit = rng.random((sixth, 6)) < 0.5
    q[sixth:2 * sixth] = np.where(
        at_limit, np.where(rng.random((sixth, 6)) < 0.5, POSITION_LOWER, POSITION_UPPER),
        q[sixth:2 * sixth],
    ) + rng.choice([0.0, 1e-13, -1e-13, 1e-9], (sixth, 6))
    # q2 = 0 and q3 = pi/2: the arm straight up, the wrist centre on joint 1's axis.
    q[2 * sixth:3 * sixth, 1] = rng.choice([0.0, 1e-13, -1e-10, 1e-7], sixth)
    q[2 * sixth:3 * sixth, 2] = PI / 2
    X = fk_batch(q)
    moved = X[3 * sixth:4 * sixth]
    wrist = moved[:, :3, 3] + kinematics._D6 * moved[:, :3, 1] - [0.0, 0.0, kinematics._H1]
    scale = (kinematics._A2 + kinematics._D4) / np.linalg.norm(wrist, axis=1) * rng.choice(
        [1.0 - 1e-9, 1.0 - 1e-13, 1.0, 1.0 + 1e-13, 1.0 + 1e-6, 1.3], sixth
    )
    moved[:, :3, 3] += (scale[:, None] - 1.0) * wrist
    rows, columns = rng.integers(0, 3, (2, sixth))
    X[np.arange(4 * sixth, 5 * sixth), rows, columns] += rng.choice(
        [-1e-8, -3e-9, 3e-9, 3e-9, 1e-8], sixth
    )
    return q, X


def test_ik_nearest_is_the_first_of_ik_all_and_reproduces_the_pose():
    # On 3000 poses and a reference each: near the joint vector of the pose (or of the pose
    # before it was moved), anywhere within the limits, or far outside them. Equal bit for
    # bit: the same branch, the same angles.
    rng = np.random.default_rng(14)
    count = 3000
    q_all, X_all = _edge_transforms(rng, count)
    q_near_all = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))
    q_near_all[::3] = rng.uniform(-20.0, 20.0, size=q_near_all[::3].shape)
    q_near_all[1::3] = q_all[1::3] + rng.normal(scale=0.01, size=q_near_all[1::3].shape)
    solutions = []
    for X, q_near in zip(X_all, q_near_all, strict=True):
        expected = ik_all(X, q_near=q_near)
        if len(expected):
            q = ik_nearest(X, q_near)
            np.testing.assert_array_equal(q, expected[0])
            solutions.append((q, X))
        else:
            with pytest.raises(UnreachablePoseError):
                ik_nearest(X, q_near)
    assert count // 2 < len(solutions) < count  # both kinds, in numbers
    q, X = map(np.array, zip(*solutions))
    assert np.all(q >= POSITION_LOWER - LIMIT_TOLERANCE)
    assert np.all(q <= POSITION_UPPER + LIMIT_TOLERANCE)
    X_q = fk_batch(q)
    assert np.linalg.norm(X_q[:, :3, 3] - X[:, :3, 3], axis=1).max() <= 1e-9 + 1e-15
    # Against the rotations nearest to the targets' (the polar factors, by SVD).
    U, _, Vt = np.linalg.svd(X[:, :3, :3])
    R = np.swapaxes(X_q[:, :3, :3], 1, 2) @ (U @ Vt)
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]])
    trace = np.trace(R, axis1=1, axis2=2)
    angle = np.arctan2(0.5 * np.linalg.norm(skew, axis=0), 0.5 * (trace - 1.0))
    assert angle.max() <= 1e-9 + 1e-15


def test_ik_nearest_falls_back_to_the_nearest_confirmed_branch(monkeypatch):
    # The forward kinematics rejects a branch within the limits only at the edges (the reach
    # clipped); here it is made to reject ik_nearest's own answer, and the next one must again
    # be ik_all's first (or none, ik_nearest raising).
    rng = np.random.default_rng(15)
    _, X_all = _edge_transforms(rng, 300)
    q_near_all = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(300, 6))
    reproduces = kinematics._reproduces
    rejected = set()
    monkeypatch.setattr(kinematics, "_reproduces",
                        lambda q, R, p: tuple(q) not in rejected and reproduces(q, R, p))
    fallbacks = 0
    for X, q_near in zip(X_all, q_near_all, strict=True):
        rejected.clear()
        try:
            rejected.add(tuple(ik_nearest(X, q_near).tolist()))
        except UnreachablePoseError:
            continue
        expected = ik_all(X, q_near=q_near)
        if len(expected):
            np.testing.assert_array_equal(ik_nearest(X, q_near), expected[0])
            fallbacks += 1
        else:
            with pytest.raises(UnreachablePoseError, match="joint limit|no branch"):
                ik_nearest(X, q_near)
    assert fallbacks > 100


def test_ik_nearest_with_a_reference_too_far_for_the_distances():
    # Squares of 1e200 overflow: every branch is infinitely far, and the tie goes to the lower
    # branch index, as in ik_all.
    X = kinematics.fk([0.3, -0.2, 0.5, 0.4, 1.0, 0.2])
    for q_near in ([1e200] * 6, [1e200, -1e200, 0.0, 0.0, 0.0, 1e200]):
        np.testing.assert_array_equal(ik_nearest(X, q_near), ik_all(X, q_near=q_near)[0])


def test_ik_batch_is_independent_of_its_chunks():
    rng = np.random.default_rng(13)
    chunk = kinematics._BATCH_CHUNK
    q_all = _hard_joint_vectors(rng, 2 * chunk + 17)
    X_all = fk_batch(q_all)
    solutions, valid = ik_batch(X_all)
    edges = [0, 1, chunk - 1, chunk, chunk + 1, 2 * chunk + 16]
    for index in [*edges, *rng.integers(0, 2 * chunk, 30)]:
        single_solutions, single_valid = ik_batch(X_all[index:index + 1])
        np.testing.assert_array_equal(single_solutions[0], solutions[index])
        np.testing.assert_array_equal(single_valid[0], valid[index])


def test_ik_batch_names_a_bad_entry_in_a_later_chunk():
    X = fk_batch(np.zeros((kinematics._BATCH_CHUNK + 10, 6)))
    X[kinematics._BATCH_CHUNK + 3, :3, :3] *= 2.0
    with pytest.raises(ValueError, match=rf"X\[{kinematics._BATCH_CHUNK + 3}\]"):
        ik_batch(X)


@pytest.mark.parametrize("joint", range(6))
@pytest.mark.parametrize("q_near", [0.0, -0.5, 2.5, -7.0, 12.0])
def test_array_wrap_with_one_reference_matches_the_scalar_wrap(joint, q_near):
    # One reference for the whole array (as ik_batch's q = 0): the array wrap may skip the
    # shifts altogether, or take the joint's middle instead of near; the answers are the
    # scalar wrap's, angle by angle, whichever way a whole array goes.
    rng = np.random.default_rng(100 + joint)
    lower, upper = POSITION_LOWER[joint], POSITION_UPPER[joint]
    middle = 0.5 * (lower + upper)
    edges = np.array([lower, upper, middle - PI, middle + PI, -PI, PI, 0.0])
    edges = np.concatenate([edges, edges + 1e-12, edges - 1e-12, edges + 2 * PI, edges - 2 * PI])
    samples = [
        rng.uniform(-PI, PI, 500), rng.uniform(lower, upper, 500),
        rng.uniform(middle - 3.1, middle + 3.1, 500), rng.uniform(-9.0, 9.0, 500),
        rng.uniform(-40.0, 40.0, 500), edges, np.clip(edges, lower, upper),
        np.clip(edges, -PI, PI), np.clip(edges, lower, middle), np.clip(edges, middle, upper),
        middle + np.array([PI + 1e-9, 3.15, 0.0]), middle - np.array([PI + 1e-9, 3.15, 0.0]),
        np.array([middle]),
    ]
    for q in samples:
        wrapped, inside = kinematics._ArrayMath.wrap(q, q_near, joint)
        inside = np.broadcast_to(inside, q.shape)
        for i in range(q.size):
            expected, expected_inside = kinematics._ScalarMath.wrap(float(q[i]), q_near, joint)
            assert inside[i] == expected_inside
            if expected_inside:
                assert wrapped[i] == expected
            else:
                assert wrapped[i] == pytest.approx(expected, abs=1e-12)


def test_array_abs_angle_matches_the_scalar_one():
    rng = np.random.default_rng(19)
    for angles in (rng.uniform(-PI, PI, 1000), rng.uniform(-20.0, 20.0, 1000),
                   np.array([PI, -PI, 0.0, 3.1416, -3.1416, 2 * PI, 3 * PI]),
                   np.array([3.2, -3.25, 1.0])):
        expected = [kinematics._ScalarMath.abs_angle(angle) for angle in angles.tolist()]
        np.testing.assert_allclose(kinematics._ArrayMath.abs_angle(angles), expected,
                                   rtol=0, atol=1e-15)


def test_array_cos_sin_is_accurate():
    angles = np.concatenate([
        np.random.default_rng(16).uniform(-20.0, 20.0, 100_000),
        [0.0, -0.0, PI, -PI, PI / 2, -PI / 2, 2 * PI, 1e-300, 3.1416, -3.1416],
    ])
    cos, sin = kinematics._ArrayMath.cos_sin(angles)
    np.testing.assert_allclose(cos, np.cos(angles), rtol=0, atol=5e-16)
    np.testing.assert_allclose(sin, np.sin(angles), rtol=0, atol=5e-16)


def _rotation_about(axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rodrigues' formula for unit axes (N, 3) and angles (N,)."""
    K = np.zeros((len(axes), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    K -= np.swapaxes(K, 1, 2)
    return (np.eye(3) + np.sin(angles)[:, None, None] * K
            + (1.0 - np.cos(angles))[:, None, None] * K @ K)


def test_fk_check_measures_position_and_angle_errors():
    # The check that ik_batch's and ik_all's branches pass, on poses moved from fk(q) by known
    # errors, half the tolerance or twice it (far from it next to rounding): on arrays and on
    # floats alike.
    rng = np.random.default_rng(17)
    count = 3000
    q = np.concatenate([_hard_joint_vectors(rng, count // 2),
                        rng.uniform(-2 * PI, 2 * PI, size=(count - count // 2, 6))])
    X = fk_batch(q)
    offsets = rng.choice([0.0, 0.5e-9, 2e-9], count)
    tilts = rng.choice([0.0, 0.5e-9, 2e-9], count)
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    axes = rng.normal(size=(count, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    X[:, :3, 3] += offsets[:, None] * directions
    X[:, :3, :3] = X[:, :3, :3] @ _rotation_about(axes, tilts)
    expected = (offsets < 1e-9) & (tilts < 1e-9)
    R = tuple(tuple(X[:, i, j] for j in range(3)) for i in range(3))
    p = tuple(X[:, i, 3] for i in range(3))
    cos_sin = [kinematics._ArrayMath.cos_sin(angles) for angles in q.T]
    T, w = kinematics._arm_check_terms(*cos_sin[:3], R, p)
    passed = kinematics._wrist_check(*cos_sin[3:], T, w, kinematics._ArrayMath)
    np.testing.assert_array_equal(passed, expected)
    for i in range(0, count, 7):
        rows = X[i, :3].tolist()
        assert kinematics._reproduces(
            q[i].tolist(), [row[:3] for row in rows], [row[3] for row in rows]
        ) == expected[i]


@pytest.mark.parametrize("chunk", [1, 7, 64])
def test_ik_batch_is_independent_of_the_chunk_size(monkeypatch, chunk):
    # Each chunk decides for itself which shortcuts its arrays allow (no wrapping needed, no
    # singular pose, ...): every way gives the same answers, bit for bit. 1000 is no multiple
    # of the chunks.
    rng = np.random.default_rng(18)
    _, X = _edge_transforms(rng, 1000)
    solutions, valid = ik_batch(X)
    monkeypatch.setattr(kinematics, "_BATCH_CHUNK", chunk)
    chunk_solutions, chunk_valid = ik_batch(X)
    np.testing.assert_array_equal(chunk_solutions, solutions)
    np.testing.assert_array_equal(chunk_valid, valid)


def test_ik_batch_branches_are_the_one_pose_branches():
    # ik_batch solves the four arm branches at once, stacked along two axes (shoulder, elbow):
    # its branch b must be branch b of the one-pose path, angle for angle, and valid exactly
    # where that branch lies within the limits and reproduces the pose. (The paths differ in
    # atan2's last bits only, which the singular poses amplify.)
    rng = np.random.default_rng(20)
    q_all = np.concatenate([rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(200, 6)),
                            _hard_joint_vectors(rng, 200)])
    X_all = fk_batch(q_all)
    solutions, valid = ik_batch(X_all)
    for index, X in enumerate(X_all):
        R, p, q_near = kinematics._check_one(X, None)
        reachable, _, branches = kinematics._solve_branches(R, p, q_near, kinematics._ScalarMath)
        tolerance = 1e-12 if index < 200 else 1e-6
        for branch, (q, inside) in enumerate(branches):
            difference = np.remainder(solutions[index, branch] - q + PI, 2 * PI) - PI
            assert np.abs(difference).max() <= tolerance
            if index < 200:
                assert valid[index, branch] == (
                    reachable and all(inside) and kinematics._reproduces(q, R, p)
                )
