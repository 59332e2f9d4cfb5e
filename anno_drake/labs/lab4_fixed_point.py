"""Lab 4: the ee turning about a fixed point, by the Jacobian.

The ee origin stays at home, (0.2289, 0, 0.454), while the tool turns: 45 degrees about the
world x axis and back, 45 degrees about the world y axis and back, then tilted 30 degrees and
swept once around a cone about the vertical, and back upright. The reference asks for zero
linear velocity throughout; any drift of the ee origin is the controller's error.
"""

import numpy as np
from pydrake.systems.framework import System

from anno_drake.arm.kinematics import fk, rotation_angle
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.realism import RealismResults
from anno_drake.arm.scenario import LabScenario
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


def MakeLab4Reference() -> CartesianReference:
    """The fixed-point rotation reference from home."""
    x_axis, y_axis = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    return CartesianReference(fk(HOME), [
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
    scenario: LabScenario | None = None,
) -> VelocityLabDiagram:
    """The Lab 4 diagram: rotation reference, controller, velocity-controlled arm."""
    return MakeVelocityControlDiagram(
        MakeLab4Reference(), gain=gain, controller=controller, meshcat=meshcat, name="lab4",
        scenario=scenario,
    )


def _measure(lab: VelocityLabDiagram, progress: SimulationProgress | None = None) -> dict:
    run = SimulateVelocityLab(lab, HOME, lab.reference.end_time + SETTLE_TIME, progress)
    drift = np.linalg.norm(run.X_WE[:, :3, 3] - FIXED_POINT, axis=1)
    R_start = fk(HOME)[:3, :3]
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
            scenario: LabScenario | None = None) -> dict:
    """Simulates Lab 4 closed loop (or with `controller`) and once open loop (K = 0).

    `meshcat` (optional) draws the closed-loop run; `progress` (optional) advances both;
    `scenario` (optional) sets the plant's and simulator's configs of both.

    Returns:
        The figures of `diagrams/lab4_fixed_point.py --json` plus "run" (the logs).
    """
    closed, open_loop = MeasureClosedAndOpenLoop(MakeLab4Diagram, _measure, gain, controller,
                                                 meshcat=meshcat, progress=progress,
                                                 scenario=scenario)
    return {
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
