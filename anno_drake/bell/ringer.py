"""The Lab 5 state machine (`BellRinger`)."""

import bisect
import enum
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.polynomial import Polynomial
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    EventStatus,
    InputPortIndex,
    LeafSystem,
    State,
)
from pydrake.systems.primitives import Adder, MatrixGain, PortSwitch, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.bell.planner import BellPlan, Segment

# The state machine needs far less than the plant's rate: in Lab 5 the ee stays within the
# strike tolerance of B for about 0.44 s and of the bell for about 0.56 s at every visit, and
# the motion does not wait for it: the command runs on into the next segment at its planned
# time (see `_CalcVelocityCommand` and `MakeBellRinger`).
DEFAULT_RINGER_PERIOD = 0.05
# Position feedback (1/s) on the planned q, added to the planned joint velocity.
DEFAULT_POSITION_GAIN = 20.0


class Mode(enum.IntEnum):
    """What the arm is doing."""

    TO_B = 0  # first approach A -> B, or on the way back from the bell
    TO_BELL = 1  # swinging from B to the bell
    STRIKE = 2  # within tolerance of the bell, strike counted, swing not yet finished
    DONE = 3  # the task's time is over: finish the current segment, then hold still


@dataclass(frozen=True)
class RingerStatus:
    """The state machine's abstract state (immutable: an update that changes it makes a new one).

    Attributes:
        mode: the current mode.
        segment: index into the ringer's segments of the motion being followed.
        segment_start: time (s) at which that segment started.
        armed: the ee has been within tolerance of B since the last strike.
        strikes: (time, distance from the bell centre) of each strike; the distance is the
            closest the ee came while within tolerance of that strike.
        on_schedule: every segment so far started at its planned time, so the command is the
            nominal one (`BellRinger.NominalPlannedCommand`).
    """

    mode: Mode = Mode.TO_B
    segment: int = 0
    segment_start: float = 0.0
    armed: bool = False
    strikes: tuple = ()
    on_schedule: bool = True

    def __deepcopy__(self, memo):
        # Drake copies abstract state around every update; an immutable value can be shared.
        return self


def _distance(p, point) -> float:
    return math.sqrt((p[0] - point[0]) ** 2 + (p[1] - point[1]) ** 2 + (p[2] - point[2]) ** 2)


class _SegmentCommand:
    """A planned segment's share of the velocity command as a function of the time t since the
    segment's start: the plan's mean velocity over the step h the command is held for,
    (q_plan(t + h) - q_plan(t)) / h, plus K q_plan(t).

    For the planner's cubic (and any C1 piecewise polynomial of degree <= 3) this is one cubic
    per piece, qdot + (h/2) qddot + (h^2/6) qdddot + K q_plan, rebuilt from the plan's values
    and velocities at the breaks (cubic Hermite interpolation reproduces each piece) and
    evaluated by Horner's rule, instead of B-spline evaluations through Drake a step; in the
    last step of a piece it runs the piece on. Other segments are evaluated as written above.
    """

    def __init__(self, segment: Segment, step: float, gain: float):
        self.segment = segment
        self.duration = segment.duration
        self._step, self._gain = float(step), float(gain)
        # After its end the segment holds its last point at rest.
        self.held = (gain * segment.value(segment.duration)).tolist()
        self._breaks, self._coefficients = self._Cubics()
        if self._coefficients is not None:
            # Per piece, per joint (c0, c1, c2, c3) as floats: Horner's rule on six joints in
            # Python costs less than numpy's calls on 6-vectors.
            self._pieces = [[tuple(joint) for joint in piece.tolist()]
                            for piece in self._coefficients]

    def _Direct(self, t: float) -> np.ndarray:
        segment, h = self.segment, self._step
        value = segment.value(t)
        if t + h <= self.duration:
            mean_velocity = (segment.value(t + h) - value) / h
        else:
            # The last step runs on past the end (into the next segment, or a hold): to second
            # order, as the segment would go on.
            mean_velocity = segment.velocity(t) + 0.5 * h * segment.acceleration(t)
        return mean_velocity + self._gain * value

    def _Cubics(self):
        """(the breaks, the command's coefficients per piece (pieces, 6, 4), lowest power
        first) or (None, None) where the segment is not such a polynomial."""
        breaks, degree = self.segment.pieces()
        if degree > 3 or len(breaks) < 2:
            return None, None
        h, K = self._step, self._gain
        coefficients = []
        for t0, t1 in zip(breaks[:-1], breaks[1:]):
            span = t1 - t0
            p0, p1 = self.segment.value(t0), self.segment.value(t1)
            m0, m1 = self.segment.velocity(t0), self.segment.velocity(t1)
            # q_plan = a0 + a1 s + a2 s^2 + a3 s^3 with s = t - t0 (cubic Hermite).
            a0, a1 = p0, m0
            a2 = (3.0 * (p1 - p0) / span - 2.0 * m0 - m1) / span
            a3 = (2.0 * (p0 - p1) / span + m0 + m1) / span**2
            # A piece may not be C1 at a break (a linear spline's corners): check that the cubic
            # reproduces the segment inside the piece.
            for fraction in (0.3, 0.7):
                s = fraction * span
                rebuilt = a0 + s * (a1 + s * (a2 + s * a3))
                expected = self.segment.value(t0 + s)
                if np.abs(rebuilt - expected).max() > 1e-12 * (1.0 + np.abs(expected).max()):
                    return None, None
            coefficients.append(np.column_stack([
                a1 + h * a2 + h * h * a3 + K * a0, 2.0 * a2 + 3.0 * h * a3 + K * a1,
                3.0 * a3 + K * a2, K * a3,
            ]))
        return breaks, np.array(coefficients)

    def Polynomials(self, start: float) -> tuple[list, list] | None:
        """The command's pieces shifted to start at `start`: (breaks, per piece a (6, 1) array of
        pydrake Polynomials in the time since the piece's start), or None where the segment is
        not a piecewise cubic."""
        if self._breaks is None:
            return None
        pieces = [np.array([[Polynomial(row)] for row in coefficients])
                  for coefficients in self._coefficients]
        return [start + t for t in self._breaks], pieces

    def __call__(self, t: float) -> list:
        """The command's planned part at t (s since the segment's start), six floats."""
        if not 0.0 <= t <= self.duration:
            return self.held
        if self._breaks is None:
            return self._Direct(t).tolist()
        index = min(bisect.bisect_right(self._breaks, t), len(self._breaks) - 1) - 1
        s = t - self._breaks[index]
        return [((c3 * s + c2) * s + c1) * s + c0 for c0, c1, c2, c3 in self._pieces[index]]


class BellRinger(LeafSystem):
    """Sequences the planned motion and counts strikes from the measured ee position.

    The motion is the plan's approach (A -> B), then swings B -> bell and back, each started when
    the previous one has ended and its goal has been reached. A strike counts when the ee origin
    comes within `tolerance` of the bell centre; the next one only after the ee has been back
    within `tolerance` of B.

    Ports:
        input `ee_pose`: measured ee pose `[x, y, z, roll, pitch, yaw]` (m, rad).
        input `arm_state`: measured `[q; v]` (12).
        output `velocity_command`: the plan's mean velocity over the next step,
            (q_plan(t + h) - q_plan(t)) / h, plus K (q_plan(t) - measured q) (rad/s), h being
            how long the arm holds a command (its step).
        output `mode`: the `Mode` as a number.
        output `strike_count`: strikes so far.
        output `command_source` (only after `DeclareCommandSourcePort`): which input of a
            `PortSwitch` carries the command, the nominal one while on schedule, else this
            system's `velocity_command` (see `MakeBellRinger`).

    Args:
        plan: the planned motion.
        bell_center, waypoint_b: positions (m).
        tolerance: strike and return tolerance (m).
        end_time: no segment starts at or after it; then the arm finishes the segment it is on
            and holds still (mode DONE).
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
        self._gain = float(position_gain)
        # The approach, the swing to the bell and the swing back.
        self._segments = tuple(_SegmentCommand(segment, command_hold, self._gain) for segment in
                               (plan.approach, plan.swing, plan.swing.Reversed()))
        self._bell = np.asarray(bell_center, dtype=float).tolist()
        self._b = np.asarray(waypoint_b, dtype=float).tolist()
        self._tolerance = float(tolerance)
        self._end_time = float(end_time)
        self._period = float(period)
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

    def DeclareCommandSourcePort(self, nominal: InputPortIndex, own: InputPortIndex) -> None:
        """Declares the output `command_source` for a PortSwitch: `nominal` while on schedule,
        else `own` (the switch's input that carries this system's `velocity_command`). Call
        before any context is made."""
        self.DeclareAbstractOutputPort(
            "command_source", lambda: AbstractValue.Make(nominal),
            lambda context, output: output.set_value(
                nominal if self.Status(context).on_schedule else own),
            prerequisites_of_calc={self.all_state_ticket()},
        )

    # The sequence of segments: 0 is the approach, odd ones go to the bell, even ones back.
    def _segment(self, index: int) -> _SegmentCommand:
        return self._segments[0 if index == 0 else 2 - index % 2]

    def _goal(self, index: int) -> list:
        return self._bell if index % 2 == 1 else self._b

    def NominalPlannedCommand(self) -> PiecewisePolynomial | None:
        """The planned part of the command (mean velocity over the step + K q_plan) over the run
        when every segment starts at its planned time: the approach at 0, then swings one after the
        other while they start before the end time, then holding the last point. None where a
        segment is not a piecewise cubic."""
        breaks, pieces, start, index = [], [], 0.0, 0
        while True:
            segment = self._segment(index)
            shifted = segment.Polynomials(start)
            if shifted is None:
                return None
            segment_breaks, segment_pieces = shifted
            breaks.extend(segment_breaks[:-1])
            pieces.extend(segment_pieces)
            start += segment.duration
            index += 1
            if start >= self._end_time:
                break
        # Then the last point, held (a constant piece; beyond it the trajectory stays constant).
        breaks.extend([start, start + 1.0])
        pieces.append(np.array([[Polynomial([value])] for value in segment.held]))
        return PiecewisePolynomial(pieces, breaks)

    def Status(self, context: Context) -> RingerStatus:
        """The state machine's status in a context (strikes, mode...)."""
        return context.get_abstract_state(self._status_index).get_value()

    def _Update(self, context: Context, state: State):
        status = self.Status(context)
        now = context.get_time()
        p = self._ee_pose_port.Eval(context)[:3].tolist()
        distance_to_bell = _distance(p, self._bell)
        mode, segment, segment_start = status.mode, status.segment, status.segment_start
        armed = status.armed or _distance(p, self._b) <= self._tolerance
        strikes, on_schedule = status.strikes, status.on_schedule
        if mode == Mode.TO_BELL and armed and distance_to_bell <= self._tolerance:
            mode, armed = Mode.STRIKE, False
            strikes = (*strikes, (now, distance_to_bell))
        elif mode == Mode.STRIKE and distance_to_bell < strikes[-1][1]:
            # Within tolerance (the strike's distance is): a closer approach to this strike.
            strikes = (*strikes[:-1], (strikes[-1][0], distance_to_bell))
        if mode != Mode.DONE:
            planned_end = segment_start + self._segment(segment).duration
            if now >= planned_end and _distance(p, self._goal(segment)) <= self._tolerance:
                # On time (the goal reached at the first update after the planned end, at most
                # one period late): keep to the schedule; after a delay, restart from now.
                start = planned_end if now - planned_end <= self._period else now
                if start < self._end_time:
                    on_schedule = on_schedule and start == planned_end
                    segment, segment_start = segment + 1, start
                    mode = Mode.TO_BELL if segment % 2 == 1 else Mode.TO_B
            elif now >= planned_end and planned_end < self._end_time:
                on_schedule = False  # the goal was not reached in time: waiting for it
        if now >= self._end_time:
            mode = Mode.DONE  # no segment starts any more
        new = RingerStatus(mode, segment, segment_start, armed, strikes, on_schedule)
        if new == status:
            # Most updates change nothing: say so, and Drake keeps the context (and the cached
            # velocity command) as it is.
            return EventStatus.DidNothing()
        state.get_mutable_abstract_state(self._status_index).set_value(new)
        return EventStatus.Succeeded()

    def _CalcVelocityCommand(self, context: Context, output: BasicVector) -> None:
        status = self.Status(context)
        index = status.segment
        segment = self._segment(index)
        elapsed = context.get_time() - status.segment_start
        if (elapsed > segment.duration and status.mode != Mode.DONE
                and status.segment_start + segment.duration < self._end_time):
            # Between the planned end and the update that switches segments: continue into the
            # next one if the goal is reached, so that the command stays smooth.
            p = self._ee_pose_port.Eval(context)
            if _distance(p, self._goal(index)) <= self._tolerance:
                elapsed -= segment.duration
                segment = self._segment(index + 1)
        # The plan's mean velocity over the step the command is held for, and feedback.
        K = self._gain
        q = self._state_port.Eval(context)[:NUM_JOINTS].tolist()
        output.SetFromVector([planned - K * measured
                              for planned, measured in zip(segment(elapsed), q)])

    def _CalcMode(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self.Status(context).mode))

    def _CalcStrikeCount(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(len(self.Status(context).strikes)))


def MakeBellRinger(plan: BellPlan, bell_center, waypoint_b, tolerance: float, end_time: float,
                   period: float = DEFAULT_RINGER_PERIOD,
                   position_gain: float = DEFAULT_POSITION_GAIN,
                   command_hold: float = 1e-3) -> Diagram:
    """The bell_ringer role as Lab 5 runs it: a `BellRinger` whose command, while on schedule,
    is evaluated by Drake's C++ systems instead of Python at every step.

    On schedule (every segment started at its planned time, as in every run that reaches its
    goals) the command is a fixed function of time and the state: the ringer's
    `NominalPlannedCommand` in a TrajectorySource, minus K q by a gain on the measured state.
    A PortSwitch passes it on, or the ringer's own (Python) `velocity_command` once the
    ringer's `command_source` says it is off schedule; the two agree to 1e-12 while on
    schedule (tests/test_fast_paths.py). When a goal is missed the nominal command has run on
    into the next segment until the ringer's next update notices, at most one `period`. Where
    the plan is not piecewise cubic the state machine's own command is used throughout.

    Returns:
        The diagram, named "bell_ringer", with inputs `ee_pose`, `arm_state` and outputs
        `velocity_command`, `mode`, `strike_count`; its BellRinger (for `Status`) is its
        subsystem "state_machine". As a factory for `--use bell_ringer=...` it is the built-in.
    """
    builder = DiagramBuilder()
    ringer = builder.AddNamedSystem("state_machine", BellRinger(
        plan, bell_center, waypoint_b, tolerance, end_time, period=period,
        position_gain=position_gain, command_hold=command_hold,
    ))
    builder.ExportInput(ringer.GetInputPort("ee_pose"), "ee_pose")
    arm_state = builder.ExportInput(ringer.GetInputPort("arm_state"), "arm_state")
    planned = ringer.NominalPlannedCommand()
    if planned is None:
        builder.ExportOutput(ringer.GetOutputPort("velocity_command"), "velocity_command")
    else:
        switch = builder.AddNamedSystem("command_switch", PortSwitch(NUM_JOINTS))
        nominal_port = switch.DeclareInputPort("nominal")
        own_port = switch.DeclareInputPort("state_machine")
        ringer.DeclareCommandSourcePort(nominal_port.get_index(), own_port.get_index())
        builder.Connect(ringer.GetOutputPort("velocity_command"), own_port)
        builder.Connect(ringer.GetOutputPort("command_source"),
                        switch.get_port_selector_input_port())
        source = builder.AddNamedSystem("nominal_planned_command", TrajectorySource(planned))
        identity = np.eye(NUM_JOINTS)
        feedback = builder.AddNamedSystem("position_feedback", MatrixGain(
            -float(position_gain) * np.hstack([identity, np.zeros_like(identity)])))
        builder.ConnectInput(arm_state, feedback.get_input_port())
        total = builder.AddNamedSystem("nominal_command", Adder(2, NUM_JOINTS))
        builder.Connect(source.get_output_port(), total.get_input_port(0))
        builder.Connect(feedback.get_output_port(), total.get_input_port(1))
        builder.Connect(total.get_output_port(), nominal_port)
        builder.ExportOutput(switch.get_output_port(), "velocity_command")
    builder.ExportOutput(ringer.GetOutputPort("mode"), "mode")
    builder.ExportOutput(ringer.GetOutputPort("strike_count"), "strike_count")
    diagram = builder.Build()
    diagram.set_name("bell_ringer")
    return diagram
