"""Lab 3: quintic joint trajectories through via points, inside the course's motion limits.

The four ee waypoints of the course (docs/lab3-trajectory.md) go through IK on one consistent
branch (each solution nearest the previous one, the first nearest home); a minimum-jerk quintic
through them, timed as fast as the course limits allow, passes points 2 and 3 at speed and stops
at point 4. Its joint velocities go to the arm's velocity interface as feed-forward, with
position feedback on the planned q:

    trajectory [q; qdot], qddot --\\
                                   follower --> station (arm.velocity)
    arm.position_measured --------/

The follower sends qdot + (h/2) qddot + K (q_plan - q): the command is held over each plant
step h, and qdot + (h/2) qddot is the plan's mean velocity over the step to second order, so the
integrated reference does not trail the plan by half a step.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, System
from pydrake.systems.primitives import MatrixGain, Multiplexer

from anno_drake.arm.kinematics import ik_nearest, pose_to_transform
from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER, MotionLimits
from anno_drake.arm.realism import RealismResults
from anno_drake.arm.scenario import LabScenario
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmStation, SetArmPositions, StationConfig
from anno_drake.harness.logs import LogPeriodically
from anno_drake.harness.progress import SimulationProgress
from anno_drake.harness.roles import BuildReplacement, ReplacementLabel, RoleContractError
from anno_drake.harness.watch import AdvanceWatched, WatchRoleOutput
from anno_drake.labs.export import CommandedFromLog, LogCommanded
from anno_drake.systems.quintic import QuinticTrajectory, time_quintic_trajectory
from anno_drake.systems.quintic_source import QuinticTrajectorySource

HOME = np.zeros(NUM_JOINTS)
WAYPOINTS = np.array([
    [0.2289, 0.0, 0.454, 1.57, 0.0, 0.0],
    [0.3, 0.25, 0.322, 1.57, -1.57, 0.0],
    [0.3, 0.1, 0.172, 1.57, -1.57, 0.0],
    [0.3, -0.1, 0.122, 1.57, -1.57, 0.0],
])
SEED_ERRORS = [4.03e-3, 3.82e-3, 3.73e-3]  # at points 2, 3, 4 (m)
SEED_SPEEDS = [0.068, 0.026]  # through points 2, 3 (m/s)
DEFAULT_POSITION_GAIN = 20.0
# The trajectory is timed to the limits times this: the simulated arm tracks it with a lag of
# about one step, which adds a few 1e-5 to the peaks.
LIMIT_SAFETY = 0.999
SETTLE_TIME = 1.0
LOG_PERIOD = 1e-3
BUILT_IN_LABEL = "the built-in quintic trajectory"
# A planned joint speed below this (rad/s) counts as at rest, for where a trajectory that does
# not declare its via times ends.
AT_REST_SPEED = 1e-9


def Lab3JointWaypoints(waypoints=WAYPOINTS) -> np.ndarray:
    """IK of the ee waypoints on one branch: each solution nearest the previous one."""
    q_points, q_near = [], HOME
    for index, pose in enumerate(np.asarray(waypoints, dtype=float)):
        try:
            q_near = ik_nearest(pose_to_transform(pose), q_near)
        except ValueError as error:
            raise ValueError(f"waypoint {index + 1}: {error}") from error
        q_points.append(q_near)
    return np.array(q_points)


def MakeLab3Trajectory(limits: MotionLimits | None = None) -> QuinticTrajectory:
    """The minimum-jerk quintic through the Lab 3 joint waypoints, timed to the limits."""
    velocity_limit, acceleration_limit = (limits or MotionLimits()).validated("limits")
    return time_quintic_trajectory(Lab3JointWaypoints(), LIMIT_SAFETY * velocity_limit,
                                   LIMIT_SAFETY * acceleration_limit)


@dataclass
class Lab3Diagram:
    """A built Lab 3 diagram and its handles."""

    diagram: Diagram
    station: Diagram
    trajectory: QuinticTrajectory
    state_logger: object
    watches: list
    scenario: LabScenario
    label: str = BUILT_IN_LABEL
    via_times: np.ndarray | None = None
    via_times_declared: bool | None = None
    planned_logger: object = None
    commanded_logger: object = None


def DeclaredViaTimes(system: System, default) -> tuple[np.ndarray, bool]:
    """The times a trajectory replacement declares for the start and its three via points
    (a `via_times` method or attribute of its system), or `default` when it declares none.

    Returns:
        (the four times, whether the system declared them).

    Raises:
        RoleContractError: for declared times that are not four increasing finite times >= 0.
    """
    declared = getattr(system, "via_times", None)
    if declared is None:
        return np.asarray(default, dtype=float), False
    value = declared() if callable(declared) else declared
    try:
        times = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        times = None
    count = len(WAYPOINTS)
    if (times is None or times.shape != (count,) or not np.all(np.isfinite(times))
            or times[0] < 0 or np.any(np.diff(times) <= 0)):
        raise RoleContractError(
            f"the trajectory replacement's via_times must be {count} increasing times >= 0 "
            f"(s: the start and the three via points), got {value!r}")
    return times, True


def MakeLab3Diagram(trajectory: QuinticTrajectory | None = None, source: System | None = None,
                    position_gain: float = DEFAULT_POSITION_GAIN, meshcat=None,
                    scenario: LabScenario | None = None) -> Lab3Diagram:
    """Wires the trajectory role, the follower and the velocity-controlled arm.

    Args:
        trajectory: default `MakeLab3Trajectory()`.
        source: a system (or a factory of one) for the trajectory role, see
            `anno_drake.harness.roles`: output `state`, [q; qdot] (12), optionally
            `acceleration` (6). Default a `QuinticTrajectorySource` of the trajectory. The lab
            still measures at the trajectory's via times.
        position_gain: K (1/s) of the follower.
        meshcat: optional Meshcat instance.
        scenario: the plant's and simulator's configs (default `LabScenario()`).
    """
    trajectory = trajectory or MakeLab3Trajectory()
    scenario = scenario or LabScenario()
    builder = DiagramBuilder()
    station = builder.AddNamedSystem(
        "station", MakeArmStation(StationConfig(interface="velocity"),
                                  plant_config=scenario.plant_config, meshcat=meshcat,
                                  realism=scenario.realism)
    )
    label, via_times, declared = BUILT_IN_LABEL, np.asarray(trajectory.via_times()), None
    if source is None:
        source = QuinticTrajectorySource(trajectory)
    else:
        velocity_limit, acceleration_limit = MotionLimits().validated("limits")
        replacement = source
        source = BuildReplacement(
            source, "trajectory", q_points=Lab3JointWaypoints(), velocity_limit=velocity_limit,
            acceleration_limit=acceleration_limit, via_times=trajectory.via_times(),
            trajectory=trajectory,
        )
        label = ReplacementLabel(replacement, source)
        via_times, declared = DeclaredViaTimes(source, via_times)
    source = builder.AddNamedSystem("trajectory", source)
    time_step = station.GetSubsystemByName("plant").time_step()
    has_acceleration = source.HasOutputPort("acceleration")
    sizes = [2 * NUM_JOINTS, NUM_JOINTS] + ([NUM_JOINTS] if has_acceleration else [])
    mux = builder.AddNamedSystem("follower_inputs", Multiplexer(sizes))
    identity = np.eye(NUM_JOINTS)
    blocks = [position_gain * identity, identity, -position_gain * identity]
    if has_acceleration:
        blocks.append(0.5 * time_step * identity)
    follower = builder.AddNamedSystem("follower", MatrixGain(np.hstack(blocks)))
    builder.Connect(source.GetOutputPort("state"), mux.get_input_port(0))
    builder.Connect(station.GetOutputPort("arm.position_measured"), mux.get_input_port(1))
    if has_acceleration:
        builder.Connect(source.GetOutputPort("acceleration"), mux.get_input_port(2))
    builder.Connect(mux.get_output_port(), follower.get_input_port())
    builder.Connect(follower.get_output_port(), station.GetInputPort("arm.velocity"))
    state_logger = LogPeriodically(station.GetOutputPort("arm.state_true"), builder,
                                   LOG_PERIOD)
    state_logger.set_name("log_state")
    # The role's own output, so that plots and figures say what it planned.
    planned_logger = LogPeriodically(source.GetOutputPort("state"), builder, LOG_PERIOD)
    planned_logger.set_name("log_planned")
    # What the arm was commanded, at every step, for the exports to the real arm.
    commanded_logger = LogCommanded(builder, station, time_step)
    limit = np.asarray(StationConfig().velocity_limit, dtype=float)
    watches = [WatchRoleOutput(builder, source, "trajectory", "state",
                               np.concatenate([POSITION_LOWER, -limit]),
                               np.concatenate([POSITION_UPPER, limit]),
                               "the joint limits and the arm's velocity limit")]
    diagram = builder.Build()
    diagram.set_name("lab3")
    return Lab3Diagram(diagram, station, trajectory, state_logger, watches, scenario, label,
                       via_times, declared, planned_logger, commanded_logger)


def RunLab3(limits: MotionLimits | None = None, source=None, *, meshcat=None,
            progress: SimulationProgress | None = None,
            scenario: LabScenario | None = None) -> dict:
    """Simulates Lab 3 and measures the ee at each via time from the plant.

    Args:
        limits: the motion limits (default: the course's).
        source: a replacement for the trajectory role (see `MakeLab3Diagram`).
        meshcat: optional Meshcat to draw the arm in.
        progress: optional SimulationProgress that advances the simulation.
        scenario: the plant's and simulator's configs (default `LabScenario()`).

    Returns:
        The figures of `diagrams/lab3_trajectory.py --json` plus "trajectory", the logged
        "times" (T,), "q" and "v" (T, 6), and "commanded" (the station's reference at every
        step, a `CommandedMotion` for `anno_drake.labs.export`).
    """
    velocity_limit, acceleration_limit = (limits or MotionLimits()).validated("limits")
    lab = MakeLab3Diagram(MakeLab3Trajectory(limits), source=source, meshcat=meshcat,
                          scenario=scenario)
    trajectory = lab.trajectory
    context = lab.diagram.CreateDefaultContext()
    station_context = lab.station.GetMyMutableContextFromRoot(context)
    SetArmPositions(lab.station, station_context, trajectory.via_positions()[0])
    plant = lab.station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    ee = plant.GetFrameByName(EE_FRAME_NAME)
    simulator = Simulator(lab.diagram, context)
    ApplySimulatorConfig(lab.scenario.simulator_config, simulator)
    time_step = plant.time_step()
    via_times = lab.via_times
    end_time = via_times[-1] + SETTLE_TIME

    def ee_now():
        X_WE = plant.CalcRelativeTransform(plant_context, plant.world_frame(), ee)
        V_WE = ee.CalcSpatialVelocityInWorld(plant_context)
        return np.array(X_WE.translation()), np.array(V_WE.translational())

    waypoints = []
    for target, via_time in zip(WAYPOINTS[1:], via_times[1:]):
        # The discrete plant's state is defined at its steps: take the steps on either side
        # of the via time and interpolate linearly between them. (Any time in (t_n, t_n + h]
        # holds the state of step n + 1, so half a step on is a safe place to read it.)
        before = np.floor(via_time / time_step + 1e-9) * time_step
        AdvanceWatched(simulator, before, lab.watches, progress, end_time)
        p_before, v_before = ee_now()
        AdvanceWatched(simulator, before + 0.5 * time_step, lab.watches, progress, end_time)
        p_after, v_after = ee_now()
        fraction = (via_time - before) / time_step
        p = p_before + fraction * (p_after - p_before)
        v = v_before + fraction * (v_after - v_before)
        waypoints.append({
            "target": target,
            "time": float(via_time),
            "reached": p,
            "error": float(np.linalg.norm(p - target[:3])),
            "speed": float(np.linalg.norm(v)),
        })
    AdvanceWatched(simulator, end_time, lab.watches, progress)
    log = lab.state_logger.FindLog(context)
    v = log.data()[NUM_JOINTS:].T
    acceleration = np.diff(v, axis=0) / np.diff(log.sample_times())[:, None]
    planned = lab.planned_logger.FindLog(context)
    planned_times = planned.sample_times()
    planned_q, planned_v = planned.data()[:NUM_JOINTS].T, planned.data()[NUM_JOINTS:].T
    if lab.label == BUILT_IN_LABEL:
        # The quintic's own peaks, exact (the logs sample them every millisecond).
        planned_velocity = trajectory.peak_velocity()
        planned_acceleration = trajectory.peak_acceleration()
    else:
        planned_velocity = np.max(np.abs(planned_v), axis=0)
        planned_acceleration = np.max(
            np.abs(np.diff(planned_v, axis=0)) / np.diff(planned_times)[:, None], axis=0)
    moving = np.flatnonzero(np.max(np.abs(planned_v), axis=1) > AT_REST_SPEED)
    motion_end = float(planned_times[moving[-1]]) if moving.size else 0.0
    # Tracking: the arm against what the role itself commanded, sample by sample.
    count = min(len(planned_times), len(log.sample_times()))
    joint_tracking = np.max(np.abs(log.data()[:NUM_JOINTS].T[:count] - planned_q[:count]))
    return {
        **RealismResults(lab.scenario),
        "waypoints": waypoints,
        "trajectory_label": lab.label,
        "via_times": via_times.tolist(),
        # None for the built-in; whether a replacement declared its own via times.
        "via_times_declared": lab.via_times_declared,
        # The built-in's or the declared span of the via times; else the end of the motion.
        "duration": (float(via_times[-1] - via_times[0]) if lab.via_times_declared is not False
                     else motion_end),
        # When the role's commanded joint speeds last moved (s): the end of its motion.
        "motion_end": motion_end,
        "still_moving_at_end": bool(np.max(np.abs(planned_v[-1])) > AT_REST_SPEED),
        "max_joint_tracking_error": float(joint_tracking),
        "max_velocity_ratio": float(np.max(np.abs(v) / velocity_limit)),
        "max_acceleration_ratio": float(np.max(np.abs(acceleration) / acceleration_limit)),
        "planned_velocity_ratio": float(np.max(planned_velocity / velocity_limit)),
        "planned_acceleration_ratio": float(np.max(planned_acceleration / acceleration_limit)),
        "segment_durations": (np.diff(via_times).tolist()
                              if lab.via_times_declared is not False else None),
        "planned_times": planned_times,
        "planned_q": planned_q,
        "trajectory": trajectory,
        "times": log.sample_times(),
        "q": log.data()[:NUM_JOINTS].T,
        "v": v,
        "commanded": CommandedFromLog(lab.commanded_logger.FindLog(context)),
    }
