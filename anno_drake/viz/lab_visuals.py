"""What each lab shows: its plots and its Meshcat overlays, made from its results.

One class per lab, built from what the lab's `Run*` returned (and, for Lab 1, the `ArmTrace`
of its six short simulations). Each has
- `Plot(folder)`: writes `<lab>_joints.png` (q, qdot, qddot against the limits),
  `<lab>_ee_path.png` (the ee path in 3-D with its targets) and the lab's plots over time
  (`<lab>_errors.png`; Lab 5 also `lab5_clearance.png` and `lab5_strikes.png`);
- `Draw(meshcat)`: the planned path, the ee's trail (growing as the replay plays), markers at
  the targets, and a camera that frames the arm and all of these (its pose is kept in
  `camera`, as (camera position, target)).
"""

import math
from pathlib import Path

import numpy as np

from anno_drake.arm.kinematics import fk, fk_batch, pose_to_transform
from anno_drake.arm.limits import (
    COURSE_ACCELERATION_LIMIT,
    COURSE_VELOCITY_LIMIT,
    HARDWARE_VELOCITY_LIMIT,
    NUM_JOINTS,
)
from anno_drake.arm.station import (
    ARM_MODEL_NAME,
    DEFAULT_COMMAND_ACCELERATION_LIMIT,
    MakeArmControlPlant,
)
from anno_drake.viz import plots
from anno_drake.viz.arm_trace import ArmTrace
from anno_drake.viz.recording import (
    DEFAULT_VIEW_DIRECTION,
    SECOND_MARKER_COLOR,
    START_MARKER_COLOR,
    AimCamera,
    DrawMarkers,
    DrawPath,
    DrawTrail,
    SetGroundHeight,
)

# The tool axis in the ee frame (the ee frame is DH frame 6 turned by Rx(-pi/2), so DH z6, the
# tool axis, is the ee's -y).
TOOL_AXIS_IN_EE = np.array([0.0, -1.0, 0.0])
# Lab 4 draws the point this far along the tool axis, to show the turning.
TOOL_POINT_DISTANCE = 0.1
# Bodies of the arm are drawn within about this of their frame origins (m): the camera keeps
# that much around them.
BODY_PADDING = 0.1
LAB5_VIEW_DIRECTION = (0.9, -1.0, 0.8)
# Lab 5's table (models/table.sdf) is a 0.05 m slab with its top at z = 0: the floor of the
# replay goes under it.
LAB5_GROUND_HEIGHT = -0.05

# The limits the arm station's interfaces impose, which bind Labs 1, 2 and 4 (the course's
# motion limits bind only the labs that plan to them, 3 and 5).
INTERFACE_ACCELERATION_LIMIT = np.full(NUM_JOINTS, DEFAULT_COMMAND_ACCELERATION_LIMIT)
_COURSE_NOTE = ("grey dots: the course's motion limits, for comparison only (they bind the "
                "labs that plan to them, 3 and 5)")
POSITION_INTERFACE_LEGEND = (
    "red dashes: the limits this lab runs under: the joint range, the arm's "
    f"{HARDWARE_VELOCITY_LIMIT[0]:g} rad/s (arm limit) and the position interface's "
    f"{DEFAULT_COMMAND_ACCELERATION_LIMIT:g} rad/s$^2$ slew (interface limit); " + _COURSE_NOTE)
VELOCITY_INTERFACE_LEGEND = (
    "red dashes: the limits this lab runs under: the joint range, the arm's "
    f"{HARDWARE_VELOCITY_LIMIT[0]:g} rad/s (arm limit) and the velocity interface's "
    f"{DEFAULT_COMMAND_ACCELERATION_LIMIT:g} rad/s$^2$ on the command's change (interface "
    "limit); " + _COURSE_NOTE)
COURSE_LEGEND = ("red dashes: the joint range and the course's motion limits, to which the "
                 "motion is planned")


def _interface_joint_plot(path: Path, times, q, v, title: str, legend: str,
                          events=()) -> Path:
    """Joints of a lab that moves through one of the station's interfaces (Labs 1, 2, 4)."""
    return plots.PlotJointMotion(
        path, times, q, v, HARDWARE_VELOCITY_LIMIT, INTERFACE_ACCELERATION_LIMIT, title,
        reference_velocity_limit=COURSE_VELOCITY_LIMIT,
        reference_acceleration_limit=COURSE_ACCELERATION_LIMIT, events=events,
        velocity_limit_name="arm limit", acceleration_limit_name="interface limit",
        reference_name="course limit", legend=legend)


def _rotation_angles(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Angles of R_a^T R_b for stacks of rotations (N, 3, 3).

    From atan2 of the sine (half the norm of the skew part) and the cosine: arccos of the
    trace alone loses everything below about 1e-8 rad.
    """
    R = np.einsum("nji,njk->nik", R_a, R_b)
    cosine = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]],
                    axis=1)
    return np.arctan2(0.5 * np.linalg.norm(skew, axis=1), cosine)


def _poses_to_transforms(poses) -> np.ndarray:
    return np.array([pose_to_transform(pose) for pose in np.asarray(poses, dtype=float)])


def ArmExtentPoints(q_samples, count: int = 40) -> np.ndarray:
    """Points that bound the arm over a motion: every body's origin, padded, at up to `count`
    of the joint vectors (for framing a camera)."""
    q_samples = np.asarray(q_samples, dtype=float).reshape(-1, NUM_JOINTS)
    if len(q_samples) > count:
        q_samples = q_samples[np.linspace(0, len(q_samples) - 1, count).astype(int)]
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    corners = BODY_PADDING * np.array(
        [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    bodies = [plant.get_body(index) for index in plant.GetBodyIndices(
        plant.GetModelInstanceByName(ARM_MODEL_NAME))]
    points = []
    for q in q_samples:
        plant.SetPositions(context, q)
        for body in bodies:
            points.extend(plant.EvalBodyPoseInWorld(context, body).translation() + corners)
    # The base box stands on the table.
    points.extend([[x, y, z] for x in (-0.15, 0.15) for y in (-0.15, 0.15) for z in (0.0, 0.13)])
    return np.array(points)


def _decimate(times, values, count: int = 4000):
    """At most about `count` samples, evenly spaced in index (for lines in Meshcat)."""
    step = max(1, int(math.ceil(len(times) / count)))
    index = np.arange(0, len(times), step)
    if index[-1] != len(times) - 1:
        index = np.append(index, len(times) - 1)
    return np.asarray(times)[index], np.asarray(values)[index]


def _frame_camera(meshcat, q, extra_points, direction=DEFAULT_VIEW_DIRECTION):
    """Aims the camera at the arm over the motion and the extra points; returns
    (camera position, target)."""
    return AimCamera(meshcat, np.vstack([ArmExtentPoints(q),
                                         np.asarray(extra_points).reshape(-1, 3)]), direction)


class Lab1Visuals:
    """Lab 1: six commands from home, each held for the settle time."""

    name = "lab1"

    def __init__(self, results: dict, trace: ArmTrace):
        self.results = results
        self.trace = trace
        fk_targets = [pose_to_transform(entry["computed"]) for entry in results["fk"]]
        ik_targets = [pose_to_transform(entry["target"]) for entry in results["ik"]]
        self.targets = np.array(fk_targets + ik_targets)
        self.labels = ([f"FK {index + 1}" for index in range(len(fk_targets))]
                       + [f"IK {index + 1}" for index in range(len(ik_targets))])

    def _errors(self):
        trace = self.trace
        command = np.searchsorted(np.asarray(trace.start_indices), np.arange(len(trace.times)),
                                  side="right") - 1
        X = _poses_to_transforms(trace.ee_poses)
        targets = self.targets[np.clip(command, 0, len(self.targets) - 1)]
        position = np.linalg.norm(X[:, :3, 3] - targets[:, :3, 3], axis=1)
        orientation = _rotation_angles(X[:, :3, :3], targets[:, :3, :3])
        return command, position, orientation

    def Plot(self, folder: Path) -> list[Path]:
        folder = Path(folder)
        trace = self.trace
        starts = list(trace.starts)
        written = [_interface_joint_plot(
            folder / "lab1_joints.png", trace.times, trace.q, trace.v,
            "Lab 1 - joints under position control, six commands from home (sampled every "
            "5 ms)", POSITION_INTERFACE_LEGEND, events=starts)]
        written.append(plots.PlotEePath(
            folder / "lab1_ee_path.png", trace.ee_poses[:, :3],
            "Lab 1 - ee paths from home to each FK group and IK target",
            markers=[plots.Marker("FK groups (computed ee)", self.targets[:3, :3, 3]),
                     plots.Marker("IK targets", self.targets[3:, :3, 3], color="tab:orange",
                                  marker="^")],
            break_indices=trace.start_indices))
        command, position, orientation = self._errors()
        curves_position, curves_orientation = [], []
        for index, label in enumerate(self.labels):
            mine = command == index
            color = f"C{index}"
            curves_position.append(plots.Curve(label, trace.times[mine], position[mine], color))
            curves_orientation.append(
                plots.Curve(label, trace.times[mine], orientation[mine], color))
        written.append(plots.PlotTimePanels(folder / "lab1_errors.png", [
            plots.Panel("ee position error (m)", curves_position, log=True,
                        events=[(t, "new command") for t in starts]),
            plots.Panel("ee orientation error (rad)", curves_orientation, log=True),
        ], "Lab 1 - distance of the simulated ee from each command's target while it settles"))
        return written

    def Draw(self, meshcat) -> None:
        trace = self.trace
        DrawMarkers(meshcat, "fk_targets", self.targets[:3, :3, 3])
        DrawMarkers(meshcat, "ik_targets", self.targets[3:, :3, 3],
                    rgba=SECOND_MARKER_COLOR)
        DrawTrail(meshcat, "trail", trace.times, trace.ee_poses[:, :3], piece_duration=0.05,
                  break_indices=trace.start_indices)
        self.camera = _frame_camera(meshcat, trace.q, self.targets[:, :3, 3])


class _VelocityLabVisuals:
    """Shared by Labs 2 and 4: a VelocityLabRun with the reference pose logged."""

    name = "lab"

    def __init__(self, results: dict):
        self.results = results
        run = results["run"]
        self.times = np.asarray(run.times)
        self.X = np.asarray(run.X_WE)
        self.q = np.asarray(run.q)
        self.v = np.asarray(run.v)
        self.X_reference = _poses_to_transforms(run.reference_pose)

    def _joint_plot(self, folder: Path, title: str) -> Path:
        return _interface_joint_plot(folder / f"{self.name}_joints.png", self.times, self.q,
                                     self.v, title, VELOCITY_INTERFACE_LEGEND)

    def _controller(self) -> str:
        # Which controller ran: the built-in or the user's (the labs' controller_label).
        return self.results.get("controller_label", "the built-in controller")

    def _tracking_errors(self):
        position = np.linalg.norm(self.X[:, :3, 3] - self.X_reference[:, :3, 3], axis=1)
        orientation = _rotation_angles(self.X[:, :3, :3], self.X_reference[:, :3, :3])
        return position, orientation


class Lab2Visuals(_VelocityLabVisuals):
    """Lab 2: the straight line by the Jacobian."""

    name = "lab2"

    def Plot(self, folder: Path) -> list[Path]:
        from anno_drake.labs.lab2_velocity import (
            DIRECTION,
            HOME,
            SEED_SIMULATED_STOP,
            SPEED_PROFILE,
            THEORETICAL_STOP,
        )

        folder = Path(folder)
        written = [self._joint_plot(folder, "Lab 2 - joints while the ee follows the line")]
        written.append(plots.PlotEePath(
            folder / "lab2_ee_path.png", self.X[:, :3, 3],
            "Lab 2 - the ee along (1, 0, -1)/sqrt(2) from home",
            planned=self.X_reference[:, :3, 3],
            markers=[plots.Marker("theoretical stop", THEORETICAL_STOP),
                     plots.Marker("seed's simulated stop", SEED_SIMULATED_STOP,
                                  color="tab:orange", marker="x", size=60)]))
        start = fk(HOME)[:3, 3]
        p = self.X[:, :3, 3]
        along = np.clip((p - start) @ DIRECTION, 0.0, SPEED_PROFILE.distance)
        deviation = np.linalg.norm(p - (start + along[:, None] * DIRECTION), axis=1)
        position, orientation = self._tracking_errors()
        seed_error = float(np.linalg.norm(SEED_SIMULATED_STOP - THEORETICAL_STOP))
        written.append(plots.PlotTimePanels(folder / "lab2_errors.png", [
            plots.Panel("distance (m)", [
                plots.Curve("ee from the reference point", self.times, position),
                plots.Curve("ee from the line", self.times, deviation, style="--"),
            ], log=True, thresholds=[(seed_error, "seed's stop error")]),
            plots.Panel("orientation error (rad)", [
                plots.Curve("ee from the reference orientation", self.times, orientation)],
                log=True),
        ], f"Lab 2 - errors over time ({self._controller()})"))
        return written

    def Draw(self, meshcat) -> None:
        from anno_drake.labs.lab2_velocity import SEED_SIMULATED_STOP, THEORETICAL_STOP

        DrawPath(meshcat, "planned_path", self.X_reference[:, :3, 3])
        DrawMarkers(meshcat, "targets", [THEORETICAL_STOP])
        DrawMarkers(meshcat, "seed_stop", [SEED_SIMULATED_STOP], rgba=SECOND_MARKER_COLOR)
        times, points = _decimate(self.times, self.X[:, :3, 3])
        DrawTrail(meshcat, "trail", times, points, piece_duration=0.25)
        self.camera = _frame_camera(meshcat, self.q, self.X_reference[:, :3, 3])


class Lab4Visuals(_VelocityLabVisuals):
    """Lab 4: turning about a fixed point."""

    name = "lab4"

    def _tool_points(self, X: np.ndarray) -> np.ndarray:
        return X[:, :3, 3] + TOOL_POINT_DISTANCE * (X[:, :3, :3] @ TOOL_AXIS_IN_EE)

    def Plot(self, folder: Path) -> list[Path]:
        from anno_drake.labs.lab4_fixed_point import FIXED_POINT, SEED_MAX_DRIFT

        folder = Path(folder)
        written = [self._joint_plot(folder, "Lab 4 - joints while the tool turns about the "
                                            "fixed point")]
        drift = np.linalg.norm(self.X[:, :3, 3] - FIXED_POINT, axis=1)
        units = "um" if drift.max() < 1e-4 else "mm"
        written.append(plots.PlotEePath(
            folder / "lab4_ee_path.png", self.X[:, :3, 3],
            f"Lab 4 - drift of the ee origin, relative to the fixed point "
            f"({plots.UNIT_LABELS[units]})",
            markers=[plots.Marker("fixed point", FIXED_POINT)], units=units,
            origin=FIXED_POINT))
        written.append(plots.PlotEePath(
            folder / "lab4_tool_path.png", self._tool_points(self.X),
            f"Lab 4 - the point {TOOL_POINT_DISTANCE} m along the tool axis",
            planned=self._tool_points(self.X_reference),
            markers=[plots.Marker("fixed point", FIXED_POINT)], label="simulated tool point"))
        _, orientation = self._tracking_errors()
        R_start = self.X[0, :3, :3]
        turned = np.degrees(_rotation_angles(np.broadcast_to(R_start, self.X[:, :3, :3].shape),
                                             self.X[:, :3, :3]))
        written.append(plots.PlotTimePanels(folder / "lab4_errors.png", [
            plots.Panel("drift of the ee origin (m)", [
                plots.Curve("|p - fixed point|", self.times, drift)],
                log=True, thresholds=[(SEED_MAX_DRIFT, "seed's largest drift")]),
            plots.Panel("orientation error (rad)", [
                plots.Curve("ee from the reference orientation", self.times, orientation)],
                log=True),
            plots.Panel("rotation from the start (deg)", [
                plots.Curve("angle of R_start^T R", self.times, turned)],
                thresholds=[(40.0, "the lab asks >= 40 deg")]),
        ], f"Lab 4 - errors over time ({self._controller()})"))
        return written

    def Draw(self, meshcat) -> None:
        from anno_drake.labs.lab4_fixed_point import FIXED_POINT

        planned = self._tool_points(self.X_reference)
        DrawPath(meshcat, "planned_tool_path", planned)
        DrawMarkers(meshcat, "fixed_point", [FIXED_POINT])
        times, tool = _decimate(self.times, self._tool_points(self.X))
        DrawTrail(meshcat, "tool_trail", times, tool, piece_duration=0.25)
        times, points = _decimate(self.times, self.X[:, :3, 3])
        DrawTrail(meshcat, "trail", times, points, piece_duration=0.25)
        self.camera = _frame_camera(meshcat, self.q, planned)


class Lab3Visuals:
    """Lab 3: the trajectory that ran (the built-in quintic or a replacement) through the via
    points; its planned curves are the role's own logged output."""

    name = "lab3"

    def __init__(self, results: dict):
        self.results = results
        self.label = results.get("trajectory_label", "the built-in quintic trajectory")
        self.via_times = list(results["via_times"])
        self.planned_times = np.asarray(results["planned_times"])
        self.planned_q = np.asarray(results["planned_q"])
        self.times = np.asarray(results["times"])
        self.q = np.asarray(results["q"])
        self.v = np.asarray(results["v"])
        self.X = fk_batch(self.q)

    def _planned_at(self, times) -> np.ndarray:
        """The role's logged planned joint positions at `times` (linear between samples)."""
        return np.column_stack([np.interp(times, self.planned_times, joint)
                                for joint in self.planned_q.T])

    def Plot(self, folder: Path) -> list[Path]:
        from anno_drake.labs.lab3_trajectory import WAYPOINTS

        folder = Path(folder)
        via_times = self.via_times
        written = [plots.PlotJointMotion(
            folder / "lab3_joints.png", self.times, self.q, self.v, COURSE_VELOCITY_LIMIT,
            COURSE_ACCELERATION_LIMIT,
            f"Lab 3 - joints along {self.label} (via points marked)",
            events=via_times, velocity_limit_name="course limit",
            acceleration_limit_name="course limit", legend=COURSE_LEGEND)]
        q_plan = self._planned_at(self.times)
        X_plan = fk_batch(q_plan)
        written.append(plots.PlotEePath(
            folder / "lab3_ee_path.png", self.X[:, :3, 3],
            "Lab 3 - the ee through the four waypoints", planned=X_plan[:, :3, 3],
            markers=[plots.Marker("waypoints", WAYPOINTS[:, :3])]))
        ee_error = np.linalg.norm(self.X[:, :3, 3] - X_plan[:, :3, 3], axis=1)
        joint_error = np.max(np.abs(self.q - q_plan), axis=1)
        speed = np.linalg.norm(np.gradient(self.X[:, :3, 3], self.times, axis=0), axis=1)
        events = [(t, "via time") for t in via_times]
        written.append(plots.PlotTimePanels(folder / "lab3_errors.png", [
            plots.Panel("tracking error", [
                plots.Curve("ee from the planned ee (m)", self.times, ee_error),
                plots.Curve("largest joint from its plan (rad)", self.times, joint_error,
                            style="--")], log=True, events=events),
            plots.Panel("ee speed (m/s)", [plots.Curve("simulated", self.times, speed)],
                        events=events),
        ], f"Lab 3 - tracking what {self.label} commanded"))
        return written

    def Draw(self, meshcat) -> None:
        from anno_drake.labs.lab3_trajectory import WAYPOINTS

        dense = np.linspace(self.planned_times[0], self.planned_times[-1], 600)
        q_plan = self._planned_at(dense)
        planned = fk_batch(q_plan)[:, :3, 3]
        DrawPath(meshcat, "planned_path", planned)
        DrawMarkers(meshcat, "waypoints", WAYPOINTS[:, :3])
        times, points = _decimate(self.times, self.X[:, :3, 3])
        DrawTrail(meshcat, "trail", times, points, piece_duration=0.25)
        self.camera = _frame_camera(meshcat, self.q, planned)


class Lab5Visuals:
    """Lab 5: ringing the bell around the obstacle."""

    name = "lab5"
    # The clearance plot samples the logged motion this often (s).
    CLEARANCE_PERIOD = 0.02

    def __init__(self, results: dict, scenario):
        self.results = results
        self.scenario = scenario
        self.plan = results["plan"]
        self.times = np.asarray(results["times"])
        self.q = np.asarray(results["q"])
        self.v = np.asarray(results["v"])
        self.X = fk_batch(self.q)

    def _planned_points(self, count: int = 300) -> np.ndarray:
        approach, swing = self.plan.approach, self.plan.swing
        q = [approach.value(t) for t in np.linspace(0.0, approach.duration, count)]
        q += [swing.value(t) for t in np.linspace(0.0, swing.duration, count)]
        return fk_batch(np.array(q))[:, :3, 3]

    def Clearances(self):
        """(times, obstacle clearance, table clearance) of the logged motion, from SceneGraph,
        every CLEARANCE_PERIOD."""
        from anno_drake.bell.scene import MakeLab5Geometry

        geometry = MakeLab5Geometry(self.scenario)
        step = max(1, int(round(self.CLEARANCE_PERIOD / np.median(np.diff(self.times)))))
        index = np.arange(0, len(self.times), step)
        values = np.array([geometry.Clearances(self.q[i], max_distance=0.3) for i in index])
        return self.times[index], values[:, 0], values[:, 1]

    def Plot(self, folder: Path) -> list[Path]:
        from anno_drake.bell.scenario import ScenarioStrikeBound
        from anno_drake.labs.lab5_bell import OTHER_REPORT_STRIKES, SEED_STRIKES

        folder = Path(folder)
        scenario = self.scenario
        strike_times = list(self.results["strike_times"])
        strikes = [(t, "strike") for t in strike_times]
        course = (np.allclose(scenario.limits.velocity, COURSE_VELOCITY_LIMIT)
                  and np.allclose(scenario.limits.acceleration, COURSE_ACCELERATION_LIMIT))
        limit_name = "course limit" if course else "scenario limit"
        written = [plots.PlotJointMotion(
            folder / "lab5_joints.png", self.times, self.q, self.v,
            scenario.limits.velocity, scenario.limits.acceleration,
            "Lab 5 - joints while ringing the bell (strikes marked)", events=strike_times,
            velocity_limit_name=limit_name, acceleration_limit_name=limit_name,
            legend=COURSE_LEGEND if course else
            "red dashes: the joint range and the scenario's motion limits, to which the motion "
            "is planned")]
        bell, b = np.asarray(scenario.bell.center), np.asarray(scenario.waypoint_b)
        a = fk(self.plan.targets["A"])[:3, 3]
        obstacle = scenario.obstacle
        markers = [plots.Marker("B", b, color="tab:blue", marker="s")]
        # The run starts at A: one marker says both, else A gets its own.
        starts_at_a = np.linalg.norm(self.X[0, :3, 3] - a) < 1e-3
        if not starts_at_a:
            markers.insert(0, plots.Marker("A", a, color="tab:purple", marker="D"))
        written.append(plots.PlotEePath(
            folder / "lab5_ee_path.png", self.X[:, :3, 3],
            f"Lab 5 - the ee around the obstacle (route: {self.results['route']})",
            planned=self._planned_points(), markers=markers,
            start_label="start = A" if starts_at_a else "start",
            solids=[plots.Cylinder(np.asarray(obstacle.center), obstacle.radius,
                                   obstacle.height, label="obstacle (the bottle)"),
                    plots.Ball(bell, scenario.bell.radius, label="bell")]))
        p = self.X[:, :3, 3]
        tolerance = scenario.strike_tolerance
        written.append(plots.PlotTimePanels(folder / "lab5_errors.png", [
            plots.Panel("distance (m)", [
                plots.Curve("ee to the bell centre", self.times, np.linalg.norm(p - bell,
                                                                                 axis=1)),
                plots.Curve("ee to B", self.times, np.linalg.norm(p - b, axis=1),
                            style="--")], log=True,
                thresholds=[(tolerance, f"strike tolerance ({tolerance * 1000:g} mm)")],
                events=strikes),
        ], "Lab 5 - the ee's distance to the bell and to B"))
        times, obstacle_clearance, table_clearance = self.Clearances()
        margin = scenario.clearance_margin
        written.append(plots.PlotTimePanels(folder / "lab5_clearance.png", [
            plots.Panel("clearance (m)", [
                plots.Curve("arm to the obstacle", times, obstacle_clearance),
                plots.Curve("links 2-6 to the table", times, table_clearance, style="--")],
                thresholds=[(margin, f"margin ({margin * 1000:g} mm)"), (0.0, "contact")],
                events=strikes),
        ], f"Lab 5 - clearance from SceneGraph every {self.CLEARANCE_PERIOD * 1000:g} ms "
           f"(least: {np.min(obstacle_clearance) * 1000:.1f} mm to the obstacle)"))
        duration = self.results["duration"]
        count_times = np.concatenate([[0.0], strike_times, [duration]])
        counts = np.concatenate([[0], np.arange(1, len(strike_times) + 1),
                                 [len(strike_times)]])
        planned = self.plan.StrikeTimes(duration)
        # The scene's own bound under its limits (results from before it was recorded: computed).
        bound = self.results.get("strike_bound")
        if bound is None:
            bound = ScenarioStrikeBound(scenario, duration, self.plan.targets).strikes
        written.append(plots.PlotTimePanels(folder / "lab5_strikes.png", [
            plots.Panel("strikes so far", [
                plots.Curve("this simulation", count_times, counts, step=True),
                plots.Curve("planned", np.concatenate([[0.0], planned, [duration]]),
                            np.concatenate([[0], np.arange(1, len(planned) + 1),
                                            [len(planned)]]), style="--", step=True)],
                thresholds=[(bound, f"this scene's bound under its limits ({bound})"),
                            (SEED_STRIKES, f"seed ({SEED_STRIKES} in 100 s)"),
                            (OTHER_REPORT_STRIKES,
                             f"other report ({OTHER_REPORT_STRIKES} in 100 s)")],
                events=strikes),
        ], "Lab 5 - strike times: " + ", ".join(f"{t:.2f}" for t in strike_times) + " s"))
        return written

    def Draw(self, meshcat) -> None:
        planned = self._planned_points()
        SetGroundHeight(meshcat, LAB5_GROUND_HEIGHT)
        DrawPath(meshcat, "planned_path", planned)
        DrawMarkers(meshcat, "start_a", [fk(self.plan.targets["A"])[:3, 3]],
                    rgba=START_MARKER_COLOR)
        times, points = _decimate(self.times, self.X[:, :3, 3], count=20000)
        DrawTrail(meshcat, "trail", times, points, piece_duration=0.5)
        scenario = self.scenario
        obstacle = np.asarray(scenario.obstacle.center)
        scene = [scenario.bell.center, scenario.waypoint_b,
                 obstacle + [0, 0, 0.5 * scenario.obstacle.height],
                 obstacle - [0, 0, 0.5 * scenario.obstacle.height]]
        # From the front right, above: B, the obstacle and the bell side by side.
        self.camera = _frame_camera(meshcat, self.q, np.vstack([planned, scene]),
                                    direction=LAB5_VIEW_DIRECTION)
