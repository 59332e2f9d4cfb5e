"""JacobianVelocityController: resolved-rate control of the ee (the role "controller").

qdot = J^+ (V_des + K * error), with J the ee Jacobian (the arm's closed form, or a given
plant's), J^+ a damped least-squares inverse whose damping rises as the smallest singular value
falls (an LU solve where J is provably too far from singular to be damped, the SVD elsewhere),
and the whole vector scaled down together when a joint would exceed its velocity limit.
"""

import math
from dataclasses import dataclass
from operator import truediv

import numpy as np
from numpy.linalg import _umath_linalg
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from anno_drake.arm.kinematics import pose_and_jacobian, rotation_rows
from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT, NUM_JOINTS
from anno_drake.arm.station import EE_FRAME_NAME

# numpy's LU solve itself (LAPACK's gesv), what np.linalg.solve calls after checks that cost
# more than the solve on a 6 x 6.
_LU_SOLVE = _umath_linalg.solve

DEFAULT_CONTROL_PERIOD = 1e-3
# Feedback gains (1/s) on the orientation and position errors.
DEFAULT_GAIN = 10.0
# Damped least squares: no damping while the smallest singular value of J is above
# SINGULAR_THRESHOLD; below it the damping grows smoothly up to MAX_DAMPING at sigma = 0.
SINGULAR_THRESHOLD = 0.02
MAX_DAMPING = 0.02


@dataclass(frozen=True)
class JacobianControllerConfig:
    """The controller's own settings (the gain and the velocity limit, which the lab gives any
    controller, are constructor arguments).

    Attributes:
        period: the sampling period (s), positive.
        singular_threshold: the smallest singular value of J below which the damping starts
            (J's units: m/rad for the translational rows, 1 for the rotational), positive.
        max_damping: the damping lambda at a singular value of 0 (J's units), >= 0.
    """

    period: float = DEFAULT_CONTROL_PERIOD
    singular_threshold: float = SINGULAR_THRESHOLD
    max_damping: float = MAX_DAMPING

    def __post_init__(self):
        for name, positive in (("period", True), ("singular_threshold", True),
                               ("max_damping", False)):
            value = getattr(self, name)
            is_number = (isinstance(value, (int, float, np.floating, np.integer))
                         and not isinstance(value, bool))
            if not (is_number and math.isfinite(value) and (value > 0 if positive else
                                                             value >= 0)):
                what = "a positive number" if positive else "a number >= 0"
                raise ValueError(f"{name} must be {what}, got {value!r}")


def rotation_error_vector(R_actual: np.ndarray, R_desired: np.ndarray) -> np.ndarray:
    """The rotation vector (axis * angle, world frame) that turns R_actual into R_desired."""
    return np.array(_rotation_error(np.asarray(R_actual, dtype=float).tolist(),
                                    np.asarray(R_desired, dtype=float).tolist()))


def _rotation_error(a: list, d: list) -> list:
    """`rotation_error_vector` on rows of floats: this runs at every control step, where
    numpy's overhead per call outweighs the arithmetic of 3 x 3 matrices."""
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    (d00, d01, d02), (d10, d11, d12), (d20, d21, d22) = d
    # R = R_desired R_actual^T, R_ij = d_i . a_j.
    skew = (0.5 * ((d20 * a10 + d21 * a11 + d22 * a12) - (d10 * a20 + d11 * a21 + d12 * a22)),
            0.5 * ((d00 * a20 + d01 * a21 + d02 * a22) - (d20 * a00 + d21 * a01 + d22 * a02)),
            0.5 * ((d10 * a00 + d11 * a01 + d12 * a02) - (d00 * a10 + d01 * a11 + d02 * a12)))
    sine = math.sqrt(skew[0] ** 2 + skew[1] ** 2 + skew[2] ** 2)
    cosine = 0.5 * ((d00 * a00 + d01 * a01 + d02 * a02) + (d10 * a10 + d11 * a11 + d12 * a12)
                    + (d20 * a20 + d21 * a21 + d22 * a22) - 1.0)
    if sine < 1e-12:
        if cosine > 0:
            return list(skew)  # small angle: the skew part is the rotation vector itself
        # Half a turn: the axis is the column of (R + I) with the largest norm.
        columns = np.array(d) @ np.array(a).T + np.eye(3)
        axis = columns[:, np.argmax(np.linalg.norm(columns, axis=0))]
        return (np.pi * axis / np.linalg.norm(axis)).tolist()
    scale = math.atan2(sine, cosine) / sine
    return [scale * skew[0], scale * skew[1], scale * skew[2]]


def damped_pseudoinverse_solve(J: np.ndarray, V: np.ndarray,
                               singular_threshold: float = SINGULAR_THRESHOLD,
                               max_damping: float = MAX_DAMPING) -> tuple[np.ndarray, float]:
    """Solves J qdot = V in the damped least-squares sense.

    The damping lambda is 0 while the smallest singular value sigma_min of J is at least
    `singular_threshold`; below it lambda^2 = max_damping^2 (1 - (sigma_min / threshold)^2).

    Args:
        J: the (6, n) Jacobian.
        V: the (6,) spatial velocity to reach.
        singular_threshold: where the damping starts (J's units).
        max_damping: lambda at sigma_min = 0 (J's units).

    Returns:
        (qdot, smallest singular value of J).
    """
    U, sigma, Vt = np.linalg.svd(J)
    sigma_min = sigma[-1]
    damping_squared = 0.0
    if sigma_min < singular_threshold:
        damping_squared = max_damping**2 * (1.0 - (sigma_min / singular_threshold) ** 2)
    gains = sigma / (sigma**2 + damping_squared)
    return Vt.T @ (gains * (U.T @ V)), sigma_min


def scale_to_limits(qdot: np.ndarray, limit) -> np.ndarray:
    """Scales the whole vector down so that no joint exceeds its limit (direction kept).

    Args:
        qdot: the joint velocities.
        limit: the per-joint limits (an array, or a list of floats, which is quicker).
    """
    if isinstance(limit, np.ndarray):
        limit = limit.tolist()
    ratio = max(map(truediv, map(abs, qdot.tolist()), limit))
    return qdot / ratio if ratio > 1.0 else qdot


class JacobianVelocityController(LeafSystem):
    """Resolved-rate control of the ee, sampled at a fixed period.

    Ports:
        input `V_WE_desired`: desired spatial velocity of the ee in the world, `[w; v]`
            (rad/s, m/s).
        input `X_WE_desired` (only when `gain > 0`): desired ee pose `[x, y, z, roll, pitch,
            yaw]` (m, rad), the pose V_WE_desired integrates to.
        input `arm_state`: the arm's measured `[q; v]` (12).
        output `velocity_command`: joint velocities (rad/s), held between samples.

    The gain and the velocity limit are the arguments the lab gives any controller (the role's
    factory arguments, `anno_drake.harness.roles`), so the class is itself a factory for the
    role; the rest of its settings are in `config`.

    Args:
        gain: K (1/s), the feedback on the pose error; 0 is the course's open-loop method.
        velocity_limit: per-joint speed limits (rad/s) the command is scaled into.
        config: the sampling period and the damping near singularities.
        plant: a plant of the arm whose Jacobian and ee pose the controller uses, in a context
            of its own (default: none, the arm's closed form, `pose_and_jacobian`, which equals
            the arm's plant to 1e-15 and takes fewer calls from Python at every sample).

    Raises:
        ValueError: naming the argument, for a gain that is not a finite number >= 0, a
            velocity limit that is not 6 positive numbers, or a config of the wrong type.
    """

    def __init__(
        self,
        gain: float = DEFAULT_GAIN,
        velocity_limit=HARDWARE_VELOCITY_LIMIT,
        config: JacobianControllerConfig = JacobianControllerConfig(),
        plant: MultibodyPlant | None = None,
    ):
        super().__init__()
        if not isinstance(config, JacobianControllerConfig):
            raise ValueError(
                f"config must be a JacobianControllerConfig, got {type(config).__name__}")
        if not (np.isfinite(gain) and gain >= 0):
            raise ValueError(f"gain must be >= 0, got {gain!r}")
        self._config = config
        self._velocity_limit = np.asarray(velocity_limit, dtype=float)
        if self._velocity_limit.shape != (NUM_JOINTS,) or np.any(self._velocity_limit <= 0):
            raise ValueError(f"velocity_limit must be 6 positive numbers, got {velocity_limit}")
        self._gain = float(gain)
        self._plant = plant
        if plant is not None:
            self._plant_context = plant.CreateDefaultContext()
            self._ee_frame = plant.GetFrameByName(EE_FRAME_NAME)
            self._world_frame = plant.world_frame()
            self._Kinematics = self._PlantKinematics
        else:
            self._Kinematics = self._ClosedFormKinematics
        self._limit = self._velocity_limit.tolist()

        self._V_desired_port = self.DeclareVectorInputPort("V_WE_desired", 6)
        self._X_desired_port = (
            self.DeclareVectorInputPort("X_WE_desired", 6) if self._gain > 0 else None
        )
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
        self._command_index = self.DeclareDiscreteState(NUM_JOINTS)
        self.DeclareInitializationDiscreteUpdateEvent(self._Update)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=config.period, offset_sec=0.0, update=self._Update
        )
        # The held command is the state itself: no Python call to read it.
        self.DeclareStateOutputPort("velocity_command", self._command_index)
        self._zero = np.zeros(3)
        # [V | I]: the right-hand sides of the solve for J^-1 V and J^-1.
        self._right_hand_sides = np.hstack([np.zeros((NUM_JOINTS, 1)), np.eye(NUM_JOINTS)])
        self._largest_inverse_norm_squared = config.singular_threshold ** -2

    @property
    def config(self) -> JacobianControllerConfig:
        """The controller's period and damping settings."""
        return self._config

    def CalcVelocityCommand(self, q: np.ndarray, V_desired: np.ndarray, pose_desired=None):
        """The command for joint positions q (what a sample computes), for tests and tools."""
        q = np.asarray(q, dtype=float)
        V_desired = np.asarray(V_desired, dtype=float)
        if self._gain > 0 and pose_desired is not None:
            pose_desired = np.asarray(pose_desired, dtype=float)
        else:
            pose_desired = None
        return self._Command(q, V_desired, pose_desired)

    def _PlantKinematics(self, q: np.ndarray, with_pose: bool):
        """(R_WE's rows, p_WE, J) from the given plant (R and p None unless `with_pose`)."""
        self._plant.SetPositions(self._plant_context, q)
        J = self._plant.CalcJacobianSpatialVelocity(
            self._plant_context, JacobianWrtVariable.kV, self._ee_frame, self._zero,
            self._world_frame, self._world_frame,
        )
        if not with_pose:
            return None, None, J
        X_WE = self._plant.CalcRelativeTransform(
            self._plant_context, self._world_frame, self._ee_frame
        ).GetAsMatrix34().tolist()
        return [row[:3] for row in X_WE], (X_WE[0][3], X_WE[1][3], X_WE[2][3]), J

    @staticmethod
    def _ClosedFormKinematics(q: np.ndarray, with_pose: bool):
        """(R_WE's rows, p_WE, J) from the arm's closed form."""
        R, p, columns = pose_and_jacobian(q.tolist())
        # (J's transpose, a view: the LU solve reads any layout)
        return R, p, np.array(columns).T

    def _Command(self, q: np.ndarray, V_desired: np.ndarray, pose_desired) -> np.ndarray:
        # (runs at every sample: plain floats and numpy's own gufuncs, no wrappers)
        R, p, J = self._Kinematics(q, pose_desired is not None)
        # The right-hand side V is written straight into the solve's first column.
        right = self._right_hand_sides
        if pose_desired is None:
            right[:, 0] = V_desired
        else:
            x, y, z, roll, pitch, yaw = pose_desired.tolist()
            K = self._gain
            w = _rotation_error(R, rotation_rows(roll, pitch, yaw))
            wx, wy, wz, vx, vy, vz = V_desired.tolist()
            right[:, 0] = (wx + K * w[0], wy + K * w[1], wz + K * w[2],
                           vx + K * (x - p[0]), vy + K * (y - p[1]), vz + K * (z - p[2]))
        qdot = self._UndampedSolve(J)
        if qdot is None:
            qdot, _ = damped_pseudoinverse_solve(J, right[:, 0].copy(),
                                                 self._config.singular_threshold,
                                                 self._config.max_damping)
        return scale_to_limits(qdot, self._limit)

    def _UndampedSolve(self, J: np.ndarray, V: np.ndarray | None = None) -> np.ndarray | None:
        """J^-1 V where J is certainly conditioned well enough for no damping, else None.

        One LU solve gives J^-1 V and J^-1 together: sigma_min(J) = 1 / |J^-1|_2 >=
        1 / |J^-1|_F, so a Frobenius norm of J^-1 within 1 / singular_threshold means the
        damped least squares has no damping here, and its answer is J^-1 V. (The LU solve
        costs a sixth of the SVD, and rounds as well: tests/test_jacobian_controller.py.)

        Args:
            J: the Jacobian.
            V: the right-hand side (default: the one `_Command` wrote into the solve's first
                column).
        """
        right = self._right_hand_sides
        if V is not None:
            right[:, 0] = V
        # (an exactly singular J makes the solve answer NaN, taken below as "use the SVD",
        # without a floating-point warning)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            solution = _LU_SOLVE(J, right)
            # (|[J^-1 V, J^-1]|_F bounds |J^-1|_F from above)
            norm_squared = np.vdot(solution, solution)
        if not norm_squared <= self._largest_inverse_norm_squared:
            return None  # (NaN too: an exactly singular J)
        return solution[:, 0]

    def _Update(self, context: Context, discrete_state: DiscreteValues) -> None:
        q = self._state_port.Eval(context)[:NUM_JOINTS]
        pose = self._X_desired_port.Eval(context) if self._X_desired_port else None
        command = self._Command(q, self._V_desired_port.Eval(context), pose)
        discrete_state.set_value(self._command_index, command)
