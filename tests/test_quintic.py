"""Tests for anno_drake.systems.quintic: quintic segments, minimum-jerk via points, timing to
limits.

Each property is checked against something computed independently of the module's own
derivation: a 6x6 linear solve for the coefficients, finite differences of value(), Gauss-Legendre
quadrature and a brute-force least-squares fit for the jerk, dense sampling for the peaks, the
closed form for a rest-to-rest segment, and a grid search for the timing.
"""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anno_drake.arm.limits import COURSE_ACCELERATION_LIMIT, COURSE_VELOCITY_LIMIT, NUM_JOINTS
from anno_drake.systems.quintic import (
    REST_TO_REST_ACCELERATION_FACTOR,
    REST_TO_REST_VELOCITY_FACTOR,
    QuinticTrajectory,
    evaluate_quintic,
    quintic_coefficients,
    time_quintic_trajectory,
)

# Joint-space points of the course's scenes (docs/lab5-bell.md): home, B, a point over the bottle
# chosen for these tests, and the bell.
HOME = np.zeros(NUM_JOINTS)
POINT_B = np.array([0.5234, -1.2835, 0.0904, 0.0, 1.1927, 0.5234])
OVER_BOTTLE = np.array([0.1, -1.0, 0.3, 0.2, 1.0, 0.1])
BELL = np.array([-0.7085, -1.4472, 0.5651, 0.0, 0.8826, -0.7085])
COURSE_POINTS = np.array([HOME, POINT_B, OVER_BOTTLE, BELL])

moderate = st.floats(-2.0, 2.0, allow_nan=False)
durations_strategy = st.floats(0.5, 4.0)


def boundary_matrix(T: float) -> np.ndarray:
    """Rows of [t^k], [k t^(k-1)], [k (k-1) t^(k-2)] at t = 0 and t = T, for c0..c5."""
    rows = []
    for t in (0.0, T):
        rows.append([t**k for k in range(6)])
        rows.append([k * t ** (k - 1) if k >= 1 else 0.0 for k in range(6)])
        rows.append([k * (k - 1) * t ** (k - 2) if k >= 2 else 0.0 for k in range(6)])
    return np.array(rows)


def random_trajectory(seed: int, num_points: int = 5, num_joints: int = 3) -> QuinticTrajectory:
    """A minimum-jerk trajectory through random points at random (moderate) via times."""
    rng = np.random.default_rng(seed)
    q_points = rng.uniform(-2.0, 2.0, size=(num_points, num_joints))
    times = np.concatenate([[rng.uniform(-1.0, 1.0)], rng.uniform(0.5, 3.0, num_points - 1)])
    return QuinticTrajectory(q_points, np.cumsum(times))


def dense_times(trajectory: QuinticTrajectory, per_segment: int = 2000) -> np.ndarray:
    """Sample times covering every segment, via times included."""
    times = trajectory.via_times()
    return np.concatenate(
        [np.linspace(times[s], times[s + 1], per_segment) for s in range(len(times) - 1)]
    )


def sampled_ratios(trajectory, velocity_limit, acceleration_limit) -> tuple[float, float]:
    """Largest sampled |qd| / v_max and |qdd| / a_max over all joints."""
    _, qd, qdd = trajectory.value(dense_times(trajectory))
    return (
        float((np.abs(qd) / velocity_limit).max()),
        float((np.abs(qdd) / acceleration_limit).max()),
    )


def segment_jerk(coefficients: np.ndarray, local_time: np.ndarray) -> np.ndarray:
    """Jerk of segment coefficients (..., 6) at local times broadcast against (...)."""
    c = coefficients
    return 6.0 * c[..., 3] + 24.0 * c[..., 4] * local_time + 60.0 * c[..., 5] * local_time**2


def quadrature_jerk(trajectory: QuinticTrajectory) -> np.ndarray:
    """Per-joint integral of squared jerk by 3-point Gauss-Legendre (exact for degree 4)."""
    nodes, weights = np.polynomial.legendre.leggauss(3)
    total = np.zeros(trajectory.num_joints())
    for s, T in enumerate(trajectory.segment_durations()):
        local = 0.5 * T * (nodes + 1.0)
        jerk = segment_jerk(trajectory.coefficients()[s][None], local[:, None])
        total += 0.5 * T * (weights[:, None] * jerk**2).sum(axis=0)
    return total


# Segments.


@settings(max_examples=100, deadline=None)
@given(moderate, moderate, moderate, moderate, moderate, moderate, durations_strategy)
def test_segment_meets_boundary_conditions(q0, v0, a0, q1, v1, a1, T):
    c = quintic_coefficients(q0, v0, a0, q1, v1, a1, T)
    q, qd, qdd = evaluate_quintic(c, np.array([0.0, T]))
    np.testing.assert_allclose(q, [q0, q1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, [v0, v1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qdd, [a0, a1], rtol=0, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(moderate, moderate, moderate, moderate, moderate, moderate, durations_strategy)
def test_coefficients_match_a_direct_linear_solve(q0, v0, a0, q1, v1, a1, T):
    # The module uses a hand-derived closed form; this solves the six conditions directly.
    expected = np.linalg.solve(boundary_matrix(T), [q0, v0, a0, q1, v1, a1])
    actual = quintic_coefficients(q0, v0, a0, q1, v1, a1, T)
    np.testing.assert_allclose(actual, expected, rtol=1e-9, atol=1e-11)


def test_rest_to_rest_segment_is_the_textbook_polynomial():
    dq, T = 1.3, 2.0
    c = quintic_coefficients(0.5, 0.0, 0.0, 0.5 + dq, 0.0, 0.0, T)
    expected = [0.5, 0.0, 0.0, 10.0 * dq / T**3, -15.0 * dq / T**4, 6.0 * dq / T**5]
    np.testing.assert_allclose(c, expected, rtol=1e-14, atol=1e-15)


def test_coefficients_broadcast_over_joints_and_segments():
    q0 = np.zeros((3, 1))
    q1 = np.arange(4.0)
    T = np.full((3, 4), 2.0)
    c = quintic_coefficients(q0, 0.0, 0.0, q1, 0.0, 0.0, T)
    assert c.shape == (3, 4, 6)
    q, qd, qdd = evaluate_quintic(c, 2.0)
    assert q.shape == qd.shape == qdd.shape == (3, 4)
    np.testing.assert_allclose(q, np.broadcast_to(q1, (3, 4)), atol=1e-12)


def test_evaluate_quintic_derivatives_match_finite_differences():
    c = quintic_coefficients(0.3, -0.4, 0.2, 1.1, 0.5, -0.3, 2.5)
    t = np.linspace(0.1, 2.4, 13)
    h = 1e-5
    q_plus, qd_plus, _ = evaluate_quintic(c, t + h)
    q_minus, qd_minus, _ = evaluate_quintic(c, t - h)
    _, qd, qdd = evaluate_quintic(c, t)
    np.testing.assert_allclose((q_plus - q_minus) / (2 * h), qd, atol=1e-8)
    np.testing.assert_allclose((qd_plus - qd_minus) / (2 * h), qdd, atol=1e-8)


# Trajectories through via points.


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 6), st.integers(1, 6))
def test_every_segment_meets_its_via_conditions(seed, num_points, num_joints):
    trajectory = random_trajectory(seed, num_points, num_joints)
    c = trajectory.coefficients()
    T = trajectory.segment_durations()
    q_start, qd_start, qdd_start = evaluate_quintic(c, 0.0)
    q_end, qd_end, qdd_end = evaluate_quintic(c, T[:, None])
    q_via, v_via, a_via = (
        trajectory.via_positions(),
        trajectory.via_velocities(),
        trajectory.via_accelerations(),
    )
    for actual, expected in (
        (q_start, q_via[:-1]),
        (qd_start, v_via[:-1]),
        (qdd_start, a_via[:-1]),
        (q_end, q_via[1:]),
        (qd_end, v_via[1:]),
        (qdd_end, a_via[1:]),
    ):
        np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-12)
    # Rest at both ends, by the via rule.
    np.testing.assert_array_equal(v_via[[0, -1]], 0.0)
    np.testing.assert_array_equal(a_via[[0, -1]], 0.0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 6))
def test_q_qd_qdd_continuous_at_via_points(seed, num_points):
    trajectory = random_trajectory(seed, num_points)
    c = trajectory.coefficients()
    T = trajectory.segment_durations()
    # Left limit: segment s at its end; right limit: segment s + 1 at its start.
    left = evaluate_quintic(c[:-1], T[:-1, None])
    right = evaluate_quintic(c[1:], 0.0)
    for left_value, right_value in zip(left, right):
        np.testing.assert_allclose(left_value, right_value, rtol=0, atol=1e-12)
    # Through value(), just either side of every interior via time: across 2e-9 s a continuous
    # qdd moves by at most (jerk, here < 2000 rad/s^3) x 2e-9, far below the tolerance.
    epsilon = 1e-9
    interior = trajectory.via_times()[1:-1]
    before = trajectory.value(interior - epsilon)
    after = trajectory.value(interior + epsilon)
    for before_value, after_value in zip(before, after):
        np.testing.assert_allclose(before_value, after_value, rtol=0, atol=1e-5)


def test_value_derivatives_match_finite_differences():
    trajectory = random_trajectory(7, num_points=5, num_joints=6)
    t = np.linspace(trajectory.start_time() + 0.01, trajectory.end_time() - 0.01, 101)
    h = 1e-5
    q_plus, qd_plus, _ = trajectory.value(t + h)
    q_minus, qd_minus, _ = trajectory.value(t - h)
    _, qd, qdd = trajectory.value(t)
    np.testing.assert_allclose((q_plus - q_minus) / (2 * h), qd, atol=1e-7)
    np.testing.assert_allclose((qd_plus - qd_minus) / (2 * h), qdd, atol=1e-7)


def test_value_shapes():
    trajectory = random_trajectory(3, num_points=4, num_joints=6)
    middle = 0.5 * (trajectory.start_time() + trajectory.end_time())
    for t, shape in (
        (middle, (6,)),
        (np.full(5, middle), (5, 6)),
        (np.full((2, 3), middle), (2, 3, 6)),
    ):
        for array in trajectory.value(t):
            assert array.shape == shape


def test_hold_before_start_and_after_end():
    q_points = np.array([[0.1, -0.2], [0.7, 0.4], [-0.3, 0.9]])
    trajectory = QuinticTrajectory(q_points, [1.0, 2.5, 4.0])
    q, qd, qdd = trajectory.value([-5.0, 0.999, 4.001, 100.0])
    np.testing.assert_array_equal(q, q_points[[0, 0, -1, -1]])
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    # At the ends themselves the path is at the end points and at rest.
    q, qd, qdd = trajectory.value([1.0, 4.0])
    np.testing.assert_allclose(q, q_points[[0, -1]], atol=1e-12)
    np.testing.assert_allclose(qd, 0.0, atol=1e-12)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    assert trajectory.start_time() == 1.0
    assert trajectory.end_time() == 4.0
    np.testing.assert_allclose(trajectory.segment_durations(), [1.5, 1.5])


def test_hold_after_end_is_at_rest_even_with_a_given_end_velocity():
    q_points = np.array([[0.0], [1.0]])
    trajectory = QuinticTrajectory(q_points, [0.0, 1.0], velocities=[[0.0], [0.5]])
    _, qd, _ = trajectory.value([1.0, 1.5])
    np.testing.assert_allclose(qd[:, 0], [0.5, 0.0], atol=1e-12)


def test_explicit_via_velocities_and_accelerations_are_used():
    q_points = np.array([[0.0, 1.0], [0.5, 0.8], [1.0, 0.2]])
    velocities = np.array([[0.0, 0.0], [0.3, -0.2], [0.1, 0.0]])
    accelerations = np.array([[0.0, 0.1], [0.05, 0.0], [0.0, 0.0]])
    trajectory = QuinticTrajectory(q_points, [0.0, 1.0, 3.0], velocities, accelerations)
    np.testing.assert_array_equal(trajectory.via_velocities(), velocities)
    np.testing.assert_array_equal(trajectory.via_accelerations(), accelerations)
    _, qd, qdd = trajectory.value([0.0, 1.0, 3.0])
    np.testing.assert_allclose(qd, velocities, atol=1e-12)
    np.testing.assert_allclose(qdd, accelerations, atol=1e-12)


def test_jerk_integral_matches_quadrature():
    trajectory = random_trajectory(11, num_points=5, num_joints=6)
    np.testing.assert_allclose(trajectory.jerk_integral(), quadrature_jerk(trajectory), rtol=1e-10)


def test_minimum_jerk_vias_match_a_brute_force_least_squares():
    # Brute force: the jerk at Gauss-Legendre nodes is affine in the interior via velocities and
    # accelerations x, so sum w jerk^2 = |W (G x + g)|^2. G and g are found by probing
    # trajectories built with explicit vias, and numpy's lstsq gives the minimiser.
    rng = np.random.default_rng(5)
    num_points = 5
    q_points = rng.uniform(-1.5, 1.5, size=(num_points, 1))
    times = np.cumsum([0.0, 1.2, 0.7, 2.0, 1.5])
    nodes, weights = np.polynomial.legendre.leggauss(3)
    num_unknowns = 2 * (num_points - 2)

    def weighted_jerk(x: np.ndarray) -> np.ndarray:
        velocities = np.zeros((num_points, 1))
        accelerations = np.zeros((num_points, 1))
        velocities[1:-1, 0] = x[0::2]
        accelerations[1:-1, 0] = x[1::2]
        trajectory = QuinticTrajectory(q_points, times, velocities, accelerations)
        rows = []
        for s, T in enumerate(trajectory.segment_durations()):
            local = 0.5 * T * (nodes + 1.0)
            jerk = segment_jerk(trajectory.coefficients()[s, 0], local)
            rows.append(np.sqrt(0.5 * T * weights) * jerk)
        return np.concatenate(rows)

    offset = weighted_jerk(np.zeros(num_unknowns))
    G = np.stack([weighted_jerk(e) - offset for e in np.eye(num_unknowns)], axis=1)
    x_best, *_ = np.linalg.lstsq(G, -offset, rcond=None)

    automatic = QuinticTrajectory(q_points, times)
    x_automatic = np.empty(num_unknowns)
    x_automatic[0::2] = automatic.via_velocities()[1:-1, 0]
    x_automatic[1::2] = automatic.via_accelerations()[1:-1, 0]
    np.testing.assert_allclose(x_automatic, x_best, rtol=1e-7, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1e-3, 1.0))
def test_perturbing_the_vias_increases_the_jerk(seed, size):
    automatic = random_trajectory(seed, num_points=4, num_joints=2)
    rng = np.random.default_rng(seed + 1)
    velocities = automatic.via_velocities()
    accelerations = automatic.via_accelerations()
    velocities[1:-1] += size * rng.normal(size=velocities[1:-1].shape)
    accelerations[1:-1] += size * rng.normal(size=accelerations[1:-1].shape)
    perturbed = QuinticTrajectory(
        automatic.via_positions(), automatic.via_times(), velocities, accelerations
    )
    assert np.all(perturbed.jerk_integral() > automatic.jerk_integral())


def test_given_velocities_with_chosen_accelerations_minimise_over_the_accelerations():
    q_points = np.array([[0.0], [0.6], [0.9], [0.4]])
    times = [0.0, 1.0, 2.5, 3.5]
    velocities = np.array([[0.0], [0.4], [-0.1], [0.0]])
    best = QuinticTrajectory(q_points, times, velocities=velocities)
    np.testing.assert_array_equal(best.via_velocities(), velocities)
    np.testing.assert_array_equal(best.via_accelerations()[[0, -1]], 0.0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        accelerations = best.via_accelerations()
        accelerations[1:-1] += 0.05 * rng.normal(size=(2, 1))
        other = QuinticTrajectory(q_points, times, velocities, accelerations)
        assert other.jerk_integral()[0] > best.jerk_integral()[0]


def test_peak_functions_match_dense_sampling():
    trajectory = random_trajectory(13, num_points=4, num_joints=6)
    _, qd, qdd = trajectory.value(dense_times(trajectory, 20000))
    sampled_velocity = np.abs(qd).max(axis=0)
    sampled_acceleration = np.abs(qdd).max(axis=0)
    # Sampling can only miss a peak, by O(step^2); the exact peak must not be exceeded.
    assert np.all(sampled_velocity <= trajectory.peak_velocity() * (1 + 1e-12))
    assert np.all(sampled_acceleration <= trajectory.peak_acceleration() * (1 + 1e-12))
    np.testing.assert_allclose(trajectory.peak_velocity(), sampled_velocity, rtol=1e-6)
    np.testing.assert_allclose(trajectory.peak_acceleration(), sampled_acceleration, rtol=1e-6)


def test_peaks_of_a_joint_that_does_not_move_are_zero():
    q_points = np.array([[0.0, 0.3], [1.0, 0.3], [0.5, 0.3]])
    trajectory = QuinticTrajectory(q_points, [0.0, 2.0, 3.0])
    assert trajectory.peak_velocity()[1] == 0.0
    assert trajectory.peak_acceleration()[1] == 0.0
    assert trajectory.peak_velocity()[0] > 0.0


# Timing.


@pytest.mark.parametrize(
    ("dq", "velocity_limit", "acceleration_limit"),
    [
        (1.2319, 0.7854, 0.3491),  # the bell swing: acceleration bound
        (-1.2835, 0.6981, 0.2618),  # home to B on joint 2, backwards
        (0.05, 0.7854, 0.3491),  # a short step
        (3.0, 0.5, 2.0),  # velocity bound
    ],
)
def test_two_point_timing_matches_the_rest_to_rest_closed_form(
    dq, velocity_limit, acceleration_limit
):
    trajectory = time_quintic_trajectory(
        [[0.2], [0.2 + dq]], [velocity_limit], [acceleration_limit]
    )
    expected = max(
        1.875 * abs(dq) / velocity_limit,
        np.sqrt(10.0 * np.sqrt(3.0) / 3.0 * abs(dq) / acceleration_limit),
    )
    assert trajectory.end_time() == pytest.approx(expected, rel=1e-6)
    assert REST_TO_REST_VELOCITY_FACTOR == 1.875
    assert REST_TO_REST_ACCELERATION_FACTOR == pytest.approx(5.7735, abs=1e-4)


@pytest.fixture(scope="module")
def course_timing() -> QuinticTrajectory:
    """The course path timed once for the tests below (it is the slowest call here)."""
    return time_quintic_trajectory(COURSE_POINTS)


def test_course_path_respects_the_limits_and_is_tight(course_timing):
    trajectory = course_timing
    velocity_ratio, acceleration_ratio = sampled_ratios(
        trajectory, COURSE_VELOCITY_LIMIT, COURSE_ACCELERATION_LIMIT
    )
    assert velocity_ratio <= 1.0
    assert acceleration_ratio <= 1.0
    assert max(velocity_ratio, acceleration_ratio) >= 0.95
    # The exact peaks say the same, and never exceed the limits.
    assert np.all(trajectory.peak_velocity() <= COURSE_VELOCITY_LIMIT)
    assert np.all(trajectory.peak_acceleration() <= COURSE_ACCELERATION_LIMIT)
    binding = max(
        (trajectory.peak_velocity() / COURSE_VELOCITY_LIMIT).max(),
        (trajectory.peak_acceleration() / COURSE_ACCELERATION_LIMIT).max(),
    )
    assert binding >= 0.999
    # It passes through its vias at speed, so it beats stopping at every via point.
    steps = np.abs(np.diff(COURSE_POINTS, axis=0))
    stop_everywhere = np.maximum(
        1.875 * steps / COURSE_VELOCITY_LIMIT, np.sqrt(5.7735 * steps / COURSE_ACCELERATION_LIMIT)
    ).max(axis=1)
    assert trajectory.end_time() < stop_everywhere.sum()
    assert np.any(np.abs(trajectory.via_velocities()[1:-1]) > 1e-3)


@settings(max_examples=8, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(2, 4),
    st.integers(1, 3),
)
def test_timed_trajectories_respect_the_limits_and_are_tight(seed, num_points, num_joints):
    rng = np.random.default_rng(seed)
    q_points = rng.uniform(-2.0, 2.0, size=(num_points, num_joints))
    velocity_limit = rng.uniform(0.2, 2.0, num_joints)
    acceleration_limit = rng.uniform(0.2, 2.0, num_joints)
    trajectory = time_quintic_trajectory(
        q_points, velocity_limit, acceleration_limit, start_time=rng.uniform(-5, 5)
    )
    velocity_ratio, acceleration_ratio = sampled_ratios(
        trajectory, velocity_limit, acceleration_limit
    )
    assert velocity_ratio <= 1.0
    assert acceleration_ratio <= 1.0
    assert max(velocity_ratio, acceleration_ratio) >= 0.95


def test_timing_is_no_worse_than_a_grid_search_over_the_split():
    # With three points only the split between the two segments matters: scan it and stretch
    # each candidate to fit exactly, using only the public trajectory and peak functions.
    q_points = np.array([[0.0, 0.5], [0.9, -0.4], [1.6, 0.3]])
    velocity_limit = np.array([0.7854, 0.6981])
    acceleration_limit = np.array([0.3491, 0.2618])

    def fitted_total(first_share: float) -> float:
        # Total time 1 stretched by the factor that makes the binding peak just fit.
        trajectory = QuinticTrajectory(q_points, [0.0, first_share, 1.0])
        return max(
            (trajectory.peak_velocity() / velocity_limit).max(),
            np.sqrt((trajectory.peak_acceleration() / acceleration_limit).max()),
        )

    grid_best = min(fitted_total(share) for share in np.linspace(0.02, 0.98, 241))
    trajectory = time_quintic_trajectory(q_points, velocity_limit, acceleration_limit)
    assert trajectory.end_time() <= grid_best * (1 + 1e-3)


def test_timing_is_deterministic_and_start_time_only_shifts_it(course_timing):
    first = course_timing
    again = time_quintic_trajectory(COURSE_POINTS)
    np.testing.assert_array_equal(first.segment_durations(), again.segment_durations())
    later = time_quintic_trajectory(COURSE_POINTS, start_time=5.0)
    assert later.start_time() == 5.0
    np.testing.assert_allclose(later.segment_durations(), first.segment_durations(), rtol=1e-8)


def test_given_durations_are_used_as_given():
    durations = [2.0, 1.0, 3.0]
    trajectory = time_quintic_trajectory(COURSE_POINTS, durations=durations, start_time=10.0)
    np.testing.assert_allclose(trajectory.segment_durations(), durations, rtol=1e-14)
    assert trajectory.start_time() == 10.0
    np.testing.assert_allclose(trajectory.via_times(), [10.0, 12.0, 13.0, 16.0])


def test_tiny_step_gets_a_short_positive_duration_within_the_limits():
    q_points = np.array([[0.0, 0.0], [1.0, 0.5], [1.0 + 1e-9, 0.5], [2.0, 1.0]])
    trajectory = time_quintic_trajectory(q_points, [0.8, 0.8], [0.4, 0.4])
    durations = trajectory.segment_durations()
    assert np.all(durations > 0)
    assert durations[1] < 0.01
    velocity_ratio, acceleration_ratio = sampled_ratios(trajectory, 0.8, 0.4)
    assert max(velocity_ratio, acceleration_ratio) <= 1.0
    assert max(velocity_ratio, acceleration_ratio) >= 0.95


def test_identical_consecutive_points_are_rejected_unless_durations_are_given():
    q_points = np.array([[0.0], [1.0], [1.0], [2.0]])
    with pytest.raises(ValueError, match=r"q_points\[1\] and q_points\[2\] are identical"):
        time_quintic_trajectory(q_points, 1.0, 1.0)
    # With durations given the repeated point is kept: the path is there at both via times.
    trajectory = time_quintic_trajectory(q_points, 1.0, 1.0, durations=[2.0, 1.0, 2.0])
    q, _, _ = trajectory.value([2.0, 3.0])
    np.testing.assert_allclose(q[:, 0], [1.0, 1.0], atol=1e-12)


def test_scalar_limits_apply_to_every_joint():
    q_points = np.array([[0.0, 0.0], [1.0, -1.0]])
    trajectory = time_quintic_trajectory(q_points, 0.5, 0.3)
    assert np.all(trajectory.peak_velocity() <= 0.5)
    assert np.all(trajectory.peak_acceleration() <= 0.3)


# Bad input.


def test_coefficient_errors_name_the_argument():
    good = dict(q0=0.0, v0=0.0, a0=0.0, q1=1.0, v1=0.0, a1=0.0, T=1.0)
    for name, value in (("T", 0.0), ("T", -1.0), ("T", [1.0, 0.0])):
        with pytest.raises(ValueError, match=r"\bT\b"):
            quintic_coefficients(**{**good, name: value})
    for name in ("q0", "v0", "a0", "q1", "v1", "a1", "T"):
        for bad in (np.nan, np.inf):
            with pytest.raises(ValueError, match=rf"\b{name}\b"):
                quintic_coefficients(**{**good, name: bad})
    with pytest.raises(ValueError, match="coefficients"):
        evaluate_quintic(np.zeros(5), 0.0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(q_points=[[0.0, 1.0]], times=[0.0]), "q_points"),
        (dict(q_points=[0.0, 1.0], times=[0.0, 1.0]), "q_points"),
        (dict(q_points=[[0.0], [np.nan]], times=[0.0, 1.0]), "q_points"),
        (dict(q_points=[[0.0], [1.0]], times=[0.0, 0.0]), "times"),
        (dict(q_points=[[0.0], [1.0], [2.0]], times=[0.0, 2.0, 1.0]), "times"),
        (dict(q_points=[[0.0], [1.0]], times=[0.0, 1.0, 2.0]), "times"),
        (dict(q_points=[[0.0], [1.0]], times=[0.0, np.nan]), "times"),
        (dict(q_points=[[0.0], [1.0]], times=[0.0, 1.0], velocities=[0.0, 0.0]), "velocities"),
        (
            dict(q_points=[[0.0], [1.0]], times=[0.0, 1.0], accelerations=[[0.0], [np.nan]]),
            "accelerations",
        ),
    ],
)
def test_trajectory_errors_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        QuinticTrajectory(**kwargs)


def test_value_rejects_nan_time():
    trajectory = random_trajectory(1)
    with pytest.raises(ValueError, match=r"\bt\b"):
        trajectory.value(np.nan)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(q_points=[[0.0] * 6]), "q_points"),
        (dict(q_points=[[0.0] * 6, [np.nan] * 6]), "q_points"),
        (dict(q_points=COURSE_POINTS[:, :2]), "velocity_limit"),  # six default limits, two joints
        (dict(q_points=COURSE_POINTS, velocity_limit=0.0), "velocity_limit"),
        (dict(q_points=COURSE_POINTS, velocity_limit=-COURSE_VELOCITY_LIMIT), "velocity_limit"),
        (dict(q_points=COURSE_POINTS, velocity_limit=np.nan), "velocity_limit"),
        (dict(q_points=COURSE_POINTS, acceleration_limit=0.0), "acceleration_limit"),
        (
            dict(
                q_points=COURSE_POINTS, acceleration_limit=np.r_[COURSE_ACCELERATION_LIMIT[:5], -1]
            ),
            "acceleration_limit",
        ),
        (dict(q_points=COURSE_POINTS, durations=[1.0, 2.0]), "durations"),
        (dict(q_points=COURSE_POINTS, durations=[1.0, 0.0, 2.0]), "durations"),
        (dict(q_points=COURSE_POINTS, durations=[1.0, np.nan, 2.0]), "durations"),
        (dict(q_points=COURSE_POINTS, start_time=np.nan), "start_time"),
    ],
)
def test_timing_errors_name_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        time_quintic_trajectory(**kwargs)
