"""Role contracts: the built-ins meet them, replacements are checked before any simulation."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.planner import PlanBellRinging
from anno_drake.bell.ringer import BellRinger
from anno_drake.harness.roles import (
    ROLES,
    BuildReplacement,
    CheckRole,
    DescribeRoles,
    LoadReplacement,
    RoleContractError,
)
from anno_drake.labs.lab1_kinematics import MakeLab1Diagram
from anno_drake.labs.lab2_velocity import MakeLab2Diagram, MakeLab2Reference
from anno_drake.labs.lab3_trajectory import MakeLab3Diagram, MakeLab3Trajectory
from anno_drake.labs.lab5_bell import MakeLab5Diagram
from anno_drake.labs.velocity import SimulateVelocityLab
from anno_drake.systems.ik import IkSystem
from anno_drake.systems.jacobian_controller import JacobianVelocityController
from anno_drake.systems.quintic_source import QuinticTrajectorySource

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture(scope="module")
def lab5_plan():
    return PlanBellRinging(Lab5Scenario())


def _built_ins(lab5_plan):
    scenario = Lab5Scenario()
    return {
        "ik": [IkSystem()],
        "controller": [JacobianVelocityController(gain=0.0), JacobianVelocityController()],
        "trajectory": [QuinticTrajectorySource(MakeLab3Trajectory())],
        "bell_ringer": [BellRinger(lab5_plan, scenario.bell.center, scenario.waypoint_b,
                                   scenario.strike_tolerance, end_time=100.0)],
    }


def test_every_built_in_meets_its_contract(lab5_plan):
    built_ins = _built_ins(lab5_plan)
    assert set(built_ins) == set(ROLES)
    for role, systems in built_ins.items():
        for system in systems:
            CheckRole(system, role)
            reference = LoadReplacement(ROLES[role].reference)
            assert isinstance(system, reference)


class _WrongSizeController(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 5,
                                     lambda context, output: output.SetZero())


class _MissingPortIk(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("pose", 6)
        self.DeclareVectorInputPort("position_measured", 6)
        self.DeclareVectorOutputPort("position_command", 6,
                                     lambda context, output: output.SetZero())


def test_wrong_size_is_rejected_before_simulation():
    with pytest.raises(RoleContractError, match=r"'velocity_command' has size 5.*needs 6"):
        MakeLab2Diagram(controller=_WrongSizeController())


def test_missing_port_is_named():
    with pytest.raises(RoleContractError, match=r"no input port 'ee_pose'.*'pose' \(6\)"):
        MakeLab1Diagram("pose", ik=_MissingPortIk())


def test_not_a_system_is_rejected():
    with pytest.raises(RoleContractError, match=r"returned 42 \(int\), not a Drake System"):
        BuildReplacement(lambda: 42, "controller")
    with pytest.raises(RoleContractError, match="System or a factory"):
        BuildReplacement(3.0, "controller")


def test_factory_gets_only_the_arguments_it_names():
    seen = {}

    def factory(velocity_limit):
        seen["velocity_limit"] = velocity_limit
        return JacobianVelocityController(gain=0.0, velocity_limit=velocity_limit)

    system = BuildReplacement(factory, "controller", velocity_limit=np.full(6, 2.0), gain=4.0)
    assert isinstance(system, JacobianVelocityController)
    np.testing.assert_array_equal(seen["velocity_limit"], np.full(6, 2.0))


def test_built_in_as_replacement_gives_identical_results():
    reference = MakeLab2Reference()
    duration = 3.0  # shortened: identical logs over the start show the same system runs
    default = SimulateVelocityLab(MakeLab2Diagram(), np.zeros(6), duration)
    replaced = SimulateVelocityLab(
        MakeLab2Diagram(controller=LoadReplacement(ROLES["controller"].reference)),
        np.zeros(6), duration,
    )
    np.testing.assert_array_equal(default.q, replaced.q)
    np.testing.assert_array_equal(default.X_WE, replaced.X_WE)
    assert default.times[-1] == pytest.approx(duration)
    assert np.ptp(default.q[:, 0]) > 0 and reference.end_time > duration  # it moved


def test_other_labs_accept_replacements(lab5_plan):
    trajectory_source = BuildReplacement(
        LoadReplacement(f"{EXAMPLES / 'naive_trajectory.py'}:LinearJointTrajectory"),
        "trajectory", q_points=np.zeros((4, 6)), via_times=[0.0, 1.0, 2.0, 3.0],
    )
    assert MakeLab3Diagram(source=trajectory_source).diagram.HasSubsystemNamed("trajectory")
    lab = MakeLab5Diagram(Lab5Scenario(), lab5_plan, ringer=lambda plan, scenario, end_time:
                          BellRinger(plan, scenario.bell.center, scenario.waypoint_b,
                                     scenario.strike_tolerance, end_time))
    assert isinstance(lab.ringer, BellRinger)


def test_abstract_port_is_rejected():
    from pydrake.common.value import AbstractValue

    class _AbstractIk(LeafSystem):
        def __init__(self):
            super().__init__()
            self.DeclareAbstractInputPort("ee_pose", AbstractValue.Make(0))
            self.DeclareVectorInputPort("position_measured", 6)
            self.DeclareVectorOutputPort("position_command", 6,
                                         lambda context, output: output.SetZero())

    with pytest.raises(RoleContractError, match="abstract"):
        CheckRole(_AbstractIk(), "ik")


def test_load_replacement_errors(tmp_path):
    assert LoadReplacement("anno_drake.systems.ik:IkSystem") is IkSystem
    with pytest.raises(ValueError, match="module:Name"):
        LoadReplacement("anno_drake.systems.ik")
    with pytest.raises(ValueError, match="cannot import"):
        LoadReplacement("no_such_module_here:Thing")
    with pytest.raises(ValueError, match="has no 'Missing'"):
        LoadReplacement("anno_drake.systems.ik:Missing")
    with pytest.raises(ValueError, match="no such file"):
        LoadReplacement(f"{tmp_path / 'absent.py'}:Thing")
    source = tmp_path / "mine.py"
    source.write_text("from pydrake.systems.primitives import ConstantVectorSource\n"
                      "def Make():\n    return ConstantVectorSource([0.0] * 12)\n")
    assert callable(LoadReplacement(f"{source}:Make"))


def test_describe_roles_lists_every_port():
    text = DescribeRoles()
    for role in ROLES.values():
        assert role.name in text
        for port in role.ports:
            assert f"'{port.name}'" in text


def _Spline():
    """A 6-joint cubic through four points, its values known from Drake's own polynomial."""
    from pydrake.trajectories import PiecewisePolynomial

    rng = np.random.default_rng(3)
    q_points = rng.uniform(-0.5, 0.5, (4, 6))
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        [0.0, 1.0, 2.5, 4.0], q_points.T, np.zeros(6), np.zeros(6))


def _Outputs(system, time):
    context = system.CreateDefaultContext()
    context.SetTime(time)
    return {name: system.GetOutputPort(name).Eval(context)
            for name in ("state", "acceleration") if system.HasOutputPort(name)}


@pytest.mark.parametrize("order, taken", [
    (1, "'y0' (12) is taken as 'state'"),
    (2, "'y0' (18) is taken as 'state' (entries 0-11) and 'acceleration' (entries 12-17)"),
])
def test_trajectory_source_is_taken_under_its_own_port_name(order, taken):
    from pydrake.systems.primitives import TrajectorySource

    from anno_drake.harness.roles import OutputsRenamed, ReportAdaptations

    spline = _Spline()
    source = TrajectorySource(spline, output_derivative_order=order)
    notes = []
    with ReportAdaptations(notes.append):
        system = BuildReplacement(source, "trajectory")
    assert isinstance(system, OutputsRenamed) and system.system is source
    # An unnamed system stays unnamed for the lab to name (not after its address).
    assert system.get_name() == "" and source.get_name() == "TrajectorySource"
    assert len(notes) == 1 and taken in notes[0] and "no output 'state'" in notes[0]
    for time in (0.3, 1.7, 3.2):
        outputs = _Outputs(system, time)
        np.testing.assert_allclose(outputs["state"], np.concatenate(
            [spline.value(time).ravel(), spline.EvalDerivative(time, 1).ravel()]), atol=1e-12)
        if order == 2:
            np.testing.assert_allclose(outputs["acceleration"],
                                       spline.EvalDerivative(time, 2).ravel(), atol=1e-12)
        else:
            assert "acceleration" not in outputs
    # Outside a ReportAdaptations block nobody is told, and the system is still taken.
    assert BuildReplacement(TrajectorySource(spline, output_derivative_order=order),
                            "trajectory").HasOutputPort("state")
    assert len(notes) == 1


def test_a_single_output_of_another_size_is_refused_with_the_rule():
    from pydrake.systems.primitives import TrajectorySource

    source = TrajectorySource(_Spline(), output_derivative_order=0)
    with pytest.raises(RoleContractError, match=r"no output port 'state'.*'y0' \(6\).*a "
                       r"single output port of size 12 or 18 is taken under any name"):
        BuildReplacement(source, "trajectory")


class _TwoOutputs(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("q", 12, lambda context, output: output.SetZero())
        self.DeclareVectorOutputPort("extra", 6, lambda context, output: output.SetZero())


class _OwnTrajectory(LeafSystem):
    """A trajectory of one's own with its output under another name and a method of its own."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("out", 12, lambda context, output: output.SetFromVector(
            np.full(12, context.get_time())))

    def via_times(self):
        return [0.0, 1.0]


def test_only_a_single_output_is_renamed():
    # Two outputs, neither named as the role's: which one is meant is not guessed.
    with pytest.raises(RoleContractError, match=r"no output port 'state'.*'q' \(12\), "
                       r"'extra' \(6\)$"):
        BuildReplacement(_TwoOutputs(), "trajectory")
    # One output under another name: renamed, and the system's own methods stay reachable.
    system = BuildReplacement(_OwnTrajectory, "trajectory")
    assert system.via_times() == [0.0, 1.0]
    np.testing.assert_array_equal(_Outputs(system, 0.25)["state"], np.full(12, 0.25))
    # A system with the role's port names is left as it is.
    built_in = QuinticTrajectorySource(MakeLab3Trajectory())
    assert BuildReplacement(built_in, "trajectory") is built_in


def test_a_controller_with_one_unnamed_output_keeps_its_inputs():
    from pydrake.systems.primitives import MatrixGain

    # A MatrixGain's ports are u0 and y0: the inputs are not renamed, so the contract still
    # names the missing one.
    with pytest.raises(RoleContractError, match=r"no input port 'V_WE_desired'.*'u0' \(6\)"):
        BuildReplacement(MatrixGain(np.eye(6)), "controller")


USER_CODE = '''
import numpy as np

from anno_drake.arm.kinematics import fk


def through_the_library():
    return fk(np.full(6, np.nan))


def through_numpy():
    return np.linalg.inv(np.zeros((3, 3)))


def deep(depth):
    if depth == 0:
        raise RuntimeError("at the bottom")
    return deep(depth - 1)
'''


def _Raised(function, *arguments):
    try:
        function(*arguments)
    except Exception as error:
        return error
    raise AssertionError("it did not raise")


@pytest.fixture
def user_code(tmp_path):
    path = tmp_path / "user_code.py"
    path.write_text(USER_CODE)
    return LoadReplacement(f"{path}:through_the_library").__globals__, path


def _LineOf(text):
    return [number for number, line in enumerate(USER_CODE.splitlines(), 1)
            if line.strip() == text][0]


def test_user_frames_leave_out_the_library_and_numpy(user_code):
    from anno_drake.harness.roles import UserFrames

    module, path = user_code
    # The kinematics raise (a NaN pose) inside anno_drake, numpy inside numpy: the frames
    # kept are the user's own line that called them, and the test's own frame here.
    for function, line in (("through_the_library", "return fk(np.full(6, np.nan))"),
                           ("through_numpy", "return np.linalg.inv(np.zeros((3, 3)))")):
        error = _Raised(module[function])
        frames = [frame for frame in UserFrames(error) if frame.filename == str(path)]
        assert [(frame.name, frame.lineno, frame.line) for frame in frames] == [
            (function, _LineOf(line), line)]
        assert all("anno_drake" not in frame.filename and "numpy" not in frame.filename
                   for frame in UserFrames(error))


def test_deep_recursion_shows_the_innermost_frames(user_code):
    from anno_drake.harness.roles import MAX_USER_FRAMES, FormatUserFrames

    module, path = user_code
    lines = FormatUserFrames(_Raised(module["deep"], 30))
    # 31 frames of deep and the test's own _Raised: the innermost ten are shown.
    assert lines[0] == f"  ... {32 - MAX_USER_FRAMES} earlier frames of your code"
    assert len(lines) == 1 + 2 * MAX_USER_FRAMES
    bottom = 'raise RuntimeError("at the bottom")'
    assert lines[-2].endswith(f"user_code.py:{_LineOf(bottom)} in deep")
    assert lines[-1] == f"    {bottom}"


def test_frames_quoted_in_a_message_are_read_when_there_is_no_traceback(user_code):
    from anno_drake.harness.roles import FormatUserFrames

    _, path = user_code
    line = _LineOf("return np.linalg.inv(np.zeros((3, 3)))")
    error = RuntimeError(f'Traceback (most recent call last):\n  File "{path}", line {line}, '
                         'in through_numpy\nnumpy.linalg.LinAlgError: Singular matrix')
    assert FormatUserFrames(error)[-2:] == [
        f"  {path}:{line} in through_numpy", "    return np.linalg.inv(np.zeros((3, 3)))"]
