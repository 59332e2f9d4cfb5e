"""The replaceable roles of the labs and their port contracts.

Each lab is a harness: one piece of it (the IK, the Jacobian controller, the trajectory source,
the bell ringer) can be swapped for a system of your own, and the lab runs its usual
measurement on it. A replacement is any Drake `System` with the ports its role names, of the
sizes given; extra ports are ignored. The built-in LeafSystems are the reference
implementations and pass the same checks.

A replacement may also be given as a factory: a callable (a class, or a function) returning the
system. The lab calls it with those of the role's `factory_arguments` that the callable's
signature names (for example `velocity_limit` or `plan`), so a factory takes only what it needs.

A system whose only output port has the size of the role's output but another name (Drake's
`TrajectorySource` calls its output `y0`) is taken as it is: `AdaptOutputs` exports that port
under the role's name, or splits it into the role's outputs when its size is theirs together
(a `TrajectorySource` with `output_derivative_order=2` gives the trajectory role's `state` and
`acceleration`), and says so through `ReportAdaptations`.

`LoadReplacement("package.module:Name")` or `LoadReplacement("path/to/file.py:Name")` imports
one, which is what the lab scripts' `--use ROLE=...` does; `CheckFactory` then checks, before
anything is built, that the lab can call it. A factory that raises is reported as a
`ReplacementError` naming the role, the exception and the line of the replacement's own file
(`DescribeRaised`, which the scripts also use for an exception raised during the run);
`FormatRaised` adds the frames of the user's own files (`UserFrames`), the part of the
traceback that is theirs to fix.
"""

import contextlib
import importlib
import importlib.util
import inspect
import linecache
import os
import re
import sys
import sysconfig
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pydrake.systems.framework import Diagram, DiagramBuilder, PortDataType, System
from pydrake.systems.primitives import Demultiplexer


@dataclass(frozen=True)
class PortContract:
    """One port of a role.

    Attributes:
        name: the port's name.
        direction: "input" or "output".
        size: its vector size.
        meaning: what it carries, with units.
        optional: the lab connects it when present and manages without it otherwise.
    """

    name: str
    direction: str
    size: int
    meaning: str
    optional: bool = False


@dataclass(frozen=True)
class Role:
    """A replaceable piece of a lab.

    Attributes:
        name: the role's name on the command line (`--use NAME=...`).
        labs: the labs it belongs to.
        ports: its port contracts.
        rate: when the lab evaluates it.
        reference: the built-in implementation.
        factory_arguments: what a factory may ask for, and what each is.
    """

    name: str
    labs: tuple[str, ...]
    ports: tuple[PortContract, ...]
    rate: str
    reference: str
    factory_arguments: dict


ROLES = {
    "ik": Role(
        name="ik",
        labs=("lab1",),
        ports=(
            PortContract("ee_pose", "input", 6,
                         "desired ee pose [x, y, z, roll, pitch, yaw] in the base frame (m, rad)"),
            PortContract("position_measured", "input", 6, "the arm's joint positions (rad)"),
            PortContract("position_command", "output", 6,
                         "joint positions for the arm's position interface (rad)"),
        ),
        rate="its output is read at every 1 ms plant step (IkSystem samples at 100 Hz)",
        reference="anno_drake.systems.ik:IkSystem",
        factory_arguments={},
    ),
    "controller": Role(
        name="controller",
        labs=("lab2", "lab4"),
        ports=(
            PortContract("V_WE_desired", "input", 6,
                         "desired ee spatial velocity [w; v] in the world (rad/s, m/s)"),
            PortContract("X_WE_desired", "input", 6,
                         "the pose V_WE_desired integrates to [x, y, z, roll, pitch, yaw] "
                         "(m, rad)", optional=True),
            PortContract("arm_state", "input", 12, "measured [q; v] (rad, rad/s)"),
            PortContract("velocity_command", "output", 6,
                         "joint velocities for the arm's velocity interface (rad/s)"),
        ),
        rate="its output is read at every 1 ms plant step and held over it",
        reference="anno_drake.systems.jacobian_controller:JacobianVelocityController",
        factory_arguments={
            "velocity_limit": "per-joint speed limits (rad/s), 6 numbers",
            "gain": "the lab's feedback gain (1/s) from --gain",
        },
    ),
    "trajectory": Role(
        name="trajectory",
        labs=("lab3",),
        ports=(
            PortContract("state", "output", 12, "planned [q; qdot] (rad, rad/s)"),
            PortContract("acceleration", "output", 6, "planned qddot (rad/s^2)",
                         optional=True),
        ),
        rate="a function of time, read at every 1 ms plant step",
        reference="anno_drake.systems.quintic_source:QuinticTrajectorySource",
        factory_arguments={
            "q_points": "joint waypoints (4, 6) from the lab's IK, rad",
            "velocity_limit": "per-joint speed limits (rad/s)",
            "acceleration_limit": "per-joint acceleration limits (rad/s^2)",
            "via_times": "the built-in trajectory's via times (s), which the lab measures at",
            "trajectory": "the built-in QuinticTrajectory through the waypoints",
        },
    ),
    "bell_ringer": Role(
        name="bell_ringer",
        labs=("lab5",),
        ports=(
            PortContract("ee_pose", "input", 6, "measured ee pose [x, y, z, roll, pitch, yaw]"),
            PortContract("arm_state", "input", 12, "measured [q; v] (rad, rad/s)"),
            PortContract("velocity_command", "output", 6,
                         "joint velocities for the arm's velocity interface (rad/s)"),
            PortContract("strike_count", "output", 1, "strikes counted so far", optional=True),
        ),
        rate="its output is read at every plant step (2 ms in Lab 5); strikes are counted by "
             "the lab",
        # (The built-in is MakeBellRinger: this state machine, its command passed through
        # Drake's C++ systems while on schedule.)
        reference="anno_drake.bell.ringer:BellRinger",
        factory_arguments={
            "plan": "the planner's BellPlan (approach, swing, targets)",
            "scenario": "the Lab5Scenario",
            "bell_center": "the bell's centre (m)",
            "waypoint_b": "B (m)",
            "tolerance": "the strike tolerance (m)",
            "end_time": "the simulated duration (s)",
            "command_hold": "the plant step over which each command is held (s)",
        },
    ),
}


class RoleContractError(ValueError):
    """A replacement's ports do not match its role; the message names the port."""


class ReplacementError(RuntimeError):
    """A replacement raised an exception, while it was built or during the run.

    The message is one line: the role, the exception's type and message, and the innermost
    line of the replacement's own file that it passed through (`file:line`).

    Attributes:
        role: the role's name.
        error: the exception the replacement raised.
        replacement: the object given for the role (the factory that raised).
        when: when it raised, as the message says it ("while the lab was built").
    """

    def __init__(self, message: str, role: str, error: BaseException, replacement=None,
                 when: str = "while the lab was built"):
        super().__init__(message)
        self.role = role
        self.error = error
        self.replacement = replacement
        self.when = when


def CheckRole(system: System, role_name: str) -> None:
    """Checks that a system has the ports of a role, of the right sizes.

    Raises:
        RoleContractError: naming the role, the port, and what was expected and found.
    """
    if role_name not in ROLES:
        raise ValueError(f"unknown role {role_name!r}; roles: {', '.join(ROLES)}")
    role = ROLES[role_name]
    if not isinstance(system, System):
        raise RoleContractError(
            f"the {role_name} replacement must be a Drake System, got {type(system).__name__}"
        )
    label = f"{role_name} replacement '{system.get_name() or type(system).__name__}'"
    for port in role.ports:
        has = system.HasInputPort if port.direction == "input" else system.HasOutputPort
        if not has(port.name):
            if port.optional:
                continue
            names = _port_names(system, port.direction)
            hint = ""
            if port.direction == "output" and system.num_output_ports() == 1:
                sizes = " or ".join(str(size) for size in _AdaptableSizes(role))
                hint = f" (a single output port of size {sizes} is taken under any name)"
            raise RoleContractError(
                f"{label} has no {port.direction} port '{port.name}' ({port.size}: "
                f"{port.meaning}); its {port.direction} ports: {names or 'none'}{hint}"
            )
        actual = (system.GetInputPort(port.name) if port.direction == "input"
                  else system.GetOutputPort(port.name))
        if actual.get_data_type() != PortDataType.kVectorValued:
            raise RoleContractError(f"{label}: {port.direction} port '{port.name}' must be a "
                                    f"vector port of size {port.size}, it is abstract")
        if actual.size() != port.size:
            raise RoleContractError(
                f"{label}: {port.direction} port '{port.name}' has size {actual.size()}, "
                f"the role needs {port.size} ({port.meaning})"
            )


def _port_names(system: System, direction: str) -> str:
    if direction == "input":
        ports = [system.get_input_port(i) for i in range(system.num_input_ports())]
    else:
        ports = [system.get_output_port(i) for i in range(system.num_output_ports())]
    return ", ".join(f"'{port.get_name()}' ({port.size()})" for port in ports)


def _AdaptableSizes(role: Role) -> list[int]:
    """The sizes of a single output that `AdaptOutputs` takes for a role: its required outputs
    together, and all its outputs together when some are optional."""
    outputs = [port for port in role.ports if port.direction == "output"]
    required = sum(port.size for port in outputs if not port.optional)
    every = sum(port.size for port in outputs)
    return [required] if every == required else [required, every]


class OutputsRenamed(Diagram):
    """A system whose single output port is exported under a role's output names.

    Made by `AdaptOutputs`. The output goes out whole under one name, or split (a Drake
    `Demultiplexer`) into consecutive parts, one for each name. Attributes the diagram does not
    have are looked up on the wrapped system, so that the methods of a trajectory of one's own
    stay reachable.

    Attributes:
        system: the wrapped system.
        note: one line saying which port was taken as what.
    """

    def __init__(self, system: System, ports: list, note: str):
        super().__init__()
        name = system.get_name()
        if not name:
            # (A builder names an unnamed system after its address; its class reads better in
            # the diagram's graph. The wrapper keeps the empty name: the lab names it.)
            system.set_name(type(system).__name__)
        builder = DiagramBuilder()
        inner = builder.AddSystem(system)
        output = inner.get_output_port(0)
        if len(ports) == 1:
            builder.ExportOutput(output, ports[0].name)
        else:
            split = builder.AddNamedSystem(
                "split", Demultiplexer([port.size for port in ports]))
            builder.Connect(output, split.get_input_port())
            for index, port in enumerate(ports):
                builder.ExportOutput(split.get_output_port(index), port.name)
        for index in range(inner.num_input_ports()):
            builder.ExportInput(inner.get_input_port(index),
                                inner.get_input_port(index).get_name())
        builder.BuildInto(self)
        self.set_name(name)
        self.system = system
        self.note = note

    def __getattr__(self, name: str):
        system = self.__dict__.get("system")
        if system is None:
            raise AttributeError(name)
        return getattr(system, name)


# Who is told when AdaptOutputs renames a port (see ReportAdaptations).
_ADAPTATION_LISTENERS: list[Callable[[str], None]] = []


@contextlib.contextmanager
def ReportAdaptations(listener: Callable[[str], None]):
    """Within the block, `listener(note)` is called with one line each time `AdaptOutputs`
    takes a port under another name (the scripts print it)."""
    _ADAPTATION_LISTENERS.append(listener)
    try:
        yield
    finally:
        _ADAPTATION_LISTENERS.remove(listener)


def AdaptOutputs(system: System, role_name: str) -> System:
    """The system, or its single output exported under the role's output names.

    A system that has none of the role's output ports but exactly one vector output port is
    taken when that port's size is the role's required outputs together (it becomes them) or
    all its outputs together (it is split into them, in the contract's order): for the
    trajectory role a `TrajectorySource`'s `y0` of size 12 becomes `state`, and of size 18
    (`output_derivative_order=2`) `state` and `acceleration`. Anything else is returned as it
    is, for `CheckRole` to judge.

    Args:
        system: the replacement.
        role_name: its role.

    Returns:
        `system` itself, or an `OutputsRenamed` around it (whose `note` is also passed to the
        listeners of `ReportAdaptations`).
    """
    role = ROLES[role_name]
    outputs = [port for port in role.ports if port.direction == "output"]
    if (not isinstance(system, System) or system.num_output_ports() != 1
            or any(system.HasOutputPort(port.name) for port in outputs)):
        return system
    port = system.get_output_port(0)
    if port.get_data_type() != PortDataType.kVectorValued:
        return system
    required = [contract for contract in outputs if not contract.optional]
    if port.size() == sum(contract.size for contract in required):
        taken = required
    elif port.size() == sum(contract.size for contract in outputs):
        taken = outputs
    else:
        return system
    label = f"the {role_name} replacement '{system.get_name() or type(system).__name__}'"
    if len(taken) == 1:
        what = f"'{taken[0].name}'"
    else:
        parts, start = [], 0
        for contract in taken:
            parts.append(f"'{contract.name}' (entries {start}-{start + contract.size - 1})")
            start += contract.size
        what = " and ".join(parts)
    note = (f"{label} has no output '{taken[0].name}': its only output "
            f"'{port.get_name()}' ({port.size()}) is taken as {what}")
    adapted = OutputsRenamed(system, taken, note)
    for listener in list(_ADAPTATION_LISTENERS):
        listener(note)
    return adapted


def BuildReplacement(replacement, role_name: str, **available) -> System:
    """A checked system for a role from a system or a factory of one.

    Args:
        replacement: a System, or a callable returning one.
        role_name: which role it plays.
        available: the lab's factory arguments; the callable gets those its signature names
            (all of them if it takes **kwargs).

    Returns:
        The system, its single output renamed to the role's when that fits (`AdaptOutputs`).

    Raises:
        ReplacementError: when the factory raises.
        RoleContractError: when the result is not a System or its ports do not match.
    """
    if isinstance(replacement, System):
        system = replacement
    elif callable(replacement):
        try:
            parameters = inspect.signature(replacement).parameters
        except (TypeError, ValueError):
            parameters = {}
        takes_all = any(p.kind == inspect.Parameter.VAR_KEYWORD for p in parameters.values())
        arguments = {key: value for key, value in available.items()
                     if takes_all or key in parameters}
        try:
            system = replacement(**arguments)
        except Exception as error:
            when = "while the lab was built"
            raise ReplacementError(DescribeRaised(role_name, replacement, error, when),
                                   role_name, error, replacement, when) from error
        if not isinstance(system, System):
            label = getattr(replacement, "__qualname__", None) or type(replacement).__name__
            raise RoleContractError(
                f"the {role_name} replacement {label} returned {_short_repr(system)} "
                f"({type(system).__name__}), not a Drake System")
    else:
        raise RoleContractError(
            f"the {role_name} replacement must be a System or a factory of one, got "
            f"{type(replacement).__name__}"
        )
    system = AdaptOutputs(system, role_name)
    CheckRole(system, role_name)
    return system


class _SpecError(ValueError):
    """A --use spec that names nothing importable (raised by the loader itself)."""


def _looks_like_a_path(module_part: str) -> bool:
    return (module_part.endswith(".py") or "/" in module_part or os.sep in module_part
            or (Path(module_part).suffix != "" and Path(module_part).exists()))


def _ImportFile(path: Path, spec: str):
    if path.is_dir():
        raise _SpecError(f"{path} is a folder, not a Python file (from {spec!r}); name a "
                         "file.py, or a module on the Python path as module:Name")
    if path.suffix != ".py":
        raise _SpecError(f"{path} is not a Python file (.py) (from {spec!r})")
    module_name = f"anno_drake_replacement_{path.stem}"
    module_spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[module_name] = module
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(module_name, None)
        raise
    return module


def _module_file(module_name: str) -> str | None:
    try:
        found = importlib.util.find_spec(module_name)
    except Exception:
        return None
    return getattr(found, "origin", None)


def _DescribeImportFailure(error: Exception, spec: str, path: str | None) -> str:
    if isinstance(error, SyntaxError):
        where = f"{_short(error.filename)}:{error.lineno}" if error.lineno else error.filename
        return f"{where}: {type(error).__name__}: {error.msg} (importing {spec!r})"
    frame = UserFrame(error, path)
    where = f"{frame}: " if frame else ""
    return (f"{where}importing {spec!r} raised {type(error).__name__}: "
            f"{_one_line(str(error))}")


def LoadReplacement(spec: str):
    """Imports `module:Name` or `path/to/file.py:Name` and returns the named object.

    Raises:
        ValueError: for a malformed spec, a missing module or file, a file that is not a
            Python file, a file or module that fails to import (a syntax error, an exception:
            the message names `file:line`), or a missing name.
    """
    module_part, separator, name = spec.rpartition(":")
    if not separator or not module_part or not name:
        raise ValueError(f"expected 'module:Name' or 'file.py:Name', got {spec!r}")
    path = None
    try:
        if _looks_like_a_path(module_part):
            path = Path(module_part)
            if not path.exists():
                raise _SpecError(f"no such file {path} (from {spec!r})")
            module = _ImportFile(path, spec)
        else:
            try:
                module = importlib.import_module(module_part)
            except ModuleNotFoundError as error:
                # The module itself (or its package) missing; one that its own code fails to
                # import is reported below, at the line that imports it.
                if error.name is not None and (module_part + ".").startswith(error.name + "."):
                    raise _SpecError(f"cannot import {module_part!r} (from {spec!r}): "
                                     f"{error}") from error
                raise
    except _SpecError:
        raise
    except Exception as error:
        where = str(path) if path is not None else _module_file(module_part)
        raise ValueError(_DescribeImportFailure(error, spec, where)) from error
    if not hasattr(module, name):
        raise ValueError(f"{module_part} has no {name!r} (from {spec!r})")
    return getattr(module, name)


def CheckFactory(replacement, role_name: str) -> None:
    """Checks, before anything is built, that a replacement can be given to its role: a
    System, or a callable whose required parameters are all among the role's
    `factory_arguments`.

    Raises:
        RoleContractError: naming the replacement and what is wrong with it.
    """
    if isinstance(replacement, System):
        return
    label = getattr(replacement, "__qualname__", None) or type(replacement).__name__
    if not callable(replacement):
        raise RoleContractError(
            f"the {role_name} replacement must be a System or a factory of one (a class or "
            f"a function), got {label!r}, a {type(replacement).__name__}")
    try:
        parameters = inspect.signature(replacement).parameters.values()
    except (TypeError, ValueError):
        return  # (a compiled callable: what it takes is known only by calling it)
    offered = ROLES[role_name].factory_arguments
    for parameter in parameters:
        required = parameter.default is inspect.Parameter.empty and parameter.kind not in (
            inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
        if required and (parameter.name not in offered
                         or parameter.kind == inspect.Parameter.POSITIONAL_ONLY):
            what = ", ".join(offered) if offered else "nothing"
            raise RoleContractError(
                f"the {role_name} replacement {label} needs an argument {parameter.name!r}, "
                f"which the lab does not give (a {role_name} factory may take: {what}); is it "
                "a System class or a function returning one?")


def _short_repr(value, width: int = 60) -> str:
    text = _one_line(repr(value))
    return text if len(text) <= width else text[:width - 3] + "..."


def _one_line(text: str) -> str:
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return " / ".join(lines) if lines else "(no message)"


def ReplacementFile(replacement) -> str | None:
    """The source file a replacement (a system, a class or a function) is defined in."""
    target = replacement
    if not (inspect.isclass(replacement) or inspect.isfunction(replacement)
            or inspect.ismethod(replacement)):
        target = type(replacement)  # a system or another callable object: its class
    try:
        path = inspect.getsourcefile(target)
    except TypeError:
        path = None
    if path is None:
        module = sys.modules.get(getattr(target, "__module__", None) or "")
        path = getattr(module, "__file__", None)
    return os.path.abspath(path) if path else None


def _same_file(a: str, b: str | None) -> bool:
    return b is not None and os.path.abspath(a) == os.path.abspath(b)


def _raised_in(error: BaseException, path) -> bool:
    return any(_same_file(frame.filename, str(path))
               for frame in traceback.extract_tb(error.__traceback__))


# A traceback quoted in an exception's message (an exception passed through C++ as text).
_QUOTED_FRAME = re.compile(r'File "([^"]+)", line (\d+)')


def UserFrame(error: BaseException, path: str | None) -> str | None:
    """Where in a replacement's own file an exception was raised: `file:line (function)` of
    the innermost frame of its traceback in `path` (or, when the exception came through C++
    as text, of the innermost frame quoted in its message); None if it did not pass there."""
    if path is None:
        return None
    frames = [frame for frame in traceback.extract_tb(error.__traceback__)
              if _same_file(frame.filename, path)]
    if frames:
        frame = frames[-1]
        return f"{_short(frame.filename)}:{frame.lineno} (in {frame.name})"
    quoted = [(name, line) for name, line in _QUOTED_FRAME.findall(str(error))
              if _same_file(name, path)]
    if quoted:
        name, line = quoted[-1]
        return f"{_short(name)}:{line}"
    return None


def _short(path: str) -> str:
    try:
        relative = os.path.relpath(path)
    except ValueError:
        return path
    return relative if not relative.startswith("..") else path


def _LibraryFolders() -> list[Path]:
    """The folders whose code is not the user's: this package and the project's scripts,
    pydrake, the standard library and installed packages."""
    package = Path(__file__).resolve().parents[1]
    folders = [package, package.parent / "diagrams", package.parent / "benchmarks"]
    pydrake = sys.modules.get("pydrake")
    if getattr(pydrake, "__file__", None):
        folders.append(Path(pydrake.__file__).resolve().parent)
    paths = sysconfig.get_paths()
    folders += [Path(paths[key]).resolve() for key in ("stdlib", "platstdlib", "purelib",
                                                       "platlib") if paths.get(key)]
    return folders


def _IsUserFile(filename: str, library: list[Path]) -> bool:
    if not filename or filename.startswith("<"):
        return False  # (generated code: <frozen importlib._bootstrap>, <string>)
    path = Path(os.path.abspath(filename))
    try:
        path = path.resolve()
    except OSError:
        pass
    return not any(path.is_relative_to(folder) for folder in library)


# A frame quoted in an exception's message: file, line and, when given, the function.
_QUOTED_FRAME_IN = re.compile(r'File "([^"]+)", line (\d+)(?:, in ([^\s]+))?')


def UserFrames(error: BaseException, own_file: str | None = None) -> list[traceback.FrameSummary]:
    """The frames of an exception's traceback that are in the user's own files, outermost
    first: those outside this package, the project's scripts, pydrake, the standard library
    and installed packages (numpy's own frames are left out too). When the traceback has none
    (an exception passed through C++ as text), the frames quoted in its message.

    Args:
        error: the exception.
        own_file: a file that counts as the user's wherever it is (the replacement's own, even
            when it is an installed package's).
    """
    library = _LibraryFolders()
    frames = [frame for frame in traceback.extract_tb(error.__traceback__)
              if _IsUserFile(frame.filename, library) or _same_file(frame.filename, own_file)]
    if frames:
        return frames
    quoted = []
    for filename, line, name in _QUOTED_FRAME_IN.findall(str(error)):
        if _IsUserFile(filename, library):
            source = linecache.getline(filename, int(line)).strip()
            quoted.append(traceback.FrameSummary(filename, int(line), name or "?",
                                                 line=source or None))
    return quoted


# The most frames FormatUserFrames shows (the innermost; deep recursion is cut short).
MAX_USER_FRAMES = 10


def FormatUserFrames(error: BaseException, own_file: str | None = None) -> list[str]:
    """The user's own frames of an exception (`UserFrames`) as lines to print, two a frame
    (`file:line in function`, then the source line), innermost last, like a traceback."""
    frames = UserFrames(error, own_file)
    lines = []
    if len(frames) > MAX_USER_FRAMES:
        lines.append(f"  ... {len(frames) - MAX_USER_FRAMES} earlier frames of your code")
        frames = frames[-MAX_USER_FRAMES:]
    for frame in frames:
        lines.append(f"  {_short(frame.filename)}:{frame.lineno} in {frame.name}")
        if frame.line:
            lines.append(f"    {frame.line.strip()}")
    return lines


def FormatRaised(role_name: str, replacement, error: BaseException, when: str) -> str:
    """What the scripts print for a replacement that raised: the `DescribeRaised` line, which
    ends at the innermost line of the replacement's file, and then the user's own frames from
    the outermost in (`FormatUserFrames`).

    Args:
        role_name: the role.
        replacement: the object given for it (a system, a class or a function).
        error: what it raised.
        when: e.g. "while the lab was built" or "at t = 0.500 s simulated".
    """
    frames = FormatUserFrames(error, ReplacementFile(replacement))
    head = DescribeRaised(role_name, replacement, error, when)
    return "\n".join([head, *frames])


def RaisedIn(error: BaseException, replacement) -> bool:
    """Whether an exception passed through a replacement's own file."""
    return UserFrame(error, ReplacementFile(replacement)) is not None


def RaisedBy(error: BaseException, replacements: dict) -> str | None:
    """The role whose replacement raised an exception the lab caught, or None for the lab's own.

    The one whose file the traceback passes through; else, when the lab has one replacement
    and the traceback passes through the user's own files at all (a replacement that inherits
    its callbacks from a file of its own beside it, say), that one: the lab calls no other
    code of the user's.

    Args:
        error: the exception, with the traceback from where the lab caught it.
        replacements: the replacements by role.
    """
    for role, replacement in replacements.items():
        if RaisedIn(error, replacement):
            return role
    if len(replacements) == 1 and UserFrames(error):
        return next(iter(replacements))
    return None


def DescribeRaised(role_name: str, replacement, error: BaseException, when: str) -> str:
    """One line for a replacement that raised: role, exception, and the line of its file.

    Args:
        role_name: the role.
        replacement: the object given for it (a system, a class or a function).
        error: what it raised.
        when: e.g. "while the lab was built" or "at t = 0.500 s".
    """
    label = getattr(replacement, "__qualname__", None) or type(replacement).__name__
    frame = UserFrame(error, ReplacementFile(replacement))
    where = f", at {frame}" if frame else ""
    return (f"the {role_name} replacement {label} raised {type(error).__name__}: "
            f"{_one_line(str(error))} {when}{where}")


def DescribeRoles() -> str:
    """The roles and their contracts as text, for --help and the README."""
    lines = []
    for role in ROLES.values():
        lines.append(f"{role.name} ({', '.join(role.labs)}; built-in {role.reference}):")
        for port in role.ports:
            optional = ", optional" if port.optional else ""
            lines.append(f"  {port.direction} '{port.name}' [{port.size}{optional}]: "
                         f"{port.meaning}")
        lines.append(f"  rate: {role.rate}")
        if role.factory_arguments:
            lines.append("  a factory may take: " + "; ".join(
                f"{key} ({meaning})" for key, meaning in role.factory_arguments.items()))
        sizes = " or ".join(str(size) for size in _AdaptableSizes(role))
        lines.append(f"  a system with a single output port of size {sizes} is taken under "
                     "any port name")
    return "\n".join(lines)


def ReplacementLabel(replacement, built: System | None = None) -> str:
    """How reports and plots name a replacement: "your <name>", the name its system was given
    (`set_name`), else its class's or factory's name.

    Args:
        replacement: the object given for the role (a system, a class or a function).
        built: the system built from it, if already built (its name is preferred).
    """
    name = built.get_name() if built is not None else ""
    if isinstance(replacement, System) and not name:
        name = replacement.get_name()
    if not name:
        name = (getattr(replacement, "__qualname__", None)
                or type(replacement).__name__)
    return f"your {name}"
