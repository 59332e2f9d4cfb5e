"""Planning the bell task: A -> B, then B -> bell -> B ... as fast as the motion limits allow.

The swing B -> bell is a time-optimal trajectory found by `KinematicTrajectoryOptimization`
(cubic B-spline, duration minimised, joint velocity and acceleration bounds on the spline's
control points, which bound the whole curve, and SceneGraph signed-distance constraints
between the arm and the obstacle and table on samples along the path). The way back is the
same swing reversed in time, so the periodic motion is continuous in position, velocity and
acceleration (a time-reversed curve keeps its acceleration). The approach A -> B is planned the
same way, ending with the swing's starting acceleration, and starting from rest with zero
acceleration.

Several initial guesses are tried, all built from the scenario's geometry (no scene-specific
numbers): the straight joint-space path, and paths through an ee via point over the obstacle's
far side, over its top and past its near side. The fastest one that passes a dense clearance
check wins.
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import BsplineBasis
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import Solve
from pydrake.trajectories import BsplineTrajectory

from anno_drake.kinematics import UnreachablePoseError, ik_nearest, pose_to_transform
from anno_drake.lab5_scene import Lab5Geometry, MakeLab5Geometry
from anno_drake.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER
from anno_drake.scenario import Lab5Scenario, ScenarioJointTargets

# 32 cubic pieces: fine enough that the bang-bang optimum of the binding joint loses about
# 1 ms a swing to the spline's smoothness; 48 gains 0.4 ms and costs minutes of planning.
NUM_CONTROL_POINTS = 32
# The optimiser's bounds are the limits times this, so that its constraint tolerance (about
# 1e-6) cannot leave a planned peak above the limit.
LIMIT_SAFETY = 0.9999
NUM_COLLISION_SAMPLES = 60
# The optimiser keeps this much more than the margin at its samples, so that the dense check
# between samples still finds at least the margin.
CLEARANCE_BUFFER = 0.0015
# Distances beyond margin + this are not evaluated by the constraint (culling).
INFLUENCE_OFFSET = 0.02
CHECK_STEP = 0.005
# An ee via point is put this far beyond the obstacle's surface (m): room for the wrist.
VIA_STANDOFF = 0.06
# Approach duration search: multiples of its lower bound tried in turn.
APPROACH_FACTORS = (1.0005, 1.002, 1.005, 1.01, 1.015, 1.02, 1.03, 1.05, 1.1, 1.2, 1.4, 1.7, 2.0)


class PlanningError(RuntimeError):
    """No collision-free motion within the limits was found; the message says which part."""


class Segment:
    """A joint trajectory over [0, duration]: a B-spline, possibly time-reversed, possibly
    after a rest at its first point.

    Args:
        spline: the motion, over [spline.start_time(), spline.end_time()].
        reverse: run it backwards.
        rest: seconds at rest at the spline's first point before it starts (in forward time;
            reversed, the rest comes last).
    """

    def __init__(self, spline: BsplineTrajectory, reverse: bool = False, rest: float = 0.0):
        if not (math.isfinite(rest) and rest >= 0.0):
            raise ValueError(f"rest must be a non-negative time, got {rest!r}")
        self._spline = spline
        self._velocity = spline.MakeDerivative(1)
        self._acceleration = spline.MakeDerivative(2)
        self._reverse = reverse
        self._rest = float(rest)
        self._moving = spline.end_time() - spline.start_time()
        self.duration = self._rest + self._moving

    def Reversed(self) -> "Segment":
        return Segment(self._spline, not self._reverse, self._rest)

    def Stretched(self, factor: float, rest: float = 0.0) -> "Segment":
        """The same path `factor` times slower (velocities / factor, accelerations /
        factor^2, a rest factor times longer), after `rest` more seconds at rest."""
        if not (math.isfinite(factor) and factor > 0.0):
            raise ValueError(f"factor must be positive, got {factor!r}")
        start = self._spline.start_time()
        basis = self._spline.basis()
        knots = [start + factor * (knot - start) for knot in basis.knots()]
        spline = BsplineTrajectory(BsplineBasis(basis.order(), knots),
                                   self._spline.control_points())
        return Segment(spline, self._reverse, factor * self._rest + rest)

    def _forward(self, t: float) -> float:
        """Forward time since the segment's start (the rest included), clamped to it."""
        t = min(max(t, 0.0), self.duration)
        return self.duration - t if self._reverse else t

    def _spline_time(self, forward: float) -> float:
        return self._spline.start_time() + min(max(forward - self._rest, 0.0), self._moving)

    def value(self, t: float) -> np.ndarray:
        return self._spline.value(self._spline_time(self._forward(t))).ravel()

    def velocity(self, t: float) -> np.ndarray:
        """Joint velocities; zero outside [0, duration], where the segment holds its ends."""
        forward = self._forward(t)
        if not 0.0 <= t <= self.duration or forward < self._rest:
            return np.zeros(NUM_JOINTS)
        v = self._velocity.value(self._spline_time(forward)).ravel()
        return -v if self._reverse else v

    def acceleration(self, t: float) -> np.ndarray:
        """Joint accelerations; zero outside [0, duration]."""
        forward = self._forward(t)
        if not 0.0 <= t <= self.duration or forward < self._rest:
            return np.zeros(NUM_JOINTS)
        return self._acceleration.value(self._spline_time(forward)).ravel()

    def pieces(self) -> tuple[list[float], int]:
        """Where the segment's polynomial pieces meet and their degree.

        Returns:
            (the times in [0, duration] between pieces, ends included; the pieces' degree):
            a piecewise polynomial of that degree with these breaks reproduces the segment.
        """
        start = self._spline.start_time()
        times = sorted({self._rest + min(max(knot - start, 0.0), self._moving)
                        for knot in self._spline.basis().knots()})
        if self._rest > 0.0:
            times = [0.0, *times]
        if self._reverse:
            times = [self.duration - t for t in reversed(times)]
        return times, self._spline.basis().order() - 1

    def control_point_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Peak |qdot| and |qddot| per joint bounded by the derivative control points."""
        velocity = np.abs(np.hstack(self._velocity.control_points())).max(axis=1)
        acceleration = np.abs(np.hstack(self._acceleration.control_points())).max(axis=1)
        return velocity, acceleration


@dataclass
class BellPlan:
    """The planned motion and its figures.

    Attributes:
        targets: joint positions "A", "B", "bell".
        approach: A -> B.
        swing: B -> bell; the way back is `swing.Reversed()`.
        planning_time: wall seconds spent planning.
        min_clearance: least arm-obstacle distance over a dense check of the swing and approach.
        min_table_clearance: least distance of links 2 to 6 to the table.
        velocity_ratio, acceleration_ratio: planned peaks over the limits (whole plan).
        swing_lower_bound: the rest-to-rest bound of the slowest joint, 2 sqrt(|dq| / a_max).
        approach_lower_bound: the same for A -> B.
        route: which initial guess produced the swing.
    """

    targets: dict
    approach: Segment
    swing: Segment
    planning_time: float
    min_clearance: float
    min_table_clearance: float
    velocity_ratio: float
    acceleration_ratio: float
    swing_lower_bound: float
    approach_lower_bound: float
    route: str
    attempts: list = field(default_factory=list)

    @property
    def cycle_time(self) -> float:
        """B -> bell -> B."""
        return 2.0 * self.swing.duration

    def StrikeTimes(self, duration: float) -> np.ndarray:
        """Planned arrival times at the bell within `duration`."""
        first = self.approach.duration + self.swing.duration
        if first > duration:
            return np.zeros(0)
        count = int(math.floor((duration - first) / self.cycle_time + 1e-9)) + 1
        return first + self.cycle_time * np.arange(count)


def AlignPlanToSteps(plan: BellPlan, step: float) -> BellPlan:
    """The plan on a simulation's time grid: every segment a whole number of steps long.

    The arm is then at B and at the bell exactly at a step of a simulation with that step (a
    swing ending between steps is seen a fraction of a step early or late, about 5e-8 m away
    at 2 ms). The swing and the approach are stretched by one factor, the one that rounds the
    swing's duration up to whole steps (so a swing grows by less than a step); one factor keeps
    them C2 where they meet at B. The approach then starts with a rest at A, shorter than a
    step, so that it too ends on a step. Peak velocity and acceleration only go down.

    Args:
        plan: a plan from `PlanBellRinging`.
        step: the simulation's step (s).
    """
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be a positive time, got {step!r}")

    def steps(duration: float) -> int:
        return max(1, math.ceil(duration / step - 1e-9))

    factor = steps(plan.swing.duration) * step / plan.swing.duration
    moving = factor * plan.approach.duration
    rest = max(0.0, steps(moving) * step - moving)
    start_speed = max(np.abs(plan.approach.velocity(0.0)).max(),
                      np.abs(plan.approach.acceleration(0.0)).max())
    if rest > 0.0 and start_speed > 1e-9:
        raise ValueError(
            "the approach must start at rest (zero velocity and acceleration) to wait at A, "
            f"its largest is {start_speed:.3g}"
        )
    return dataclasses.replace(
        plan, approach=plan.approach.Stretched(factor, rest), swing=plan.swing.Stretched(factor),
        velocity_ratio=plan.velocity_ratio / factor,
        acceleration_ratio=plan.acceleration_ratio / factor**2,
    )


def _rest_to_rest_bound(q_from, q_to, acceleration_limit) -> float:
    return float(np.max(2.0 * np.sqrt(np.abs(np.asarray(q_to) - q_from) / acceleration_limit)))


def _via_guesses(scenario: Lab5Scenario, q_from, q_to) -> dict:
    """Joint-space via points for the initial guesses, from the scenario's geometry."""
    guesses = {"straight": 0.5 * (q_from + q_to)}
    center = np.asarray(scenario.obstacle.center, dtype=float)
    radial = center[:2] / max(np.linalg.norm(center[:2]), 1e-9)
    reach = scenario.obstacle.radius + scenario.clearance_margin + VIA_STANDOFF
    low_z = 0.5 * (scenario.waypoint_b[2] + scenario.bell.center[2])
    top_z = scenario.obstacle.height + scenario.clearance_margin + VIA_STANDOFF
    points = {
        "far side": np.array([*(center[:2] + reach * radial), low_z]),
        "over the top": np.array([*center[:2], top_z]),
        "near side": np.array([*(center[:2] - reach * radial), low_z]),
    }
    rpy = 0.5 * (np.asarray(scenario.tool_rpy_at_b) + np.asarray(scenario.tool_rpy_at_bell))
    q_middle = 0.5 * (q_from + q_to)
    for name, point in points.items():
        try:
            q = ik_nearest(pose_to_transform(np.concatenate([point, rpy])), q_middle)
        except UnreachablePoseError:
            continue
        if scenario.free_tool_yaw:
            q[5] = q_middle[5]
        guesses[name] = q
    return guesses


def _solve_segment(
    geometry: Lab5Geometry,
    scenario: Lab5Scenario,
    q_from,
    q_to,
    q_via,
    duration_guess: float,
    *,
    fixed_duration: float | None = None,
    start_acceleration=None,
    end_acceleration=None,
):
    """One KinematicTrajectoryOptimization solve. Returns the BsplineTrajectory or None."""
    velocity_limit, acceleration_limit = scenario.limits.validated("limits")
    velocity_limit = LIMIT_SAFETY * velocity_limit
    acceleration_limit = LIMIT_SAFETY * acceleration_limit
    optimization = KinematicTrajectoryOptimization(NUM_JOINTS, NUM_CONTROL_POINTS, 4)
    program = optimization.get_mutable_prog()
    if fixed_duration is None:
        optimization.AddDurationConstraint(0.5 * duration_guess, 4.0 * duration_guess)
        optimization.AddDurationCost(1.0)
    else:
        optimization.AddDurationConstraint(fixed_duration, fixed_duration)
    optimization.AddPositionBounds(POSITION_LOWER, POSITION_UPPER)
    optimization.AddVelocityBounds(-velocity_limit, velocity_limit)
    optimization.AddAccelerationBounds(-acceleration_limit, acceleration_limit)
    zeros = np.zeros(NUM_JOINTS)
    optimization.AddPathPositionConstraint(q_from, q_from, 0.0)
    optimization.AddPathPositionConstraint(q_to, q_to, 1.0)
    optimization.AddPathVelocityConstraint(zeros, zeros, 0.0)
    optimization.AddPathVelocityConstraint(zeros, zeros, 1.0)
    # Path accelerations are in normalised time s = t / T: d2q/ds2 = T^2 qddot.
    for s, acceleration in ((0.0, start_acceleration), (1.0, end_acceleration)):
        if acceleration is not None:
            value = np.asarray(acceleration) * fixed_duration**2
            optimization.AddPathAccelerationConstraint(value, value, s)
    distance = MinimumDistanceLowerBoundConstraint(
        geometry.plant, scenario.clearance_margin + CLEARANCE_BUFFER, geometry.plant_context,
        None, INFLUENCE_OFFSET,
    )
    for s in np.linspace(0.0, 1.0, NUM_COLLISION_SAMPLES):
        optimization.AddPathPositionConstraint(distance, s)
    # Initial guess: piecewise linear in joint space through the via point.
    knots = np.linspace(0.0, 1.0, NUM_CONTROL_POINTS)
    guess = np.array([np.interp(knots, [0.0, 0.5, 1.0], [a, b, c])
                      for a, b, c in zip(q_from, q_via, q_to)])
    duration = fixed_duration or duration_guess
    optimization.SetInitialGuess(BsplineTrajectory(
        BsplineBasis(4, NUM_CONTROL_POINTS, initial_parameter_value=0.0,
                     final_parameter_value=duration),
        [guess[:, [i]] for i in range(NUM_CONTROL_POINTS)],
    ))
    result = Solve(program)
    if not result.is_success():
        return None
    return optimization.ReconstructTrajectory(result)


def _dense_clearance(geometry: Lab5Geometry, segment: Segment) -> tuple[float, float]:
    times = np.arange(0.0, segment.duration + 0.5 * CHECK_STEP, CHECK_STEP)
    obstacle, table = np.inf, np.inf
    for t in np.append(times, segment.duration):
        distances = geometry.Clearances(segment.value(t))
        obstacle = min(obstacle, distances[0])
        table = min(table, distances[1])
    return obstacle, table


def PlanBellRinging(scenario: Lab5Scenario, geometry: Lab5Geometry | None = None) -> BellPlan:
    """Plans the approach and the swing for a checked scenario.

    Raises:
        PlanningError: when no route keeps the margin within the limits.
    """
    start = time.perf_counter()
    geometry = geometry or MakeLab5Geometry(scenario)
    _, acceleration_limit = scenario.limits.validated("limits")
    margin = scenario.clearance_margin
    targets = ScenarioJointTargets(scenario)
    q_a, q_b, q_bell = targets["A"], targets["B"], targets["bell"]
    swing_bound = _rest_to_rest_bound(q_b, q_bell, acceleration_limit)

    best, attempts = None, []
    for route, q_via in _via_guesses(scenario, q_b, q_bell).items():
        spline = _solve_segment(geometry, scenario, q_b, q_bell, q_via, 1.2 * swing_bound)
        if spline is None:
            attempts.append((route, None, None))
            continue
        segment = Segment(spline)
        clearance, table = _dense_clearance(geometry, segment)
        attempts.append((route, segment.duration, clearance))
        if min(clearance, table) >= margin and (best is None
                                                or segment.duration < best[1].duration):
            best = (route, segment, clearance, table)
    if best is None:
        raise PlanningError(
            "no collision-free swing between B and the bell keeps the clearance margin of "
            f"{margin} m within the motion limits; tried: "
            + ", ".join(f"{name} ({'no solution' if d is None else f'{d:.3f} s, {c:.4f} m'})"
                        for name, d, c in attempts)
        )
    route, swing, swing_clearance, swing_table = best

    approach_bound = _rest_to_rest_bound(q_a, q_b, acceleration_limit)
    approach = None
    for factor in APPROACH_FACTORS:
        duration = factor * approach_bound
        spline = _solve_segment(
            geometry, scenario, q_a, q_b, 0.5 * (q_a + q_b), duration,
            fixed_duration=duration, start_acceleration=np.zeros(NUM_JOINTS),
            end_acceleration=swing.acceleration(0.0),
        )
        if spline is None:
            continue
        candidate = Segment(spline)
        clearance, table = _dense_clearance(geometry, candidate)
        if min(clearance, table) >= margin:
            approach = (candidate, clearance, table)
            break
    if approach is None:
        raise PlanningError(
            f"no collision-free approach from A to B within {APPROACH_FACTORS[-1]} times its "
            f"lower bound of {approach_bound:.3f} s"
        )
    approach, approach_clearance, approach_table = approach

    velocity_limit, acceleration_limit = scenario.limits.validated("limits")
    peaks = [segment.control_point_bounds() for segment in (approach, swing)]
    return BellPlan(
        targets=targets,
        approach=approach,
        swing=swing,
        planning_time=time.perf_counter() - start,
        min_clearance=min(swing_clearance, approach_clearance),
        min_table_clearance=min(swing_table, approach_table),
        velocity_ratio=float(max(np.max(v / velocity_limit) for v, _ in peaks)),
        acceleration_ratio=float(max(np.max(a / acceleration_limit) for _, a in peaks)),
        swing_lower_bound=swing_bound,
        approach_lower_bound=approach_bound,
        route=route,
        attempts=attempts,
    )
