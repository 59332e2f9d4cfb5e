"""The safety stop between a lab's controller and the arm: a predicted collision or a joint
fault brings the arm to a controlled stop, and the event is recorded.

`SafetySupervisor` checks, every `period`:

- the clearance ahead (Lab 5, with a scene): the arm's measured q moved on for `horizon`
  seconds at its measured velocity, and SceneGraph's signed distances there between the arm's
  links and the scene (the obstacle, and links 2 to 6 against the table). Below the margin,
  the arm is stopped. The joints' accelerations are small next to their velocities over so
  short a horizon, so the straight-line prediction is where the arm will be, and a stop at the
  arm's deceleration takes less than the horizon: the arm comes to rest before it reaches the
  pose that was predicted too close. A check whose predicted pose is so close to one measured
  clear that no distance can be under the margin (`anno_drake.bell.monitor.MotionBound`)
  asks SceneGraph for nothing: its answer is known.
- a joint fault: a joint's measured velocity falls short of the velocity its servo is
  commanded (`desired_state`'s) by more than `fault_velocity_threshold`, realising less than
  half of it, at every check for `fault_time`. A servo that tracks its reference moves at its
  commanded speed, a constant lag included; soft servos sagging under gravity move faster, not
  slower; a push throws the arm off its speed only while the push starts and ends (during it
  the servo holds the arm deflected but moving on); a locked joint, or an encoder that no
  longer counts, reads zero however fast the joint is commanded.

The stop ramps the velocity command from what the arm was commanded when it fired down to zero,
every joint together, at `stop_deceleration` (within the station's own limit on the command's
change), then holds zero: the arm stands still where it stopped. The lab's own command passes
through unchanged until then, through a PortSwitch (no Python in the command's path at every
step while nothing has happened).
"""

import math
import operator
from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    EventStatus,
    InputPortIndex,
    LeafSystem,
    OutputPort,
    State,
)
from pydrake.systems.primitives import PortSwitch

from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.station import (
    DEFAULT_COMMAND_ACCELERATION_LIMIT,
    DEFAULT_DAMPING_RATIO,
    DEFAULT_SERVO_FREQUENCY,
    MakeArmControlPlant,
)
from anno_drake.bell.monitor import (
    CERTIFYING_RANGE,
    DISTANCE_SLACK,
    ArmFirst,
    GeometryLabel,
    MotionBound,
)

# Checks every 20 ms: a stop from the arm's top speed (3 rad/s) at its deceleration takes 50 ms,
# and the check's period adds to it.
DEFAULT_SAFETY_PERIOD = 0.02
# Looks as far ahead as the longest stop plus a period and a margin.
DEFAULT_HORIZON = 0.08
# A joint that tracks its servo's command moves at its speed to far better than this (rad/s) ...
DEFAULT_FAULT_VELOCITY_THRESHOLD = 0.05
# ... except for a few servo time constants after a disturbance (s).
DEFAULT_FAULT_TIME = 0.1

# The event kinds a run's `events` may hold (each {time, kind, detail}).
EVENT_KINDS = {
    "fault": "a fault injected into the run (its configuration)",
    "safety_stop": "the clearance predicted a short horizon ahead fell below the margin: "
                   "the arm was stopped",
    "joint_fault": "a joint's commanded and measured motion disagreed (a locked joint or a "
                   "frozen encoder): the arm was stopped",
    "resync": "the arm fell behind its plan: the ringer re-timed the rest of the segment from "
              "the measured state",
    "collision": "the collision monitor found the arm in penetration",
}
# The kinds that mean the arm was stopped.
STOP_KINDS = ("safety_stop", "joint_fault")
# No joint off its commanded speed.
_ALL_AGREE = (None,) * NUM_JOINTS
# What a check returns, made once: most checks find nothing, and a new EventStatus per check
# is one more call into Drake.
_DID_NOTHING = EventStatus.DidNothing()
_SUCCEEDED = EventStatus.Succeeded()


@dataclass(frozen=True)
class SafetyConfig:
    """The safety stop's settings.

    Attributes:
        period: how often it checks (s), positive.
        horizon: how far ahead the clearance is predicted (s), positive.
        stop_deceleration: the stop's deceleration (rad/s^2) of the fastest joint, positive;
            by default the station's limit on its command's change.
        fault_velocity_threshold: how far a joint's measured velocity may be from its servo's
            commanded one (rad/s), positive ...
        fault_time: ... for longer than this (s), positive.
        enabled: false turns the stop off (the events are then not detected either).
    """

    period: float = DEFAULT_SAFETY_PERIOD
    horizon: float = DEFAULT_HORIZON
    stop_deceleration: float = DEFAULT_COMMAND_ACCELERATION_LIMIT
    fault_velocity_threshold: float = DEFAULT_FAULT_VELOCITY_THRESHOLD
    fault_time: float = DEFAULT_FAULT_TIME
    enabled: bool = True

    def __post_init__(self):
        for name in ("period", "horizon", "stop_deceleration", "fault_velocity_threshold",
                     "fault_time"):
            value = getattr(self, name)
            is_number = (isinstance(value, (int, float, np.floating, np.integer))
                         and not isinstance(value, bool))
            if not (is_number and math.isfinite(value) and value > 0):
                raise ValueError(f"safety.{name} must be a positive number, got {value!r}")
        if not isinstance(self.enabled, bool):
            raise ValueError(f"safety.enabled must be true or false, got {self.enabled!r}")


def ServoDampingRate(realism, q) -> float:
    """How fast (1/s) the arm's servos damp a joint's motion, the slowest joint's.

    The ideal station's computed torque: zeta omega. A PID servo on effort: kd_j / (2 M_jj),
    its derivative gain over twice the joint's inertia (the nominal model's, at q).

    Args:
        realism: the scenario's `RealismConfig` (None: the ideal station).
        q: the arm's pose (rad).
    """
    if realism is None or realism.servo != "pid":
        return DEFAULT_DAMPING_RATIO * DEFAULT_SERVO_FREQUENCY
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, dtype=float))
    inertia = np.diag(plant.CalcMassMatrix(context))
    return float(np.min(np.asarray(realism.pid.kd, dtype=float) / (2.0 * inertia)))


def SafetyConfigFor(realism, q) -> SafetyConfig:
    """The default settings for the arm's servos: a joint must stay off its speed for longer
    than its servo takes to settle after a push (four damping times) before it counts as
    stuck, and never less than `DEFAULT_FAULT_TIME`.

    Args:
        realism: the scenario's `RealismConfig` (None: the ideal station).
        q: the arm's start pose (rad).
    """
    settle = 4.0 / ServoDampingRate(realism, q)
    return SafetyConfig(fault_time=max(DEFAULT_FAULT_TIME, settle))


@dataclass(frozen=True)
class SafetyEvent:
    """Something the safety stop saw.

    Attributes:
        time: when (s of simulated time).
        kind: one of `EVENT_KINDS`.
        detail: what, in words (the geometries and the clearance, or the joint).
    """

    time: float
    kind: str
    detail: str

    def AsDict(self) -> dict:
        """{time, kind, detail}, as a run's JSON lists events."""
        return {"time": self.time, "kind": self.kind, "detail": self.detail}


@dataclass(frozen=True)
class SafetyStatus:
    """The supervisor's abstract state (immutable).

    Attributes:
        stopped: the arm is being (or has been) stopped.
        stop_time: when the stop started (s).
        stop_from: the velocity command the stop ramps down from (rad/s, per joint).
        stop_duration: how long the ramp takes (s).
        disagreeing: per joint, since when its measured velocity has been off its commanded
            one at every check (None: it is not).
        events: the SafetyEvents so far.
    """

    stopped: bool = False
    stop_time: float = 0.0
    stop_from: tuple = (0.0,) * NUM_JOINTS
    stop_duration: float = 0.0
    disagreeing: tuple = _ALL_AGREE
    events: tuple = ()

    def __deepcopy__(self, memo):
        # Drake copies abstract state around every update; an immutable value can be shared.
        return self


class SafetySupervisor(LeafSystem):
    """Decides when the arm must stop, and commands the stop.

    Ports:
        input `arm_state`: the measured [q; v] (12), as the controller sees it.
        input `desired_state`: the station's servo reference [q_ref; u_prev] (12).
        output `stop_command`: the stop's velocity command (6, rad/s).
        output `command_source`: which input of the PortSwitch passes: the lab's command until
            a stop, then `stop_command`.
        output `stopped`: 1 once stopped, else 0.

    Args:
        config: the settings.
        command_input, stop_input: the switch's input indices for the lab's command and the
            stop's.
        geometry: a `Lab5Geometry` of the scene for the clearance check (None: no clearance
            check, only the joint faults).
        clearance_margin: the least clearance (m) the prediction must keep.
    """

    def __init__(self, config: SafetyConfig, command_input: InputPortIndex,
                 stop_input: InputPortIndex, geometry=None, clearance_margin: float = 0.0):
        super().__init__()
        self._config = config
        self._command_input, self._stop_input = command_input, stop_input
        self._geometry = geometry
        self._margin = float(clearance_margin)
        if geometry is not None and not (math.isfinite(self._margin) and self._margin > 0):
            raise ValueError(f"clearance_margin must be a positive number (m), got "
                             f"{clearance_margin!r}")
        if geometry is not None:
            query_port = geometry.plant.get_geometry_query_input_port()
            self._copy = (geometry.plant, geometry.plant_context, query_port)
            self._bound = MotionBound(geometry.plant,
                                      query_port.Eval(geometry.plant_context).inspector())
            self._certifying_range = self._margin + CERTIFYING_RANGE
            # The last predicted pose measured, how far from it the arm is certain to keep the
            # margin, and its least clearance (up to the certifying range): functions of the
            # pose alone, so they hold for every context.
            self._measured = None
            # MotionBound's reaches, for the check that runs at every period (inf where the
            # bound does not cover the plant: inf * |dq| is then never <= a radius, nor is the
            # nan of inf * 0, so nothing is certified).
            self._reaches = self._bound.reaches
        self._threshold = float(config.fault_velocity_threshold)
        self._horizon = float(config.horizon)
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
        self._desired_port = self.DeclareVectorInputPort("desired_state", 2 * NUM_JOINTS)
        self._status_index = self.DeclareAbstractState(AbstractValue.Make(SafetyStatus()))
        if config.enabled:
            self.DeclarePeriodicUnrestrictedUpdateEvent(float(config.period), 0.0, self._Update)
        self.DeclareVectorOutputPort(
            "stop_command", NUM_JOINTS, self._CalcStopCommand,
            prerequisites_of_calc={self.time_ticket(), self.all_state_ticket()})
        self.DeclareAbstractOutputPort(
            "command_source", lambda: AbstractValue.Make(command_input),
            self._CalcCommandSource, prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareVectorOutputPort("stopped", 1, self._CalcStopped,
                                     prerequisites_of_calc={self.all_state_ticket()})

    @property
    def config(self) -> SafetyConfig:
        """The settings."""
        return self._config

    def Status(self, context: Context) -> SafetyStatus:
        """The supervisor's status in a context (its events, whether it stopped)."""
        return context.get_abstract_state(self._status_index).get_value()

    def _Update(self, context: Context, state: State):
        # (plain floats, as few calls into Drake and Python operations as can be: this runs
        # every period, nearly always to find nothing; numpy's overhead on 6-vectors would
        # dominate it)
        status = context.get_abstract_state(self._status_index).get_value()
        if status.stopped:
            return _DID_NOTHING
        measured = self._state_port.Eval(context).tolist()
        commanded = self._desired_port.Eval(context).tolist()[NUM_JOINTS:]
        q, v = measured[:NUM_JOINTS], measured[NUM_JOINTS:]
        if max(map(abs, map(operator.sub, v, commanded))) <= self._threshold:
            disagreeing, event = _ALL_AGREE, None  # every joint at its speed: as nearly always
        else:
            now = context.get_time()
            disagreeing = self._Disagreeing(status.disagreeing, now, v, commanded)
            event = self._JointFault(disagreeing, now, v, commanded)
        if event is None and self._geometry is not None:
            # The clearance predicted `horizon` ahead: the memo's check (so close to a pose
            # measured clear that no distance can be under the margin, see
            # `anno_drake.bell.monitor.MotionBound`), then a measurement only where it does not
            # certify the predicted pose.
            predicted = list(map(operator.add, q, map(self._horizon.__mul__, v)))
            memo = self._measured
            if memo is None:
                event = self._MeasureClearance(context, predicted, None)
            else:
                moved = sum(map(operator.mul, self._reaches,
                                map(abs, map(operator.sub, predicted, memo[0]))))
                if not moved <= memo[1]:
                    event = self._MeasureClearance(context, predicted, moved)
        if event is not None:
            new = self._Stop(status, event.time, np.asarray(commanded), event)
        elif disagreeing is status.disagreeing or disagreeing == status.disagreeing:
            return _DID_NOTHING
        else:
            new = SafetyStatus(disagreeing=disagreeing, events=status.events)
        state.get_mutable_abstract_state(self._status_index).set_value(new)
        return _SUCCEEDED

    def _Disagreeing(self, since: tuple, now: float, v: list, commanded: list) -> tuple:
        threshold = self._config.fault_velocity_threshold
        # Off its commanded speed and realising less than half of it (or going the other way):
        # a joint that does not follow. One that goes faster (an arm sagging under gravity on
        # soft servos) is not stuck.
        off = [abs(speed - command) > threshold and speed * command < 0.5 * command**2
               for speed, command in zip(v, commanded)]
        if not any(off):
            return _ALL_AGREE  # as nearly always: one tuple, compared by identity
        return tuple((start if start is not None else now) if joint_off else None
                     for start, joint_off in zip(since, off))

    def _JointFault(self, disagreeing: tuple, now: float, v: list, commanded: list):
        lasting = [joint for joint, start in enumerate(disagreeing)
                   if start is not None and now - start >= self._config.fault_time - 1e-9]
        if not lasting:
            return None
        # Which joint: the one that moves least of the speed it is commanded. A stuck joint
        # moves none of it; the servo's torques meant for it then throw the others about, and
        # those are off their speeds too.
        joint = min(lasting, key=lambda joint: abs(v[joint]) / max(abs(commanded[joint]), 1e-12))
        return SafetyEvent(now, "joint_fault", (
            f"joint {joint + 1}: measured at {v[joint]:.3f} rad/s while commanded "
            f"{commanded[joint]:.3f} rad/s, off by more than "
            f"{self._config.fault_velocity_threshold:g} rad/s for "
            f"{now - disagreeing[joint]:.2f} s: a locked joint or a frozen encoder"))

    def _MeasureClearance(self, context: Context, predicted: list, moved: float | None):
        """Measures the clearance at the predicted pose, remembers it for the checks after,
        and returns the safety_stop event where it is under the margin, else None.

        Args:
            moved: the bound on the motion from the last pose measured to this one (None: none
                was measured yet).
        """
        horizon = self._config.horizon
        measured = self._measured
        plant, plant_context, query_port = self._copy
        plant.SetPositions(plant_context, predicted)
        query = query_port.Eval(plant_context)
        base_ids = self._geometry.base_ids
        closest, least = None, self._certifying_range
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self._certifying_range):
            # (the distance first: a pair's ids cost Python more)
            if pair.distance < least and not (pair.id_A in base_ids or pair.id_B in base_ids):
                closest, least = pair, pair.distance  # (the base does not move: not counted)
        # How far the arm may move from here and still be certain to keep the margin; nothing
        # where this least clearance disagrees with the last one by more than the motion allows
        # (SceneGraph's iterative distance can slip, see `anno_drake.bell.monitor`).
        # (`DistancesConsistent` for the one distance, written out: this runs at every
        # measurement; `MotionBound.Moved`'s inf where the bound does not cover the plant)
        certain = measured is None or abs(least - measured[2]) <= (
            (moved if self._bound.covers else math.inf) + DISTANCE_SLACK)
        self._measured = (predicted,
                          least - self._margin - DISTANCE_SLACK if certain else -math.inf, least)
        if least >= self._margin:
            return None
        inspector = query.inspector()
        names = ArmFirst(GeometryLabel(inspector, closest.id_A),
                         GeometryLabel(inspector, closest.id_B))
        return SafetyEvent(context.get_time(), "safety_stop", (
            f"{names[0]} - {names[1]}: clearance {closest.distance:.4f} m predicted "
            f"{horizon:g} s ahead at the current velocity, under the margin "
            f"{self._margin:g} m"))

    def _Stop(self, status: SafetyStatus, now: float, commanded: np.ndarray,
              event: SafetyEvent) -> SafetyStatus:
        fastest = float(np.max(np.abs(commanded)))
        duration = fastest / self._config.stop_deceleration
        detail = f"{event.detail}; stopping in {duration:.3f} s"
        return SafetyStatus(True, now, tuple(commanded.tolist()), duration, status.disagreeing,
                            (*status.events, SafetyEvent(event.time, event.kind, detail)))

    def _CalcStopCommand(self, context: Context, output: BasicVector) -> None:
        status = self.Status(context)
        if not status.stopped or status.stop_duration <= 0.0:
            output.SetFromVector(np.zeros(NUM_JOINTS))
            return
        remaining = max(0.0, 1.0 - (context.get_time() - status.stop_time) / status.stop_duration)
        output.SetFromVector(remaining * np.asarray(status.stop_from))

    def _CalcCommandSource(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self._stop_input if self.Status(context).stopped
                         else self._command_input)

    def _CalcStopped(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, 1.0 if self.Status(context).stopped else 0.0)


@dataclass
class SafetyStop:
    """The safety stop as a lab wires it.

    Attributes:
        supervisor: the SafetySupervisor (for `Status`).
        command: the input the lab's own velocity command goes to.
        output: the command to send on to the arm.
    """

    supervisor: SafetySupervisor
    command: object
    output: OutputPort


def AddSafetyStop(builder: DiagramBuilder, config: SafetyConfig, arm_state: OutputPort,
                  desired_state: OutputPort, geometry=None,
                  clearance_margin: float = 0.0) -> SafetyStop:
    """Adds the supervisor and its switch to a lab's builder.

    Args:
        builder: the lab's builder.
        config: the settings.
        arm_state: the measured [q; v] as the controller sees it.
        desired_state: the station's `arm.desired_state`.
        geometry, clearance_margin: as for `SafetySupervisor`.

    Returns:
        The SafetyStop: connect the lab's command to `command` and `output` to the arm.
    """
    switch = builder.AddNamedSystem("safety_switch", PortSwitch(NUM_JOINTS))
    command = switch.DeclareInputPort("command")
    stop = switch.DeclareInputPort("stop")
    supervisor = builder.AddNamedSystem("safety_supervisor", SafetySupervisor(
        config, command.get_index(), stop.get_index(), geometry, clearance_margin))
    builder.Connect(arm_state, supervisor.GetInputPort("arm_state"))
    builder.Connect(desired_state, supervisor.GetInputPort("desired_state"))
    builder.Connect(supervisor.GetOutputPort("stop_command"), stop)
    builder.Connect(supervisor.GetOutputPort("command_source"),
                    switch.get_port_selector_input_port())
    return SafetyStop(supervisor, command, switch.get_output_port())
