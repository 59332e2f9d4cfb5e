"""The lab scripts with --use: built-ins give the default figures, bad replacements are
stopped with a clear message and a non-zero status, before or during the run."""

import json
from pathlib import Path

import numpy as np
import pytest
from lab_scripts import LoadScript

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _script(name):
    return LoadScript(name)


def _run_json(script, tmp_path, *arguments):
    out = tmp_path / f"out{len(list(tmp_path.iterdir()))}.json"
    assert _script(script).main(["--quiet", "--json", str(out), *arguments]) == 0
    return json.loads(out.read_text())


def _check_identical(default: dict, replaced: dict) -> None:
    """`replaced` (a run through --use) against `default` (the script's own, left unchanged)."""
    default, replaced = dict(default), dict(replaced)
    default.pop("planning_time", None)
    replaced.pop("planning_time", None)
    # The report names what ran: the built-in by name, the same system through --use as the
    # user's (whose via times it declares).
    for key, built_in in (("trajectory_label", "the built-in quintic trajectory"),
                          ("via_times_declared", None)):
        if key in default:
            assert default.pop(key) == built_in
            assert replaced.pop(key) != built_in
    assert replaced == default


def test_built_in_ik_through_use_gives_identical_figures(tmp_path):
    # Lab 1 with its settling cut to 1.5 s: the figures, not the accuracy, are compared.
    extra = ["--settle-time", "1.5"]
    default = _run_json("lab1_kinematics.py", tmp_path, *extra)
    replaced = _run_json("lab1_kinematics.py", tmp_path, "--use",
                         "ik=anno_drake.systems.ik:IkSystem", *extra)
    _check_identical(default, replaced)


def test_built_in_trajectory_through_use_gives_identical_figures(tmp_path, lab3_script_run):
    # Against the script's default run (conftest.py, which also wrote its plots and replay:
    # what is drawn must not change the figures).
    assert lab3_script_run.status == 0
    replaced = _run_json("lab3_trajectory.py", tmp_path, "--use",
                         "trajectory=anno_drake.systems.quintic_source:QuinticTrajectorySource")
    _check_identical(lab3_script_run.data, replaced)


def test_built_in_bell_ringer_through_use_gives_identical_figures(tmp_path, lab5_script_run):
    # 10 s of Lab 5 (one strike), against the script's default run of the same 10 s
    # (conftest.py): identical figures show the same system ran.
    assert lab5_script_run.status == 0
    replaced = _run_json("lab5_bell.py", tmp_path, "--duration", "10", "--use",
                         "bell_ringer=anno_drake.bell.ringer:MakeBellRinger")
    _check_identical(lab5_script_run.data, replaced)


def test_the_python_state_machine_alone_rings_the_same(tmp_path, lab5_script_run):
    # The BellRinger LeafSystem alone computes its command in Python at every step; the
    # built-in passes the same command through C++ while on schedule. Shortened to 10 s, as is
    # the script's default run it is compared with (conftest.py).
    assert lab5_script_run.status == 0
    default = lab5_script_run.data
    alone = _run_json("lab5_bell.py", tmp_path, "--duration", "10",
                      "--use", "bell_ringer=anno_drake.bell.ringer:BellRinger")
    assert alone["strikes"] == default["strikes"] == 1
    np.testing.assert_allclose(alone["strike_times"], default["strike_times"], atol=1e-12)
    for key in ("max_velocity_ratio", "max_acceleration_ratio"):
        # (acceleration from differences of velocities: 1e-5 of the limit at most)
        assert alone[key] == pytest.approx(default[key], rel=1e-5), key
    # The least clearance is read from SceneGraph's box-cylinder distance, which jumps by
    # micrometres under joint changes of 1e-12 rad near the closest approach: compared to
    # three times that jitter, measured on the same plan (about 4.5e-6 m). A real difference
    # still shows: one of the first three joints 2e-4 rad off the path there moves the
    # clearance by 3e-5 to 4e-5 m.
    from lab5_clearance import ClearanceJitter

    from anno_drake.bell.config import Lab5Scenario
    from anno_drake.bell.planner import PlanBellRinging

    scenario = Lab5Scenario()
    jitter = ClearanceJitter(scenario, PlanBellRinging(scenario))
    assert 0.0 < jitter < 2e-5  # a tolerance that would still see a real difference
    assert alone["min_clearance"] == pytest.approx(default["min_clearance"], abs=3 * jitter)
    assert max(alone["strike_errors"]) < 1e-9


WRONG_SIZE = '''
from pydrake.systems.framework import LeafSystem

class Wrong(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 7, lambda c, o: o.SetZero())
'''

NAN_AFTER_HALF_SECOND = '''
import numpy as np
from pydrake.systems.framework import LeafSystem

class Broken(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        value = np.nan if context.get_time() >= 0.5 else 0.0
        output.SetFromVector(np.full(6, value))
'''

SATURATING = NAN_AFTER_HALF_SECOND.replace("np.nan", "50.0")


def test_wrong_port_size_rejected_before_simulation(tmp_path, capsys):
    path = tmp_path / "wrong.py"
    path.write_text(WRONG_SIZE)
    status = _script("lab2_velocity.py").main(["--quiet", "--use", f"controller={path}:Wrong"])
    assert status == 2
    error = capsys.readouterr().err
    assert "'velocity_command' has size 7" in error and "needs 6" in error


@pytest.mark.parametrize("source, words", [
    (NAN_AFTER_HALF_SECOND, r"t = 0.500 s: its 'velocity_command'[0] output nan"),
    (SATURATING, "asked 50, beyond the arm's velocity limit"),
])
def test_misbehaving_controller_stops_the_run_with_a_report(tmp_path, capsys, source, words):
    path = tmp_path / "broken.py"
    path.write_text(source)
    out = tmp_path / "lab4.json"
    status = _script("lab4_fixed_point.py").main(
        ["--quiet", "--json", str(out), "--use", f"controller={path}:Broken"])
    assert status == 3
    error = capsys.readouterr().err
    assert "stopped: the controller stopped the run" in error and words in error
    assert not out.exists()


@pytest.mark.parametrize("use, words", [
    ("ik=anno_drake.systems.ik:IkSystem", "this lab's roles are controller"),
    ("controller", "expected ROLE=module:Name"),
    ("controller=no_such_module:Thing", "cannot import"),
])
def test_bad_use_option(capsys, use, words):
    assert _script("lab2_velocity.py").main(["--quiet", "--use", use]) == 2
    assert words in capsys.readouterr().err


RAISING = '''
import numpy as np
from pydrake.systems.framework import LeafSystem


def first_beyond(values):
    return values[7]


class Indexing(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self._state = self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        q = self._state.Eval(context)[:6]
        if context.get_time() >= 0.2:
            first_beyond(q)
        output.SetFromVector(np.zeros(6))


class Multiplying(Indexing):
    def _Calc(self, context, output):
        J = np.eye(6)[:, :5]
        output.SetFromVector(J @ self._state.Eval(context)[:6])


class Constructing(Indexing):
    def __init__(self):
        super().__init__()
        self._scale = 1.0 / 0.0


def Factory(gain):
    return {"gain": gain}["velocity_limit"]
'''


def _Shown(path) -> str:
    """A file as the scripts name it: relative to the working folder when inside it."""
    import os

    relative = os.path.relpath(path)
    return str(path) if relative.startswith("..") else relative


def _Line(source: str, text: str) -> int:
    """The line number of the only line of `source` that is `text` (stripped)."""
    numbers = [number for number, line in enumerate(source.splitlines(), 1)
               if line.strip() == text]
    assert len(numbers) == 1, text
    return numbers[0]


@pytest.mark.parametrize("name, head, frames", [
    ("Indexing", "IndexError: index 7 is out of bounds for axis 0 with size 6 at t = 0.200 s "
     "simulated", [("_Calc", "first_beyond(q)"), ("first_beyond", "return values[7]")]),
    ("Multiplying", "ValueError: matmul: Input operand 1 has a mismatch in its core dimension",
     [("_Calc", "output.SetFromVector(J @ self._state.Eval(context)[:6])")]),
    ("Constructing", "ZeroDivisionError: float division by zero while the lab was built",
     [("__init__", "self._scale = 1.0 / 0.0")]),
    ("Factory", "KeyError: 'velocity_limit' while the lab was built",
     [("Factory", 'return {"gain": gain}["velocity_limit"]')]),
])
def test_an_exception_in_your_code_shows_your_frames_only(tmp_path, capsys, name, head, frames):
    path = tmp_path / "raising.py"
    path.write_text(RAISING)
    out = tmp_path / "lab2.json"
    status = _script("lab2_velocity.py").main(
        ["--quiet", "--json", str(out), "--use", f"controller={path}:{name}"])
    from anno_drake.cli import EXIT_BAD_INPUT, EXIT_ROLE_ERROR

    assert status == EXIT_ROLE_ERROR != EXIT_BAD_INPUT  # (a contract error is EXIT_BAD_INPUT)
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines[0].startswith(f"error: the controller replacement {name} raised {head}")
    expected = []
    for function, text in frames:
        expected += [f"  {_Shown(path)}:{_Line(RAISING, text)} in {function}", f"    {text}"]
    # The lab's, Drake's and numpy's frames are left out, and so is Python's own traceback.
    assert lines[1:] == expected
    assert not out.exists()


def test_a_drake_trajectory_source_runs_lab3(tmp_path, capsys):
    from pydrake.trajectories import PiecewisePolynomial

    from anno_drake.arm.limits import MotionLimits
    from anno_drake.labs.lab3_trajectory import Lab3JointWaypoints, MakeLab3Trajectory

    example = EXAMPLES / "trajectory_source.py"
    out = tmp_path / "lab3.json"
    status = _script("lab3_trajectory.py").main(
        ["--json", str(out), "--use",
         f"trajectory={example}:CubicSplineTrajectory"])
    assert status == 0
    printed = capsys.readouterr().out
    assert ("its only output 'y0' (18) is taken as 'state' (entries 0-11) and 'acceleration' "
            "(entries 12-17)") in printed
    results = json.loads(out.read_text())
    # The spline the example builds, made here again from the lab's own waypoints and times:
    # the simulated peaks are its peaks (the built-in quintic's are 0.88 and 0.999).
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        MakeLab3Trajectory().via_times(), Lab3JointWaypoints().T, np.zeros(6), np.zeros(6))
    times = np.linspace(spline.start_time(), spline.end_time(), 20001)
    velocity_limit, acceleration_limit = MotionLimits().validated("limits")
    planned_velocity = max(np.max(np.abs(spline.EvalDerivative(t, 1).ravel()) / velocity_limit)
                           for t in times)
    planned_acceleration = max(
        np.max(np.abs(spline.EvalDerivative(t, 2).ravel()) / acceleration_limit) for t in times)
    assert results["max_velocity_ratio"] == pytest.approx(planned_velocity, rel=1e-3)
    assert results["max_acceleration_ratio"] == pytest.approx(planned_acceleration, rel=1e-2)
    assert planned_acceleration > 1.1  # (not the quintic's: above the course's limit)
    # With its acceleration fed forward the arm passes the waypoints as closely as the
    # built-in does.
    assert max(entry["error"] for entry in results["waypoints"]) < 1e-7


HELPER_BASE = '''
import numpy as np
from pydrake.systems.framework import LeafSystem


class Base(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        output.SetFromVector(np.ones(6) / self.scale())

    def scale(self):
        return [1.0, 2.0][2]
'''


def test_an_exception_in_a_file_beside_yours_is_still_yours(tmp_path, capsys):
    # The replacement's class only inherits its callbacks from a helper file of the user's:
    # its own file is not in the traceback, the helper's is.
    (tmp_path / "my_helpers.py").write_text(HELPER_BASE)
    (tmp_path / "mine.py").write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(tmp_path)!r})\n"
        "from my_helpers import Base\n"
        "\n"
        "class Mine(Base):\n"
        "    pass\n")
    status = _script("lab2_velocity.py").main(
        ["--quiet", "--use", f"controller={tmp_path / 'mine.py'}:Mine"])
    assert status == 4
    lines = capsys.readouterr().err.strip().splitlines()
    helper = _Shown(tmp_path / "my_helpers.py")
    assert lines == [
        "error: the controller replacement Mine raised IndexError: list index out of range at "
        "t = 0.000 s simulated",
        f"  {helper}:{_Line(HELPER_BASE, 'output.SetFromVector(np.ones(6) / self.scale())')} "
        "in _Calc",
        "    output.SetFromVector(np.ones(6) / self.scale())",
        f"  {helper}:{_Line(HELPER_BASE, 'return [1.0, 2.0][2]')} in scale",
        "    return [1.0, 2.0][2]",
    ]
