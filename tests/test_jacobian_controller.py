"""JacobianVelocityController on static contexts, against the closed-form Jacobian."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator

from anno_drake.arm.kinematics import fk, jacobian, transform_to_pose
from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT
from anno_drake.arm.station import MakeArmControlPlant
from anno_drake.systems.jacobian_controller import (
    MAX_DAMPING,
    SINGULAR_THRESHOLD,
    JacobianControllerConfig,
    JacobianVelocityController,
    damped_pseudoinverse_solve,
    pose_and_jacobian,
    rotation_error_vector,
    scale_to_limits,
)

REGULAR_Q = np.array([0.3, -0.6, 0.4, 0.2, 0.9, -0.1])
WRIST_SINGULAR_Q = np.array([0.3, -0.6, 0.4, 0.2, np.pi / 2, -0.1])
ELBOW_SINGULAR_Q = np.array([0.3, -0.6, np.pi / 2, 0.2, 0.9, -0.1])


def axis_rotation(axis, angle):
    """Drake's rotation about a unit axis (independent of the code under test)."""
    axis = np.asarray(axis, dtype=float)
    return RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis))).matrix()


def _command(controller, q, V, pose=None):
    """The controller's output after its initialization sample, on a static context."""
    context = controller.CreateDefaultContext()
    controller.GetInputPort("V_WE_desired").FixValue(context, V)
    controller.GetInputPort("arm_state").FixValue(context, np.concatenate([q, np.zeros(6)]))
    if controller.HasInputPort("X_WE_desired"):
        controller.GetInputPort("X_WE_desired").FixValue(
            context, transform_to_pose(fk(q)) if pose is None else pose
        )
    Simulator(controller, context).Initialize()
    return controller.GetOutputPort("velocity_command").Eval(context)


def test_output_is_least_squares_solution_away_from_singularities():
    rng = np.random.default_rng(3)
    controller = JacobianVelocityController(gain=0.0)
    for _ in range(20):
        q = REGULAR_Q + rng.uniform(-0.2, 0.2, 6)
        V = rng.uniform(-0.05, 0.05, 6)
        expected = np.linalg.lstsq(jacobian(q), V, rcond=None)[0]
        np.testing.assert_allclose(_command(controller, q, V), expected, atol=1e-10)


def test_feedback_adds_gain_times_pose_error():
    gain = 7.0
    controller = JacobianVelocityController(gain=gain)
    q = REGULAR_Q
    X = fk(q)
    # Desired pose: 1 mm along y and 0.01 rad about z away from the current one.
    X_desired = X.copy()
    X_desired[:3, 3] += [0.0, 1e-3, 0.0]
    X_desired[:3, :3] = axis_rotation([0.0, 0.0, 1.0], 0.01) @ X[:3, :3]
    V = np.array([0.0, 0.0, 0.01, 0.02, 0.0, 0.0])
    error = np.array([0.0, 0.0, 0.01, 0.0, 1e-3, 0.0])
    expected = np.linalg.solve(jacobian(q), V + gain * error)
    actual = _command(controller, q, V, transform_to_pose(X_desired))
    np.testing.assert_allclose(actual, expected, atol=1e-10)


@pytest.mark.parametrize("q_singular", [WRIST_SINGULAR_Q, ELBOW_SINGULAR_Q])
@pytest.mark.parametrize("offset", [0.0, 1e-9, 1e-6, 1e-3])
def test_finite_and_within_limits_at_and_near_singularities(q_singular, offset):
    controller = JacobianVelocityController(gain=0.0)
    q = q_singular.copy()
    q[4 if q_singular is WRIST_SINGULAR_Q else 2] += offset
    sigma_min = np.linalg.svd(jacobian(q), compute_uv=False)[-1]
    assert sigma_min < 2e-3  # really at or near a singularity
    rng = np.random.default_rng(5)
    for _ in range(10):
        V = rng.uniform(-0.1, 0.1, 6)
        command = _command(controller, q, V)
        assert np.all(np.isfinite(command))
        assert np.all(np.abs(command) <= HARDWARE_VELOCITY_LIMIT + 1e-12)


def test_damped_solution_is_exact_when_well_conditioned_and_bounded_otherwise():
    J = jacobian(REGULAR_Q)
    V = np.array([0.1, -0.2, 0.05, 0.01, 0.02, -0.03])
    qdot, sigma_min = damped_pseudoinverse_solve(J, V)
    assert sigma_min > 0.02
    np.testing.assert_allclose(J @ qdot, V, atol=1e-12)
    J_singular = jacobian(WRIST_SINGULAR_Q)
    qdot, sigma_min = damped_pseudoinverse_solve(J_singular, V)
    assert sigma_min < 1e-12
    # With damping lambda, |qdot| <= |V| / (2 lambda) for every singular direction.
    assert np.linalg.norm(qdot) <= np.linalg.norm(V) / (2 * 0.02) + 1e-9


def test_scaling_keeps_direction():
    limit = np.full(6, 1.0)
    qdot = np.array([4.0, -2.0, 1.0, 0.0, 0.5, -1.0])
    scaled = scale_to_limits(qdot, limit)
    assert np.max(np.abs(scaled)) == pytest.approx(1.0)
    np.testing.assert_allclose(scaled * 4.0, qdot)
    np.testing.assert_array_equal(scale_to_limits(qdot / 10, limit), qdot / 10)


def test_rotation_error_vector():
    R = axis_rotation([1.0, 2.0, 2.0], 0.0) @ fk(REGULAR_Q)[:3, :3]
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    for angle in [0.0, 1e-8, 0.3, 2.0, np.pi]:
        R_desired = axis_rotation(axis, angle) @ R
        vector = rotation_error_vector(R, R_desired)
        if angle == np.pi:
            # Half a turn: +axis and -axis are the same rotation.
            assert abs(abs(vector @ axis) - np.pi) < 1e-9
        else:
            np.testing.assert_allclose(vector, angle * axis, atol=1e-12)


def test_bad_arguments():
    with pytest.raises(ValueError, match="gain"):
        JacobianVelocityController(gain=-1.0)
    with pytest.raises(ValueError, match="velocity_limit"):
        JacobianVelocityController(velocity_limit=[1.0] * 5)
    with pytest.raises(ValueError, match="^config must be a JacobianControllerConfig, got "
                                         "float$"):
        JacobianVelocityController(config=1e-3)


@pytest.mark.parametrize("field, value, message", [
    ("period", 0.0, "period must be a positive number, got 0.0"),
    ("period", float("inf"), "period must be a positive number, got inf"),
    ("singular_threshold", -0.02, "singular_threshold must be a positive number, got -0.02"),
    ("max_damping", float("nan"), "max_damping must be a number >= 0, got nan"),
    ("max_damping", "0.02", "max_damping must be a number >= 0, got '0.02'"),
])
def test_bad_config_is_a_one_line_error_naming_the_field(field, value, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        JacobianControllerConfig(**{field: value})


def test_config_sets_the_period_and_the_damping():
    # A wider, stronger damped band than the default, where the default damps nothing: the
    # command is the damped least-squares closed form of the config's own figures.
    config = JacobianControllerConfig(period=4e-3, singular_threshold=0.2, max_damping=0.05)
    controller = JacobianVelocityController(gain=0.0, config=config)
    assert controller.config is config
    q = WRIST_SINGULAR_Q.copy()
    q[4] += 0.3
    J = jacobian(q)
    sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
    assert SINGULAR_THRESHOLD < sigma_min < config.singular_threshold
    damping_squared = config.max_damping**2 * (1.0 - (sigma_min / config.singular_threshold)**2)
    V = np.array([0.0, 0.0, 0.01, 0.01, 0.0, -0.01])
    expected = np.linalg.solve(J.T @ J + damping_squared * np.eye(6), J.T @ V)
    command = _command(controller, q, V)
    np.testing.assert_allclose(command, expected, rtol=0, atol=1e-11 * np.linalg.norm(expected))
    default = _command(JacobianVelocityController(gain=0.0), q, V)
    np.testing.assert_allclose(default, np.linalg.lstsq(J, V, rcond=None)[0], atol=1e-11)
    assert np.linalg.norm(default - command) > 1e-3 * np.linalg.norm(expected)
    # The period: the command is sampled at 0 and 4 ms, so a change of V at 1 ms shows at 4 ms.
    context = controller.CreateDefaultContext()
    controller.GetInputPort("V_WE_desired").FixValue(context, V)
    controller.GetInputPort("arm_state").FixValue(context, np.concatenate([q, np.zeros(6)]))
    simulator = Simulator(controller, context)
    simulator.AdvanceTo(1e-3)
    controller.GetInputPort("V_WE_desired").FixValue(context, 2 * V)
    simulator.AdvanceTo(3.9e-3)
    np.testing.assert_allclose(controller.GetOutputPort("velocity_command").Eval(context),
                               command, rtol=1e-12)
    simulator.AdvanceTo(4.1e-3)
    np.testing.assert_allclose(controller.GetOutputPort("velocity_command").Eval(context),
                               2 * command, rtol=1e-9)


def test_open_loop_has_no_pose_input():
    assert not JacobianVelocityController(gain=0.0).HasInputPort("X_WE_desired")
    assert JacobianVelocityController(gain=1.0).HasInputPort("X_WE_desired")


def _drake_jacobian(q):
    """Drake's own ee Jacobian [w; v] in the world, from the arm's plant."""
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    frame = plant.GetFrameByName("ee")
    return plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, frame,
                                             np.zeros(3), plant.world_frame(),
                                             plant.world_frame())


# Offsets of joint 5 from the wrist singularity (q5 = pi/2) that put the smallest singular value
# across the damped band (0, SINGULAR_THRESHOLD): about 0.019, 0.0135, 4.5e-3 and 1.1e-5.
@pytest.mark.parametrize("offset", [0.085, 0.06, 0.02, 5e-5])
def test_damped_band_is_the_damped_least_squares_closed_form(offset):
    controller = JacobianVelocityController(gain=0.0)
    q = WRIST_SINGULAR_Q.copy()
    q[4] += offset
    J = jacobian(q)
    np.testing.assert_allclose(_drake_jacobian(q), J, rtol=0, atol=1e-14)
    sigma_min = np.linalg.svd(J, compute_uv=False)[-1]
    assert 0.0 < sigma_min < SINGULAR_THRESHOLD
    # The documented damping: lambda^2 = MAX_DAMPING^2 (1 - (sigma_min / threshold)^2), and
    # the damped least-squares solution (J^T J + lambda^2 I)^-1 J^T V, by normal equations
    # rather than the SVD the controller uses.
    damping_squared = MAX_DAMPING**2 * (1.0 - (sigma_min / SINGULAR_THRESHOLD) ** 2)
    rng = np.random.default_rng(11)
    for _ in range(5):
        V = rng.uniform(-0.01, 0.01, 6)
        expected = np.linalg.solve(J.T @ J + damping_squared * np.eye(6), J.T @ V)
        # Small enough not to be scaled to the limits: the damping alone is checked.
        assert np.all(np.abs(expected) < HARDWARE_VELOCITY_LIMIT)
        scale = np.linalg.norm(expected)
        command = _command(controller, q, V)
        # Measured within 5e-13 of it, relative (the damping's form without its
        # (1 - (sigma / threshold)^2) factor would be 1e-8 off even at sigma = 1.1e-5).
        np.testing.assert_allclose(command, expected, rtol=0, atol=1e-11 * scale)
        # The check tells damped from undamped: the plain least-squares solution is far off.
        undamped = np.linalg.lstsq(J, V, rcond=None)[0]
        assert np.linalg.norm(undamped - command) > 1e-4 * scale


def test_damping_vanishes_at_the_threshold_and_is_full_at_the_singularity():
    # Continuous at sigma = threshold (no jump in the command as the arm enters the band).
    J = np.diag([1.0, 0.8, 0.5, 0.3, 0.1, SINGULAR_THRESHOLD * (1 - 1e-12)])
    V = np.ones(6)
    qdot, _ = damped_pseudoinverse_solve(J, V)
    np.testing.assert_allclose(qdot, V / np.diag(J), rtol=1e-9)
    # At sigma = 0 the weakest direction gets nothing and the others sigma / (sigma^2 + d^2).
    J[5, 5] = 0.0
    qdot, sigma_min = damped_pseudoinverse_solve(J, V)
    assert sigma_min == 0.0
    sigma = np.diag(J)
    np.testing.assert_allclose(qdot, sigma / (sigma**2 + MAX_DAMPING**2), rtol=1e-12)


def _sampled_sigma_min_band():
    """Poses whose J has sigma_min from well below to well above the damping threshold: the
    wrist turned away from its singularity by growing angles."""
    poses = []
    for offset in (0.0, 1e-6, 1e-3, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1, 0.3, 0.6):
        q = WRIST_SINGULAR_Q.copy()
        q[4] -= offset
        poses.append(q)
    return poses


def test_lu_path_agrees_with_the_damped_svd_to_rounding_and_hands_over_below_threshold():
    # Where J is well conditioned the controller solves J qdot = V by LU instead of the SVD;
    # where the Frobenius bound cannot prove sigma_min >= threshold it takes the SVD. Either way
    # the command is the damped least squares' (the SVD's) to rounding, J's condition times
    # 1e-16, and the LU path is taken wherever sigma_min is comfortably above the threshold.
    controller = JacobianVelocityController(gain=0.0)
    rng = np.random.default_rng(11)
    took_lu = []
    for q in _sampled_sigma_min_band():
        J = jacobian(q)
        sigma = np.linalg.svd(J, compute_uv=False)
        V = rng.uniform(-0.05, 0.05, 6)
        expected, _ = damped_pseudoinverse_solve(J, V)
        expected = scale_to_limits(expected, HARDWARE_VELOCITY_LIMIT)
        actual = _command(controller, q, V)
        tolerance = 1e-15 * (sigma[0] / sigma[-1]) * np.linalg.norm(expected) + 1e-300
        assert np.linalg.norm(actual - expected) <= 10 * tolerance, q
        undamped = controller._UndampedSolve(J, V)
        took_lu.append(undamped is not None)
        if undamped is not None:
            # (proved undamped: the SVD agrees that sigma_min is at least the threshold)
            assert sigma[-1] >= SINGULAR_THRESHOLD
        if sigma[-1] > np.sqrt(6) * SINGULAR_THRESHOLD:
            # |J^-1|_F <= sqrt(6) / sigma_min: the bound proves it from here on
            assert undamped is not None, q
    assert took_lu[0] is False and took_lu[-1] is True


def test_exactly_singular_jacobian_takes_the_svd_without_a_warning():
    import warnings

    controller = JacobianVelocityController(gain=0.0)
    J = np.zeros((6, 6))
    V = np.ones(6)
    with warnings.catch_warnings(record=True) as caught:
        # (appended: every warning the module does not filter itself is recorded)
        warnings.filterwarnings("always", append=True)
        assert controller._UndampedSolve(J, V) is None
        np.testing.assert_array_equal(_command(controller, np.zeros(6), np.zeros(6)),
                                      np.zeros(6))
    assert [str(warning.message) for warning in caught] == []


def test_closed_form_pose_and_jacobian_are_the_plants():
    # The controller's default kinematics (the arm's closed form, one set of cosines and
    # sines) against Drake's own on the arm's plant: the ee pose and the Jacobian to 1e-14.
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    frame = plant.GetFrameByName("ee")
    rng = np.random.default_rng(5)
    for q in [np.zeros(6), WRIST_SINGULAR_Q, ELBOW_SINGULAR_Q, *rng.uniform(-3, 3, (20, 6))]:
        R, p, columns = pose_and_jacobian(q.tolist())
        plant.SetPositions(context, q)
        X_WE = plant.CalcRelativeTransform(context, plant.world_frame(), frame)
        np.testing.assert_allclose(R, X_WE.rotation().matrix(), rtol=0, atol=1e-14)
        np.testing.assert_allclose(p, X_WE.translation(), rtol=0, atol=1e-14)
        np.testing.assert_allclose(np.array(columns).T, _drake_jacobian(q), rtol=0, atol=1e-14)


def test_closed_form_and_plant_kinematics_give_the_same_command():
    # Closed loop (the pose error too) and open loop, on poses across the workspace: the
    # default controller and one given the arm's plant command the same to rounding, J's
    # condition times 1e-16 relative.
    rng = np.random.default_rng(9)
    for gain in (10.0, 0.0):
        closed_form = JacobianVelocityController(gain=gain)
        with_plant = JacobianVelocityController(gain=gain, plant=MakeArmControlPlant())
        for q in rng.uniform(-2.5, 2.5, (20, 6)):
            V = rng.uniform(-0.05, 0.05, 6)
            pose = transform_to_pose(fk(q + rng.uniform(-1e-3, 1e-3, 6)))
            expected = with_plant.CalcVelocityCommand(q, V, pose)
            actual = closed_form.CalcVelocityCommand(q, V, pose)
            sigma = np.linalg.svd(jacobian(q), compute_uv=False)
            tolerance = 1e-15 * (sigma[0] / sigma[-1]) * np.linalg.norm(expected)
            assert np.linalg.norm(actual - expected) <= 10 * tolerance, q
            # (the command is not trivially zero: the pose error and V both move the arm)
            assert np.linalg.norm(expected) > 1e-3
