"""The bound on how far the arm's collision geometry moves with its joints (`MotionBound`), and
the monitor and safety stop that skip what it proves cannot matter: their records and answers
are those of measuring everything, to the bit."""

import math

import numpy as np
import pytest
from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet, ProximityProperties
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
)
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.monitor import DISTANCE_SLACK, MotionBound
from anno_drake.bell.scene import MakeLab5Geometry


@pytest.fixture(scope="module")
def copy():
    geometry = MakeLab5Geometry(Lab5Scenario())
    query_port = geometry.plant.get_geometry_query_input_port()
    inspector = query_port.Eval(geometry.plant_context).inspector()
    return geometry, query_port, inspector, MotionBound(geometry.plant, inspector)


def _random_poses(count: int, seed: int) -> np.ndarray:
    # Within the arm's reach of its limits (the bound holds at any pose).
    return np.random.default_rng(seed).uniform(-2.5, 2.5, size=(count, 6))


def test_reaches_bound_every_corner_and_are_nearly_reached(copy):
    # Independently of how the reaches are computed: every corner of every moving collision
    # box, posed by the plant, is within its joint's reach of the joint's axis, and some pose
    # comes close to each reach (a bound 100 times too loose would not).
    geometry, _, inspector, bound = copy
    plant, context = geometry.plant, geometry.plant_context
    joints = [plant.get_joint(index) for index in plant.GetJointIndices()
              if isinstance(plant.get_joint(index), RevoluteJoint)]
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    farthest = np.zeros(len(joints))
    for q in _random_poses(150, seed=1):
        plant.SetPositions(context, q)
        for j, joint in enumerate(joints):
            X_WJ = plant.EvalBodyPoseInWorld(context, joint.child_body()).multiply(
                joint.frame_on_child().GetFixedPoseInBodyFrame())
            origin, axis = X_WJ.translation(), X_WJ.rotation().matrix() @ joint.revolute_axis()
            for body in plant.GetBodiesKinematicallyAffectedBy([joint.index()]):
                X_WB = plant.EvalBodyPoseInWorld(context, plant.get_body(body))
                for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(body)):
                    obb = inspector.GetObbInGeometryFrame(geometry_id)
                    X_WG = X_WB.multiply(inspector.GetPoseInFrame(geometry_id))
                    corners = X_WG.multiply(obb.pose().multiply(
                        (signs * obb.half_width()).T)).T - origin
                    along = np.outer(corners @ axis, axis)
                    from_axis = np.linalg.norm(corners - along, axis=1)
                    farthest[j] = max(farthest[j], from_axis.max())
    reaches = np.array(bound.reaches)
    assert np.all(farthest <= reaches + 1e-12)
    assert np.all(farthest >= 0.6 * reaches)


def test_distances_change_no_more_than_the_bound(copy):
    # SceneGraph's signed distances between two poses differ by at most the bound, but for the
    # iterative box-cylinder distances' own error (some 5e-5 m), a tenth of the slack kept;
    # for the pairs within the ranges the monitor and the safety stop certify from (0.08 and
    # 0.04 m). (Further away the solver can slip: at one of these poses it puts link1 3.6 cm
    # further from the bottle, 0.173 m for 0.137, than at poses 1e-3 rad around it.)
    geometry, query_port, _, bound = copy
    plant, context = geometry.plant, geometry.plant_context

    def distances(q):
        plant.SetPositions(context, q)
        return {(pair.id_A, pair.id_B): pair.distance for pair in
                query_port.Eval(context).ComputeSignedDistancePairwiseClosestPoints(10.0)}

    rng = np.random.default_rng(2)
    worst_excess, worst_ratio = -math.inf, 0.0
    for q0 in _random_poses(300, seed=3):
        before = distances(q0)
        for scale in (1e-9, 1e-5, 1e-3, 3e-2):
            q1 = q0 + rng.normal(0.0, scale, 6)
            moved = bound.Moved(q1.tolist(), q0.tolist())
            after = distances(q1)
            changes = [abs(after[pair] - before[pair]) for pair in before
                       if pair in after and min(before[pair], after[pair]) < 0.1]
            if changes:
                worst_excess = max(worst_excess, max(changes) - moved)
                if scale == 3e-2:
                    worst_ratio = max(worst_ratio, max(changes) / moved)
    assert worst_excess < DISTANCE_SLACK / 10
    assert worst_ratio > 0.2  # and the bound is not far above what the distances do


def _Plant(joint_type: str, weld_to_moving: bool = False, filtered: bool = True):
    """A chain of three boxes 0.3 m long along x, each from its joint to the next one's, by
    joints of one type (about or along z and x); optionally a fourth box welded to the last
    one; the first and last boxes' pair filtered or not."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    inertia = SpatialInertia.SolidBoxWithMass(1.0, 0.1, 0.1, 0.1)
    parent, bodies = plant.world_frame(), []
    for i in range(3):
        body = plant.AddRigidBody(f"box{i}", inertia)
        if joint_type == "revolute":
            plant.AddJoint(RevoluteJoint(f"joint{i}", parent, body.body_frame(), [0.0, 0.0, 1.0]))
        else:
            plant.AddJoint(PrismaticJoint(f"joint{i}", parent, body.body_frame(), [1.0, 0, 0]))
        plant.RegisterCollisionGeometry(body, RigidTransform([0.15, 0.0, 0.0]),
                                        Box(0.3, 0.1, 0.1), f"box{i}", ProximityProperties())
        parent = plant.AddFrame(FixedOffsetFrame(f"end{i}", body.body_frame(),
                                                 RigidTransform([0.3, 0.0, 0.0])))
        bodies.append(body)
    if weld_to_moving:
        tool = plant.AddRigidBody("tool", inertia)
        plant.WeldFrames(parent, tool.body_frame())
        plant.RegisterCollisionGeometry(tool, RigidTransform(), Box(0.05, 0.05, 0.05), "tool",
                                        ProximityProperties())
    plant.Finalize()
    if filtered:
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(
            GeometrySet([geometry for body in bodies
                         for geometry in plant.GetCollisionGeometriesForBody(body)])))
    diagram = builder.Build()
    context = plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    return plant, plant.get_geometry_query_input_port().Eval(context).inspector()


def test_the_bound_doubles_when_two_moving_geometries_are_measured_and_gives_up_elsewhere():
    filtered = MotionBound(*_Plant("revolute"))
    # About joint 0: the next two joints 0.3 and 0.6 m out, then the last box's far corner
    # from its joint (0.3, 0.05, 0.05); the true farthest point, the chain stretched, is
    # hypot(0.9, 0.05) = 0.9014. The last joint carries only its own box: from its axis.
    far_corner = math.sqrt(0.3**2 + 2 * 0.05**2)
    assert filtered.covers
    assert filtered.reaches == pytest.approx(
        (0.6 + far_corner, 0.3 + far_corner, math.hypot(0.3, 0.05)), abs=1e-12)
    measured_against_each_other = MotionBound(*_Plant("revolute", filtered=False))
    assert measured_against_each_other.reaches == tuple(2 * r for r in filtered.reaches)
    for plant_and_inspector in (_Plant("prismatic"), _Plant("revolute", weld_to_moving=True)):
        bound = MotionBound(*plant_and_inspector)
        assert not bound.covers and bound.Moved([0.0] * 3, [0.0] * 3) == math.inf


def test_the_logged_monitor_records_what_measuring_every_sample_records():
    # 12 s of Lab 5 instead of 100: the approach and the first swing, past the bottle and
    # back; the monitor's log, measured after the run with its skips, against every 10 ms
    # sample of the logged joints measured on a fresh copy of the scene.
    from anno_drake.arm.station import SetArmPositions
    from anno_drake.bell import monitor as monitor_module
    from anno_drake.bell.planner import PlanBellRinging
    from anno_drake.labs.lab5_bell import MakeLab5Diagram, MonitorRange

    scenario = Lab5Scenario()
    geometry = MakeLab5Geometry(scenario)
    lab = MakeLab5Diagram(scenario, PlanBellRinging(scenario, geometry), duration=12.0,
                          geometry=geometry)
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context),
                    lab.plan.targets["A"])
    Simulator(lab.diagram, context).AdvanceTo(12.0)
    measured = []
    original = monitor_module._Meter.Measure

    def counted(self, *arguments):
        measured.append(arguments[2])
        return original(self, *arguments)

    monitor_module._Meter.Measure = counted
    try:
        status = lab.monitor.Status(lab.monitor.GetMyContextFromRoot(context))
    finally:
        monitor_module._Meter.Measure = original

    log = lab.state_logger.FindLog(context)
    times, q = log.sample_times(), log.data()[:6].T
    every = np.flatnonzero(np.isclose(np.round(times / 0.01) * 0.01, times, atol=1e-12, rtol=0))
    fresh = MakeLab5Geometry(scenario)
    port, cut = fresh.plant.get_geometry_query_input_port(), MonitorRange(scenario)
    obstacle = table = cut
    for index in every:
        fresh.plant.SetPositions(fresh.plant_context, q[index])
        for pair in port.Eval(fresh.plant_context).ComputeSignedDistancePairwiseClosestPoints(
                cut):
            if fresh.obstacle_id in (pair.id_A, pair.id_B):
                obstacle = min(obstacle, pair.distance)
            else:
                table = min(table, pair.distance)
    assert status.samples == len(every) == 1201
    assert (status.min_clearance, status.min_table_clearance) == (obstacle, table)
    assert 0.0 < status.min_clearance < scenario.clearance_margin + 0.01  # it passed close
    assert status.penetrations == () and status.collided_pairs == ()
    # And it skipped most samples: only where the arm is near the bottle or moves far.
    assert len(measured) < 0.5 * status.samples


def _CheckAlongThePath(supervisor, context, poses, v, forget: bool):
    """Runs the supervisor's own periodic update (the memo's check inline) at each pose, the
    arm at its commanded speed (no joint fault), 20 ms apart; returns (the stop's time and
    event, the number of measurements)."""
    measure, measurements = supervisor._MeasureClearance, []

    def counted(check_context, predicted, moved):
        measurements.append(predicted)
        return measure(check_context, predicted, moved)

    supervisor._MeasureClearance = counted
    state_port, desired_port = (supervisor.GetInputPort("arm_state"),
                                supervisor.GetInputPort("desired_state"))
    for index, q in enumerate(poses):
        if forget:
            supervisor._measured = None
        context.SetTime(0.02 * index)
        state_port.FixValue(context, np.concatenate([q, v]))
        desired_port.FixValue(context, np.concatenate([q, v]))
        supervisor._Update(context, context.get_mutable_state())
        status = supervisor.Status(context)
        if status.stopped:
            return (status.stop_time, status.events), len(measurements)
    return None, len(measurements)


def test_the_safety_stops_update_with_its_memo_stops_where_one_without_does():
    # The same path into the bottle, through the supervisor's `_Update` (the memo's check
    # written inline there): the stop at the same check with the same words, fewer queries.
    from anno_drake.bell.safety import SafetyConfig, SafetySupervisor
    from anno_drake.bell.scenario import ScenarioJointTargets

    scenario = Lab5Scenario()
    geometry = MakeLab5Geometry(scenario)
    targets = ScenarioJointTargets(scenario)
    direction = 0.5 * (targets["bell"] - targets["B"])
    poses = [targets["B"] + fraction * direction for fraction in np.linspace(0.0, 1.0, 300)]
    results = []
    for forget in (False, True):
        supervisor = SafetySupervisor(SafetyConfig(), 0, 1, geometry, scenario.clearance_margin)
        results.append(_CheckAlongThePath(supervisor, supervisor.CreateDefaultContext(), poses,
                                          0.3 * direction, forget))
    (remembered, remembered_count), (forgotten, forgotten_count) = results
    assert remembered is not None and remembered == forgotten
    assert remembered[1][0].kind == "safety_stop"
    stop_index = round(remembered[0] / 0.02)
    assert forgotten_count == stop_index + 1  # every check measured, up to the stop
    assert remembered_count < 0.9 * forgotten_count


def test_a_supervisor_whose_bound_does_not_cover_the_plant_measures_every_check():
    # Reaches of inf (MotionBound's answer for a plant it does not cover): nothing is
    # certified, not even the same pose again (inf * 0 is nan, which certifies nothing either).
    from anno_drake.bell.safety import SafetyConfig, SafetySupervisor
    from anno_drake.bell.scenario import ScenarioJointTargets

    scenario = Lab5Scenario()
    geometry = MakeLab5Geometry(scenario)
    supervisor = SafetySupervisor(SafetyConfig(), 0, 1, geometry, scenario.clearance_margin)
    supervisor._reaches = (math.inf,) * 6
    q_b = ScenarioJointTargets(scenario)["B"]
    poses = [q_b] * 5 + [q_b + 1e-3] * 5
    stop, count = _CheckAlongThePath(supervisor, supervisor.CreateDefaultContext(), poses,
                                     np.zeros(6), forget=False)
    assert stop is None and count == len(poses)


@pytest.mark.parametrize("jump, measured_again", [(0.02, False), (0.2, True)])
def test_a_measurement_out_of_line_with_the_one_before_certifies_nothing(copy, jump,
                                                                         measured_again):
    # The measured distances stand in for SceneGraph's: 8 cm at q0; at q1, 4 cm of motion
    # further, 8 cm + `jump`. A jump the motion allows certifies q1 (the same pose again is
    # not measured); one it does not (SceneGraph slipping) certifies nothing.
    from anno_drake.bell.monitor import _Meter, _MonitorRecord

    geometry, _, _, bound = copy
    meter = _Meter(geometry.obstacle_id, 0.05, geometry)
    values, calls = [(0.08, 0.08), (0.08 + jump, 0.08)], []

    def measure(record, query, now, query_range):
        obstacle, table = values[len(calls)] if len(calls) < len(values) else values[-1]
        calls.append(now)
        record.min_clearance = min(record.min_clearance, obstacle, 0.05)
        record.min_table_clearance = min(record.min_table_clearance, table, 0.05)
        return obstacle, table

    meter.Measure = measure
    record = _MonitorRecord()
    q0 = [0.0, -1.0, 0.5, 0.0, 1.0, 0.0]
    q1 = [0.04 / bound.reaches[0], *q0[1:]]
    assert bound.Moved(q1, q0) == pytest.approx(0.04)
    for now, q in ((0.0, q0), (0.01, q0), (0.02, q1), (0.03, q1)):
        meter.SampleCopy(record, now, q)
    assert record.samples == 4
    assert calls == ([0.0, 0.02, 0.03] if measured_again else [0.0, 0.02])
