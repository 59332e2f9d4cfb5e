"""The Lab 5 scenario's fields: the dataclasses a scenario file is read into.

Their defaults are the course's scene (docs/lab5-bell.md), written here and nowhere else: a
scenario file gives only what it changes, and `diagrams/lab5_bell.py --print-scenario` prints
the whole of it. Loaded and checked by `scenario.LoadLab5Scenario`.
"""

from dataclasses import dataclass, field

from pydrake.multibody.plant import MultibodyPlantConfig

from anno_drake.arm.limits import MotionLimits
from anno_drake.arm.scenario import LabScenario
from anno_drake.arm.station import DefaultPlantConfig
from anno_drake.bell.monitor import DEFAULT_MONITOR_PERIOD

# Lab 5's plant step (s), twice the other labs': the plan is stretched to whole steps and its
# command is exact over each held step, so the figures do not depend on the step, and the
# longest lab takes fewer steps.
LAB5_TIME_STEP = 2e-3


@dataclass
class BellConfig:
    """The bell: a sphere; a strike is the ee origin within tolerance of its centre.

    Attributes:
        center: [x, y, z] (m).
        radius: (m).
    """

    center: list[float] = field(default_factory=lambda: [0.28, -0.24, 0.08])
    radius: float = 0.015


@dataclass
class ObstacleConfig:
    """The obstacle ("bottle"): an upright cylinder standing on the table.

    Attributes:
        center: centre of the cylinder [x, y, z] (m).
        radius: (m).
        height: (m).
    """

    center: list[float] = field(default_factory=lambda: [0.27, 0.0, 0.11])
    radius: float = 0.03
    height: float = 0.22


@dataclass(eq=False)
class Lab5Scenario(LabScenario):
    """Everything the bell task depends on.

    Attributes:
        start_pose: ee pose A where the arm starts at rest, [x, y, z, roll, pitch, yaw].
        waypoint_b: position of B [x, y, z] (m).
        bell: the bell.
        obstacle: the obstacle.
        tool_rpy_at_b: tool orientation [roll, pitch, yaw] at B (rad).
        tool_rpy_at_bell: tool orientation at the bell (rad).
        free_tool_yaw: when true only the tool axis is prescribed at B and the bell; its turn
            about that axis is free, so joint 6 need not move.
        strike_tolerance: a strike is the ee origin within this distance of the bell centre,
            the return within this distance of B (m).
        clearance_margin: least distance kept between the arm and the obstacle, and between
            links 2 to 6 and the table (m).
        duration: simulated time (s).
        limits: joint velocity and acceleration limits of the motion.
        monitor_period: how often the collision monitor samples SceneGraph's distances (s,
            at least the plant's step).
        plant_config: as every lab's (`LabScenario`), its time step Lab 5's 2 ms.
        simulator_config: as every lab's.
        realism: as every lab's: the servo profile, sensing, model error and faults.
    """

    start_pose: list[float] = field(
        default_factory=lambda: [0.2289, 0.0, 0.454, 1.57, 0.0, 0.0]
    )
    waypoint_b: list[float] = field(default_factory=lambda: [0.26, 0.15, 0.08])
    bell: BellConfig = field(default_factory=BellConfig)
    obstacle: ObstacleConfig = field(default_factory=ObstacleConfig)
    tool_rpy_at_b: list[float] = field(default_factory=lambda: [1.57, 0.0, 0.0])
    tool_rpy_at_bell: list[float] = field(default_factory=lambda: [1.57, 0.0, 0.0])
    free_tool_yaw: bool = True
    strike_tolerance: float = 0.005
    clearance_margin: float = 0.010
    duration: float = 100.0
    limits: MotionLimits = field(default_factory=MotionLimits)
    monitor_period: float = DEFAULT_MONITOR_PERIOD
    plant_config: MultibodyPlantConfig = field(
        default_factory=lambda: DefaultPlantConfig(LAB5_TIME_STEP)
    )
