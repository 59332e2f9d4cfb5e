"""The Lab 5 state machine (`BellRinger`) and the obstacle watch (`CollisionMonitor`)."""

import copy
import enum
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import GeometryId, QueryObject
from pydrake.systems.framework import BasicVector, Context, LeafSystem, State

from anno_drake.bell_planner import BellPlan, Segment
from anno_drake.limits import NUM_JOINTS

DEFAULT_RINGER_PERIOD = 1e-3
DEFAULT_MONITOR_PERIOD = 2e-3
# Position feedback (1/s) on the planned q, added to the planned joint velocity.
DEFAULT_POSITION_GAIN = 20.0


class Mode(enum.IntEnum):
    """What the arm is doing."""

    TO_B = 0  # first approach A -> B, or on the way back from the bell
    TO_BELL = 1  # swinging from B to the bell
    STRIKE = 2  # within tolerance of the bell, strike counted, swing not yet finished
    DONE = 3  # the task's time is over: finish the current segment, then hold still


@dataclass
class RingerStatus:
    """The state machine's abstract state.

    Attributes:
        mode: the current mode.
        segment: index into the ringer's segments of the motion being followed.
        segment_start: time (s) at which that segment started.
        armed: the ee has been within tolerance of B since the last strike.
        strikes: (time, distance from the bell centre) of each strike; the distance is the
            closest the ee came while within tolerance of that strike.
    """

    mode: Mode = Mode.TO_B
    segment: int = 0
    segment_start: float = 0.0
    armed: bool = False
    strikes: list = field(default_factory=list)

    def __deepcopy__(self, memo):
        # Drake copies abstract state at every update: copy only what can change (the list
        # holds immutable tuples), far cheaper than a generic deep copy.
        return RingerStatus(self.mode, self.segment, self.segment_start, self.armed,
                            list(self.strikes))


class BellRinger(LeafSystem):
    """Sequences the planned motion and counts strikes from the measured ee position.

    The motion is the plan's approach (A -> B), then swings B -> bell and back, each started when
    the previous one has ended and its goal has been reached. A strike counts when the ee origin
    comes within `tolerance` of the bell centre; the next one only after the ee has been back
    within `tolerance` of B.

    Ports:
        input `ee_pose`: measured ee pose `[x, y, z, roll, pitch, yaw]` (m, rad).
        input `arm_state`: measured `[q; v]` (12).
        output `velocity_command`: planned qdot + (h/2) planned qddot + K (planned q -
            measured q) (rad/s), h being how long the arm holds a command (its step).
        output `mode`: the `Mode` as a number.
        output `strike_count`: strikes so far.

    Args:
        plan: the planned motion.
        bell_center, waypoint_b: positions (m).
        tolerance: strike and return tolerance (m).
        end_time: after it, the arm holds still (mode DONE).
        period: the state machine's update period (s).
        position_gain: K (1/s).
        command_hold: h (s), the plant step over which the station holds each command.
    """

    def __init__(
        self,
        plan: BellPlan,
        bell_center,
        waypoint_b,
        tolerance: float,
        end_time: float,
        period: float = DEFAULT_RINGER_PERIOD,
        position_gain: float = DEFAULT_POSITION_GAIN,
        command_hold: float = 1e-3,
    ):
        super().__init__()
        self._half_step = 0.5 * float(command_hold)
        self._approach = plan.approach
        self._swings = (plan.swing, plan.swing.Reversed())
        self._bell = np.asarray(bell_center, dtype=float)
        self._b = np.asarray(waypoint_b, dtype=float)
        self._tolerance = float(tolerance)
        self._end_time = float(end_time)
        self._gain = float(position_gain)
        self._ee_pose_port = self.DeclareVectorInputPort("ee_pose", 6)
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
        self._status_index = self.DeclareAbstractState(AbstractValue.Make(RingerStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._Update)
        self.DeclareVectorOutputPort(
            "velocity_command", NUM_JOINTS, self._CalcVelocityCommand,
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket(),
                                   self._state_port.ticket(), self._ee_pose_port.ticket()},
        )
        self.DeclareVectorOutputPort("mode", 1, self._CalcMode,
                                     prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareVectorOutputPort("strike_count", 1, self._CalcStrikeCount,
                                     prerequisites_of_calc={self.all_state_ticket()})

    # The sequence of segments: 0 is the approach, odd ones go to the bell, even ones back.
    def _segment(self, index: int) -> Segment:
        if index == 0:
            return self._approach
        return self._swings[(index - 1) % 2]

    def _goal(self, index: int) -> np.ndarray:
        return self._bell if index % 2 == 1 else self._b

    def Status(self, context: Context) -> RingerStatus:
        """The state machine's status in a context (strikes, mode...)."""
        return context.get_abstract_state(self._status_index).get_value()

    def _Update(self, context: Context, state: State) -> None:
        status = copy.deepcopy(self.Status(context))
        now = context.get_time()
        p = self._ee_pose_port.Eval(context)[:3]
        distance_to_b = float(np.linalg.norm(p - self._b))
        distance_to_bell = float(np.linalg.norm(p - self._bell))
        if distance_to_b <= self._tolerance:
            status.armed = True
        if status.mode == Mode.TO_BELL and status.armed and distance_to_bell <= self._tolerance:
            status.mode = Mode.STRIKE
            status.armed = False
            status.strikes.append((now, distance_to_bell))
        elif status.mode == Mode.STRIKE and distance_to_bell <= self._tolerance:
            time_struck, closest = status.strikes[-1]
            status.strikes[-1] = (time_struck, min(closest, distance_to_bell))
        if now >= self._end_time:
            status.mode = Mode.DONE  # no segment starts any more
        elif status.mode != Mode.DONE:
            segment = self._segment(status.segment)
            planned_end = status.segment_start + segment.duration
            goal_reached = float(np.linalg.norm(p - self._goal(status.segment))) <= (
                self._tolerance
            )
            if now >= planned_end and goal_reached:
                # Keep to the schedule when on time; restart from now after a delay.
                status.segment_start = planned_end if now - planned_end < 0.01 else now
                status.segment += 1
                status.mode = Mode.TO_BELL if status.segment % 2 == 1 else Mode.TO_B
        state.get_mutable_abstract_state(self._status_index).set_value(status)

    def _CalcVelocityCommand(self, context: Context, output: BasicVector) -> None:
        status = self.Status(context)
        q = self._state_port.Eval(context)[:NUM_JOINTS]
        index = status.segment
        segment = self._segment(index)
        elapsed = context.get_time() - status.segment_start
        if elapsed > segment.duration and status.mode != Mode.DONE:
            # Between the planned end and the update that switches segments: continue into the
            # next one if the goal is reached, so that the command stays smooth.
            p = self._ee_pose_port.Eval(context)[:3]
            if np.linalg.norm(p - self._goal(index)) <= self._tolerance:
                elapsed -= segment.duration
                segment = self._segment(index + 1)
        # qdot + (h/2) qddot is the plan's mean velocity over the step the command is held for.
        output.SetFromVector(segment.velocity(elapsed)
                             + self._half_step * segment.acceleration(elapsed)
                             + self._gain * (segment.value(elapsed) - q))

    def _CalcMode(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self.Status(context).mode))

    def _CalcStrikeCount(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(len(self.Status(context).strikes)))


@dataclass
class MonitorStatus:
    """What the collision monitor has seen.

    Attributes:
        min_clearance: least signed distance arm-obstacle (m).
        min_table_clearance: least signed distance of links 2 to 6 to the table (m).
        penetrations: (time, geometry names, depth) of every sample with a negative distance.
        samples: number of samples taken.
    """

    min_clearance: float = np.inf
    min_table_clearance: float = np.inf
    penetrations: list = field(default_factory=list)
    samples: int = 0

    def __deepcopy__(self, memo):
        return MonitorStatus(self.min_clearance, self.min_table_clearance,
                             list(self.penetrations), self.samples)


class CollisionMonitor(LeafSystem):
    """Watches SceneGraph's signed distances between the arm and the scene during a simulation.

    Ports:
        input `query_object`: SceneGraph's query port.

    Args:
        obstacle_id: the obstacle's collision geometry (other pairs count as table pairs).
        max_distance: distances beyond it are not computed (culling); the minimum is reported
            as at most this.
        period: sampling period (s).
    """

    def __init__(self, obstacle_id: GeometryId, max_distance: float = 0.05,
                 period: float = DEFAULT_MONITOR_PERIOD):
        super().__init__()
        self._obstacle_id = obstacle_id
        self._max_distance = float(max_distance)
        self._query_port = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self._status_index = self.DeclareAbstractState(AbstractValue.Make(MonitorStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._Update)

    def Status(self, context: Context) -> MonitorStatus:
        """The monitor's record in a context."""
        return context.get_abstract_state(self._status_index).get_value()

    def _Update(self, context: Context, state: State) -> None:
        status = copy.deepcopy(context.get_abstract_state(self._status_index).get_value())
        query: QueryObject = self._query_port.Eval(context)
        status.samples += 1
        obstacle, table = self._max_distance, self._max_distance
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self._max_distance):
            if self._obstacle_id in (pair.id_A, pair.id_B):
                obstacle = min(obstacle, pair.distance)
            else:
                table = min(table, pair.distance)
            if pair.distance < 0:
                inspector = query.inspector()
                names = (inspector.GetName(pair.id_A), inspector.GetName(pair.id_B))
                status.penetrations.append((context.get_time(), names, -pair.distance))
        status.min_clearance = min(status.min_clearance, obstacle)
        status.min_table_clearance = min(status.min_table_clearance, table)
        state.get_mutable_abstract_state(self._status_index).set_value(status)
