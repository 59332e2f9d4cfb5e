"""The C++ chain of the Jacobian controller against the Python controller it mirrors."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from anno_drake.arm.kinematics import fk, jacobian, transform_to_pose
from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT
from anno_drake.arm.station import SetArmPositions
from anno_drake.labs import velocity
from anno_drake.labs.lab2_velocity import HOME, MakeLab2Diagram
from anno_drake.systems.jacobian_controller import (
    SINGULAR_THRESHOLD,
    JacobianVelocityController,
)
from anno_drake.systems.jacobian_controller_cpp import MakeCppJacobianVelocityController

# The chain and the Python controller solve the same equations in different orders (cofactors
# of two 3 x 3 blocks against an LU of the 6 x 6): they agree to rounding, amplified by J's
# conditioning, which the chain's bound keeps below 50^2 |J|.
RELATIVE_TOLERANCE = 1e-12
WRIST_SINGULAR_Q = np.array([0.3, -0.6, 0.4, 0.2, np.pi / 2, -0.1])
ELBOW_SINGULAR_Q = np.array([0.3, -0.6, np.pi / 2, 0.2, 0.9, -0.1])


class _Chain:
    """The chain on a static context: its command and which path it took."""

    def __init__(self, gain):
        self.diagram = MakeCppJacobianVelocityController(gain=gain)
        self.context = self.diagram.CreateDefaultContext()
        self._limits = self.diagram.GetSubsystemByName("limits")

    def Command(self, q, V, pose=None):
        self.diagram.GetInputPort("V_WE_desired").FixValue(self.context, V)
        self.diagram.GetInputPort("arm_state").FixValue(self.context,
                                                        np.concatenate([q, np.zeros(6)]))
        if pose is not None:
            self.diagram.GetInputPort("X_WE_desired").FixValue(self.context, pose)
        return self.diagram.GetOutputPort("velocity_command").Eval(self.context).copy()

    def ClosedForm(self) -> bool:
        """Whether the last command came from the chain (not the Python damped path)."""
        limits_context = self._limits.GetMyContextFromRoot(self.context)
        return bool(self._limits.get_output_port().Eval(limits_context)[-1] > 0.5)


def _assert_close(actual, expected):
    scale = np.max(np.abs(expected))
    assert np.max(np.abs(actual - expected)) <= RELATIVE_TOLERANCE * scale, (actual, expected)


def _near_pose(q, rng, size=1e-3):
    """A desired pose near fk(q), as the labs give: the feedback then matters."""
    return transform_to_pose(fk(q)) + rng.uniform(-size, size, 6)


@pytest.mark.parametrize("gain", [10.0, 0.0])
def test_chain_equals_python_controller_at_random_poses(gain):
    rng = np.random.default_rng(17)
    chain = _Chain(gain)
    python = JacobianVelocityController(gain=gain)
    closed_form = 0
    for _ in range(150):
        q = rng.uniform(-2.5, 2.5, 6)
        V = rng.uniform(-0.1, 0.1, 6)
        pose = _near_pose(q, rng) if gain > 0 else None
        _assert_close(chain.Command(q, V, pose), python.CalcVelocityCommand(q, V, pose))
        closed_form += chain.ClosedForm()
    # (about half of the random poses are far enough from a singularity for the bound)
    assert 40 <= closed_form <= 120


def test_closed_form_only_where_sigma_min_is_above_the_threshold():
    # The bound is a proof: wherever the chain keeps its own command, the SVD's smallest
    # singular value is at least the threshold (so the damping is zero).
    rng = np.random.default_rng(5)
    chain = _Chain(0.0)
    smallest_kept, largest_rejected_sigma = np.inf, 0.0
    for _ in range(300):
        q = rng.uniform(-3.0, 3.0, 6)
        chain.Command(q, np.full(6, 0.01))
        sigma_min = np.linalg.svd(jacobian(q), compute_uv=False)[-1]
        if chain.ClosedForm():
            smallest_kept = min(smallest_kept, sigma_min)
        else:
            largest_rejected_sigma = max(largest_rejected_sigma, sigma_min)
    assert smallest_kept >= SINGULAR_THRESHOLD
    # ... and the bound is not so loose that it rejects everything well away from singular.
    assert smallest_kept < 1.5 * SINGULAR_THRESHOLD


@pytest.mark.parametrize("q", [WRIST_SINGULAR_Q, ELBOW_SINGULAR_Q,
                               WRIST_SINGULAR_Q + [0, 0, 0, 0, 5e-3, 0]],
                         ids=["wrist", "elbow", "near_wrist"])
def test_singular_poses_take_the_damped_path(q):
    rng = np.random.default_rng(2)
    chain = _Chain(10.0)
    python = JacobianVelocityController(gain=10.0)
    V = rng.uniform(-0.05, 0.05, 6)
    pose = _near_pose(q, rng)
    command = chain.Command(q, V, pose)
    assert not chain.ClosedForm()
    np.testing.assert_array_equal(command, python.CalcVelocityCommand(q, V, pose))
    assert np.all(np.isfinite(command))


def test_half_turn_error_takes_the_damped_path():
    q = np.array([0.3, -0.6, 0.4, 0.2, 0.9, -0.1])
    X = fk(q)
    # the desired pose: the ee's turned by half a turn about its own z
    X_desired = X.copy()
    X_desired[:3, :3] = X[:3, :3] @ np.diag([-1.0, -1.0, 1.0])
    pose = transform_to_pose(X_desired)
    chain = _Chain(10.0)
    command = chain.Command(q, np.zeros(6), pose)
    assert not chain.ClosedForm()
    np.testing.assert_array_equal(
        command, JacobianVelocityController(gain=10.0).CalcVelocityCommand(q, np.zeros(6), pose))


def test_command_is_scaled_into_the_velocity_limits():
    rng = np.random.default_rng(8)
    chain = _Chain(10.0)
    python = JacobianVelocityController(gain=10.0)
    limit = np.asarray(HARDWARE_VELOCITY_LIMIT)
    scaled = 0
    for _ in range(40):
        q = np.array([0.3, -0.6, 0.4, 0.2, 0.9, -0.1]) + rng.uniform(-0.2, 0.2, 6)
        V = rng.uniform(-3.0, 3.0, 6)
        pose = _near_pose(q, rng)
        command = chain.Command(q, V, pose)
        assert chain.ClosedForm()
        _assert_close(command, python.CalcVelocityCommand(q, V, pose))
        ratio = np.max(np.abs(command) / limit)
        assert ratio <= 1.0 + 1e-15
        scaled += ratio > 1.0 - 1e-12
    assert scaled >= 30  # (these speeds are well beyond the limits: most are scaled)


def test_bad_gain_is_refused_by_name():
    with pytest.raises(ValueError, match="gain must be >= 0, got -1"):
        MakeCppJacobianVelocityController(gain=-1.0)


def test_first_value_is_the_initialization_sample_then_held():
    # The Python controller samples in an initialization event: its command is there before
    # the first step. The chain's output must be too (a bare ZeroOrderHold would give zero),
    # and then stay held between samples while its inputs change.
    q = np.array([0.3, -0.6, 0.4, 0.2, 0.9, -0.1])
    V = np.array([0.01, -0.02, 0.03, 0.04, -0.05, 0.02])
    pose = transform_to_pose(fk(q))
    python = JacobianVelocityController(gain=10.0)
    chain = _Chain(10.0)
    expected = python.CalcVelocityCommand(q, V, pose)
    chain.Command(q, V, pose)
    simulator = Simulator(chain.diagram, chain.context)
    simulator.Initialize()
    output = chain.diagram.GetOutputPort("velocity_command")
    _assert_close(output.Eval(chain.context), expected)
    simulator.AdvanceTo(0.5e-3)  # (the sample at 0 taken, the next at 1 ms not yet)
    chain.diagram.GetInputPort("V_WE_desired").FixValue(chain.context, 2 * V)
    _assert_close(output.Eval(chain.context), expected)
    simulator.AdvanceTo(1.5e-3)
    _assert_close(output.Eval(chain.context), python.CalcVelocityCommand(q, 2 * V, pose))


def test_in_lab2_the_commands_equal_the_python_controllers(monkeypatch):
    # 0.3 s of Lab 2 (what the comparison needs: the start from rest and the first speed-up).
    def Commands():
        lab = MakeLab2Diagram()
        context = lab.diagram.CreateDefaultContext()
        SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), HOME)
        Simulator(lab.diagram, context).AdvanceTo(0.3)
        log = lab.loggers["commanded"].FindLog(context)
        return log.data()[velocity.COMMAND_LOG_ROWS].T

    python = Commands()
    monkeypatch.setattr(velocity, "JacobianVelocityController",
                        MakeCppJacobianVelocityController)
    chain = Commands()
    assert python.shape == chain.shape and python.shape[0] >= 300
    scale = np.max(np.abs(python))
    assert scale > 1e-3  # (the arm is moving by the end)
    # In closed loop the two runs' poses part by rounding (eps on a metre), which the feedback
    # turns into up to K eps 1 m |J^-1| of command whatever its size (|J^-1|_F <= 1 /
    # SINGULAR_THRESHOLD wherever the chain keeps its own command).
    floor = 10.0 * np.finfo(float).eps * 1.0 / SINGULAR_THRESHOLD
    assert np.max(np.abs(chain - python)) <= RELATIVE_TOLERANCE * scale + floor
