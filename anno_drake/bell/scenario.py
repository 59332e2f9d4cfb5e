"""The Lab 5 scenario: where A, B, the bell and the obstacle are, and the task's tolerances.

Scenarios are YAML files loaded into `Lab5Scenario` (`anno_drake.common.yaml_config`); any field
left out keeps its default, the course's scene (docs/lab5-bell.md), and YAML overrides may be
laid on the file (`--scenario-text`). `LoadLab5Scenario` checks the result before anything is
simulated and names the bad field in its error.
"""

import functools
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from anno_drake.arm.kinematics import UnreachablePoseError, ik_nearest, pose_to_transform
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.scenario import MIN_STEPS, CheckLabScenario
from anno_drake.bell.config import Lab5Scenario, ObstacleConfig
from anno_drake.bell.strike_bound import ComputeStrikeBound, StrikeBound
from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError, Shown

# The scenario files shipped with the project, each a variation of the default scene.
SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "models" / "scenarios"

# Footprint of the arm's base box (m, half-widths about the base origin): an obstacle may not
# stand on it.
BASE_HALF_WIDTH = 0.15
# The base box's height above the table (m).
BASE_HEIGHT = 0.13

# The longest simulated time a scenario (or the command line) may ask for (s): an hour of the
# task is hundreds of strikes; more is a typo, and an unbounded one would never finish.
MAX_DURATION = 3600.0


# The collision monitor's longest sampling period (s): the arm moves up to about 0.5 m/s, so a
# longer period could step over a thin part of the obstacle.
MAX_MONITOR_PERIOD = 0.05

# A strike tolerance wider than this is no longer "reaching the bell" (m).
MAX_STRIKE_TOLERANCE = 0.02


def LoadLab5Scenario(filename: str | Path | None = None, *, data: str | None = None,
                     overrides: Sequence[str] = ()) -> Lab5Scenario:
    """Loads and checks a scenario from a YAML file (or YAML text); defaults fill the rest.

    Numbers are read as a person writes them (`5e-3` and `1e9` too, which YAML 1.1 would read
    as strings). `{}` is the default scene; an empty file is refused, as a truncated one would
    be.

    Args:
        filename: the scenario file; default none: the default scene.
        data: YAML text instead of a file.
        overrides: YAML mappings laid on the file in order (`--scenario-text`), e.g.
            `"{duration: 20, plant_config: {time_step: 0.001}}"`.

    Returns:
        The checked `Lab5Scenario`.

    Raises:
        ScenarioError: in one line, naming the field where there is one: a file that is missing,
            a directory, not UTF-8 text or too large; YAML that is malformed, nested too deep,
            empty, or gives a key twice; unknown keys, fields without a value, wrong kinds, bad
            sizes, negative sizes, limits <= 0, a duration over MAX_DURATION, a strike
            tolerance too wide for the scene, a bad plant or simulator config; B or the bell
            out of reach or closer than the clearance margin to the obstacle, the table or the
            arm's base (see `CheckLab5Scenario`).
    """
    scenario = LoadTypedYaml(Lab5Scenario, path=filename, text=data, overrides=overrides)
    CheckLab5Scenario(scenario)
    return scenario


def _vector(value, size: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ScenarioError(f"{name} must be {size} finite numbers, got {Shown(value)}")
    return array


def _positive(value, name: str) -> float:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ScenarioError(f"{name} must be a positive number, got {Shown(value)}")
    return float(value)


def ScenarioJointTargets(scenario: Lab5Scenario) -> dict:
    """Joint positions at A, B and the bell (IK nearest home, then nearest each other).

    Returns:
        {"A": q_A, "B": q_B, "bell": q_bell}. With `free_tool_yaw`, joint 6 at B and at the bell
        takes the value it has at A, which turns the tool about its own axis only.

    Raises:
        ScenarioError: naming the field whose pose is out of reach.
    """
    home = np.zeros(NUM_JOINTS)
    targets = {}
    poses = {
        "start_pose": np.asarray(scenario.start_pose, dtype=float),
        "waypoint_b": np.concatenate([scenario.waypoint_b, scenario.tool_rpy_at_b]),
        "bell.center": np.concatenate([scenario.bell.center, scenario.tool_rpy_at_bell]),
    }
    q_near = home
    for key, name in (("A", "start_pose"), ("B", "waypoint_b"), ("bell", "bell.center")):
        try:
            q = ik_nearest(pose_to_transform(poses[name]), q_near)
        except UnreachablePoseError as error:
            raise ScenarioError(f"{name} cannot be reached: {error}") from error
        targets[key] = q
        q_near = q
    if scenario.free_tool_yaw:
        for key in ("B", "bell"):
            targets[key][5] = targets["A"][5]
    return targets


def CheckLab5Scenario(scenario: Lab5Scenario) -> None:
    """Raises ScenarioError naming the first bad field of a scenario.

    Beyond the kinds and sizes of the fields: the obstacle stands on the table, clear of the
    arm's base by `clearance_margin`; B and the bell lie outside the obstacle and the base box;
    `strike_tolerance` is at most MAX_STRIKE_TOLERANCE and less than half the distance from B
    to the bell (the two zones apart); and the arm, standing at A, at B and at the bell
    (`ScenarioJointTargets`), is reachable within the joint limits and keeps the margin from
    the obstacle, from the table and from its own base, measured by SceneGraph on the
    collision geometry the run uses.

    The tool-yaw choices checked: with `free_tool_yaw`, every turn of the tool about its axis
    (joint 6); joint 6 carries only the flange, a disc about that axis, so the clearance is the
    same for all of them and one check covers them. Without it, the one yaw prescribed.
    """
    _vector(scenario.start_pose, 6, "start_pose")
    _vector(scenario.waypoint_b, 3, "waypoint_b")
    _vector(scenario.tool_rpy_at_b, 3, "tool_rpy_at_b")
    _vector(scenario.tool_rpy_at_bell, 3, "tool_rpy_at_bell")
    _vector(scenario.bell.center, 3, "bell.center")
    _positive(scenario.bell.radius, "bell.radius")
    center = _vector(scenario.obstacle.center, 3, "obstacle.center")
    radius = _positive(scenario.obstacle.radius, "obstacle.radius")
    height = _positive(scenario.obstacle.height, "obstacle.height")
    _positive(scenario.strike_tolerance, "strike_tolerance")
    _positive(scenario.clearance_margin, "clearance_margin")
    _positive(scenario.duration, "duration")
    if scenario.duration > MAX_DURATION:
        raise ScenarioError(
            f"duration must be at most {MAX_DURATION:g} s, got {scenario.duration:g}"
        )
    CheckLabScenario(scenario)
    time_step = scenario.plant_config.time_step
    if scenario.duration < MIN_STEPS * time_step:
        raise ScenarioError(
            f"duration {scenario.duration:g} s is shorter than {MIN_STEPS} plant steps "
            f"({MIN_STEPS * time_step:g} s at a {time_step:g} s step): nothing would be "
            "simulated to measure"
        )
    period = _positive(scenario.monitor_period, "monitor_period")
    if not time_step <= period <= MAX_MONITOR_PERIOD:
        raise ScenarioError(
            f"monitor_period must be in [{time_step:g} (the plant's step), "
            f"{MAX_MONITOR_PERIOD:g}] s, got {period:g}"
        )
    try:
        scenario.limits.validated("limits")
    except ValueError as error:
        raise ScenarioError(str(error)) from error
    # The obstacle stands on the table and off the base's footprint.
    if abs(center[2] - 0.5 * height) > 1e-9:
        raise ScenarioError(
            f"obstacle.center z = {center[2]} must be half the height ({0.5 * height}): the "
            "obstacle stands on the table"
        )
    margin = scenario.clearance_margin
    dx = max(abs(center[0]) - BASE_HALF_WIDTH, 0.0)
    dy = max(abs(center[1]) - BASE_HALF_WIDTH, 0.0)
    gap = math.hypot(dx, dy) - radius
    if gap < 0.0:
        raise ScenarioError(
            f"obstacle.center {center[:2].tolist()} with radius {radius} overlaps the arm's "
            f"base ({2 * BASE_HALF_WIDTH} m square about the origin)"
        )
    if gap < margin:
        raise ScenarioError(
            f"obstacle.center: the obstacle is {gap:.4f} m from the arm's base, less than "
            f"clearance_margin {margin:g}"
        )
    b = np.asarray(scenario.waypoint_b, dtype=float)
    bell = np.asarray(scenario.bell.center, dtype=float)
    for name, point in (("waypoint_b", b), ("bell.center", bell)):
        inside_radius = math.hypot(point[0] - center[0], point[1] - center[1]) < radius
        if inside_radius and point[2] <= height:
            raise ScenarioError(f"{name} {point.tolist()} lies inside the obstacle")
        # The point itself against the base box (the links are checked below).
        outside = np.maximum(np.abs(point) - [BASE_HALF_WIDTH, BASE_HALF_WIDTH, 0.0], 0.0)
        outside[2] = max(point[2] - BASE_HEIGHT, 0.0)
        distance = float(np.linalg.norm(outside))
        if distance < margin:
            where = "inside" if distance == 0.0 else f"{distance:.4f} m from"
            raise ScenarioError(
                f"{name} {point.tolist()} is {where} the arm's base ({2 * BASE_HALF_WIDTH:g} x "
                f"{2 * BASE_HALF_WIDTH:g} x {BASE_HEIGHT:g} m about the origin), closer than "
                f"clearance_margin {margin:g}"
            )
    # Both zones must stay apart (the two would overlap: a strike and a return at once), and a
    # strike is reaching the bell, not passing near it.
    tolerance, half_distance = scenario.strike_tolerance, 0.5 * float(np.linalg.norm(bell - b))
    if tolerance > MAX_STRIKE_TOLERANCE or tolerance >= half_distance:
        raise ScenarioError(
            f"strike_tolerance {tolerance:g} m is too wide: it must be at most "
            f"{MAX_STRIKE_TOLERANCE:g} m and less than half the distance from B to the bell "
            f"({half_distance:.4f} m)"
        )
    _CheckPoseClearances(scenario, ScenarioJointTargets(scenario))


@functools.lru_cache(maxsize=8)
def _CheckingGeometry(obstacle: tuple):
    # Building the plant costs more than the rest of the load: a scene with the same obstacle
    # (most scenes keep the default) reuses it. Only the checks below use this geometry.
    from anno_drake.bell.scene import MakeLab5Geometry

    center, radius, height = obstacle
    scene = Lab5Scenario(obstacle=ObstacleConfig(list(center), radius, height))
    return MakeLab5Geometry(scene, base_pairs=True)


def _CheckPoseClearances(scenario: Lab5Scenario, targets: dict) -> None:
    """Refuses A, B or the bell where the arm, standing there, is closer than the margin to the
    obstacle, the table or its own base (SceneGraph's distances, the run's geometry)."""
    obstacle = scenario.obstacle
    geometry = _CheckingGeometry((tuple(float(x) for x in obstacle.center),
                                  float(obstacle.radius), float(obstacle.height)))
    margin = scenario.clearance_margin
    things = {"obstacle": "the obstacle", "table": "the table", "base": "the arm's base"}
    for name, key, where in (("start_pose", "A", "at A"), ("waypoint_b", "B", "at B"),
                             ("bell.center", "bell", "at the bell")):
        clearances = geometry.SceneClearances(targets[key], max_distance=2.0 * margin + 0.01)
        for kind, thing in things.items():
            distance = clearances[kind]
            if distance < margin:
                inside = " (in penetration)" if distance < 0.0 else ""
                raise ScenarioError(
                    f"{name}: {where} the arm is {distance:.4f} m from {thing}{inside}, less "
                    f"than clearance_margin {margin:g}"
                )


def ScenarioStrikeBound(scenario: Lab5Scenario, duration: float | None = None,
                        targets: dict | None = None) -> StrikeBound:
    """The most strikes the scene allows under its motion limits (`ComputeStrikeBound`).

    The joints move from rest to rest A -> B and B -> bell, each within its velocity and
    acceleration limits. With `free_tool_yaw` joint 6 keeps A's value at B and at the bell
    (`ScenarioJointTargets`), its fastest choice, so the bound holds for every tool yaw.

    Args:
        scenario: a checked scenario.
        duration: the run's simulated time; default the scenario's.
        targets: `ScenarioJointTargets(scenario)`, if already computed.
    """
    targets = targets or ScenarioJointTargets(scenario)
    velocity, acceleration = scenario.limits.validated("limits")
    return ComputeStrikeBound(targets["A"], targets["B"], targets["bell"], velocity,
                              acceleration, scenario.duration if duration is None else duration)
