"""Lab 5: ring the bell around the obstacle, as often as the motion limits allow.

    planner (before the simulation) -> BellRinger --velocity_command--> station (arm.velocity)
                                    ^-- arm.ee_pose_measured, arm.state_estimated --'
    station.state_true -> LoggedCollisionMonitor (logged in C++ at its period; measured after
                          the run on a query-only copy of the arm and the scene)

The simulated arm keeps its collision geometry, so a run that does hit something (the stop
turned off, a ringer of one's own) is held by contact as the real arm would be; in a nominal run
nothing touches. The monitor and the safety stop measure their own query-only copy of the
geometry (`MakeLab5Geometry`) at the arm's joints, so their samples ask the plant's SceneGraph
for nothing; the monitor only observes, so its samples are logged by Drake's C++ logger during
the run and measured when its record is read, after it.

With faults (`anno_drake.arm.faults`) their systems sit around the station; the safety stop
(`anno_drake.bell.safety`) sits between the ringer and the arm in every run, silent unless the
clearance predicted ahead falls below the margin or a joint fault shows.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder

from anno_drake.arm.faults import (
    AddFaults,
    AdvanceWithJointLocks,
    FaultEvents,
    FaultPorts,
    ScenarioFaults,
)
from anno_drake.arm.kinematics import fk_batch
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.realism import RealismResults
from anno_drake.arm.station import (
    DEFAULT_DAMPING_RATIO,
    DEFAULT_SERVO_FREQUENCY,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)
from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.monitor import CollisionMonitorConfig, LoggedCollisionMonitor
from anno_drake.bell.planner import AlignPlanToSteps, BellPlan, PlanBellRinging
from anno_drake.bell.ringer import (
    DEFAULT_POSITION_GAIN,
    BellRinger,
    BellRingerConfig,
    MakeBellRinger,
)
from anno_drake.bell.safety import (
    STOP_KINDS,
    AddSafetyStop,
    SafetyConfig,
    SafetyConfigFor,
    SafetySupervisor,
    ServoDampingRate,
)
from anno_drake.bell.scenario import MAX_DURATION, ScenarioStrikeBound
from anno_drake.bell.scene import AddLab5Scene, MakeLab5Geometry
from anno_drake.harness.logs import LogPeriodically
from anno_drake.harness.progress import SimulationProgress
from anno_drake.harness.roles import BuildReplacement
from anno_drake.harness.watch import AdvanceWatched, CommandWatch
from anno_drake.labs.export import CommandedFromLog, LogCommanded

# docs/lab5-bell.md: the seed's and the other report's strike counts, and the default scene's
# bound (each run compares itself with its own scene's, `ScenarioStrikeBound`; this one is for the
# comparison with the original report, whose scene is the default).
SEED_STRIKES = 10
OTHER_REPORT_STRIKES = 9
STRIKE_BOUND = 13


@dataclass
class Lab5Diagram:
    """A built Lab 5 diagram and its handles."""

    diagram: Diagram
    station: Diagram
    ringer: BellRinger
    monitor: LoggedCollisionMonitor
    plan: BellPlan
    scenario: Lab5Scenario
    state_logger: object
    watches: list
    safety: SafetySupervisor | None = None
    fault_ports: FaultPorts | None = None
    commanded_logger: object = None


def MakeLab5Diagram(scenario: Lab5Scenario, plan: BellPlan | None = None, meshcat=None,
                    duration: float | None = None, ringer=None, *, faults=None,
                    safety: SafetyConfig | None = None, geometry=None) -> Lab5Diagram:
    """Plans (unless given a plan) and wires the Lab 5 diagram for a checked scenario.

    Args:
        scenario: a checked scenario.
        plan: the planned motion; default `PlanBellRinging(scenario)`. Either is run aligned to
            the plant's steps (`AlignPlanToSteps`); the diagram's `plan` is that one.
        meshcat: optional Meshcat instance.
        duration: simulated time; default the scenario's.
        ringer: a system (or a factory of one) for the bell_ringer role, see
            `anno_drake.harness.roles`: inputs `ee_pose` (6), `arm_state` (12); output
            `velocity_command` (6). Default `MakeBellRinger`'s. The lab counts strikes itself.
        faults: the run's faults (`FaultConfig`s); default the scenario's realism profile's.
        safety: the safety stop's settings; default `SafetyConfigFor` the scenario's servos.
        geometry: the scene's `Lab5Geometry`, the query-only copy the safety stop and the
            collision monitor measure; default a new one (`MakeLab5Geometry`).

    Raises:
        RoleContractError: when the replacement's ports do not match the role.
        ScenarioError: naming a bad fault.
    """
    # The plant's step and the monitor's period are the scenario's; the state is logged at
    # every step. On the plant's step grid, so that the arm is at B and at the bell exactly
    # at a step.
    time_step, monitor_period = scenario.plant_config.time_step, scenario.monitor_period
    plan = AlignPlanToSteps(plan or PlanBellRinging(scenario), time_step)
    duration = scenario.duration if duration is None else duration
    builder = DiagramBuilder()
    # The plant keeps its contact geometry (a run into the table or the obstacle is held by
    # contact, not passed through: dropping it made the simulation only 4 % faster at 2 ms);
    # the safety stop and the collision monitor measure a query-only copy of the arm and the
    # scene (`geometry`) instead, posed at the arm's joints when they sample.
    geometry = geometry if geometry is not None else MakeLab5Geometry(scenario)
    station = builder.AddNamedSystem(
        "station",
        MakeArmStation(StationConfig(interface="velocity",
                                     initial_positions=list(plan.targets["A"])),
                       plant_config=scenario.plant_config,
                       add_scene=lambda plant, parser: AddLab5Scene(plant, parser, scenario),
                       meshcat=meshcat, realism=scenario.realism),
    )
    if ringer is None:
        role = MakeBellRinger(
            plan, scenario.bell.center, scenario.waypoint_b, scenario.strike_tolerance,
            end_time=duration, command_hold=station.GetSubsystemByName("plant").time_step(),
            config=BellRingerConfig(position_gain=RingerPositionGain(scenario, plan.targets["A"])),
        )
    else:
        role = BuildReplacement(
            ringer, "bell_ringer", plan=plan, scenario=scenario,
            bell_center=scenario.bell.center, waypoint_b=scenario.waypoint_b,
            tolerance=scenario.strike_tolerance, end_time=duration,
            command_hold=station.GetSubsystemByName("plant").time_step(),
        )
    role = builder.AddNamedSystem("bell_ringer", role)
    fault_ports = AddFaults(builder, station,
                            ScenarioFaults(scenario) if faults is None else faults)
    # The state machine, for its status: MakeBellRinger's is inside its diagram.
    ringer = role
    if isinstance(role, Diagram) and role.HasSubsystemNamed("state_machine"):
        ringer = role.GetSubsystemByName("state_machine")
    builder.Connect(fault_ports.ee_pose, role.GetInputPort("ee_pose"))
    builder.Connect(fault_ports.state, role.GetInputPort("arm_state"))
    # The safety stop sees the arm as the ringer does.
    safety_stop = AddSafetyStop(
        builder,
        SafetyConfigFor(scenario.realism, plan.targets["A"]) if safety is None else safety,
        fault_ports.state,
        station.GetOutputPort("arm.desired_state"), geometry, scenario.clearance_margin)
    builder.Connect(role.GetOutputPort("velocity_command"), safety_stop.command)
    builder.Connect(safety_stop.output, fault_ports.command)
    # The monitor sees the arm as it is (the plant's own state), not as it is measured.
    monitor = builder.AddNamedSystem(
        "collision_monitor",
        LoggedCollisionMonitor(geometry, CollisionMonitorConfig(
            max_distance=MonitorRange(scenario), period=monitor_period)),
    )
    builder.Connect(station.GetOutputPort("arm.state_true"), monitor.GetInputPort("arm_state"))
    # The state is logged at every plant step.
    state_logger = LogPeriodically(station.GetOutputPort("arm.state_true"), builder,
                                   time_step)
    state_logger.set_name("log_state")
    limit = np.asarray(StationConfig().velocity_limit, dtype=float)
    # The watch reads the command that reaches the arm: the ringer's, until a safety stop
    # makes it irrelevant.
    command_logger = LogPeriodically(safety_stop.output, builder, time_step)
    command_logger.set_name("log_bell_ringer_velocity_command")
    watches = [CommandWatch("bell_ringer", "velocity_command", command_logger, -limit, limit,
                            "the arm's velocity limit")]
    # What the arm was commanded, at every step, for the exports to the real arm.
    commanded_logger = LogCommanded(builder, station, time_step)
    diagram = builder.Build()
    diagram.set_name("lab5")
    return Lab5Diagram(diagram, station, ringer, monitor, plan, scenario, state_logger, watches,
                       safety_stop.supervisor, fault_ports, commanded_logger)


def RingerPositionGain(scenario: Lab5Scenario, q) -> float:
    """The built-in ringer's position feedback K (1/s) for the scenario's servos.

    The ringer's feedback is a loop around the servos' own, and stays stable only well below
    the rate at which the servos damp a joint's motion (`ServoDampingRate`): for the ideal
    station's computed torque that is 150 1/s, and K = 20 1/s. For slower servos K keeps the
    same ratio to their rate, never above 20.

    Args:
        scenario: the scenario, whose `realism` says which servos the arm has.
        q: the start pose (rad).
    """
    rate = ServoDampingRate(getattr(scenario, "realism", None), q)
    ideal_rate = DEFAULT_DAMPING_RATIO * DEFAULT_SERVO_FREQUENCY
    return min(DEFAULT_POSITION_GAIN, DEFAULT_POSITION_GAIN * rate / ideal_rate)


def MonitorRange(scenario: Lab5Scenario) -> float:
    """Distances the collision monitor computes (beyond it pairs are culled)."""
    return max(0.05, 3 * scenario.clearance_margin)


def CountStrikes(times, positions, bell_center, waypoint_b, tolerance: float) -> list:
    """Strikes in a logged ee path, by the task's rule, independently of any state machine.

    A strike is the ee origin within `tolerance` of the bell centre, counted once; the next one
    counts only after the ee has been within `tolerance` of B again. The arm starts unarmed, so
    the first strike needs a visit to B too.

    Args:
        times: (T,) sample times (s).
        positions: (T, 3) ee origin positions (m).

    Returns:
        [(time of the strike, closest distance to the bell centre while within tolerance)].
    """
    positions = np.asarray(positions, dtype=float)
    to_bell = np.linalg.norm(positions - np.asarray(bell_center, dtype=float), axis=1)
    to_b = np.linalg.norm(positions - np.asarray(waypoint_b, dtype=float), axis=1)
    strikes, armed, inside = [], False, False
    for t, distance_bell, distance_b in zip(times, to_bell, to_b):
        if distance_b <= tolerance:
            armed = True
        if distance_bell <= tolerance:
            if armed:
                strikes.append([float(t), float(distance_bell)])
                armed, inside = False, True
            elif inside:
                strikes[-1][1] = min(strikes[-1][1], float(distance_bell))
        else:
            inside = False
    return [tuple(strike) for strike in strikes]


def peak_ratios(times, state, scenario) -> tuple[float, float]:
    """The largest joint speed and acceleration of a logged run, as fractions of the limits.

    Args:
        times: the log's sample times (s), increasing.
        state: the logged `[q; v]`, shape (12, samples) as Drake's logs keep it.
        scenario: the Lab5Scenario whose `limits` the ratios are taken against.

    Returns:
        (max |v| / velocity limit, max |dv/dt| / acceleration limit) over every joint and
        sample; the accelerations are finite differences of consecutive samples, and 0 for a
        log of one sample.
    """
    velocity_limit, acceleration_limit = scenario.limits.validated("limits")
    v = state[NUM_JOINTS:].T
    if len(times) < 2:
        # No step taken: nothing moved (RunLab5 refuses such durations; this is for callers
        # with logs of their own).
        return (float(np.max(np.abs(v) / velocity_limit, initial=0.0)), 0.0)
    acceleration = np.diff(v, axis=0) / np.diff(times)[:, None]
    return (float(np.max(np.abs(v) / velocity_limit)),
            float(np.max(np.abs(acceleration) / acceleration_limit)))


def CheckLab5Duration(duration, time_step: float) -> float:
    """The simulated time of a run, checked: finite, at most MAX_DURATION, at least two plant
    steps (a run needs two logged states for its accelerations).

    Raises:
        ValueError: naming the duration.
    """
    is_number = isinstance(duration, (int, float)) and not isinstance(duration, bool)
    if not (is_number and math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if duration > MAX_DURATION:
        raise ValueError(f"duration must be at most {MAX_DURATION:g} s, got {duration:g}")
    if duration < 2.0 * time_step:
        raise ValueError(f"duration {duration:g} s is shorter than two plant steps "
                         f"({2.0 * time_step:g} s): there is nothing to measure")
    return float(duration)


def _collided_pairs(monitor) -> list[dict]:
    return [{"pair": list(pair.names), "first_time": pair.first_time,
             "max_depth": pair.max_depth, "samples": pair.samples}
            for pair in monitor.collided_pairs]


def _Events(lab: Lab5Diagram, context, monitor, duration: float) -> list[dict]:
    """The run's events in order of time: the faults, the safety stop's, the ringer's
    re-synchronisations and each pair's first penetration."""
    events = FaultEvents(lab.fault_ports.faults, duration)
    if lab.safety is not None:
        status = lab.safety.Status(lab.safety.GetMyContextFromRoot(context))
        events += [event.AsDict() for event in status.events]
    stops = [event["time"] for event in events if event["kind"] in STOP_KINDS]
    if isinstance(lab.ringer, BellRinger):
        ringer_status = lab.ringer.Status(lab.ringer.GetMyContextFromRoot(context))
        # (after a stop the ringer's command no longer reaches the arm: its re-timings then
        # are of nothing)
        events += [{"time": t, "kind": "resync", "detail": detail}
                   for t, detail in getattr(ringer_status, "resyncs", ())
                   if not stops or t < stops[0]]
    events += [{"time": pair.first_time, "kind": "collision",
                "detail": f"{' - '.join(pair.names)}: in penetration, deepest "
                          f"{pair.max_depth:.4f} m over {pair.samples} samples"}
               for pair in monitor.collided_pairs]
    return sorted(events, key=lambda event: event["time"])


def RunLab5(scenario: Lab5Scenario, duration: float | None = None, ringer=None, *,
            meshcat=None, progress: SimulationProgress | None = None, faults=None,
            safety: SafetyConfig | None = None) -> dict:
    """Plans, simulates and measures Lab 5.

    `meshcat` (optional) draws the arm and the scene; `progress` (optional) advances the
    simulation. The plant's step, the monitor's period and the simulator's settings are the
    scenario's (`duration`, when given, replaces the scenario's); `faults` and `safety` as for
    `MakeLab5Diagram`.

    Returns:
        The figures of `diagrams/lab5_bell.py --json` (see there) plus "plan" and the logged
        "times" (T,), "q" and "v" (T, 6).

    Raises:
        ValueError: for a duration that is not finite and positive, over MAX_DURATION or
            shorter than two plant steps (`CheckLab5Duration`).
    """
    time_step = scenario.plant_config.time_step
    duration = CheckLab5Duration(scenario.duration if duration is None else duration,
                                 time_step)
    bound = ScenarioStrikeBound(scenario, duration)
    start = time.perf_counter()
    geometry = MakeLab5Geometry(scenario)
    plan = PlanBellRinging(scenario, geometry)
    planning_time = time.perf_counter() - start
    lab = MakeLab5Diagram(scenario, plan, meshcat=meshcat, duration=duration, ringer=ringer,
                          faults=faults, safety=safety, geometry=geometry)
    context = lab.diagram.CreateDefaultContext()
    plan = lab.plan  # as run: aligned to the plant's steps
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context),
                    plan.targets["A"])
    simulator = Simulator(lab.diagram, context)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    wall = time.perf_counter()
    AdvanceWithJointLocks(
        lambda end: AdvanceWatched(simulator, end, lab.watches, progress, total_time=duration),
        lab.station, context, lab.fault_ports.joint_locks, duration)
    simulation_time = time.perf_counter() - wall
    log = lab.state_logger.FindLog(context)
    # The ee path is fk of the logged joint positions (the plant's ee pose equals fk to 1e-15 m,
    # tests/test_arm.py): computed after the run, not read from a sensor at every step.
    ee_positions = fk_batch(log.data()[:NUM_JOINTS].T)[:, :3, 3]
    strikes = CountStrikes(log.sample_times(), ee_positions, scenario.bell.center,
                           scenario.waypoint_b, scenario.strike_tolerance)
    # The built-in state machine counts too: its count is kept beside the lab's as a check.
    ringer_strikes = on_schedule = None
    if isinstance(lab.ringer, BellRinger):
        status = lab.ringer.Status(lab.ringer.GetMyContextFromRoot(context))
        ringer_strikes, on_schedule = len(status.strikes), status.on_schedule
    monitor = lab.monitor.Status(lab.monitor.GetMyContextFromRoot(context))
    velocity_ratio, acceleration_ratio = peak_ratios(log.sample_times(), log.data(), scenario)
    events = _Events(lab, context, monitor, duration)
    return {
        **RealismResults(scenario),
        "strikes": len(strikes),
        "ringer_strikes": ringer_strikes,
        # Every segment started at its planned time (the built-in ringer's nominal command).
        "on_schedule": on_schedule,
        "strike_times": [t for t, _ in strikes],
        "strike_errors": [d for _, d in strikes],
        "strike_bound": bound.strikes,
        "strike_bound_first_strike": bound.first_strike,
        "min_clearance": monitor.min_clearance,
        "min_table_clearance": monitor.min_table_clearance,
        # Over every monitored pair (obstacle and table); negative in penetration.
        "least_clearance": monitor.least_clearance,
        # The monitor computes distances only up to its range: a figure at it means that no
        # pair came closer, and the true least distance is at least that.
        "min_clearance_is_lower_bound": monitor.min_clearance >= MonitorRange(scenario),
        "collisions": len(monitor.penetrations),
        "collided_pairs": _collided_pairs(monitor),
        "penetrations": monitor.penetrations,
        "monitor_range": MonitorRange(scenario),
        "cycle_time": plan.cycle_time,
        "planning_time": planning_time,
        "max_velocity_ratio": velocity_ratio,
        "max_acceleration_ratio": acceleration_ratio,
        "planned_velocity_ratio": plan.velocity_ratio,
        "planned_acceleration_ratio": plan.acceleration_ratio,
        "planned_min_clearance": plan.min_clearance,
        "swing_time": plan.swing.duration,
        "swing_lower_bound": plan.swing_lower_bound,
        "approach_time": plan.approach.duration,
        "approach_lower_bound": plan.approach_lower_bound,
        # Bang-bang under both the velocity and the acceleration limits (`strike_bound`).
        "swing_bound": bound.swing,
        "approach_bound": bound.approach,
        "route": plan.route,
        # What happened besides the plan: faults, safety stops, re-synchronisations,
        # collisions ({time, kind, detail}, in order of time; none in a nominal run).
        "events": events,
        "safety_stopped": any(event["kind"] in STOP_KINDS for event in events),
        # The station's reference at every step, for `anno_drake.labs.export`.
        "commanded": CommandedFromLog(lab.commanded_logger.FindLog(context)),
        "simulation_wall_time": simulation_time,
        "duration": duration,
        "time_step": time_step,
        "plan": plan,
        "times": log.sample_times(),
        "q": log.data()[:NUM_JOINTS].T,
        "v": log.data()[NUM_JOINTS:].T,
    }
