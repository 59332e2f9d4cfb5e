"""Lab 2: the ee along a straight line at a prescribed speed, by the Jacobian.

From home the ee origin moves along (1, 0, -1)/sqrt(2) with the course's speed profile
(docs/lab2-velocity.md: 0.005 t up to 4 s, 0.02 m/s until 7 s, down to 0 at 12 s): 0.15 m in
all, orientation fixed.
"""

import functools

import numpy as np
from pydrake.systems.framework import System

from anno_drake.arm.kinematics import fk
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
from anno_drake.systems.cartesian_reference import (
    CartesianReference,
    LinearMove,
    PiecewiseLinearSpeed,
)
from anno_drake.systems.jacobian_controller import DEFAULT_GAIN

HOME = np.zeros(NUM_JOINTS)
DIRECTION = np.array([1.0, 0.0, -1.0]) / np.sqrt(2.0)
SPEED_PROFILE = PiecewiseLinearSpeed(times=[0.0, 4.0, 7.0, 12.0], speeds=[0.0, 0.02, 0.02, 0.0])
# Where the ee must stop (docs/lab2-velocity.md): home + 0.15 m along the direction.
THEORETICAL_STOP = np.array([0.334966, 0.0, 0.347934])
SEED_SIMULATED_STOP = np.array([0.34861, -0.000002, 0.347941])
SEED_REPORTED_ERROR = 1e-4
SEED_ACTUAL_ERROR = float(np.linalg.norm(SEED_SIMULATED_STOP - THEORETICAL_STOP))
# Time after the reference stops for the arm to come to rest.
SETTLE_TIME = 1.0


@functools.cache
def MakeLab2Reference() -> CartesianReference:
    """The straight-line reference from home (one object, shared by every run: a reference is
    a pure function of time, and its samples are made once)."""
    return CartesianReference(fk(HOME), [LinearMove(DIRECTION, SPEED_PROFILE)])


def MakeLab2Diagram(
    gain: float = DEFAULT_GAIN, controller: System | None = None, meshcat=None,
    scenario: LabScenario | None = None,
) -> VelocityLabDiagram:
    """The Lab 2 diagram: line reference, controller (built-in with `gain`, or a replacement),
    velocity-controlled arm."""
    return MakeVelocityControlDiagram(
        MakeLab2Reference(), gain=gain, controller=controller, meshcat=meshcat, name="lab2",
        scenario=scenario,
    )


def _measure(lab: VelocityLabDiagram, progress: SimulationProgress | None = None) -> dict:
    duration = lab.reference.end_time + SETTLE_TIME
    run = SimulateVelocityLab(lab, HOME, duration, progress)
    p = run.X_WE[:, :3, 3]
    start = fk(HOME)[:3, 3]
    # Deviation from the line: distance to the segment from start to the exact stop.
    exact_stop = start + SPEED_PROFILE.distance * DIRECTION
    along = np.clip((p - start) @ DIRECTION, 0.0, SPEED_PROFILE.distance)
    deviation = np.linalg.norm(p - (start + along[:, None] * DIRECTION), axis=1)
    return {
        "exact_stop": exact_stop,
        "simulated_stop": p[-1],
        "stop_error": float(np.linalg.norm(p[-1] - exact_stop)),
        "max_path_deviation": float(deviation.max()),
        "max_joint_speed": float(np.abs(run.v).max()),
        "run": run,
    }


def RunLab2(gain: float = DEFAULT_GAIN, controller: System | None = None, *, meshcat=None,
            progress: SimulationProgress | None = None,
            scenario: LabScenario | None = None) -> dict:
    """Simulates Lab 2 closed loop (or with `controller`) and once open loop (K = 0).

    `meshcat` (optional) draws the closed-loop run; `progress` (optional) advances both;
    `scenario` (optional) sets the plant's and simulator's configs of both.

    Returns:
        The figures of `diagrams/lab2_velocity.py --json` plus "run" (the logs).
    """
    closed, open_loop = MeasureClosedAndOpenLoop(MakeLab2Diagram, _measure, gain, controller,
                                                 meshcat=meshcat, progress=progress,
                                                 scenario=scenario)
    return {
        "controller_label": closed["controller_label"],
        "theoretical_stop": THEORETICAL_STOP,
        "simulated_stop": closed["simulated_stop"],
        "stop_error": closed["stop_error"],
        "max_path_deviation": closed["max_path_deviation"],
        "max_joint_speed": closed["max_joint_speed"],
        "open_loop_stop_error": open_loop["stop_error"],
        "open_loop_max_path_deviation": open_loop["max_path_deviation"],
        **RealismResults(scenario),
        "run": closed["run"],
    }
