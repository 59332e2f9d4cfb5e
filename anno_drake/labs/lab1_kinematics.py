"""Lab 1: forward and inverse kinematics under position control.

Each FK group commands joint positions; each IK target commands an ee pose through the IK role.
The arm starts at home, settles under its servos, and the ee pose is read from the plant.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, System

from anno_drake.arm.kinematics import (
    fk,
    ik_all,
    pose_to_transform,
    rotation_angle,
    transform_to_pose,
)
from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.realism import RealismResults
from anno_drake.arm.scenario import LabScenario
from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
from anno_drake.harness.progress import SimulationProgress
from anno_drake.harness.roles import BuildReplacement
from anno_drake.harness.watch import AdvanceWatched, WatchRoleOutput
from anno_drake.systems.ik import IkSystem

HOME = np.zeros(NUM_JOINTS)

# The course's inputs (docs/lab1-kinematics.md).
FK_GROUPS = np.array([
    [0.927, -0.687, -0.396, 0.0, 1.083, 0.927],
    [0.322, -0.855, -0.021, 0.0, 0.877, 0.322],
    [-0.322, -0.636, -0.011, 0.0, 0.647, -0.322],
])
IK_TARGETS = np.array([
    [0.2, 0.2, 0.2007, 1.57, -1.57, 0.0],
    [0.15, 0.2, 0.2007, 0.0, 0.0, 0.0],
    [0.3, 0.0, 0.122, 1.57, 0.0, 0.0],
])
# The seed's figures (the original report's, docs/lab1-kinematics.md): its error between
# computed and simulated ee (m), its reached-position errors for the IK targets (m; the first
# is its own arithmetic, its listed coordinates give 1.1e-4) and its largest orientation error
# (rad).
SEED_FK_POSITION_ERRORS = [7.7e-5, 3.1e-5, 3.7e-5]
SEED_IK_POSITION_ERRORS = [1.1e-3, 1.4e-4, 1.5e-4]
SEED_MAX_ORIENTATION_ERROR = 5.3e-3

DEFAULT_SETTLE_TIME = 2.0


@dataclass
class Lab1Diagram:
    """The built Lab 1 diagram and the handles a caller needs.

    Attributes:
        diagram: input `q_command` (command="joints") or `ee_pose_command` (command="pose");
            outputs `ee_pose_measured`, `position_measured` and, for poses,
            `ik_position_command` (the IK role's output).
        station: the arm station inside it.
        command: "joints" or "pose".
    """

    diagram: Diagram
    station: Diagram
    command: str
    watches: list = field(default_factory=list)
    scenario: LabScenario = field(default_factory=LabScenario)


def MakeLab1Diagram(command: str = "pose", ik: System | None = None, meshcat=None,
                    scenario: LabScenario | None = None) -> Lab1Diagram:
    """Wires the position-controlled arm, with the IK role in front of it for poses.

    Args:
        command: "joints" to command joint positions, "pose" to command ee poses through IK.
        ik: a system (or a factory of one) for the IK role, see `anno_drake.harness.roles`: inputs
            `ee_pose`, `position_measured`; output `position_command`. Default `IkSystem`.
        meshcat: optional Meshcat instance to draw the arm in.
        scenario: the plant's and simulator's configs (default `LabScenario()`).

    Raises:
        RoleContractError: when the replacement's ports do not match the role.
    """
    if command not in ("joints", "pose"):
        raise ValueError(f"command must be 'joints' or 'pose', got {command!r}")
    scenario = scenario or LabScenario()
    builder = DiagramBuilder()
    watches = []
    station = builder.AddNamedSystem(
        "station",
        MakeArmStation(StationConfig(interface="position", initial_positions=HOME.tolist()),
                       plant_config=scenario.plant_config, meshcat=meshcat,
                       realism=scenario.realism),
    )
    if command == "joints":
        builder.ExportInput(station.GetInputPort("arm.position"), "q_command")
    else:
        ik = builder.AddNamedSystem("ik", BuildReplacement(ik, "ik") if ik else IkSystem())
        builder.Connect(station.GetOutputPort("arm.position_measured"),
                        ik.GetInputPort("position_measured"))
        builder.Connect(ik.GetOutputPort("position_command"), station.GetInputPort("arm.position"))
        builder.ExportInput(ik.GetInputPort("ee_pose"), "ee_pose_command")
        builder.ExportOutput(ik.GetOutputPort("position_command"), "ik_position_command")
        watches.append(WatchRoleOutput(builder, ik, "ik", "position_command", POSITION_LOWER,
                                       POSITION_UPPER, "the joint limits"))
    builder.ExportOutput(station.GetOutputPort("arm.ee_pose_measured"), "ee_pose_measured")
    builder.ExportOutput(station.GetOutputPort("arm.position_measured"), "position_measured")
    diagram = builder.Build()
    diagram.set_name("lab1_" + command)
    return Lab1Diagram(diagram=diagram, station=station, command=command, watches=watches,
                       scenario=scenario)


def SimulateCommand(lab: Lab1Diagram, command_value, settle_time: float = DEFAULT_SETTLE_TIME,
                    progress: SimulationProgress | None = None):
    """Starts the arm at rest at home, holds one command, and returns the settled state.

    `progress`, if given, advances the simulation (in chunks, with its observers).

    Returns:
        (ee pose measured from the plant as a (4, 4) transform, joint positions, and the IK
        role's command for poses or None).
    """
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), HOME)
    port_name = "q_command" if lab.command == "joints" else "ee_pose_command"
    lab.diagram.GetInputPort(port_name).FixValue(context, np.asarray(command_value, float))
    simulator = Simulator(lab.diagram, context)
    ApplySimulatorConfig(lab.scenario.simulator_config, simulator)
    AdvanceWatched(simulator, settle_time, lab.watches, progress)
    pose = lab.diagram.GetOutputPort("ee_pose_measured").Eval(context)
    q = lab.diagram.GetOutputPort("position_measured").Eval(context)
    q_ik = None
    if lab.command == "pose":
        q_ik = np.array(lab.diagram.GetOutputPort("ik_position_command").Eval(context))
    return pose_to_transform(pose), np.array(q), q_ik


def RunLab1(settle_time: float = DEFAULT_SETTLE_TIME, ik: System | None = None, *,
            meshcat=None, progress: SimulationProgress | None = None,
            scenario: LabScenario | None = None) -> dict:
    """Runs every FK group and IK target of the lab (docs/lab1-kinematics.md) in simulation.

    `meshcat` (optional) draws the arm; `progress` (optional) advances the simulations;
    `scenario` (optional) sets the plant's and simulator's configs.

    Returns:
        {"fk": [...], "ik": [...]} as documented for `--json` in diagrams/lab1_kinematics.py.
    """
    results = {"fk": [], "ik": [], **RealismResults(scenario)}
    joints_lab = MakeLab1Diagram("joints", meshcat=meshcat, scenario=scenario)
    for q in FK_GROUPS:
        X_computed = fk(q)
        X_simulated, _, _ = SimulateCommand(joints_lab, q, settle_time, progress)
        results["fk"].append({
            "q": q,
            "computed": transform_to_pose(X_computed),
            "simulated": transform_to_pose(X_simulated),
            "position_error": float(np.linalg.norm(X_simulated[:3, 3] - X_computed[:3, 3])),
            "orientation_error": rotation_angle(X_simulated[:3, :3], X_computed[:3, :3]),
        })
    pose_lab = MakeLab1Diagram("pose", ik=ik, meshcat=meshcat, scenario=scenario)
    for target in IK_TARGETS:
        X_target = pose_to_transform(target)
        X_simulated, _, q_ik = SimulateCommand(pose_lab, target, settle_time, progress)
        results["ik"].append({
            "target": target,
            "q": q_ik,
            "solutions": ik_all(X_target, q_near=HOME),
            "simulated": transform_to_pose(X_simulated),
            "position_error": float(np.linalg.norm(X_simulated[:3, 3] - X_target[:3, 3])),
            "orientation_error": rotation_angle(X_simulated[:3, :3], X_target[:3, :3]),
        })
    return results
