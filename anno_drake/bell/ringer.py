"""The Lab 5 state machine (`BellRinger`) and the bell_ringer role as Lab 5 runs it
(`MakeBellRinger`)."""

import enum
import math
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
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
from anno_drake.bell.planner import BellPlan
from anno_drake.bell.ringer_command import PlannedCommand, SegmentCommand

# The state machine needs far less than the plant's rate: in Lab 5 the ee stays within the
# strike tolerance of B and of the bell for several of its periods at every visit
# (tests/test_bell_ringer.py), and the motion does not wait for it: the command runs on into
# the next segment at its planned time (see `_CalcVelocityCommand` and `MakeBellRinger`).
DEFAULT_RINGER_PERIOD = 0.05
# Position feedback (1/s) on the planned q, added to the planned joint velocity.
DEFAULT_POSITION_GAIN = 20.0
# The plant step (s) a command is held over when none is given: the arm station's default.
DEFAULT_COMMAND_HOLD = 1e-3
# A joint this far (rad) behind its planned position makes the ringer re-time the segment: the
# position feedback alone would ask for a catch-up speed beyond the limits (K times the lag).
DEFAULT_RESYNC_THRESHOLD = 0.05
# Where on the segment the arm is: the planned positions sampled this many times, then refined.
_RESYNC_SAMPLES = 64
# What an update returns, made once: most updates change nothing, and a new EventStatus per
# update is one more call into Drake.
_DID_NOTHING = EventStatus.DidNothing()
_SUCCEEDED = EventStatus.Succeeded()


@dataclass(frozen=True)
class BellRingerConfig:
    """The state machine's own settings (what the lab gives every bell ringer, the plan, the
    task's points, tolerance and end time and the plant's step, are constructor arguments).

    Attributes:
        period: the state machine's update period (s), positive.
        position_gain: K (1/s), the feedback on the planned joint positions, >= 0.
        resync_threshold: when a joint is further than this behind its planned position
            (rad), the ringer re-times the rest of the segment from the measured state;
            positive (`math.inf` never re-times).
    """

    period: float = DEFAULT_RINGER_PERIOD
    position_gain: float = DEFAULT_POSITION_GAIN
    resync_threshold: float = DEFAULT_RESYNC_THRESHOLD

    def __post_init__(self):
        _CheckNumber("period", self.period, positive=True)
        _CheckNumber("position_gain", self.position_gain, positive=False)
        threshold = self.resync_threshold
        if not (isinstance(threshold, (int, float)) and not isinstance(threshold, bool)
                and threshold > 0 and not math.isnan(threshold)):
            raise ValueError(f"resync_threshold must be a positive number (rad), got "
                             f"{threshold!r}")


@dataclass(frozen=True)
class CommandSourcePort:
    """Asks a `BellRinger` for an output `command_source` that drives a PortSwitch.

    Attributes:
        nominal: the switch's input that carries the nominal command (chosen while every
            segment has started on schedule).
        own: the switch's input that carries the ringer's own `velocity_command` (chosen
            otherwise).
    """

    nominal: InputPortIndex
    own: InputPortIndex


def _CheckNumber(name: str, value, positive: bool) -> float:
    """`value` as a float, or a one-line ValueError naming `name`: finite, and > 0 (positive)
    or >= 0."""
    is_number = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(
        value, bool)
    if not (is_number and math.isfinite(value) and (value > 0 if positive else value >= 0)):
        what = "a positive number" if positive else "a number >= 0"
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return float(value)


def _CheckPoint(name: str, point) -> list:
    """A point as three floats, or a one-line ValueError naming `name`."""
    try:
        values = np.asarray(point, dtype=float)
    except (TypeError, ValueError):
        values = None
    if values is None or values.shape != (3,) or not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be 3 finite numbers (m), got {point!r}")
    return values.tolist()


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
        resyncs: (time, what) of each re-timing of a segment after the arm fell behind.
    """

    mode: Mode = Mode.TO_B
    segment: int = 0
    segment_start: float = 0.0
    armed: bool = False
    strikes: tuple = ()
    on_schedule: bool = True
    resyncs: tuple = ()

    def __deepcopy__(self, memo):
        # Drake copies abstract state around every update; an immutable value can be shared.
        return self


def _distance(p, point) -> float:
    return math.sqrt((p[0] - point[0]) ** 2 + (p[1] - point[1]) ** 2 + (p[2] - point[2]) ** 2)


class BellRinger(LeafSystem):
    """Sequences the planned motion and counts strikes from the measured ee position.

    The motion is the plan's approach (A -> B), then swings B -> bell and back, each started when
    the previous one has ended and its goal has been reached. A strike counts when the ee origin
    comes within `tolerance` of the bell centre; the next one only after the ee has been back
    within `tolerance` of B. When a joint falls further behind its planned position than the
    config's `resync_threshold` (a push, a command that dropped out), the segment is re-timed
    from the measured state: its clock set back to where on the segment the arm is, so that
    the rest of it is the plan, later, within the plan's limits (`RingerStatus.resyncs`).

    Ports:
        input `ee_pose`: measured ee pose `[x, y, z, roll, pitch, yaw]` (m, rad).
        input `arm_state`: measured `[q; v]` (12).
        output `velocity_command`: the plan's mean velocity over the next step,
            (q_plan(t + h) - q_plan(t)) / h, plus K (q_plan(t) - measured q) (rad/s), h being
            how long the arm holds a command (its step).
        output `mode`: the `Mode` as a number.
        output `strike_count`: strikes so far.
        output `command_source` (only with a `command_source` argument): which input of a
            `PortSwitch` carries the command, the nominal one while on schedule, else this
            system's `velocity_command` (see `MakeBellRinger`).

    The arguments before `config` are those the lab gives any bell ringer (the role's factory
    arguments, `anno_drake.harness.roles`), so the class is itself a factory for the role.

    Args:
        plan: the planned motion.
        bell_center, waypoint_b: positions (m).
        tolerance: strike and return tolerance (m).
        end_time: no segment starts at or after it (s); then the arm finishes the segment it is
            on and holds still (mode DONE).
        command_hold: h (s), the plant step over which the station holds each command.
        config: the state machine's own settings.
        command_source: when given, the output `command_source` is declared for a PortSwitch
            whose inputs these are.

    Raises:
        ValueError: naming the argument, for a tolerance, end time or command hold that is
            not a finite number of the right sign, or a point that is not 3 finite numbers.
    """

    def __init__(
        self,
        plan: BellPlan,
        bell_center,
        waypoint_b,
        tolerance: float,
        end_time: float,
        command_hold: float = DEFAULT_COMMAND_HOLD,
        config: BellRingerConfig = BellRingerConfig(),
        command_source: CommandSourcePort | None = None,
    ):
        super().__init__()
        if not isinstance(config, BellRingerConfig):
            raise ValueError(f"config must be a BellRingerConfig, got {type(config).__name__}")
        self._config = config
        self._gain = float(config.position_gain)
        self._period = float(config.period)
        self._bell = _CheckPoint("bell_center", bell_center)
        self._b = _CheckPoint("waypoint_b", waypoint_b)
        self._tolerance = _CheckNumber("tolerance", tolerance, positive=True)
        self._end_time = _CheckNumber("end_time", end_time, positive=False)
        self._command = PlannedCommand(
            plan, _CheckNumber("command_hold", command_hold, positive=True), self._gain)
        # The quick resync check's tolerance, under the threshold by far more than its
        # rounding (where it says "within", the exact lag is too); None: never re-timed.
        self._on_plan_tolerance = (None if math.isinf(config.resync_threshold)
                                   else config.resync_threshold - 1e-9)
        self._ee_pose_port = self.DeclareVectorInputPort("ee_pose", 6)
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
        self._status_index = self.DeclareAbstractState(AbstractValue.Make(RingerStatus()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._Update)
        self.DeclareVectorOutputPort(
            "velocity_command", NUM_JOINTS, self._CalcVelocityCommand,
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket(),
                                   self._state_port.ticket(), self._ee_pose_port.ticket()},
        )
        self.DeclareVectorOutputPort("mode", 1, self._CalcMode,
                                     prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareVectorOutputPort("strike_count", 1, self._CalcStrikeCount,
                                     prerequisites_of_calc={self.all_state_ticket()})
        self._command_source = command_source
        if command_source is not None:
            self.DeclareAbstractOutputPort(
                "command_source", lambda: AbstractValue.Make(command_source.nominal),
                self._CalcCommandSource, prerequisites_of_calc={self.all_state_ticket()},
            )

    @property
    def config(self) -> BellRingerConfig:
        """The state machine's settings."""
        return self._config

    # The sequence of segments: 0 is the approach, odd ones go to the bell, even ones back.
    def _segment(self, index: int) -> SegmentCommand:
        return self._command.Segment(index)

    def _goal(self, index: int) -> list:
        return self._bell if index % 2 == 1 else self._b

    def NominalPlannedCommand(self) -> PiecewisePolynomial | None:
        """The planned part of the command (mean velocity over the step + K q_plan) over the run
        when every segment starts at its planned time: the approach at 0, then swings one after
        the other while they start before the end time, then holding the last point. None where
        a segment is not a piecewise cubic."""
        return self._command.Nominal(self._end_time)

    def Status(self, context: Context) -> RingerStatus:
        """The state machine's status in a context (strikes, mode...)."""
        return context.get_abstract_state(self._status_index).get_value()

    def _Update(self, context: Context, state: State):
        # (plain floats, as few calls into Drake as can be, and the distances only where the
        # mode needs them: this runs every period, nearly always to change nothing)
        status = context.get_abstract_state(self._status_index).get_value()
        now = context.get_time()
        p = self._ee_pose_port.Eval(context).tolist()  # (_distance reads the position)
        mode, segment, segment_start = status.mode, status.segment, status.segment_start
        armed = status.armed or _distance(p, self._b) <= self._tolerance
        strikes, on_schedule, resyncs = status.strikes, status.on_schedule, status.resyncs
        if mode == Mode.TO_BELL or mode == Mode.STRIKE:
            distance_to_bell = _distance(p, self._bell)
            if mode == Mode.TO_BELL and armed and distance_to_bell <= self._tolerance:
                mode, armed = Mode.STRIKE, False
                strikes = (*strikes, (now, distance_to_bell))
            elif mode == Mode.STRIKE and distance_to_bell < strikes[-1][1]:
                # Within tolerance (the strike's distance is): a closer approach to this strike.
                strikes = (*strikes[:-1], (strikes[-1][0], distance_to_bell))
        command = self._command.Segment(segment)
        duration = command.duration
        tolerance = self._on_plan_tolerance
        if (mode != Mode.DONE and now - segment_start < duration and tolerance is not None
                and not command.FollowedWithin(
                    now - segment_start, self._state_port.Eval(context).tolist()[:NUM_JOINTS],
                    tolerance)):
            # (not certainly within the threshold of the plan by the quick check in plain
            # floats: `_Resync` measures the lag exactly)
            retimed = self._Resync(segment, segment_start, now,
                                   self._state_port.Eval(context)[:NUM_JOINTS])
            if retimed is not None:
                segment_start, what = retimed
                on_schedule = False
                resyncs = (*resyncs, (now, what))
        if mode != Mode.DONE:
            planned_end = segment_start + duration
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
        if (mode == status.mode and segment == status.segment and armed == status.armed
                and segment_start == status.segment_start and strikes is status.strikes
                and on_schedule == status.on_schedule and resyncs is status.resyncs):
            # Most updates change nothing: say so, and Drake keeps the context (and the cached
            # velocity command) as it is.
            return _DID_NOTHING
        new = RingerStatus(mode, segment, segment_start, armed, strikes, on_schedule, resyncs)
        state.get_mutable_abstract_state(self._status_index).set_value(new)
        return _SUCCEEDED

    def _Resync(self, index: int, segment_start: float, now: float, q: np.ndarray):
        """(the segment's new start, what was done) when the arm is behind its plan by more than
        the threshold, else None.

        The new start puts the plan where the arm is: the time on the segment whose planned
        position is nearest the measured one (sampled, then refined between the neighbouring
        samples). The rest of the segment is then the plan itself, later, so within the
        limits the plan keeps; the feedback takes up what is left off the path.
        """
        if math.isinf(self._config.resync_threshold):
            return None
        plan = self._segment(index).segment
        elapsed = now - segment_start
        lag = np.abs(plan.value(elapsed) - q)
        if lag.max() <= self._config.resync_threshold:
            return None
        times = np.linspace(0.0, elapsed, _RESYNC_SAMPLES)
        distances = [float(np.abs(plan.value(t) - q).max()) for t in times]
        best = int(np.argmin(distances))
        low, high = times[max(best - 1, 0)], times[min(best + 1, len(times) - 1)]
        fine = np.linspace(low, high, 17)
        where = float(min(fine, key=lambda t: float(np.abs(plan.value(t) - q).max())))
        if elapsed - where <= self._period:
            return None  # not behind along the path: off it, which the feedback corrects
        joint = int(np.argmax(lag))
        return now - where, (
            f"segment {index}: joint {joint + 1} {lag[joint]:.3f} rad behind its plan at "
            f"{elapsed:.3f} s into the segment; re-timed to {where:.3f} s, "
            f"{elapsed - where:.3f} s later")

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

    def _CalcCommandSource(self, context: Context, output: AbstractValue) -> None:
        source = self._command_source
        output.set_value(source.nominal if self.Status(context).on_schedule else source.own)

    def _CalcMode(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self.Status(context).mode))

    def _CalcStrikeCount(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(len(self.Status(context).strikes)))


def MakeBellRinger(plan: BellPlan, bell_center, waypoint_b, tolerance: float, end_time: float,
                   command_hold: float = DEFAULT_COMMAND_HOLD,
                   config: BellRingerConfig = BellRingerConfig()) -> Diagram:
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

    Args:
        plan, bell_center, waypoint_b, tolerance, end_time, command_hold, config: as for
            `BellRinger`.

    Returns:
        The diagram, named "bell_ringer", with inputs `ee_pose`, `arm_state` and outputs
        `velocity_command`, `mode`, `strike_count`; its BellRinger (for `Status`) is its
        subsystem "state_machine". As a factory for `--use bell_ringer=...` it is the built-in.
    """
    if not isinstance(config, BellRingerConfig):
        raise ValueError(f"config must be a BellRingerConfig, got {type(config).__name__}")
    gain = config.position_gain
    hold = _CheckNumber("command_hold", command_hold, positive=True)
    planned = PlannedCommand(plan, hold, gain).Nominal(
        _CheckNumber("end_time", end_time, positive=False))
    builder = DiagramBuilder()
    arguments = (plan, bell_center, waypoint_b, tolerance, end_time, command_hold, config)
    if planned is None:
        ringer = builder.AddNamedSystem("state_machine", BellRinger(*arguments))
        builder.ExportInput(ringer.GetInputPort("ee_pose"), "ee_pose")
        builder.ExportInput(ringer.GetInputPort("arm_state"), "arm_state")
        builder.ExportOutput(ringer.GetOutputPort("velocity_command"), "velocity_command")
    else:
        # The switch's inputs first: the ringer's `command_source` output names them.
        switch = builder.AddNamedSystem("command_switch", PortSwitch(NUM_JOINTS))
        nominal_port = switch.DeclareInputPort("nominal")
        own_port = switch.DeclareInputPort("state_machine")
        ringer = builder.AddNamedSystem("state_machine", BellRinger(
            *arguments, command_source=CommandSourcePort(nominal=nominal_port.get_index(),
                                                         own=own_port.get_index())))
        builder.ExportInput(ringer.GetInputPort("ee_pose"), "ee_pose")
        arm_state = builder.ExportInput(ringer.GetInputPort("arm_state"), "arm_state")
        builder.Connect(ringer.GetOutputPort("velocity_command"), own_port)
        builder.Connect(ringer.GetOutputPort("command_source"),
                        switch.get_port_selector_input_port())
        source = builder.AddNamedSystem("nominal_planned_command", TrajectorySource(planned))
        identity = np.eye(NUM_JOINTS)
        feedback = builder.AddNamedSystem("position_feedback", MatrixGain(
            -float(gain) * np.hstack([identity, np.zeros_like(identity)])))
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
