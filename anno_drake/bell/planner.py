"""Planning the bell task: A -> B, then B -> bell -> B ... as fast as the motion limits allow.

The swing B -> bell is a time-optimal trajectory found by `KinematicTrajectoryOptimization`
(cubic B-spline, duration minimised, joint velocity and acceleration bounds on the spline's
control points, which bound the whole curve, and SceneGraph signed-distance constraints
between the arm and the obstacle and table on samples along the path). The way back is the
same swing reversed in time, so the periodic motion is continuous in position, velocity and
acceleration (a time-reversed curve keeps its acceleration). The approach A -> B is planned the
same way, its duration minimised too, starting from rest with zero acceleration and ending at
rest with the swing's starting acceleration.

Nothing can beat a segment's bang-bang bound (`strike_bound.RestToRestTime`, under both the
velocity and the acceleration limit), so the initial guesses, all built from the scenario's
geometry (the straight joint-space path, then paths through an ee via point over the
obstacle's far side, over its top and past its near side), are tried in turn only until one
comes within a small factor of it and passes a dense clearance check.
"""

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, Sphere
from pydrake.math import BsplineBasis
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
from pydrake.planning import KinematicTrajectoryOptimization
from pydrake.solvers import SnoptSolver, Solve, SolverOptions
from pydrake.trajectories import BsplineTrajectory

from anno_drake.arm.kinematics import UnreachablePoseError, ik_nearest, pose_to_transform
from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER
from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import ScenarioJointTargets
from anno_drake.bell.scene import Lab5Geometry, MakeLab5Geometry
from anno_drake.bell.strike_bound import RestToRestTimes

# 32 cubic pieces: fine enough that a swing loses little to the spline's smoothness against
# the bang-bang optimum of its binding joint, and more pieces would gain less than they cost in
# planning; the approach loses a ramp of one piece at its start, where it must begin at rest
# (tests/test_bell_planner.py holds both to the default scene's figures).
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
# The dense clearance check samples at least this often (s), and more sparsely only where a
# bound on the arm's speed certifies the margin in between (see `_dense_clearance`).
CHECK_STEP = 0.005
# An ee via point is put this far beyond the obstacle's surface (m): room for the wrist.
VIA_STANDOFF = 0.06
# The solver's major iterations per solve: the time-optimal solves that succeed take far fewer,
# and a route the solver cannot make feasible then fails in seconds instead of minutes.
MAJOR_ITERATIONS_LIMIT = 200
# A path that slips under the margin between the constraint's samples is solved once more
# with this many times the samples, from where the first solve ended.
REFINE_FACTOR = 3
# Initial guesses last this many times the segment's bound.
GUESS_STRETCH = 1.1
# Routes are tried until one is within these factors of its bound (a swing, run 25 times in the
# default scene, is worth more tries than the approach, run once).
SWING_GOOD_ENOUGH = 1.01
APPROACH_GOOD_ENOUGH = 1.03
# A joint bounds a segment when its own rest-to-rest time is within this factor of the
# segment's bound (see `_swing_start_push`).
APPROACH_TIGHT = 0.9
SWING_TIGHT = 0.95
# The swing starts a joint that bounds the approach braking for it at this fraction of the limit.
START_PUSH = 0.99


class PlanningError(RuntimeError):
    """No collision-free motion within the limits was found; the message says which part.

    Attributes:
        tried: the routes tried and what each gave, as the message lists them ("" when the
            part failed before any was tried).
    """

    def __init__(self, message: str, tried: str = ""):
        super().__init__(message)
        self.tried = tried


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
        swing_lower_bound: the bang-bang rest-to-rest bound of the slowest joint under the
            velocity and acceleration limits (`strike_bound.RestToRestTime`).
        approach_lower_bound: the same for A -> B.
        route: which initial guess produced the swing.
        attempts: the swing's routes tried, (route, duration or None, obstacle clearance).
        approach_route, approach_attempts: the same for the approach.
        planning_cpu_time: process CPU seconds spent planning (wall time depends on the load).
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
    approach_route: str = ""
    approach_attempts: list = field(default_factory=list)
    planning_cpu_time: float = math.nan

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
    swing ending between steps is seen a fraction of a step early or late, a little short of
    its goal). The swing and the approach are stretched by one factor, the one that rounds the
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


def _via_guesses(scenario: Lab5Scenario, q_from, q_to) -> dict:
    """Joint-space via points for the initial guesses, from the scenario's geometry, in the
    order they are tried: the straight path first (the shortest), then around the obstacle."""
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


def _approach_guesses(scenario: Lab5Scenario, q_a, q_b) -> dict:
    """The approach's initial guesses: as the swing's, with a turn of the base first (A's pose
    turned to B's azimuth, then lowered) second, for an arm that starts high above the
    obstacle."""
    guesses = _via_guesses(scenario, q_a, q_b)
    turned = np.array(q_a, dtype=float)
    turned[0] = q_b[0]
    return {"straight": guesses.pop("straight"), "turn first": turned, **guesses}


def _swing_start_push(approach_times, swing_times, q_a, q_b, q_bell, acceleration_limit,
                      strict: bool = False):
    """The starting joint accelerations the swing owes the approach.

    The approach arrives at B at rest with the swing's starting acceleration (C2). A joint that
    travelled d from A arrives braking, its acceleration of the sign opposite to d; the other
    sign would mean overshooting B and coming back. The approach's bang-bang optimum arrives
    braking at the full limit, and anything less costs it a ramp of the spline's continuous
    acceleration. So a joint that bounds the approach (its rest-to-rest time within
    APPROACH_TIGHT of the approach's bound) starts the swing braking for it at START_PUSH of the
    limit, unless it also bounds the swing (within SWING_TIGHT of its bound) and carries on
    through B: there that would cost a swing every cycle.

    The other joints have time to spare in the approach for an overshoot, and are left free,
    unless `strict`: then every joint that moves in the approach starts the swing with the
    braking sign, except one that bounds the swing and carries on through B (for when the
    solver finds no approach that meets a freer swing).

    Returns:
        (signs, least): per joint the sign the swing's starting acceleration must have (0:
        free) and its least magnitude (rad/s^2).
    """
    d_approach, d_swing = np.asarray(q_b) - q_a, np.asarray(q_bell) - q_b
    free_in_swing = (np.abs(d_approach) > 1e-9) & (
        (d_approach * d_swing <= 0.0) | (swing_times < SWING_TIGHT * swing_times.max()))
    pushed = free_in_swing & (approach_times >= APPROACH_TIGHT * approach_times.max())
    signs = np.where(free_in_swing if strict else pushed, -np.sign(d_approach), 0.0)
    return signs, np.where(pushed, START_PUSH * acceleration_limit, 0.0)


def _second_derivative_weights(basis: BsplineBasis, at_end: bool) -> np.ndarray:
    """Weights w of the first (or last) three control points P with d2q/ds2 = sum w_i P_i at
    the spline's start (or end)."""
    count = basis.num_basis_functions()
    indices = range(count - 3, count) if at_end else range(3)
    s = basis.final_parameter_value() if at_end else basis.initial_parameter_value()
    weights = []
    for i in indices:
        points = [np.zeros((1, 1)) for _ in range(count)]
        points[i] = np.ones((1, 1))
        weights.append(BsplineTrajectory(basis, points).MakeDerivative(2).value(s)[0, 0])
    return np.array(weights)


def _solve_segment(
    geometry: Lab5Geometry,
    scenario: Lab5Scenario,
    q_from,
    q_to,
    guess,
    duration_guess: float,
    *,
    start_at_rest: bool = False,
    end_acceleration=None,
    start_push=None,
    num_samples: int = NUM_COLLISION_SAMPLES,
    num_control_points: int = NUM_CONTROL_POINTS,
):
    """One time-optimal KinematicTrajectoryOptimization solve, rest to rest in velocity.

    Args:
        guess: a joint-space via point (the initial guess is piecewise linear through it) or a
            BsplineTrajectory to start from.
        duration_guess: the initial guess's duration; the duration is searched within
            [0.5, 4] times it.
        start_at_rest: zero acceleration at the start too.
        end_acceleration: joint accelerations at the end (rad/s^2), or None for free.
        start_push: (signs, least): per joint the sign of the acceleration at the start (0:
            free) and its least magnitude (rad/s^2), or None.
        num_samples: path samples of the clearance constraint.
        num_control_points: the spline's control points.

    Returns:
        The BsplineTrajectory, or None when the solver does not succeed.
    """
    velocity_limit, acceleration_limit = scenario.limits.validated("limits")
    velocity_limit = LIMIT_SAFETY * velocity_limit
    acceleration_limit = LIMIT_SAFETY * acceleration_limit
    optimization = KinematicTrajectoryOptimization(NUM_JOINTS, num_control_points, 4)
    program = optimization.get_mutable_prog()
    optimization.AddDurationConstraint(0.5 * duration_guess, 4.0 * duration_guess)
    optimization.AddDurationCost(1.0)
    optimization.AddPositionBounds(POSITION_LOWER, POSITION_UPPER)
    optimization.AddVelocityBounds(-velocity_limit, velocity_limit)
    optimization.AddAccelerationBounds(-acceleration_limit, acceleration_limit)
    zeros = np.zeros(NUM_JOINTS)
    optimization.AddPathPositionConstraint(q_from, q_from, 0.0)
    optimization.AddPathPositionConstraint(q_to, q_to, 1.0)
    optimization.AddPathVelocityConstraint(zeros, zeros, 0.0)
    optimization.AddPathVelocityConstraint(zeros, zeros, 1.0)
    if start_at_rest:
        optimization.AddPathAccelerationConstraint(zeros, zeros, 0.0)
    # Path accelerations are in normalised time s = t / T, d2q/ds2 = T^2 qddot, with T a decision
    # variable: the ends' accelerations are small nonlinear constraints, so that the duration
    # stays free (with a fixed duration the least one would need a search).
    duration = optimization.duration()
    if start_push is not None and np.any(start_push[0]):
        pushed = np.flatnonzero(start_push[0])
        weights = _second_derivative_weights(optimization.basis(), at_end=False)
        sign, least = start_push[0][pushed], start_push[1][pushed]

        def push_shortfall(x):
            return least * x[-1] ** 2 - sign * (x[:-1].reshape(len(pushed), 3) @ weights)

        first = optimization.control_points()[pushed, :3]
        program.AddConstraint(push_shortfall, np.full(len(pushed), -np.inf),
                              np.zeros(len(pushed)), np.append(first.reshape(-1), duration))
    if end_acceleration is not None:
        weights = _second_derivative_weights(optimization.basis(), at_end=True)
        target = np.asarray(end_acceleration, dtype=float)

        def end_mismatch(x):
            return x[:-1].reshape(NUM_JOINTS, 3) @ weights - x[-1] ** 2 * target

        last = optimization.control_points()[:, -3:]
        program.AddConstraint(end_mismatch, zeros, zeros,
                              np.append(last.reshape(-1), duration))
    distance = MinimumDistanceLowerBoundConstraint(
        geometry.plant, scenario.clearance_margin + CLEARANCE_BUFFER, geometry.plant_context,
        None, INFLUENCE_OFFSET,
    )
    for s in np.linspace(0.0, 1.0, num_samples):
        optimization.AddPathPositionConstraint(distance, s)
    if isinstance(guess, BsplineTrajectory):
        optimization.SetInitialGuess(guess)
    else:
        knots = np.linspace(0.0, 1.0, num_control_points)
        points = np.array([np.interp(knots, [0.0, 0.5, 1.0], [a, b, c])
                           for a, b, c in zip(q_from, guess, q_to)])
        optimization.SetInitialGuess(BsplineTrajectory(
            BsplineBasis(4, num_control_points, initial_parameter_value=0.0,
                         final_parameter_value=duration_guess),
            [points[:, [i]] for i in range(num_control_points)],
        ))
    options = SolverOptions()
    options.SetOption(SnoptSolver.id(), "Major iterations limit", MAJOR_ITERATIONS_LIMIT)
    result = Solve(program, None, options)
    if not result.is_success():
        return None
    return optimization.ReconstructTrajectory(result)


def _shape_corners(shape) -> np.ndarray | None:
    """The corners of a box around a primitive, in its own frame; None for other shapes."""
    if isinstance(shape, Box):
        half = 0.5 * np.array([shape.width(), shape.depth(), shape.height()])
    elif isinstance(shape, Cylinder):
        half = np.array([shape.radius(), shape.radius(), 0.5 * shape.length()])
    elif isinstance(shape, Capsule):
        half = np.array([shape.radius(), shape.radius(), 0.5 * shape.length() + shape.radius()])
    elif isinstance(shape, Sphere):
        half = np.full(3, shape.radius())
    else:
        return None
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return signs * half


def _joint_reaches(geometry: Lab5Geometry) -> np.ndarray:
    """For each joint, a bound on the distance from its axis of any collision point it moves.

    A body's extent is the farthest of its collision geometry's box corners and of the origins
    of the joints it carries, from the origin of the joint that carries it (a revolute joint's
    origin lies on its axis, and the frames on either side share it). Any point moved by joint
    j is then within the sum of the extents of the bodies joint j moves. Infinite when a body
    has a shape this does not bound.
    """
    plant = geometry.plant
    inspector = geometry.diagram.GetSubsystemByName("scene_graph").model_inspector()
    joints = [plant.get_joint(index) for index in plant.GetJointIndices()
              if plant.get_joint(index).num_velocities() == 1]
    extents = {}
    for joint in joints:
        body = joint.child_body()
        origin = joint.frame_on_child().GetFixedPoseInBodyFrame().translation()
        points = [other.frame_on_parent().GetFixedPoseInBodyFrame().translation()
                  for other in joints if other.parent_body().index() == body.index()]
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            corners = _shape_corners(inspector.GetShape(geometry_id))
            if corners is None:
                return np.full(len(joints), np.inf)
            points.extend(inspector.GetPoseInFrame(geometry_id).multiply(corners.T).T)
        extents[body.index()] = max((np.linalg.norm(point - origin) for point in points),
                                    default=0.0)
    return np.array([sum(extents.get(index, 0.0)
                         for index in plant.GetBodiesKinematicallyAffectedBy([joint.index()]))
                     for joint in joints])


def _dense_clearance(geometry: Lab5Geometry, segment: Segment, margin: float,
                     reaches: np.ndarray) -> tuple[float, float]:
    """The least clearances (obstacle, table) along a segment, checked at least every
    CHECK_STEP and certified in between wherever the arm is farther than that from the margin.

    No collision point moves faster than sum_j |qdot_j| reach_j, and a distance changes no
    faster than the points move: from a sample at distance d the arm keeps the margin for
    (d - margin) / that speed, so the check only steps further than CHECK_STEP where it is
    sure of that.
    """
    peak_velocity, _ = segment.control_point_bounds()
    speed = float(np.dot(peak_velocity, reaches))
    obstacle, table, t = np.inf, np.inf, 0.0
    while True:
        distances = geometry.Clearances(segment.value(t))
        obstacle, table = min(obstacle, distances[0]), min(table, distances[1])
        if t >= segment.duration:
            return obstacle, table
        slack = min(distances) - margin
        step = max(CHECK_STEP, slack / speed) if speed > 0.0 else segment.duration
        t = min(t + step, segment.duration)


@dataclass
class _Candidate:
    """One route's outcome: its segment (None when the solver failed) and clearances."""

    route: str
    segment: Segment | None = None
    clearance: float = math.nan
    table_clearance: float = math.nan

    def Keeps(self, margin: float) -> bool:
        return self.segment is not None and min(self.clearance, self.table_clearance) >= margin

    def Describe(self) -> str:
        if self.segment is None:
            return f"{self.route} (no solution)"
        return (f"{self.route} ({self.segment.duration:.3f} s, obstacle {self.clearance:.4f} m, "
                f"table {self.table_clearance:.4f} m)")


def _plan_route(geometry, scenario, route, q_from, q_to, guess, duration_guess,
                **constraints) -> _Candidate:
    """Solves one route and checks it densely; a route that slips under the margin between
    the constraint's samples is solved once more from there with REFINE_FACTOR times the
    samples."""
    candidate = _Candidate(route)
    for samples in (NUM_COLLISION_SAMPLES, REFINE_FACTOR * NUM_COLLISION_SAMPLES):
        spline = _solve_segment(geometry, scenario, q_from, q_to, guess, duration_guess,
                                num_samples=samples, **constraints)
        if spline is None:
            return candidate
        candidate.segment = Segment(spline)
        candidate.clearance, candidate.table_clearance = _dense_clearance(
            geometry, candidate.segment, scenario.clearance_margin, _joint_reaches(geometry))
        if candidate.Keeps(scenario.clearance_margin):
            return candidate
        guess, duration_guess = spline, candidate.segment.duration
    return candidate


def _plan_fastest(geometry, scenario, what, guesses, q_from, q_to, bound, good_enough,
                  **constraints) -> tuple[_Candidate, list[_Candidate]]:
    """The fastest route that keeps the margin, the routes tried in turn until one is within
    `good_enough` times the bound (nothing can beat the bound, so the rest could gain little).

    Raises:
        PlanningError: when none keeps the margin, naming what was tried.
    """
    best, tried = None, []
    for route, q_via in guesses.items():
        candidate = _plan_route(geometry, scenario, route, q_from, q_to, q_via,
                                GUESS_STRETCH * bound, **constraints)
        tried.append(candidate)
        if candidate.Keeps(scenario.clearance_margin) and (
                best is None or candidate.segment.duration < best.segment.duration):
            best = candidate
        if best is not None and best.segment.duration <= good_enough * bound:
            break
    if best is None:
        described = ", ".join(c.Describe() for c in tried)
        raise PlanningError(
            f"no collision-free {what} keeps the clearance margin of "
            f"{scenario.clearance_margin} m within the motion limits (its bound "
            f"{bound:.3f} s); tried: {described}", described)
    return best, tried


def _check_ends(geometry: Lab5Geometry, scenario: Lab5Scenario, targets: dict) -> None:
    """Raises PlanningError, naming the part and the point, when the arm at B, the bell or A
    is itself closer than the margin to the obstacle or the table: no route could start or
    end there, and the solver would spend many iterations finding that out."""
    margin = scenario.clearance_margin
    for key, name, part in (("B", "B", "swing between B and the bell"),
                            ("bell", "the bell", "swing between B and the bell"),
                            ("A", "A", "approach from A to B")):
        obstacle, table = geometry.Clearances(targets[key])
        if min(obstacle, table) < margin:
            raise PlanningError(
                f"no collision-free {part}: at {name} the arm is {obstacle:.4g} m from the "
                f"obstacle and {table:.4g} m from the table, under the clearance margin of "
                f"{margin} m")


def PlanBellRinging(scenario: Lab5Scenario, geometry: Lab5Geometry | None = None) -> BellPlan:
    """Plans the swing B -> bell and the approach A -> B for a checked scenario.

    The swing first, then the approach, ending with the swing's starting acceleration. Each
    tries its initial guesses in turn and stops at the first route within SWING_GOOD_ENOUGH
    (APPROACH_GOOD_ENOUGH) times its bound that keeps the margin on a dense check. When no
    approach comes within its factor, the swing is planned again starting every joint braking
    for the approach, and the approach again after it; the faster pair wins.

    Args:
        scenario: a checked scenario (`LoadLab5Scenario`).
        geometry: its planning geometry, `MakeLab5Geometry(scenario)` when None.

    Raises:
        PlanningError: when no route keeps the margin within the limits; the one-line message
            names the part (swing or approach) and each route tried.
    """
    start, start_cpu = time.perf_counter(), time.process_time()
    geometry = geometry or MakeLab5Geometry(scenario)
    velocity_limit, acceleration_limit = scenario.limits.validated("limits")
    targets = ScenarioJointTargets(scenario)
    q_a, q_b, q_bell = targets["A"], targets["B"], targets["bell"]
    swing_times = RestToRestTimes(q_b, q_bell, velocity_limit, acceleration_limit)
    approach_times = RestToRestTimes(q_a, q_b, velocity_limit, acceleration_limit)
    swing_bound, approach_bound = float(swing_times.max()), float(approach_times.max())
    _check_ends(geometry, scenario, targets)

    unsolved = set()

    def plan(strict: bool):
        guesses = {route: q_via for route, q_via in _via_guesses(scenario, q_b, q_bell).items()
                   if route not in unsolved}
        swing = _plan_fastest(
            geometry, scenario, "swing between B and the bell", guesses, q_b, q_bell,
            swing_bound, SWING_GOOD_ENOUGH,
            start_push=_swing_start_push(approach_times, swing_times, q_a, q_b, q_bell,
                                         acceleration_limit, strict))
        unsolved.update(c.route for c in swing[1] if c.segment is None)
        approach = _plan_fastest(
            geometry, scenario, "approach from A to B", _approach_guesses(scenario, q_a, q_b),
            q_a, q_b, approach_bound, APPROACH_GOOD_ENOUGH,
            start_at_rest=True, end_acceleration=swing[0].segment.acceleration(0.0))
        return swing, approach

    # The freer swing first; when no approach meets it within APPROACH_GOOD_ENOUGH, the swing
    # again with every joint braking for the approach (see `_swing_start_push`), but for the
    # routes that found no solution even without that.
    try:
        planned, error = plan(strict=False), None
    except PlanningError as failure:
        if str(failure).startswith("no collision-free swing"):
            raise
        planned, error = None, failure
    if planned is None or planned[1][0].segment.duration > APPROACH_GOOD_ENOUGH * approach_bound:
        try:
            strict = plan(strict=True)
            if planned is None or strict[1][0].segment.duration < planned[1][0].segment.duration:
                planned = strict
        except PlanningError as failure:
            if planned is None:
                again = (f"after a swing braking every joint for it: {failure.tried}"
                         if str(failure).startswith("no collision-free approach")
                         else f"a swing braking every joint for it: {failure}")
                raise PlanningError(f"{error}; {again}", error.tried) from failure
    (swing, swing_tried), (approach, approach_tried) = planned

    peaks = [c.segment.control_point_bounds() for c in (approach, swing)]
    return BellPlan(
        targets=targets,
        approach=approach.segment,
        swing=swing.segment,
        planning_time=time.perf_counter() - start,
        min_clearance=min(swing.clearance, approach.clearance),
        min_table_clearance=min(swing.table_clearance, approach.table_clearance),
        velocity_ratio=float(max(np.max(v / velocity_limit) for v, _ in peaks)),
        acceleration_ratio=float(max(np.max(a / acceleration_limit) for _, a in peaks)),
        swing_lower_bound=swing_bound,
        approach_lower_bound=approach_bound,
        route=swing.route,
        attempts=[(c.route, c.segment and c.segment.duration, c.clearance)
                  for c in swing_tried],
        approach_route=approach.route,
        approach_attempts=[(c.route, c.segment and c.segment.duration, c.clearance)
                           for c in approach_tried],
        planning_cpu_time=time.process_time() - start_cpu,
    )
