"""The Lab 5 obstacle watch (`CollisionMonitor`, and `LoggedCollisionMonitor`, which Lab 5 runs)
and what it reports, and the bound on how far the arm's collision geometry moves with its joints
that lets it, and the safety stop, skip what cannot matter (`MotionBound`)."""

import math
import operator
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryId, QueryObject, Role
from pydrake.multibody.tree import RevoluteJoint
from pydrake.systems.framework import (
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    TriggerType,
    ValueProducer,
)
from pydrake.systems.primitives import VectorLogSink

from anno_drake.arm.station import ARM_MODEL_NAME

# Distances change smoothly, and near their least value only to second order in time: a
# sample every 10 ms finds Lab 5's least clearance almost as well as a dense one does
# (tests/test_bell_ringer.py).
DEFAULT_MONITOR_PERIOD = 0.01
# Distances beyond this (m) are not computed (culling).
DEFAULT_MONITOR_RANGE = 0.05
# The arm's links as `CollidedPair` names them.
_ARM_LINK_LABELS = frozenset({"base"} | {f"link{i}" for i in range(1, 7)})
# On a query-only copy the monitor asks SceneGraph for distances this much (m) beyond its range
# (the safety stop beyond its margin), so that one query also shows how far the arm may move
# before a pair could matter (further would certify a few more samples, but each pair found
# costs Python a few microseconds).
CERTIFYING_RANGE = 0.03
# SceneGraph's distance between a box and a cylinder comes from an iterative solver and is
# exact only to some 5e-5 m (tests/test_monitor_bound.py); a sample is skipped only with this
# much (m) to spare beyond the bound.
DISTANCE_SLACK = 1e-3


@dataclass(frozen=True)
class CollisionMonitorConfig:
    """The collision monitor's settings.

    Attributes:
        max_distance: distances beyond it are not computed (culling), and the least distances
            are reported as at most this (m), positive.
        period: the sampling period (s), positive.
    """

    max_distance: float = DEFAULT_MONITOR_RANGE
    period: float = DEFAULT_MONITOR_PERIOD

    def __post_init__(self):
        for name in ("max_distance", "period"):
            value = getattr(self, name)
            is_number = (isinstance(value, (int, float, np.floating, np.integer))
                         and not isinstance(value, bool))
            if not (is_number and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class CollidedPair:
    """A pair of geometries the monitor found in penetration.

    Attributes:
        names: the two geometries, as (arm link or scene part, the other), e.g.
            ("link6", "table").
        first_time: the first sample in penetration (s).
        max_depth: the deepest penetration sampled (m, positive).
        samples: how many samples found it in penetration.
    """

    names: tuple
    first_time: float
    max_depth: float
    samples: int


@dataclass(frozen=True)
class MonitorStatus:
    """What the collision monitor has seen (a snapshot of its record).

    Attributes:
        min_clearance: least signed distance arm-obstacle (m).
        min_table_clearance: least signed distance of links 2 to 6 to the table (m).
        penetrations: (time, geometry names, depth) of every sample with a negative distance.
        samples: number of samples taken.
        least_clearance: least signed distance over every monitored pair (m; negative in
            penetration).
        collided_pairs: a `CollidedPair` for each pair found in penetration, in the order
            first found.

    Distances are computed up to the monitor's range: a figure equal to it means no pair came
    closer, and the true least distance is at least that.
    """

    min_clearance: float = math.inf
    min_table_clearance: float = math.inf
    penetrations: tuple = ()
    samples: int = 0
    least_clearance: float = math.inf
    collided_pairs: tuple = ()


@dataclass
class _MonitorRecord:
    """The monitor's running record, kept in its context (see `CollisionMonitor`)."""

    min_clearance: float = math.inf
    min_table_clearance: float = math.inf
    penetrations: list = field(default_factory=list)
    samples: int = 0
    # Per pair of labels: [first time, deepest penetration, samples].
    collided: dict = field(default_factory=dict)
    # On a copy: the pose last measured, its least distances to the obstacle and to the table
    # (up to the certifying range), and how far (m, `MotionBound.Moved`) the arm may move from
    # it before a distance could come down to the least recorded, or to contact.
    measured_q: list | None = None
    measured: tuple = (0.0, 0.0)
    certified: float = -math.inf


def GeometryLabel(inspector, geometry_id: GeometryId) -> str:
    """A readable name for a collision geometry: the arm's link it is on ("link6"), else the
    scene part ("table", "obstacle").

    Args:
        inspector: SceneGraph's inspector.
        geometry_id: the geometry.
    """
    model, _, local = inspector.GetName(geometry_id).rpartition("::")
    if model == ARM_MODEL_NAME:
        return inspector.GetName(inspector.GetFrameId(geometry_id)).rpartition("::")[2]
    return model or local


def ArmFirst(label_a: str, label_b: str) -> tuple[str, str]:
    """Two geometries' labels with the arm's link first, e.g. ("link6", "table")."""
    if label_a not in _ARM_LINK_LABELS and label_b in _ARM_LINK_LABELS:
        return label_b, label_a
    return label_a, label_b


def _ObbCorners(inspector, geometry_id: GeometryId, X_BG) -> list | None:
    """The corners of a geometry's bounding box in its body's frame, or None without one."""
    obb = inspector.GetObbInGeometryFrame(geometry_id)
    if obb is None:
        return None
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    corners = (signs * obb.half_width()) @ obb.pose().rotation().matrix().T
    return list(X_BG.multiply((corners + obb.pose().translation()).T).T)


def _RevoluteReaches(plant, inspector, revolute: dict) -> list | None:
    """Per position of the plant, how far from its joint's axis anything it moves can be (m);
    None where a shape has no bounding box. `revolute`: each revolute joint by its child body.
    """
    corners, carried = {}, {}
    for body_index in revolute:
        corners[body_index] = []
        for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
            box = _ObbCorners(inspector, geometry_id, inspector.GetPoseInFrame(geometry_id))
            if box is None:
                return None
            corners[body_index].extend(box)
        carried[body_index] = [child for child in revolute.values()
                               if child.parent_body().index() == body_index]

    def Where(child) -> np.ndarray:
        # A joint's origin in its parent's frame (on its axis).
        return child.frame_on_parent().GetFixedPoseInBodyFrame().translation()

    farthest = {}

    def Farthest(joint) -> float:
        # How far from the joint's origin anything the joint moves can be.
        body = joint.child_body().index()
        if body not in farthest:
            origin = joint.frame_on_child().GetFixedPoseInBodyFrame().translation()
            farthest[body] = max(
                [float(np.linalg.norm(point - origin)) for point in corners[body]]
                + [float(np.linalg.norm(Where(child) - origin)) + Farthest(child)
                   for child in carried[body]], default=0.0)
        return farthest[body]

    reaches = [0.0] * plant.num_positions()
    for body, joint in revolute.items():
        X_CJ = joint.frame_on_child().GetFixedPoseInBodyFrame()
        origin, axis = X_CJ.translation(), X_CJ.rotation().matrix() @ joint.revolute_axis()

        def FromAxis(point, origin=origin, axis=axis) -> float:
            offset = point - origin
            return float(np.linalg.norm(offset - axis * float(offset @ axis)))

        reaches[joint.position_start()] = max(
            [FromAxis(point) for point in corners[body]]
            + [FromAxis(Where(child)) + Farthest(child) for child in carried[body]],
            default=0.0)
    return reaches


class MotionBound:
    """How far a change of joint positions can move a plant's collision geometry, and so how
    little its signed distances can have changed.

    Per joint a reach r_j (m): no collision point the joint moves is ever farther than r_j from
    its axis, whatever the pose (a revolute joint's axis is fixed in its child body, so for that
    body's own geometry the distance is exact; for the bodies beyond it, the next joint's
    distance from the axis plus how far anything beyond that joint reaches from it). From q0
    to q no point then moves more than sum_j r_j |q_j - q0_j| (along the straight path in joint
    space, a point's speed is at most sum_j r_j |qdot_j|), and a signed distance between a moving
    geometry and a fixed one changes by no more than that; twice that where two moving
    geometries may be measured against each other.

    The bound is infinite (nothing is ever skipped) for a plant it does not cover: a joint that
    is not revolute and moves geometry, geometry on a body welded to a moving one, or a shape
    without a bounding box.

    Args:
        plant: a finalized plant registered with a SceneGraph.
        inspector: that SceneGraph's inspector, as the context to be queried has it (its
            collision filters say which pairs are measured).
    """

    def __init__(self, plant, inspector):
        joints = [plant.get_joint(index) for index in plant.GetJointIndices()]
        revolute = {joint.child_body().index(): joint for joint in joints
                    if isinstance(joint, RevoluteJoint)}
        moved = set(plant.GetBodiesKinematicallyAffectedBy(
            [joint.index() for joint in joints if joint.num_positions() > 0]))
        geometries = {geometry_id: plant.GetBodyFromFrameId(inspector.GetFrameId(geometry_id))
                      for geometry_id in inspector.GetAllGeometryIds(Role.kProximity)}
        moving = [geometry_id for geometry_id, body in geometries.items()
                  if body is not None and body.index() in moved]
        covered = (all(isinstance(joint, RevoluteJoint) for joint in joints
                       if joint.num_positions() > 0)
                   and all(geometries[geometry_id].index() in revolute
                           for geometry_id in moving))
        reaches = _RevoluteReaches(plant, inspector, revolute) if covered else None
        self.covers = reaches is not None
        if not self.covers:
            self.reaches = (math.inf,) * plant.num_positions()
            return
        # Two moving geometries measured against each other: each moves, the distance twice.
        both_move = any(not inspector.CollisionFiltered(a, b)
                        for i, a in enumerate(moving) for b in moving[i + 1:])
        self.reaches = tuple((2.0 if both_move else 1.0) * reach for reach in reaches)

    def Moved(self, q, q0) -> float:
        """A bound (m) on how far any collision point moves from the pose q0 to the pose q
        (sequences of floats, the plant's positions)."""
        if not self.covers:
            return math.inf
        # (map rather than a generator: this runs at every sample)
        return sum(map(operator.mul, self.reaches, map(abs, map(operator.sub, q, q0))))


def DistancesConsistent(distances: tuple, before: tuple, moved: float) -> bool:
    """Whether least distances measured at two poses differ by no more than the motion between
    them allows (`moved`, from `MotionBound.Moved`), with the slack. A measurement that does not
    is not certified from: SceneGraph's iterative distance can slip by centimetres at a rare
    pose (tests/test_monitor_bound.py), and a distance measured too large would otherwise
    certify the poses after it."""
    allowed = moved + DISTANCE_SLACK
    return all(abs(now - then) <= allowed for now, then in zip(distances, before))


def _CheckSettings(config, geometry) -> None:
    if not isinstance(config, CollisionMonitorConfig):
        raise ValueError(f"config must be a CollisionMonitorConfig, got {type(config).__name__}")
    if geometry is not None and not all(
            hasattr(geometry, name) for name in ("plant", "plant_context", "obstacle_id")):
        raise ValueError(f"geometry must be a Lab5Geometry (anno_drake.bell.scene), got "
                         f"{type(geometry).__name__}")


def _StatusOf(record: _MonitorRecord) -> MonitorStatus:
    pairs = tuple(CollidedPair(names, first, depth, count)
                  for names, (first, depth, count) in record.collided.items())
    return MonitorStatus(record.min_clearance, record.min_table_clearance,
                         tuple(record.penetrations), record.samples,
                         min(record.min_clearance, record.min_table_clearance), pairs)


class _Meter:
    """Measures a monitor's samples into its record: SceneGraph's distances up to the range,
    the least to the obstacle and to the rest, and each pair in penetration.

    On a query-only copy (`geometry`) it poses the copy at the sample's q, and a sample that
    cannot change the record is not measured: each measurement asks for the distances up to
    `CERTIFYING_RANGE` beyond the range, and while the joints have moved so little since
    (`MotionBound`) that every distance is still provably at least the least one recorded, and
    positive, the sample only counts. The record is the one every sample measured would give,
    to the bit (tests/test_monitor_bound.py), as long as SceneGraph's distances are right to the
    slack; a measurement that disagrees with the one before by more than the motion allows is
    not certified from (`DistancesConsistent`).
    """

    def __init__(self, obstacle_id: GeometryId, max_distance: float, geometry=None):
        self.obstacle_id = obstacle_id
        self.max_distance = float(max_distance)
        if geometry is not None:
            # (the copy's handles kept: each call into Drake costs, at every sample)
            query_port = geometry.plant.get_geometry_query_input_port()
            self.copy = (geometry.plant, geometry.plant_context, query_port)
            self.positions = geometry.plant.num_positions()
            self._bound = MotionBound(geometry.plant,
                                      query_port.Eval(geometry.plant_context).inspector())
            self._certifying_range = self.max_distance + CERTIFYING_RANGE

    def SampleCopy(self, record: _MonitorRecord, now: float, q: list) -> None:
        """Records a sample of the copy at the joint positions q (floats)."""
        record.samples += 1
        if record.measured_q is not None and (self._bound.Moved(q, record.measured_q)
                                              <= record.certified):
            return  # no distance can have come down to the record, or to contact
        plant, plant_context, query_port = self.copy
        plant.SetPositions(plant_context, q)
        obstacle, table = self.Measure(record, query_port.Eval(plant_context), now,
                                       self._certifying_range)
        # (the record changes only here, so neither does how far the arm may go)
        if record.measured_q is None or DistancesConsistent(
                (obstacle, table), record.measured, self._bound.Moved(q, record.measured_q)):
            record.certified = min(obstacle - max(record.min_clearance, 0.0),
                                   table - max(record.min_table_clearance, 0.0)) - DISTANCE_SLACK
        else:
            record.certified = -math.inf
        record.measured_q, record.measured = q, (obstacle, table)

    def Measure(self, record: _MonitorRecord, query: QueryObject, now: float,
                query_range: float) -> tuple[float, float]:
        """Records a sample's distances (asked up to `query_range`, at least the monitor's
        range), not counting it; returns the least to the obstacle and to the table up to
        `query_range`."""
        obstacle, table, obstacle_id = query_range, query_range, self.obstacle_id
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(query_range):
            distance = pair.distance
            if distance < 0:
                self._RecordPenetration(record, query.inspector(), pair, now)
            elif distance >= obstacle and distance >= table:
                continue  # it changes neither (and a pair's ids cost Python more than it)
            if pair.id_B == obstacle_id or pair.id_A == obstacle_id:
                obstacle = min(obstacle, distance)
            else:
                table = min(table, distance)
        # Up to the monitor's range only: beyond it the record says "at least the range".
        record.min_clearance = min(record.min_clearance, obstacle, self.max_distance)
        record.min_table_clearance = min(record.min_table_clearance, table, self.max_distance)
        return obstacle, table

    @staticmethod
    def _RecordPenetration(record: _MonitorRecord, inspector, pair, now: float) -> None:
        # Only in penetration, which a good run never is: the names cost nothing otherwise.
        depth = -pair.distance
        names = (inspector.GetName(pair.id_A), inspector.GetName(pair.id_B))
        record.penetrations.append((now, names, depth))
        labels = ArmFirst(GeometryLabel(inspector, pair.id_A), GeometryLabel(inspector, pair.id_B))
        entry = record.collided.get(labels)
        if entry is None:
            record.collided[labels] = [now, depth, 1]
        else:
            entry[1] = max(entry[1], depth)
            entry[2] += 1


class CollisionMonitor(LeafSystem):
    """Watches SceneGraph's signed distances between the arm and the scene during a simulation.

    The monitor only observes: its samples are publish events, and its record lives in a cache
    entry of its context that nothing invalidates, written by those events (the way Drake's
    VectorLogSink keeps its log). An update event would do the same at a higher cost per
    sample: Drake copies and re-validates state around every update.

    It records the least distance to the obstacle, to the table, and over every monitored pair
    (the arm's own pairs, and its base and shoulder against the table, are filtered out of
    SceneGraph), and each pair found in penetration (`CollidedPair`).

    It measures either the SceneGraph of the simulated plant (input `query_object`) or, given a
    `geometry`, a query-only copy of the scene (`anno_drake.bell.scene.Lab5Geometry`) posed at
    the arm's joints (input `arm_state`): the same geometry and the same distances, without the
    simulated plant needing any collision geometry of its own (SceneGraph then poses the
    geometry only at the samples, not at every plant step); on the copy, samples that cannot
    change the record are not measured (see `LoggedCollisionMonitor`). Lab 5 uses
    `LoggedCollisionMonitor`, which measures the same samples after the run.

    Ports:
        input `query_object` (without `geometry`): SceneGraph's query port.
        input `arm_state` (with `geometry`): the arm's [q; v] (12); q poses the copy.

    Args:
        obstacle_id: the obstacle's collision geometry (other pairs count as table pairs); with
            `geometry`, its `obstacle_id`.
        config: the range and the sampling period.
        geometry: the query-only copy to measure (None: the `query_object` input).
    """

    def __init__(self, obstacle_id: GeometryId,
                 config: CollisionMonitorConfig = CollisionMonitorConfig(), geometry=None):
        super().__init__()
        _CheckSettings(config, geometry)
        self._config = config
        self._meter = _Meter(obstacle_id, config.max_distance, geometry)
        if geometry is None:
            self._query_port = self.DeclareAbstractInputPort(
                "query_object", AbstractValue.Make(QueryObject())
            )
        else:
            self._state_port = self.DeclareVectorInputPort("arm_state",
                                                           2 * self._meter.positions)
        self._record = self.DeclareCacheEntry(
            "record",
            ValueProducer(allocate=lambda: AbstractValue.Make(_MonitorRecord()),
                          calc=lambda context, value: None),
            prerequisites_of_calc={self.nothing_ticket()},
        )
        self.DeclarePeriodicPublishEvent(float(config.period), 0.0, self._Sample)

    @property
    def config(self) -> CollisionMonitorConfig:
        """The monitor's settings."""
        return self._config

    def _Record(self, context: Context) -> _MonitorRecord:
        return self._record.get_mutable_cache_entry_value(context).GetMutableValueOrThrow()

    def Status(self, context: Context) -> MonitorStatus:
        """What the monitor has recorded in a context."""
        return _StatusOf(self._Record(context))

    def _Sample(self, context: Context) -> None:
        record, meter = self._Record(context), self._meter
        if hasattr(self, "_query_port"):
            record.samples += 1
            meter.Measure(record, self._query_port.Eval(context), context.get_time(),
                          meter.max_distance)
        else:
            meter.SampleCopy(record, context.get_time(),
                             self._state_port.Eval(context).tolist()[:meter.positions])


class LoggedCollisionMonitor(Diagram):
    """The collision monitor on a query-only copy of the scene, with no Python in the
    simulation: Drake's C++ logger records the arm's state at the monitor's period, and the
    record is measured from that log when it is asked for (`Status`, after the run).

    Its record is `CollisionMonitor`'s on the same copy, to the bit (the same samples at the same
    times, measured the same way; tests/test_monitor_bound.py). Each `Status` measures the whole
    log again.

    Ports:
        input `arm_state`: the arm's [q; v] (12); q poses the copy.

    Args:
        geometry: the query-only copy (`anno_drake.bell.scene.Lab5Geometry`); its obstacle is
            the obstacle, other pairs count as table pairs.
        config: the range and the sampling period.
    """

    def __init__(self, geometry, config: CollisionMonitorConfig = CollisionMonitorConfig()):
        super().__init__()
        _CheckSettings(config, geometry)
        if geometry is None:
            raise ValueError("geometry must be a Lab5Geometry (anno_drake.bell.scene), got None")
        self._config = config
        self._meter = _Meter(geometry.obstacle_id, config.max_distance, geometry)
        builder = DiagramBuilder()
        self._logger = builder.AddNamedSystem("log", VectorLogSink(
            2 * self._meter.positions, {TriggerType.kPeriodic}, float(config.period)))
        builder.ExportInput(self._logger.get_input_port(), "arm_state")
        builder.BuildInto(self)

    @property
    def config(self) -> CollisionMonitorConfig:
        """The monitor's settings."""
        return self._config

    def Status(self, context: Context) -> MonitorStatus:
        """What the monitor has recorded in its context: every logged sample measured."""
        log = self._logger.GetLog(self.GetSubsystemContext(self._logger, context))
        record, meter = _MonitorRecord(), self._meter
        positions = log.data()[:meter.positions].T.tolist()
        for now, q in zip(log.sample_times().tolist(), positions):
            meter.SampleCopy(record, now, q)
        return _StatusOf(record)
