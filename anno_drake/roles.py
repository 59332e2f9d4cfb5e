"""The replaceable roles of the labs and their port contracts.

Each lab is a harness: one piece of it (the IK, the Jacobian controller, the trajectory source,
the bell ringer) can be swapped for a system of your own, and the lab runs its usual
measurement on it. A replacement is any Drake `System` with the ports its role names, of the
sizes given; extra ports are ignored. The built-in LeafSystems are the reference
implementations and pass the same checks.

A replacement may also be given as a factory: a callable (a class, or a function) returning the
system. The lab calls it with those of the role's `factory_arguments` that the callable's
signature names (for example `velocity_limit` or `plan`), so a factory takes only what it needs.

`LoadReplacement("package.module:Name")` or `LoadReplacement("path/to/file.py:Name")` imports
one, which is what the lab scripts' `--use ROLE=...` does.
"""

import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path

from pydrake.systems.framework import PortDataType, System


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
        reference="anno_drake.ik_system:IkSystem",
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
        reference="anno_drake.jacobian_controller:JacobianVelocityController",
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
        reference="anno_drake.quintic_source:QuinticTrajectorySource",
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
        reference="anno_drake.bell_ringer:BellRinger",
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
            raise RoleContractError(
                f"{label} has no {port.direction} port '{port.name}' ({port.size}: "
                f"{port.meaning}); its {port.direction} ports: {names or 'none'}"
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


def BuildReplacement(replacement, role_name: str, **available) -> System:
    """A checked system for a role from a system or a factory of one.

    Args:
        replacement: a System, or a callable returning one.
        role_name: which role it plays.
        available: the lab's factory arguments; the callable gets those its signature names
            (all of them if it takes **kwargs).

    Raises:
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
        system = replacement(**arguments)
    else:
        raise RoleContractError(
            f"the {role_name} replacement must be a System or a factory of one, got "
            f"{type(replacement).__name__}"
        )
    CheckRole(system, role_name)
    return system


def LoadReplacement(spec: str):
    """Imports `module:Name` or `path/to/file.py:Name` and returns the named object.

    Raises:
        ValueError: for a malformed spec, a missing module or file, or a missing name.
    """
    module_part, separator, name = spec.rpartition(":")
    if not separator or not module_part or not name:
        raise ValueError(f"expected 'module:Name' or 'file.py:Name', got {spec!r}")
    if module_part.endswith(".py") or "/" in module_part:
        path = Path(module_part)
        if not path.exists():
            raise ValueError(f"no such file {path} (from {spec!r})")
        module_name = f"anno_drake_replacement_{path.stem}"
        module_spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(module_spec)
        sys.modules[module_name] = module
        module_spec.loader.exec_module(module)
    else:
        try:
            module = importlib.import_module(module_part)
        except ImportError as error:
            raise ValueError(f"cannot import {module_part!r} (from {spec!r}): {error}") from error
    if not hasattr(module, name):
        raise ValueError(f"{module_part} has no {name!r} (from {spec!r})")
    return getattr(module, name)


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
    return "\n".join(lines)
