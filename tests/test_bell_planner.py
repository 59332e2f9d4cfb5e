"""The Lab 5 planner against closed-form bounds, finite differences and SceneGraph's distances.

Every scene is planned for real (about a second each); nothing is simulated here (tests/test_lab5.py
runs the plans).
"""

import functools
import math

import numpy as np
import pytest
from lab5_scenes import OBSTACLE_BETWEEN

from anno_drake.bell import planner as bell_planner
from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.planner import (
    CHECK_STEP,
    PlanBellRinging,
    PlanningError,
    Segment,
    _joint_reaches,
    _plan_route,
    _via_guesses,
)
from anno_drake.bell.scenario import LoadLab5Scenario, ScenarioJointTargets
from anno_drake.bell.scene import MakeLab5Geometry

# The targets: a swing within 1 % of its bound where the obstacle is not in the way
# (none of these scenes' obstacles is), the first approach within 3 %.
SWING_TARGET = 1.01
APPROACH_TARGET = 1.03
# The independent clearance check's step: a fifth of the planner's own.
FINE_STEP = 1e-3

SCENES = {
    "default": "{}",
    # B and the bell moved, the obstacle on the straight line between them.
    "obstacle between": OBSTACLE_BETWEEN,
    # B and the bell moved, the obstacle moved aside, behind the arm.
    "obstacle behind": """
waypoint_b: [0.22, 0.18, 0.09]
bell:
  center: [0.30, -0.15, 0.07]
obstacle:
  center: [-0.25, 0.25, 0.11]
""",
    # B and the bell moved, the obstacle moved aside, beyond B.
    "obstacle beyond": """
waypoint_b: [0.30, 0.05, 0.10]
bell:
  center: [0.18, -0.25, 0.06]
obstacle:
  center: [0.35, 0.30, 0.11]
""",
    # The default scene with every joint's speed limited to 0.3 rad/s: joint 1's swing of
    # 1.2319 rad then cruises at the limit (0.3^2 / 0.3491 = 0.26 rad < 1.2319 rad).
    "velocity bound": """
limits:
  velocity: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
""",
}
# A scene whose obstacle is in the way of every fast swing: 0.30 m tall and 0.24 m wide beside
# the base, B and the bell on either side. The swing goes over the top, much slower than its
# bound, and starts off with joint 1 turning away from the bell: the approach must still arrive
# at B with the swing's starting acceleration and stay within 3 % of its own bound.
OBSTRUCTED = {
    "tall obstacle between": """
waypoint_b: [0.22, 0.22, 0.08]
bell:
  center: [0.22, -0.22, 0.08]
obstacle:
  center: [0.30, 0.0, 0.15]
  radius: 0.12
  height: 0.30
""",
}


def _closed_form_bound(q_from, q_to, velocity_limit, acceleration_limit) -> float:
    """The slowest joint's bang-bang time: a triangle, or a trapezoid once v_max is reached."""
    times = []
    for d, v, a in zip(np.abs(np.subtract(q_to, q_from)), velocity_limit, acceleration_limit):
        times.append(2.0 * math.sqrt(d / a) if d <= v * v / a else d / v + v / a)
    return max(times)


@functools.cache
def _Planned(name: str):
    """The scene `name` loaded and planned, once per test process: pytest sets a parametrized
    module fixture up again whenever another parameter's test runs in between, and the tall
    obstacle is the slowest scene to plan (about 13 s of CPU)."""
    scenario = LoadLab5Scenario(data={**SCENES, **OBSTRUCTED}[name])
    geometry = MakeLab5Geometry(scenario)
    return name, scenario, geometry, PlanBellRinging(scenario, geometry)


@pytest.fixture(scope="module", params=[*SCENES, *OBSTRUCTED])
def planned(request):
    return _Planned(request.param)


def test_bounds_are_the_closed_form_bang_bang_times(planned):
    name, scenario, _, plan = planned
    v_max, a_max = scenario.limits.validated()
    q = plan.targets
    assert plan.swing_lower_bound == pytest.approx(
        _closed_form_bound(q["B"], q["bell"], v_max, a_max), rel=1e-12)
    assert plan.approach_lower_bound == pytest.approx(
        _closed_form_bound(q["A"], q["B"], v_max, a_max), rel=1e-12)
    if name == "default":
        # docs/lab5-bell.md: 2 sqrt(1.2319 / 0.3491) and 2 sqrt(1.2835 / 0.2618).
        assert plan.swing_lower_bound == pytest.approx(3.757, abs=1e-3)
        assert plan.approach_lower_bound == pytest.approx(4.428, abs=1e-3)
    if name == "velocity bound":
        # Joint 1 cruises: 1.2319 / 0.3 + 0.3 / 0.3491 s, far above its triangle 3.757 s.
        assert plan.swing_lower_bound == pytest.approx(1.2319 / 0.3 + 0.3 / 0.3491, abs=1e-3)


def test_swing_and_approach_are_close_to_their_bounds(planned):
    name, _, _, plan = planned
    # Nothing beats a bound; the spline's smoothness costs a little above it.
    assert plan.swing_lower_bound <= plan.swing.duration
    if name in SCENES:
        assert plan.swing.duration <= SWING_TARGET * plan.swing_lower_bound
    assert (plan.approach_lower_bound <= plan.approach.duration
            <= APPROACH_TARGET * plan.approach_lower_bound)
    if name == "default":
        # What NUM_CONTROL_POINTS is chosen for: the spline's smoothness costs the default swing
        # about a millisecond against the bang-bang optimum, and the approach, which must start
        # at rest, a ramp of one piece (about 2 % of its bound).
        assert plan.swing.duration - plan.swing_lower_bound < 2e-3
        assert plan.approach.duration < 1.025 * plan.approach_lower_bound


def test_plan_starts_at_rest_and_meets_the_swing_c2_at_b(planned):
    _, _, _, plan = planned
    q, approach, swing = plan.targets, plan.approach, plan.swing
    np.testing.assert_allclose(approach.value(0.0), q["A"], atol=1e-9)
    np.testing.assert_allclose(approach.value(approach.duration), q["B"], atol=1e-9)
    np.testing.assert_allclose(swing.value(0.0), q["B"], atol=1e-9)
    np.testing.assert_allclose(swing.value(swing.duration), q["bell"], atol=1e-9)
    # At rest at A with zero acceleration (AlignPlanToSteps may then wait there).
    np.testing.assert_allclose(approach.velocity(0.0), 0.0, atol=1e-9)
    np.testing.assert_allclose(approach.acceleration(0.0), 0.0, atol=1e-9)
    for t in (approach.duration, 0.0):
        np.testing.assert_allclose((approach if t else swing).velocity(t), 0.0, atol=1e-9)
    # The swing starts with the acceleration the approach ends with (continuous at B).
    np.testing.assert_allclose(approach.acceleration(approach.duration),
                               swing.acceleration(0.0), atol=1e-6)


def _finite_difference_peaks(segment: Segment, step: float = 1e-3):
    """Peak |qdot| and |qddot| per joint from differences of positions alone.

    A difference quotient is a mean of the derivative over its interval, so it can never
    exceed the derivative's own peak: a limit the spline breaks anywhere shows up here too.
    """
    times = np.linspace(0.0, segment.duration, int(segment.duration / step) + 1)
    h = times[1] - times[0]
    q = np.array([segment.value(t) for t in times])
    velocity = np.abs(np.diff(q, axis=0)).max(axis=0) / h
    acceleration = np.abs(q[2:] - 2.0 * q[1:-1] + q[:-2]).max(axis=0) / h**2
    return velocity, acceleration


def test_plan_stays_within_the_limits_by_finite_differences(planned):
    name, scenario, _, plan = planned
    v_max, a_max = scenario.limits.validated()
    assert plan.velocity_ratio <= 1.0 and plan.acceleration_ratio <= 1.0
    ratios = []
    for segment in (plan.approach, plan.swing):
        velocity, acceleration = _finite_difference_peaks(segment)
        assert np.all(velocity <= v_max * (1.0 + 1e-9)), name
        assert np.all(acceleration <= a_max * (1.0 + 1e-6)), name
        ratios.append((np.max(velocity / v_max), np.max(acceleration / a_max)))
    # Time-optimal: the binding limit is reached (the acceleration limit in every scene, as
    # joint 1 must start and stop; the velocity limit where it cruises).
    assert max(a for _, a in ratios) >= 0.99
    if name == "velocity bound":
        assert ratios[1][0] >= 0.99 and plan.velocity_ratio >= 0.99
    assert plan.velocity_ratio == pytest.approx(max(v for v, _ in ratios), abs=0.02)


def _fine_clearance(geometry, segment: Segment) -> tuple[float, float]:
    times = np.linspace(0.0, segment.duration, int(segment.duration / FINE_STEP) + 1)
    distances = np.array([geometry.Clearances(segment.value(t)) for t in times])
    return float(distances[:, 0].min()), float(distances[:, 1].min())


def test_plan_keeps_the_margin_on_a_finer_check(planned):
    _, scenario, geometry, plan = planned
    assert FINE_STEP < CHECK_STEP
    least = [_fine_clearance(geometry, segment) for segment in (plan.approach, plan.swing)]
    obstacle, table = min(c for c, _ in least), min(t for _, t in least)
    assert obstacle >= scenario.clearance_margin
    assert table >= scenario.clearance_margin
    # The planner's own figures are from a coarser grid: no lower than the finer one's by
    # more than the distance's change over a step (well under a millimetre).
    assert plan.min_clearance == pytest.approx(obstacle, abs=5e-4)
    assert plan.min_table_clearance == pytest.approx(table, abs=5e-4)


def test_every_route_the_planner_accepts_keeps_the_margin():
    # Each of the default scene's initial guesses solved as the planner solves it (the planner
    # itself stops at the first within 1 % of the bound): what its own check accepts must pass
    # the finer one.
    scenario = Lab5Scenario()
    geometry = MakeLab5Geometry(scenario)
    q = ScenarioJointTargets(scenario)
    accepted = []
    for route, q_via in _via_guesses(scenario, q["B"], q["bell"]).items():
        candidate = _plan_route(geometry, scenario, route, q["B"], q["bell"], q_via, 4.1)
        if candidate.Keeps(scenario.clearance_margin):
            accepted.append(route)
            assert min(_fine_clearance(geometry, candidate.segment)) >= \
                scenario.clearance_margin, route
    assert len(accepted) >= 3, accepted


def test_an_end_under_the_margin_is_a_one_line_error_naming_it():
    # Scenes the loader refuses, handed to the planner directly: it names the part and the
    # point at once instead of letting the solver find out.
    scenario = Lab5Scenario(clearance_margin=0.09)
    geometry = MakeLab5Geometry(scenario)
    obstacle, table = geometry.Clearances(ScenarioJointTargets(scenario)["B"])
    # The arm keeps 0.05 m from the obstacle and 0.08 m from the table at B: a margin of
    # 0.09 m cannot hold there.
    assert obstacle < 0.09 and table < 0.09
    with pytest.raises(PlanningError) as error:
        PlanBellRinging(scenario, geometry)
    assert str(error.value) == (
        f"no collision-free swing between B and the bell: at B the arm is {obstacle:.4g} m from "
        f"the obstacle and {table:.4g} m from the table, under the clearance margin of 0.09 m")
    with pytest.raises(PlanningError) as error:
        # A with the tool on the table, inside the obstacle.
        PlanBellRinging(Lab5Scenario(start_pose=[0.30, 0.0, 0.0, 1.57, 0.0, 0.0]))
    message = str(error.value)
    assert "\n" not in message
    assert message.startswith("no collision-free approach from A to B: at A the arm is -0.08")
    assert message.endswith("under the clearance margin of 0.01 m")


def test_no_route_found_is_a_one_line_error_naming_each_route_tried(monkeypatch):
    # The solver stopped after one major iteration finds nothing on any route: the message
    # names the part, the margin, the bound and every route.
    monkeypatch.setattr(bell_planner, "MAJOR_ITERATIONS_LIMIT", 1)
    with pytest.raises(PlanningError) as error:
        PlanBellRinging(Lab5Scenario())
    assert str(error.value) == (
        "no collision-free swing between B and the bell keeps the clearance margin of 0.01 m "
        "within the motion limits (its bound 3.757 s); tried: straight (no solution), far side "
        "(no solution), over the top (no solution), near side (no solution)")


def test_no_approach_found_is_a_one_line_error_naming_both_passes(monkeypatch):
    # Every approach solve made to fail (the swing solves as usual): the planner tries the
    # approach after the freer swing and again after one braking every joint for it, and says
    # so in one line.
    solve = bell_planner._solve_segment

    def no_approach(*args, **kwargs):
        return None if kwargs.get("start_at_rest") else solve(*args, **kwargs)

    monkeypatch.setattr(bell_planner, "_solve_segment", no_approach)
    with pytest.raises(PlanningError) as error:
        PlanBellRinging(Lab5Scenario())
    routes = ("straight (no solution), turn first (no solution), far side (no solution), "
              "over the top (no solution), near side (no solution)")
    assert str(error.value) == (
        "no collision-free approach from A to B keeps the clearance margin of 0.01 m within the "
        f"motion limits (its bound 4.428 s); tried: {routes}; after a swing braking every joint "
        f"for it: {routes}")


def test_joint_reaches_bound_the_speed_of_every_collision_point():
    # The certified steps of the planner's clearance check rest on this bound: every corner of
    # every box the arm collides with, moved by finite differences of random joint motions,
    # is no faster than sum_j |qdot_j| reach_j.
    geometry = MakeLab5Geometry(Lab5Scenario())
    reaches = _joint_reaches(geometry)
    plant, context = geometry.plant, geometry.plant_context
    inspector = geometry.diagram.GetSubsystemByName("scene_graph").model_inspector()
    arm_bodies = {plant.get_joint(index).child_body() for index in plant.GetJointIndices()
                  if plant.get_joint(index).num_velocities() == 1}
    corners = []
    for body in arm_bodies:
        for geometry_id in plant.GetCollisionGeometriesForBody(body):
            shape = inspector.GetShape(geometry_id)
            half = (0.5 * np.array([shape.width(), shape.depth(), shape.height()])
                    if hasattr(shape, "width")
                    else np.array([shape.radius(), shape.radius(), 0.5 * shape.length()]))
            box = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * half
            corners.append((body, inspector.GetPoseInFrame(geometry_id).multiply(box.T)))

    def world_points(q):
        plant.SetPositions(context, q)
        return np.hstack([plant.EvalBodyPoseInWorld(context, body).multiply(points)
                          for body, points in corners])

    rng = np.random.default_rng(12)
    epsilon, ratios = 1e-7, []
    for _ in range(200):
        q = rng.uniform(-2.0, 2.0, 6)
        qdot = rng.uniform(-1.0, 1.0, 6)
        speeds = np.linalg.norm(world_points(q + epsilon * qdot) - world_points(q), axis=0)
        ratios.append(speeds.max() / epsilon / np.dot(np.abs(qdot), reaches))
    assert max(ratios) <= 1.0
    # A bound, not a wild one: the fastest corner reaches a fair share of it.
    assert max(ratios) >= 0.3


def test_a_route_that_slips_under_the_margin_is_solved_again_with_more_samples(monkeypatch):
    # With the clearance constraint on only 6 samples, the far-side swing of the default scene
    # dips under the margin between them (the dense check finds it); the planner solves it once
    # more with 18 samples from there, and that one keeps the margin on the finer check too.
    scenario = Lab5Scenario()
    geometry = MakeLab5Geometry(scenario)
    q = ScenarioJointTargets(scenario)
    samples = []
    solve = bell_planner._solve_segment

    def counted(*args, **kwargs):
        samples.append(kwargs["num_samples"])
        return solve(*args, **kwargs)

    monkeypatch.setattr(bell_planner, "NUM_COLLISION_SAMPLES", 6)
    monkeypatch.setattr(bell_planner, "_solve_segment", counted)
    q_via = _via_guesses(scenario, q["B"], q["bell"])["far side"]
    candidate = _plan_route(geometry, scenario, "far side", q["B"], q["bell"], q_via, 4.1)
    assert samples == [6, 6 * bell_planner.REFINE_FACTOR]
    assert candidate.Keeps(scenario.clearance_margin)
    assert min(_fine_clearance(geometry, candidate.segment)) >= scenario.clearance_margin
