"""Bad input to the lab scripts: every case is one line on stderr naming the bad value, with
the documented exit status, and nothing is simulated (or written) for nothing.

The scripts' `main(argv)` run in-process. Runs that do start are stopped early on purpose (a
replacement that raises 50 ms in, a Lab 1 settle time of 0.1 s): the tests are about how a run
ends, not about its figures.
"""

import json

import numpy as np
import pytest
from lab_scripts import LoadScript
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from anno_drake import cli
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.scenario import MIN_TIME_STEP
from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
from anno_drake.harness.roles import CheckFactory, LoadReplacement, RoleContractError


def _script(name):
    return LoadScript(name)


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, f"expected one line, got {len(lines)}:\n{text}"
    assert "Traceback" not in text
    return lines[0]


def _refused(capsys, script, argv, status=cli.EXIT_BAD_INPUT) -> str:
    """Runs a script expecting argparse's refusal (SystemExit) and returns its one line."""
    with pytest.raises(SystemExit) as exit_info:
        _script(script).main(argv)
    assert exit_info.value.code == status
    return _one_line(capsys.readouterr().err)


def _status(capsys, script, argv) -> tuple[int, str]:
    """Runs a script that returns a status; returns (status, its one line on stderr)."""
    status = _script(script).main(argv)
    return status, _one_line(capsys.readouterr().err)


def _raised(capsys, script, argv, user_file) -> tuple[int, str]:
    """Runs a script whose replacement raises; returns (status, the `error:` line), checking
    that every line after it is one of the replacement's own frames (`file:line in function`,
    then its source line) and none is the library's."""
    status = _script(script).main(argv)
    text = capsys.readouterr().err
    lines = text.strip().splitlines()
    assert "Traceback" not in text and len(lines) >= 3, text
    frames, sources = lines[1::2], lines[2::2]
    assert len(frames) == len(sources), text
    assert all(line.startswith("  ") and f"{user_file.name}:" in line for line in frames), text
    assert all(line.startswith("    ") for line in sources), text
    return status, lines[0]


# 1. Times: finite, in range, more than a few plant steps.

@pytest.mark.parametrize("script, argv, words", [
    ("lab5_bell.py", ["--duration", "inf"], ["--duration", "'inf'", "finite"]),
    ("lab5_bell.py", ["--duration", "nan"], ["--duration", "'nan'", "finite"]),
    ("lab5_bell.py", ["--duration", "-3"], ["--duration", "'-3'", "(0, 3600]"]),
    ("lab5_bell.py", ["--duration", "3600.5"], ["--duration", "'3600.5'", "(0, 3600]"]),
    ("lab5_bell.py", ["--duration", "ten"], ["--duration", "'ten'"]),
    ("lab5_bell.py", ["--duration", "1e-9"],
     ["--duration", "1e-09 s", "shorter than 10 plant steps", "0.02 s"]),
    ("lab5_bell.py", ["--duration", "0.009", "--time-step", "0.001"],
     ["--duration", "0.009 s", "0.01 s at a 0.001 s step"]),
    ("lab5_bell.py", ["--time-step", "1e-6"], ["--time-step", "'1e-6'", "[0.0001, 1]"]),
    ("lab5_bell.py", ["--time-step", "inf"], ["--time-step", "'inf'", "finite"]),
    ("lab5_bell.py", ["--time-step", "0.01"], ["--time-step", "0.01", "too stiff"]),
    ("lab1_kinematics.py", ["--settle-time", "inf"], ["--settle-time", "'inf'", "finite"]),
    ("lab1_kinematics.py", ["--settle-time", "0"], ["--settle-time", "'0'", "(0, 3600]"]),
    ("lab1_kinematics.py", ["--settle-time", "0.005"],
     ["--settle-time", "0.005 s", "shorter than 10 plant steps"]),
])
def test_time_options_are_finite_and_in_range(capsys, script, argv, words):
    # argparse refuses what is no time in range (SystemExit); the scenario's checks refuse the
    # rest before anything is built (the script returns the status).
    try:
        status = _script(script).main(argv)
    except SystemExit as exit_info:
        status = exit_info.code
    assert status == cli.EXIT_BAD_INPUT
    line = _one_line(capsys.readouterr().err)
    for word in words:
        assert word in line, (word, line)


def test_time_argument_bounds():
    time = cli.TimeArgument(0.0, 3600.0)
    assert time("3600") == 3600.0 and time("1e-3") == 1e-3
    step = cli.TimeArgument(MIN_TIME_STEP, 1.0, include_minimum=True)
    assert step("1e-4") == 1e-4
    for text in ("0", "-1", "3600.001", "inf", "-inf", "nan", ""):
        with pytest.raises(Exception, match="time"):
            time(text)
    assert cli.MaxDuration() == 3600.0


# 7. The feedback gain of Labs 2 and 4, and the station's speed whatever it is commanded.

@pytest.mark.parametrize("script", ["lab2_velocity.py", "lab4_fixed_point.py"])
@pytest.mark.parametrize("gain, words", [
    ("1e12", ["--gain", "1e+12", "below 1", "0 <= K < 1000"]),
    ("1000", ["--gain", "1000", "is 1,", "0 <= K < 1000"]),
    ("inf", ["--gain", "inf", "finite"]),
    ("nan", ["--gain", "nan", "finite"]),
    ("-1", ["--gain", "-1", ">= 0"]),
])
def test_unusable_gain_is_refused_with_the_range(capsys, script, gain, words):
    line = _refused(capsys, script, ["--gain", gain])
    for word in words:
        assert word in line.replace("is 1, and", "is 1,"), (word, line)


def test_largest_usable_gain():
    assert cli.GainProblem(999.0) is None and cli.GainProblem(0.0) is None
    assert cli.GainProblem(1000.0) is not None
    assert cli.MaxGain() == pytest.approx(1000.0)


class _Chatter(LeafSystem):
    """A velocity command of +-3 rad/s (the limit) that reverses every `period` steps, each
    joint with its own sign: commands the velocity watch lets through."""

    def __init__(self, period: int, signs, with_controller_ports: bool = False):
        super().__init__()
        self._period, self._signs = period, np.asarray(signs, dtype=float)
        if with_controller_ports:
            self.DeclareVectorInputPort("V_WE_desired", 6)
            self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        step = int(round(context.get_time() / 1e-3))
        sign = 1.0 if (step // self._period) % 2 == 0 else -1.0
        output.SetFromVector(3.0 * sign * self._signs)


def test_station_never_exceeds_the_velocity_limit_whatever_it_is_commanded():
    # Without a limit on the command's change, these reversals ask for 6000 rad/s^2: the
    # effort limits cut the torque and the servos' catch-up drove joints 3 and 5 to 5-12 rad/s.
    # 0.3 s per case is enough: the overshoot came within the first reversals.
    builder = DiagramBuilder()
    config = StationConfig(interface="velocity")
    station = builder.AddNamedSystem("station", MakeArmStation(config))
    command = builder.AddNamedSystem("command", _Chatter(1, np.ones(6)))
    builder.Connect(command.get_output_port(), station.GetInputPort("arm.velocity"))
    logger = LogVectorOutput(station.GetOutputPort("arm.state_estimated"), builder,
                             station.plant().time_step())
    diagram = builder.Build()
    limit = np.asarray(config.velocity_limit)
    rng = np.random.default_rng(3)
    peaks = []
    for period, q_start, signs in [
        (1, np.zeros(6), np.ones(6)),
        (7, np.zeros(6), np.ones(6)),
        (50, np.array([0.27, 0.37, 1.65, 1.09, 2.17, -1.25]), np.ones(6)),
    ] + [(int(rng.choice([7, 50, 100])), rng.uniform(0.8 * POSITION_LOWER + 0.2 * POSITION_UPPER,
                                                      0.2 * POSITION_LOWER + 0.8 * POSITION_UPPER),
          rng.choice([-1.0, 1.0], 6)) for _ in range(5)]:
        command._period, command._signs = period, signs
        context = diagram.CreateDefaultContext()
        SetArmPositions(station, station.GetMyMutableContextFromRoot(context), q_start)
        Simulator(diagram, context).AdvanceTo(0.3)
        v = logger.FindLog(context).data()[6:]
        peaks.append(np.abs(v).max(axis=1))
    peaks = np.array(peaks)
    assert np.all(peaks <= limit + 1e-9), peaks.max(axis=0)
    # The commands are followed (at full speed once a reversal has been ramped through).
    assert peaks[2:].max() == pytest.approx(3.0, abs=1e-9)


def test_chattering_controller_in_lab_2_stays_within_the_velocity_limit():
    # A controller at the limit reversing every 150 ms, through Lab 2's own diagram and logs.
    # Shortened to 1 s: six reversals, where the overshoot appeared at the first.
    from anno_drake.labs.lab2_velocity import HOME, MakeLab2Diagram
    from anno_drake.labs.velocity import SimulateVelocityLab

    lab = MakeLab2Diagram(controller=_Chatter(150, [1, -1, 1, -1, 1, -1],
                                              with_controller_ports=True))
    run = SimulateVelocityLab(lab, HOME, 1.0)
    assert np.abs(run.v).max() <= 3.0 + 1e-9
    assert np.abs(run.v).max() > 2.9


def test_built_in_controller_at_a_huge_gain_stays_within_the_velocity_limit():
    # The case through the library (the scripts refuse the gain): at K = 1e12 the
    # command flips between the limits at every step, and the arm was logged at 3.53 rad/s
    # within the first 0.5 s. Shortened to those 0.5 s.
    from anno_drake.labs.lab2_velocity import HOME, MakeLab2Diagram
    from anno_drake.labs.velocity import SimulateVelocityLab

    run = SimulateVelocityLab(MakeLab2Diagram(gain=1e12), HOME, 0.5)
    assert np.abs(run.v).max() <= 3.0 + 1e-9


# 2. A replacement that raises: one line naming the role, the exception and file:line.

RAISING_ROLES = '''
import numpy as np
from pydrake.systems.framework import LeafSystem


def _broken(t):
    if t >= 0.05:
        return {}["no such key"]
    return 0.0


class Controller(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        output.SetFromVector(np.full(6, _broken(context.get_time())))


class Ik(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("ee_pose", 6)
        self._q = self.DeclareVectorInputPort("position_measured", 6)
        self.DeclareVectorOutputPort("position_command", 6, self._Calc)

    def _Calc(self, context, output):
        output.SetFromVector(self._q.Eval(context) + _broken(context.get_time()))


class Trajectory(LeafSystem):
    def __init__(self, q_points):
        super().__init__()
        self._q0 = np.asarray(q_points)[0]
        self.DeclareVectorOutputPort("state", 12, self._Calc)

    def _Calc(self, context, output):
        output.SetFromVector(np.concatenate([self._q0, np.zeros(6)]) + _broken(context.get_time()))


class Ringer(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("ee_pose", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        output.SetFromVector(np.zeros(6) + _broken(context.get_time()))


def FactoryThatRaises(gain):
    raise RuntimeError(f"cannot make a controller with gain {gain}")


def Interrupted():
    class _Stop(Controller):
        def _Calc(self, context, output):
            if context.get_time() >= 0.05:
                raise KeyboardInterrupt
            output.SetFromVector(np.zeros(6))
    return _Stop()
'''
BROKEN_LINE = 8  # `return {}["no such key"]` above


@pytest.fixture
def roles_file(tmp_path):
    path = tmp_path / "my_roles.py"
    path.write_text(RAISING_ROLES)
    return path


@pytest.mark.parametrize("script, role, name, extra", [
    ("lab2_velocity.py", "controller", "Controller", []),
    ("lab4_fixed_point.py", "controller", "Controller", []),
    # Lab 1's settling shortened: the IK raises 50 ms into its first target.
    ("lab1_kinematics.py", "ik", "Ik", ["--settle-time", "0.1"]),
    ("lab3_trajectory.py", "trajectory", "Trajectory", []),
    # (Lab 5 plans first, a second or more, then its ringer raises 50 ms in.)
    ("lab5_bell.py", "bell_ringer", "Ringer", ["--duration", "1"]),
])
def test_role_that_raises_mid_run(capsys, tmp_path, roles_file, script, role, name, extra):
    out = tmp_path / "new" / "figures.json"
    status, line = _raised(capsys, script, ["--quiet", "--json", str(out), "--use",
                                            f"{role}={roles_file}:{name}", *extra], roles_file)
    assert status == cli.EXIT_ROLE_ERROR == 4
    assert line.startswith(f"error: the {role} replacement {name} raised KeyError: "
                           "'no such key' at t = 0.05"), line
    assert f"my_roles.py:{BROKEN_LINE} (in _broken)" in line
    assert not (tmp_path / "new").exists()  # nothing written for a run that did not finish


def test_factory_that_raises_while_the_lab_is_built(capsys, roles_file):
    status, line = _raised(capsys, "lab2_velocity.py", [
        "--quiet", "--gain", "5", "--use", f"controller={roles_file}:FactoryThatRaises"],
        roles_file)
    assert status == cli.EXIT_ROLE_ERROR
    assert ("the controller replacement FactoryThatRaises raised RuntimeError: cannot make a "
            "controller with gain 5.0 while the lab was built") in line
    assert "my_roles.py:" in line and "(in FactoryThatRaises)" in line


def test_ctrl_c_during_a_run_is_one_line(capsys, tmp_path, roles_file):
    out = tmp_path / "figures.json"
    out.write_text("{}\n")
    status, line = _status(capsys, "lab2_velocity.py", [
        "--quiet", "--json", str(out), "--use", f"controller={roles_file}:Interrupted"])
    assert status == cli.EXIT_INTERRUPTED == 130
    assert line == "interrupted at t = 0.050 s simulated. No figures: the run did not finish."
    assert out.read_text() == "{}\n"  # an existing file is left as it was


def test_ctrl_c_outside_a_run(capsys):
    def main(argv):
        raise KeyboardInterrupt

    assert cli.RunScript(main) == cli.EXIT_INTERRUPTED
    assert _one_line(capsys.readouterr().err) == "interrupted"


# 3. Outputs checked before the simulation.

@pytest.mark.parametrize("option, target, words", [
    ("--json", "/sys/anno_drake_figures.json", ["--json /sys/anno_drake_figures.json",
                                                "cannot write in /sys"]),
    ("--json", "{folder}", ["--json {folder}: is a folder, not a file"]),
    ("--json", "{file}/figures.json", ["--json {file}/figures.json", "is a file, not a folder"]),
    ("--record", "{folder}", ["--record {folder}: is a folder, not a file"]),
    ("--plots", "{file}", ["--plots {file}: is a file, not a folder"]),
    ("--plots", "{file}/plots", ["is a file, not a folder"]),
])
@pytest.mark.parametrize("script", ["lab3_trajectory.py", "lab5_bell.py"])
def test_unwritable_output_is_refused_before_anything_runs(capsys, tmp_path, script, option,
                                                           target, words):
    folder, file = tmp_path / "a folder", tmp_path / "a file"
    folder.mkdir()
    file.write_text("kept\n")
    target = target.format(folder=folder, file=file)
    line = _refused(capsys, script, ["--quiet", option, target])
    for word in words:
        assert word.format(folder=folder, file=file) in line, line
    assert file.read_text() == "kept\n"
    assert sorted(path.name for path in tmp_path.iterdir()) == ["a file", "a folder"]
    assert list(folder.iterdir()) == []


def test_json_and_record_naming_one_file(capsys, tmp_path):
    target = tmp_path / "run.html"
    line = _refused(capsys, "lab2_velocity.py", ["--json", str(target), "--record", str(target)])
    assert f"--json and --record both name {target}" in line


def test_check_writable_allows_new_folders_and_existing_files(tmp_path):
    existing = tmp_path / "old.json"
    existing.write_text("old")
    assert cli.CheckWritable(existing, "--json") is None
    assert existing.read_text() == "old"  # checked without truncating
    assert cli.CheckWritable(tmp_path / "new" / "deeper" / "x.json", "--json") is None
    assert cli.CheckWritable(tmp_path / "plots", "--plots", folder=True) is None
    assert list(tmp_path.iterdir()) == [existing]  # the check made nothing


def test_json_is_written_whole_or_not_at_all(tmp_path):
    path = tmp_path / "sub" / "figures.json"
    cli.WriteJson(path, {"a": np.arange(3), "b": float("inf")})
    assert json.loads(path.read_text()) == {"a": [0, 1, 2], "b": None}
    with pytest.raises(TypeError):
        cli.WriteJson(path, {"a": object()})
    assert json.loads(path.read_text()) == {"a": [0, 1, 2], "b": None}
    assert [item.name for item in path.parent.iterdir()] == ["figures.json"]


# 4. The report on bad JSON.

@pytest.mark.parametrize("content, words", [
    (b"{not json", ["lab2_velocity.json: not JSON", "line 1 column 2"]),
    (b"[1, 2]", ["lab2_velocity.json: expected the figures of Lab 2 as a JSON object",
                 "got a list"]),
    (b'{"stop_error": 1e-10}', ["lab2_velocity.json: missing key 'simulated_stop'"]),
    (b'{"stop_error": "small", "simulated_stop": [0, 0, 0], "max_path_deviation": 0}',
     ["lab2_velocity.json: not the figures of Lab 2: a value of the wrong kind"]),
    (b"\xff\xfe\x00\x01", ["lab2_velocity.json: not text (UTF-8)"]),
    (b"[" * 100000 + b"]" * 100000, ["lab2_velocity.json: not JSON"]),
])
def test_report_on_bad_json(capsys, tmp_path, content, words):
    (tmp_path / "lab2_velocity.json").write_bytes(content)
    status, line = _status(capsys, "report.py", [str(tmp_path)])
    assert status == cli.EXIT_BAD_INPUT
    assert line.startswith(f"error: {tmp_path / 'lab2_velocity.json'}: ")
    for word in words:
        assert word in line, line
    assert not (tmp_path / "report.md").exists()


def test_report_on_a_folder_that_is_not_one(capsys, tmp_path):
    line = _refused(capsys, "report.py", [str(tmp_path / "missing")])
    assert f"{tmp_path / 'missing'} is not a folder" in line


# 5. --use that names no System factory.

RAISES_AT_IMPORT = '''
import math

VALUE = math.sqrt(-1)
'''
IMPORTS_MISSING = '''
import no_such_package_anywhere
'''
SYNTAX_ERROR = '''
class Broken(
    pass
'''
RETURNS_INT = '''
def NotASystem():
    return 42
'''


@pytest.mark.parametrize("spec, words", [
    ("{tmp}/notes.txt:Name", ["notes.txt is not a Python file (.py)"]),
    ("{tmp}:Name", ["is a folder, not a Python file"]),
    ("{tmp}/missing.py:Name", ["no such file", "missing.py"]),
    ("os:system", ["replacement system needs an argument 'command'", "velocity_limit, gain"]),
    ("math:pi", ["must be a System or a factory of one", "a float"]),
    ("{tmp}/at_import.py:Name", ["at_import.py:4 (in <module>)", "raised ValueError: math "
                                 "domain error"]),
    ("{tmp}/imports.py:Name", ["imports.py:2 (in <module>)", "ModuleNotFoundError",
                               "no_such_package_anywhere"]),
    ("{tmp}/syntax.py:Broken", ["syntax.py:2: SyntaxError"]),
    ("{tmp}/returns_int.py:NotASystem", ["controller replacement NotASystem returned 42 "
                                         "(int), not a Drake System"]),
    ("no_such_module_here:Thing", ["cannot import 'no_such_module_here'"]),
    ("anno_drake.harness.roles:NoSuchName", ["anno_drake.harness.roles has no 'NoSuchName'"]),
])
def test_use_that_names_no_system_factory(capsys, tmp_path, spec, words):
    (tmp_path / "notes.txt").write_text("hello\n")
    (tmp_path / "at_import.py").write_text(RAISES_AT_IMPORT)
    (tmp_path / "imports.py").write_text(IMPORTS_MISSING)
    (tmp_path / "syntax.py").write_text(SYNTAX_ERROR)
    (tmp_path / "returns_int.py").write_text(RETURNS_INT)
    status, line = _status(capsys, "lab2_velocity.py",
                           ["--quiet", "--use", "controller=" + spec.format(tmp=tmp_path)])
    assert status == cli.EXIT_BAD_INPUT
    assert line.startswith("error: ")
    for word in words:
        assert word in line, line


def test_check_factory_takes_what_the_role_offers():
    CheckFactory(lambda plan, scenario, end_time: None, "bell_ringer")
    CheckFactory(lambda velocity_limit, gain=1.0, **rest: None, "controller")
    with pytest.raises(RoleContractError, match="needs an argument 'plan'.*controller"):
        CheckFactory(lambda plan: None, "controller")
    with pytest.raises(RoleContractError, match="needs an argument 'x'"):
        CheckFactory(lambda x, /: None, "controller")


def test_import_errors_name_file_and_line(tmp_path):
    path = tmp_path / "at_import.py"
    path.write_text(RAISES_AT_IMPORT)
    with pytest.raises(ValueError, match=r"at_import\.py:4 \(in <module>\): importing"):
        LoadReplacement(f"{path}:Name")


# 6. A planning failure.

def test_planning_error_is_one_line(capsys, monkeypatch):
    from anno_drake.bell.planner import PlanningError

    script = _script("lab5_bell.py")

    def no_plan(*args, **kwargs):
        raise PlanningError("no collision-free swing from B to the bell")

    monkeypatch.setattr(script, "RunLab5", no_plan)
    status = script.main(["--quiet"])
    assert status == cli.EXIT_BAD_INPUT
    line = _one_line(capsys.readouterr().err)
    assert line == "error: planning: no collision-free swing from B to the bell"


def test_unexpected_errors_of_the_lab_itself_are_not_hidden(tmp_path):
    # Only what a replacement raised, or a planning failure, becomes a one-line report: a bug
    # in the lab keeps its traceback.
    args = cli.MakeLabArgumentParser("x").parse_args(["--quiet"])
    session = cli.LabSession(args)

    def buggy(**kwargs):
        raise ZeroDivisionError("a bug")

    with pytest.raises(ZeroDivisionError):
        session.Run(buggy)


# 8. The exit statuses in every script's --help.

@pytest.mark.parametrize("script", ["lab1_kinematics.py", "lab2_velocity.py",
                                    "lab3_trajectory.py", "lab4_fixed_point.py", "lab5_bell.py",
                                    "report.py"])
def test_help_lists_the_exit_statuses(capsys, script):
    with pytest.raises(SystemExit) as exit_info:
        _script(script).main(["--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "exit status: 0 done; 2 " in text and "130 interrupted" in text
    if script != "report.py":
        assert "3 a replacement's output stopped the run; 4 a replacement raised" in text


def test_ctrl_c_while_a_script_loads_is_one_line(capsys, monkeypatch):
    # The hook the scripts get while they import Drake: Ctrl-C is one line (Python then exits
    # with 130 itself); any other exception keeps its traceback.
    cli._QuietInterruptHook(KeyboardInterrupt, KeyboardInterrupt(), None)
    assert _one_line(capsys.readouterr().err) == "interrupted"
    seen = []
    monkeypatch.setattr("sys.__excepthook__", lambda *args: seen.append(args[0]))
    cli._QuietInterruptHook(ValueError, ValueError("x"), None)
    assert seen == [ValueError]
    # Only the project's own scripts get it, not a program that imports the module.
    import sys

    assert sys.excepthook is not cli._QuietInterruptHook


def test_output_that_fails_after_the_run_is_one_line(capsys, tmp_path):
    # Checked writable before the run; the folder then turns into a file before the end.
    target = tmp_path / "sub" / "figures.json"
    args = cli.MakeLabArgumentParser("x").parse_args(["--quiet", "--json", str(target)])
    session = cli.LabSession(args)
    (tmp_path / "sub").write_text("in the way\n")
    assert session.Finish({}, "report", {"a": 1.0}) == cli.EXIT_BAD_INPUT
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("error: cannot write ") and "sub" in line
    assert (tmp_path / "sub").read_text() == "in the way\n"


def test_report_on_a_folder_named_like_a_lab_json(capsys, tmp_path):
    (tmp_path / "lab3_trajectory.json").mkdir()
    status, line = _status(capsys, "report.py", [str(tmp_path)])
    assert status == cli.EXIT_BAD_INPUT
    assert line == f"error: {tmp_path / 'lab3_trajectory.json'}: cannot be read: Is a directory"


def test_report_that_cannot_be_written(capsys):
    # (sysfs refuses new files even to root)
    status, line = _status(capsys, "report.py", ["/sys"])
    assert status == cli.EXIT_BAD_INPUT
    assert line == "error: cannot write the report in /sys: Permission denied"
