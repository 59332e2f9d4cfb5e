"""Lab 4: the ee turning about a fixed point, by the Jacobian.

The ee origin stays at home, (0.2289, 0, 0.454), while the tool turns: 45 degrees about the
world x axis and back, 45 degrees about the world y axis and back, then tilted 30 degrees and
swept once around a cone about the vertical, and back upright. The reference asks for zero
linear velocity throughout; any drift of the ee origin is the controller's error.

The fixed point may be another (the course lets the real-robot run choose its own): the arm
then starts there with home's tool orientation (the IK solution nearest home), and the whole
motion is checked reachable before anything is simulated (`CheckLab4Reachable`).
"""

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.framework import System

from anno_drake.arm.kinematics import fk, ik_nearest, rotation_angle
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.realism import RealismResults
from anno_drake.arm.scenario import CheckLabScenario, LabScenario
from anno_drake.arm.station import StationConfig
from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError
from anno_drake.harness.progress import SimulationProgress
from anno_drake.labs.velocity import (
    MakeVelocityControlDiagram,
    MeasureClosedAndOpenLoop,
    SimulateVelocityLab,
    VelocityLabDiagram,
)
from anno_drake.systems.cartesian_reference import AxisRotation, CartesianReference, ConeSweep
from anno_drake.systems.jacobian_controller import DEFAULT_GAIN

HOME = np.zeros(NUM_JOINTS)
FIXED_POINT = np.array([0.2289, 0.0, 0.454])
TILT = np.radians(45.0)
CONE_TILT = np.radians(30.0)
TILT_DURATION = 2.5
CONE_DURATION = 8.0
SEED_MAX_DRIFT = 0.0214
SETTLE_TIME = 1.0
MOTION_DESCRIPTION = (
    "tilt 45 deg about world x and back, 45 deg about world y and back, then tilt 30 deg and "
    "sweep one cone about the vertical, and back upright"
)


@dataclass(eq=False)
class Lab4Scenario(LabScenario):
    """Lab 4's scenario: the shared configs and the fixed point.

    Attributes:
        fixed_point: the point the ee origin is held at, [x, y, z] (m, in the base frame);
            home's ee origin by default. The course lets a real-robot run choose its own.
    """

    fixed_point: list[float] = field(default_factory=lambda: FIXED_POINT.tolist())


def LoadLab4Scenario(filename: str | Path | None = None, *, data: str | None = None,
                     overrides: Sequence[str] = ()) -> Lab4Scenario:
    """Loads and checks Lab 4's scenario (see `LoadLabScenario`; here also the fixed point).

    Raises:
        ScenarioError: naming the bad field, in one line.
    """
    scenario = LoadTypedYaml(Lab4Scenario, path=filename, text=data, overrides=overrides)
    CheckLabScenario(scenario)
    point = scenario.fixed_point
    if len(point) != 3 or not all(math.isfinite(value) for value in point):
        raise ScenarioError(f"fixed_point must be three finite numbers [x, y, z] (m), got "
                            f"{point!r}")
    return scenario


def ScenarioFixedPoint(scenario) -> list[float] | None:
    """The scenario's fixed point when it moves it from home's ee origin, else None."""
    point = getattr(scenario, "fixed_point", None)
    if point is None or np.array_equal(np.asarray(point, dtype=float), FIXED_POINT):
        return None
    return list(point)


# The reachability check samples the reference this often (s): joint speeds are read from the
# IK solutions' differences over it.
REACH_CHECK_PERIOD = 5e-3


def Lab4StartPose(fixed_point=None) -> np.ndarray:
    """The ee's start pose (4, 4): home's, its origin moved to `fixed_point` (m) when given.

    Raises:
        ValueError: for a fixed point that is not three finite numbers (the message names it).
    """
    X_start = fk(HOME)
    if fixed_point is None:
        return X_start
    try:
        point = np.asarray(fixed_point, dtype=float)
    except (TypeError, ValueError):
        point = None
    if point is None or point.shape != (3,) or not np.all(np.isfinite(point)):
        raise ValueError(f"fixed point {fixed_point!r}: expected three finite numbers x y z (m)")
    X_start[:3, 3] = point
    return X_start


def _Point(X) -> str:
    return "(" + ", ".join(f"{value:g}" for value in X[:3, 3]) + ")"


def Lab4StartPositions(fixed_point=None) -> np.ndarray:
    """The joint positions the arm starts at: home, or the IK solution nearest home that puts
    the ee at `fixed_point` with home's orientation.

    Raises:
        ValueError: naming the point when it is out of reach.
    """
    if fixed_point is None:
        return HOME.copy()
    X_start = Lab4StartPose(fixed_point)
    try:
        return ik_nearest(X_start, HOME)
    except ValueError as error:
        raise ValueError(f"fixed point {_Point(X_start)}: the start is out of reach: "
                         f"{error}") from None


def CheckLab4Reachable(reference: CartesianReference, q_start, velocity_limit=None,
                       period: float = REACH_CHECK_PERIOD) -> float:
    """Checks that the arm can follow the whole reference: at every `period` an IK solution
    within the joint limits (each the nearest to the one before, so the arm stays on its
    branch), and joint speeds between them within the velocity limit.

    Args:
        reference: the rotation about the fixed point.
        q_start: the joint positions at the start.
        velocity_limit: per-joint speed limits (rad/s); default the arm interface's.
        period: the sampling period (s).

    Returns:
        The largest joint speed along the reference (rad/s).

    Raises:
        ValueError: one line naming the fixed point, the first time out of reach and why.
    """
    limit = np.asarray(StationConfig().velocity_limit if velocity_limit is None
                       else velocity_limit, dtype=float)
    X_start = reference.evaluate(reference.start_time)[0]
    where = f"fixed point {_Point(X_start)}"
    count = int(np.ceil((reference.end_time - reference.start_time) / period))
    times = reference.start_time + np.arange(1, count + 1) * period
    q_before, peak = np.asarray(q_start, dtype=float), 0.0
    for time in np.minimum(times, reference.end_time):
        try:
            q = ik_nearest(reference.evaluate(time)[0], q_before)
        except ValueError as error:
            # (the IK's reason without its list of every branch's violated limits)
            reason = str(error).split(": branch ")[0]
            raise ValueError(f"{where}: the motion is out of reach at t = {time:.3f} s: "
                             f"{reason}") from None
        speed = np.abs(q - q_before) / period
        over = np.flatnonzero(speed > limit)
        if over.size:
            joint = int(over[0])
            raise ValueError(
                f"{where}: the motion is out of reach at t = {time:.3f} s: joint {joint + 1} "
                f"would have to turn at {speed[joint]:.3g} rad/s, over its limit of "
                f"{limit[joint]:g} rad/s (the pose is near a singularity or a branch's end)")
        peak, q_before = max(peak, float(speed.max())), q
    return peak


def MakeLab4Reference(fixed_point=None) -> CartesianReference:
    """The fixed-point rotation reference, about home's ee origin or `fixed_point` (m); the
    same object for the same point (a reference is a pure function of time, and its samples
    are made once)."""
    X_start = Lab4StartPose(fixed_point)
    return _Lab4Reference(tuple(X_start[:3, 3].tolist()))


@functools.lru_cache(maxsize=8)
def _Lab4Reference(point: tuple) -> CartesianReference:
    X_start = Lab4StartPose()
    X_start[:3, 3] = point
    x_axis, y_axis = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    return CartesianReference(X_start, [
        AxisRotation(x_axis, TILT, TILT_DURATION),
        AxisRotation(x_axis, -TILT, TILT_DURATION),
        AxisRotation(y_axis, TILT, TILT_DURATION),
        AxisRotation(y_axis, -TILT, TILT_DURATION),
        AxisRotation(x_axis, CONE_TILT, TILT_DURATION),
        ConeSweep(CONE_TILT, CONE_DURATION),
        AxisRotation(x_axis, -CONE_TILT, TILT_DURATION),
    ])


def MakeLab4Diagram(
    gain: float = DEFAULT_GAIN, controller: System | None = None, meshcat=None,
    scenario: LabScenario | None = None, fixed_point=None,
) -> VelocityLabDiagram:
    """The Lab 4 diagram: rotation reference (about `fixed_point`, default home's ee origin),
    controller, velocity-controlled arm."""
    return MakeVelocityControlDiagram(
        MakeLab4Reference(fixed_point), gain=gain, controller=controller, meshcat=meshcat,
        name="lab4", scenario=scenario,
    )


def _measure(lab: VelocityLabDiagram, progress: SimulationProgress | None = None,
             fixed_point=None) -> dict:
    q_start = Lab4StartPositions(fixed_point)
    point = FIXED_POINT if fixed_point is None else np.asarray(fixed_point, dtype=float)
    run = SimulateVelocityLab(lab, q_start, lab.reference.end_time + SETTLE_TIME, progress)
    drift = np.linalg.norm(run.X_WE[:, :3, 3] - point, axis=1)
    R_start = fk(q_start)[:3, :3]
    turned = [rotation_angle(R_start, X[:3, :3]) for X in run.X_WE]
    return {
        "max_drift": float(drift.max()),
        "rotation_deg": float(np.degrees(max(turned))),
        "final_orientation_error": rotation_angle(run.X_WE[-1, :3, :3],
                                                  lab.reference.X_end[:3, :3]),
        "max_joint_speed": float(np.abs(run.v).max()),
        "run": run,
    }


def RunLab4(gain: float = DEFAULT_GAIN, controller: System | None = None, *, meshcat=None,
            progress: SimulationProgress | None = None,
            scenario: LabScenario | None = None, fixed_point=None) -> dict:
    """Simulates Lab 4 closed loop (or with `controller`) and once open loop (K = 0).

    `meshcat` (optional) draws the closed-loop run; `progress` (optional) advances both;
    `scenario` (optional) sets the plant's and simulator's configs of both; `fixed_point`
    (optional, m) moves the fixed point from home's ee origin (default: a `Lab4Scenario`'s
    own). The whole motion is checked reachable first (`CheckLab4Reachable`).

    Returns:
        The figures of `diagrams/lab4_fixed_point.py --json` plus "run" (the logs).

    Raises:
        ValueError: one line naming the fixed point when the motion is out of reach (the
            first time, and why) or the point is not three finite numbers.
    """
    if fixed_point is None:
        fixed_point = ScenarioFixedPoint(scenario)
    q_start = Lab4StartPositions(fixed_point)
    CheckLab4Reachable(MakeLab4Reference(fixed_point), q_start)

    def make_diagram(**arguments):
        return MakeLab4Diagram(fixed_point=fixed_point, **arguments)

    def measure(lab, progress=None):
        return _measure(lab, progress, fixed_point)

    closed, open_loop = MeasureClosedAndOpenLoop(make_diagram, measure, gain, controller,
                                                 meshcat=meshcat, progress=progress,
                                                 scenario=scenario)
    return {
        "fixed_point": Lab4StartPose(fixed_point)[:3, 3] if fixed_point is not None
        else FIXED_POINT,
        "fixed_point_given": fixed_point is not None,
        "controller_label": closed["controller_label"],
        "max_drift": closed["max_drift"],
        "rotation_deg": closed["rotation_deg"],
        "final_orientation_error": closed["final_orientation_error"],
        "max_joint_speed": closed["max_joint_speed"],
        "open_loop_max_drift": open_loop["max_drift"],
        "open_loop_final_orientation_error": open_loop["final_orientation_error"],
        **RealismResults(scenario),
        "run": closed["run"],
    }
