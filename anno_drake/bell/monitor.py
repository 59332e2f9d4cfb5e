"""The Lab 5 obstacle watch (`CollisionMonitor`) and what it reports."""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryId, QueryObject
from pydrake.systems.framework import Context, LeafSystem, ValueProducer

from anno_drake.arm.station import ARM_MODEL_NAME

# Distances change smoothly, and near their least value only to second order in time: a
# sample every 10 ms finds Lab 5's least clearance almost as well as a dense one does
# (tests/test_bell_ringer.py).
DEFAULT_MONITOR_PERIOD = 0.01
# Distances beyond this (m) are not computed (culling).
DEFAULT_MONITOR_RANGE = 0.05
# The arm's links as `CollidedPair` names them.
_ARM_LINK_LABELS = frozenset({"base"} | {f"link{i}" for i in range(1, 7)})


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
    the arm's joints (input `arm_state`, Lab 5 gives it the plant's own state): the same
    geometry and the same distances,
    without the simulated plant needing any collision geometry of its own (SceneGraph then
    poses the geometry only at the samples, not at every plant step).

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
        if not isinstance(config, CollisionMonitorConfig):
            raise ValueError(
                f"config must be a CollisionMonitorConfig, got {type(config).__name__}")
        if geometry is not None and not all(
                hasattr(geometry, name) for name in ("plant", "plant_context", "obstacle_id")):
            raise ValueError(f"geometry must be a Lab5Geometry (anno_drake.bell.scene), got "
                             f"{type(geometry).__name__}")
        self._config = config
        self._obstacle_id = obstacle_id
        self._max_distance = float(config.max_distance)
        self._geometry = geometry
        if geometry is None:
            self._query_port = self.DeclareAbstractInputPort(
                "query_object", AbstractValue.Make(QueryObject())
            )
        else:
            # (the copy's handles kept: each call into Drake costs, at every sample)
            self._copy = (geometry.plant, geometry.plant_context,
                          geometry.plant.get_geometry_query_input_port(),
                          geometry.plant.num_positions())
            self._state_port = self.DeclareVectorInputPort("arm_state", 2 * self._copy[3])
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
        record = self._Record(context)
        pairs = tuple(CollidedPair(names, first, depth, count)
                      for names, (first, depth, count) in record.collided.items())
        return MonitorStatus(record.min_clearance, record.min_table_clearance,
                             tuple(record.penetrations), record.samples,
                             min(record.min_clearance, record.min_table_clearance), pairs)

    def _Sample(self, context: Context) -> None:
        record = self._Record(context)
        if self._geometry is None:
            query: QueryObject = self._query_port.Eval(context)
        else:
            plant, plant_context, query_port, positions = self._copy
            plant.SetPositions(plant_context, self._state_port.Eval(context)[:positions])
            query = query_port.Eval(plant_context)
        obstacle, table = self._max_distance, self._max_distance
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self._max_distance):
            distance = pair.distance
            if pair.id_A == self._obstacle_id or pair.id_B == self._obstacle_id:
                obstacle = min(obstacle, distance)
            else:
                table = min(table, distance)
            if distance < 0:
                self._RecordPenetration(record, query.inspector(), pair, context.get_time())
        record.min_clearance = min(record.min_clearance, obstacle)
        record.min_table_clearance = min(record.min_table_clearance, table)
        record.samples += 1

    def _RecordPenetration(self, record: _MonitorRecord, inspector, pair, now: float) -> None:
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
