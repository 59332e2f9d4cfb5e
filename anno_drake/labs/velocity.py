"""The diagram shared by the velocity labs (2 and 4): reference -> controller -> arm.

    reference (V_WE, X_WE) --> controller --velocity_command--> station (arm.velocity)
                                   ^------ arm.state_estimated -------'

The run's faults (its realism profile's) sit around the station, and a safety stop between the
controller and the arm stops it when a joint no longer follows its commanded speed (a locked
joint, a frozen encoder); the run's `events` say when and which.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import Multiplexer

from anno_drake.arm.faults import (
    AddFaults,
    AdvanceWithJointLocks,
    FaultEvents,
    FaultPorts,
    ScenarioFaults,
)
from anno_drake.arm.kinematics import fk_batch
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.scenario import LabScenario
from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
from anno_drake.bell.safety import (
    STOP_KINDS,
    AddSafetyStop,
    SafetyConfig,
    SafetyConfigFor,
    SafetySupervisor,
)
from anno_drake.harness.logs import LogPeriodically
from anno_drake.harness.progress import SimulationProgress
from anno_drake.harness.roles import BuildReplacement, ReplacementLabel
from anno_drake.harness.watch import AdvanceWatched, CommandWatch
from anno_drake.labs.export import CommandedFromLog, CommandedMotion
from anno_drake.systems.cartesian_reference import CartesianReference
from anno_drake.systems.cartesian_reference_source import MakeSampledReferenceSource
from anno_drake.systems.jacobian_controller import DEFAULT_GAIN, JacobianVelocityController

# Loggers sample every 5 ms: the figures (stops, drifts, peaks) change slowly on that scale.
LOG_PERIOD = 5e-3
# The rows of the 5 ms log ("state"), in order: the arm's true [q; v], the velocity the station
# was commanded (after clipping), the reference pose.
MOTION_LOG_ROWS = {"state": 2 * NUM_JOINTS, "velocity_commanded": NUM_JOINTS,
                   "reference_pose": 6}
# The rows of the log at every step ("commanded") that hold the command reaching the arm.
COMMAND_LOG_ROWS = slice(2 * NUM_JOINTS, 3 * NUM_JOINTS)


@dataclass
class VelocityLabDiagram:
    """A built velocity-lab diagram and its handles.

    Attributes:
        diagram: the whole diagram.
        station: the arm station inside it.
        reference: the Cartesian reference it follows.
        loggers: "state" -> the VectorLogSink every `LOG_PERIOD` (rows `MOTION_LOG_ROWS`:
            the true [q; v], the velocity commanded, the reference pose), "commanded" -> the
            one at every plant step (the station's desired state, then the command reaching
            the arm).
    """

    diagram: Diagram
    station: Diagram
    reference: CartesianReference
    loggers: dict
    watches: list
    scenario: LabScenario
    safety: SafetySupervisor | None = None
    fault_ports: FaultPorts | None = None


def MakeVelocityControlDiagram(
    reference: CartesianReference,
    *,
    gain: float = DEFAULT_GAIN,
    controller: System | None = None,
    meshcat=None,
    name: str = "velocity_lab",
    scenario: LabScenario | None = None,
    safety: SafetyConfig | None = None,
) -> VelocityLabDiagram:
    """Wires a Cartesian reference, a controller and the velocity-controlled arm.

    Args:
        reference: what the ee should do.
        gain: feedback gain of the built-in controller (0: open loop); ignored with `controller`.
        controller: a system (or a factory of one) for the controller role, see
            `anno_drake.harness.roles`: inputs `V_WE_desired` (6), optionally `X_WE_desired` (6),
            `arm_state` (12); output `velocity_command` (6).
        meshcat: optional Meshcat instance.
        name: the diagram's name.
        scenario: the plant's and simulator's configs (default `LabScenario()`); its
            realism profile's faults are injected.
        safety: the safety stop's settings (default `SafetyConfigFor` the scenario's servos;
            it only watches for joint faults here, there being no scene).

    Raises:
        RoleContractError: when the replacement's ports do not match the role.
        ScenarioError: naming a bad fault.
    """
    scenario = scenario or LabScenario()
    builder = DiagramBuilder()
    config = StationConfig(interface="velocity")
    station = builder.AddNamedSystem(
        "station", MakeArmStation(config, plant_config=scenario.plant_config, meshcat=meshcat,
                                  realism=scenario.realism))
    plant_step = station.GetSubsystemByName("plant").time_step()
    # The reference sampled at the plant's steps, where the lab reads the controller.
    source = builder.AddNamedSystem("reference",
                                    MakeSampledReferenceSource(reference, plant_step))
    if controller is None:
        controller = JacobianVelocityController(gain=gain, velocity_limit=config.velocity_limit)
    else:
        controller = BuildReplacement(controller, "controller",
                                      velocity_limit=np.asarray(config.velocity_limit),
                                      gain=gain)
    controller = builder.AddNamedSystem("controller", controller)
    builder.Connect(source.GetOutputPort("V_WE"), controller.GetInputPort("V_WE_desired"))
    if controller.HasInputPort("X_WE_desired"):
        builder.Connect(source.GetOutputPort("X_WE"), controller.GetInputPort("X_WE_desired"))
    fault_ports = AddFaults(builder, station, ScenarioFaults(scenario))
    builder.Connect(fault_ports.state, controller.GetInputPort("arm_state"))
    if safety is None:
        # (the labs start at home)
        safety = SafetyConfigFor(scenario.realism, np.zeros(NUM_JOINTS))
    safety_stop = AddSafetyStop(builder, safety, fault_ports.state,
                                station.GetOutputPort("arm.desired_state"))
    builder.Connect(controller.GetOutputPort("velocity_command"), safety_stop.command)
    builder.Connect(safety_stop.output, fault_ports.command)
    # Two loggers, one at the loggers' period and one at every plant step, each of a C++
    # Multiplexer of the signals it needs: a logger's event costs more than the copy into one
    # vector. The ee path is not logged: it is fk of the logged joint positions (the plant's ee
    # pose equals fk to 1e-15 m, tests/test_arm.py), computed after the run instead of a sensor
    # read at every step.
    motion = builder.AddNamedSystem("motion", Multiplexer(list(MOTION_LOG_ROWS.values())))
    builder.Connect(station.GetOutputPort("arm.state_true"), motion.get_input_port(0))
    builder.Connect(station.GetOutputPort("arm.velocity_commanded"), motion.get_input_port(1))
    builder.Connect(source.GetOutputPort("X_WE"), motion.get_input_port(2))
    # At every step: what the arm was commanded (the station's `arm.desired_state`, the rows
    # `anno_drake.labs.export.CommandedFromLog` reads, for the exports to the real arm), then the
    # command that reaches the arm, which the watch reads: the controller's, until a safety stop
    # makes it irrelevant.
    commanded = builder.AddNamedSystem("commanded",
                                       Multiplexer([2 * NUM_JOINTS, NUM_JOINTS]))
    builder.Connect(station.GetOutputPort("arm.desired_state"), commanded.get_input_port(0))
    builder.Connect(safety_stop.output, commanded.get_input_port(1))
    loggers = {
        "state": LogPeriodically(motion.get_output_port(), builder, LOG_PERIOD),
        "commanded": LogPeriodically(commanded.get_output_port(), builder, plant_step),
    }
    limit = np.asarray(config.velocity_limit, dtype=float)
    watches = [CommandWatch("controller", "velocity_command", loggers["commanded"], -limit,
                            limit, "the arm's velocity limit", rows=COMMAND_LOG_ROWS)]
    for key, logger in loggers.items():
        logger.set_name(f"log_{key}")
    diagram = builder.Build()
    diagram.set_name(name)
    return VelocityLabDiagram(diagram, station, reference, loggers, watches, scenario,
                              safety_stop.supervisor, fault_ports)


@dataclass
class VelocityLabRun:
    """Logged results of a run: times (T,), ee transforms (T, 4, 4), q and v (T, 6), and what
    the arm was commanded at every plant step (`commanded`, for `anno_drake.labs.export`)."""

    times: np.ndarray
    X_WE: np.ndarray
    q: np.ndarray
    v: np.ndarray
    velocity_commanded: np.ndarray
    reference_pose: np.ndarray
    commanded: CommandedMotion | None = None
    events: list = field(default_factory=list)

    @property
    def safety_stopped(self) -> bool:
        """Whether the safety stop stopped the arm."""
        return any(event["kind"] in STOP_KINDS for event in self.events)


def SimulateVelocityLab(lab: VelocityLabDiagram, q_start, duration: float,
                        progress: SimulationProgress | None = None) -> VelocityLabRun:
    """Starts the arm at rest at q_start and simulates `duration` seconds (through `progress`,
    in chunks with its observers, when one is given)."""
    q_start = np.asarray(q_start, dtype=float)
    if q_start.shape != (NUM_JOINTS,):
        raise ValueError(f"q_start must have {NUM_JOINTS} entries, got {q_start.shape}")
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), q_start)
    simulator = Simulator(lab.diagram, context)
    ApplySimulatorConfig(lab.scenario.simulator_config, simulator)
    AdvanceWithJointLocks(
        lambda end: AdvanceWatched(simulator, end, lab.watches, progress, total_time=duration),
        lab.station, context, lab.fault_ports.joint_locks, duration)
    logs = {key: logger.FindLog(context) for key, logger in lab.loggers.items()}
    motion, start = {}, 0
    for key, size in MOTION_LOG_ROWS.items():
        motion[key] = logs["state"].data()[start:start + size].T
        start += size
    events = FaultEvents(lab.fault_ports.faults, duration)
    status = lab.safety.Status(lab.safety.GetMyContextFromRoot(context))
    events = sorted(events + [event.AsDict() for event in status.events],
                    key=lambda event: event["time"])
    q = motion["state"][:, :NUM_JOINTS]
    return VelocityLabRun(
        times=logs["state"].sample_times(),
        X_WE=fk_batch(q),
        q=q,
        v=motion["state"][:, NUM_JOINTS:],
        velocity_commanded=motion["velocity_commanded"],
        reference_pose=motion["reference_pose"],
        commanded=CommandedFromLog(logs["commanded"]),
        events=events,
    )


def MeasureClosedAndOpenLoop(make_diagram, measure, gain: float, controller=None, *,
                             meshcat=None, progress: SimulationProgress | None = None,
                             scenario: LabScenario | None = None):
    """Runs a velocity lab twice: with the controller (built-in with `gain`, or a replacement)
    and open loop (the built-in with K = 0, the course's method), for comparison.

    Args:
        make_diagram: the lab's Make*Diagram(gain=, controller=, meshcat=, scenario=).
        measure: the lab's figures from a built diagram and the progress.
        meshcat: draws the first run only.
        scenario: the plant's and simulator's configs, for both runs.

    Returns:
        (figures of the first run, figures of the open-loop run); the first also holds
        "controller_label", how reports and plots name the controller that ran.
    """
    first = make_diagram(gain=gain, controller=controller, meshcat=meshcat, scenario=scenario)
    # The two runs share their diagram's name: the status line tells them apart.
    name = first.diagram.get_name()
    if controller is not None:
        kind = ReplacementLabel(controller)
    else:
        kind = f"the built-in controller, closed loop (K = {gain:g})"
    try:
        if progress is not None:
            progress.SetLabel(f"{name}, {kind}")
        closed = measure(first, progress)
        if progress is not None:
            progress.SetLabel(f"{name}, open loop (K = 0)")
        open_loop = measure(make_diagram(gain=0.0, scenario=scenario), progress)
    finally:
        if progress is not None:
            progress.SetLabel(None)
    closed["controller_label"] = kind
    return closed, open_loop
