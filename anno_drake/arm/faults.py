"""Faults injected into a run: a push, a locked joint, a frozen encoder, a dropped command.

A fault is a `FaultConfig`: its kind, when it starts (`time`, s of simulated time) and, where
it has one, how long it lasts (`duration`, s; `.inf` until the end of the run):

- `push`: a wrench pulse on one of the arm's links, `force` (N) and `torque` (N m) in the
  world frame at the link's origin, constant over [time, time + duration), through the plant's
  applied spatial force input (the station's `arm.applied_spatial_force`);
- `joint_lock`: the joint stops where it is at `time` and stays there (a jammed gear; Drake's
  joint locking in the plant, so that the joint's velocity is zero in every later step and the
  servo's torque on it goes into the lock), for the rest of the run;
- `encoder_freeze`: the joint's measured position stays what it was at `time` (and its
  measured velocity, which the encoder's counts give, is zero) for `duration`; the arm moves
  on, but whatever reads its state sees the joint standing still;
- `command_dropout`: the command channel delivers nothing for `duration` seconds from `time`:
  the arm gets the last command it received before the dropout (`hold: last`, as a
  controller listening to a topic keeps its last message) or zero (`hold: zero`, as a
  controller with a command timeout stops).

Faults are deterministic: they need no random numbers, so a run with faults is reproduced
exactly by the same configuration (and the realism profile's seed, for its own noise).

`AddFaults` puts the systems between a station and the system that commands it; the locks
are applied by `AdvanceWithJointLocks` while the simulation is advanced.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce, MultibodyPlant
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    OutputPort,
)

from anno_drake.arm.kinematics import fk, transform_to_pose
from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.common.yaml_config import ScenarioError

FAULT_KINDS = ("push", "joint_lock", "encoder_freeze", "command_dropout")
DROPOUT_HOLDS = ("last", "zero")
ARM_LINKS = ("link1", "link2", "link3", "link4", "link5", "link6")
# A periodic event whose period is longer than any run fires once, at its offset: how a fault
# system takes its snapshot at the fault's time without an event at every step.
_ONCE = 1e9


@dataclass
class FaultConfig:
    """One fault (see the module docstring for what each kind does).

    Attributes:
        kind: "push", "joint_lock", "encoder_freeze" or "command_dropout".
        time: when the fault starts (s of simulated time, >= 0).
        duration: how long it lasts (s, > 0; `.inf`, the default, until the end of the run).
            A push needs a finite one; a lock lasts to the end (only `.inf` is accepted).
        joint: the joint that locks or whose encoder freezes (1 to 6).
        link: the link a push acts on ("link1" ... "link6").
        force: the push's force [x, y, z] in the world frame (N), at the link's origin.
        torque: the push's torque [x, y, z] in the world frame (N m).
        hold: what a command dropout delivers: "last" (the last command before it) or "zero".
    """

    kind: str = "push"
    time: float = 0.0
    duration: float = math.inf
    joint: int = 1
    link: str = "link6"
    force: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    torque: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    hold: str = "last"

    @property
    def end_time(self) -> float:
        """When the fault ends (s; inf for one that lasts to the end of the run)."""
        return self.time + self.duration

    def check(self, name: str = "fault") -> None:
        """Raises ScenarioError (a ValueError) in one line naming the first bad field.

        Args:
            name: the fault's name in its config, for the messages ("realism.faults[0]").
        """
        if self.kind not in FAULT_KINDS:
            listed = ", ".join(repr(kind) for kind in FAULT_KINDS)
            raise ScenarioError(f"{name}.kind must be one of {listed}, got {self.kind!r}")
        time = _Float(self.time)
        if time is None or not (math.isfinite(time) and time >= 0.0):
            raise ScenarioError(
                f"{name}.time must be a finite time >= 0 (s), got {self.time!r}")
        duration = _Float(self.duration)
        if duration is None or math.isnan(duration) or duration <= 0.0:
            raise ScenarioError(
                f"{name}.duration must be a positive time (s; .inf for the rest of the run), "
                f"got {self.duration!r}")
        if self.kind == "push" and not math.isfinite(duration):
            raise ScenarioError(
                f"{name}.duration of a push must be finite (s), got {self.duration!r}")
        if self.kind == "joint_lock" and math.isfinite(duration):
            raise ScenarioError(
                f"{name}.duration of a joint_lock cannot be set (a locked joint stays locked), "
                f"got {self.duration!r}")
        if self.kind in ("joint_lock", "encoder_freeze"):
            joint = self.joint
            if isinstance(joint, bool) or not isinstance(joint, (int, np.integer)) or not (
                    1 <= joint <= NUM_JOINTS):
                raise ScenarioError(
                    f"{name}.joint must be a joint number 1 to {NUM_JOINTS}, got {joint!r}")
        if self.kind == "push":
            if self.link not in ARM_LINKS:
                raise ScenarioError(
                    f"{name}.link must be one of the arm's moving links ({', '.join(ARM_LINKS)})"
                    f", got {self.link!r}")
            for key in ("force", "torque"):
                values = _Vector3(getattr(self, key))
                if values is None:
                    raise ScenarioError(
                        f"{name}.{key} must be 3 finite numbers (world frame), got "
                        f"{getattr(self, key)!r}")
        if self.kind == "command_dropout" and self.hold not in DROPOUT_HOLDS:
            listed = ", ".join(repr(hold) for hold in DROPOUT_HOLDS)
            raise ScenarioError(f"{name}.hold must be one of {listed}, got {self.hold!r}")

    def Describe(self) -> str:
        """The fault in words, as the run's events name it ("joint 2 locks")."""
        if self.kind == "push":
            force = ", ".join(f"{value:g}" for value in self.force)
            torque = ", ".join(f"{value:g}" for value in self.torque)
            return (f"a push on {self.link} for {self.duration:g} s: force ({force}) N, "
                    f"torque ({torque}) N m")
        if self.kind == "joint_lock":
            return f"joint {self.joint} locks"
        lasting = "" if math.isinf(self.duration) else f" for {self.duration:g} s"
        if self.kind == "encoder_freeze":
            return f"the encoder of joint {self.joint} freezes{lasting}"
        return f"the command drops out{lasting} (the arm gets {self._HoldWords()})"

    def _HoldWords(self) -> str:
        return "its last command" if self.hold == "last" else "zero"


def _Float(value) -> float | None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return None
    return float(value)


def _Vector3(value) -> np.ndarray | None:
    try:
        values = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        return None
    return values


def CheckFaults(faults: Sequence[FaultConfig], name: str = "faults") -> None:
    """Checks a list of faults; raises ScenarioError naming the first bad one by its index.

    Args:
        faults: the faults.
        name: the list's name in its config, for the messages ("realism.faults").
    """
    if not isinstance(faults, (list, tuple)):
        raise ScenarioError(f"{name} must be a list of faults, got {type(faults).__name__}")
    for index, fault in enumerate(faults):
        if not isinstance(fault, FaultConfig):
            raise ScenarioError(
                f"{name}[{index}] must be a FaultConfig, got {type(fault).__name__}")
        fault.check(f"{name}[{index}]")


def ScenarioFaults(scenario) -> list:
    """The faults of a scenario's realism profile (none where it lists none)."""
    realism = getattr(scenario, "realism", None)
    return list(getattr(realism, "faults", None) or [])


def FaultEvents(faults: Sequence[FaultConfig], end_time: float) -> list[dict]:
    """The faults that start before `end_time`, as a run's events: {time, kind: "fault",
    detail}, in order of time."""
    return [{"time": float(fault.time), "kind": "fault", "detail": fault.Describe()}
            for fault in sorted(faults, key=lambda fault: fault.time) if fault.time < end_time]


class ExternalPush(LeafSystem):
    """The pushes of a run as the plant's applied spatial forces.

    Output `applied_spatial_force`: a list of Drake's `ExternallyAppliedSpatialForce`, one per
    push active at the time (time <= t < time + duration), for the plant's
    `get_applied_spatial_force_input_port()`.

    Args:
        plant: the station's plant (the links are looked up in its model "anno").
        pushes: FaultConfigs of kind "push", checked.
    """

    def __init__(self, plant: MultibodyPlant, pushes: Sequence[FaultConfig]):
        super().__init__()
        arm = plant.GetModelInstanceByName("anno")
        self._pushes = []
        for push in pushes:
            applied = ExternallyAppliedSpatialForce()
            applied.body_index = plant.GetBodyByName(push.link, arm).index()
            applied.p_BoBq_B = np.zeros(3)
            applied.F_Bq_W = SpatialForce(tau=np.asarray(push.torque, dtype=float),
                                          f=np.asarray(push.force, dtype=float))
            self._pushes.append((float(push.time), float(push.end_time), applied))
        self.DeclareAbstractOutputPort(
            "applied_spatial_force",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._CalcForces, prerequisites_of_calc={self.time_ticket()})

    def _CalcForces(self, context: Context, output: AbstractValue) -> None:
        now = context.get_time()
        output.set_value([applied for start, end, applied in self._pushes if start <= now < end])


class _Snapshot(LeafSystem):
    """A pass-through that, from a time on, gives a snapshot of its input instead.

    Discrete state [taken; value], taken once at `start` (a periodic event that fires once);
    from the step after it until `end` the output is `Replace(value, input)`, else the input.
    """

    def __init__(self, size: int, start: float, end: float, port_name: str):
        super().__init__()
        self._start, self._end, self._size = float(start), float(end), size
        self._input = self.DeclareVectorInputPort(port_name, size)
        self._state = self.DeclareDiscreteState(size + 1)
        self.DeclarePeriodicDiscreteUpdateEvent(_ONCE, self._start, self._Take)
        self.DeclareVectorOutputPort(
            port_name, size, self._CalcOutput,
            prerequisites_of_calc={self.time_ticket(), self.xd_ticket(), self._input.ticket()})

    def _Take(self, context: Context, state) -> None:
        value = state.get_mutable_vector()
        value.SetAtIndex(0, 1.0)
        value.get_mutable_value()[1:] = self._input.Eval(context)

    def _Snapshot(self, context: Context) -> np.ndarray | None:
        stored = context.get_discrete_state_vector().value()
        if stored[0] == 0.0 or context.get_time() >= self._end:
            return None
        return stored[1:]

    def _CalcOutput(self, context: Context, output: BasicVector) -> None:
        value = self._input.Eval(context)
        snapshot = self._Snapshot(context)
        output.SetFromVector(value if snapshot is None else self.Replace(snapshot, value))

    def Replace(self, snapshot: np.ndarray, value: np.ndarray) -> np.ndarray:
        """What the output is while the fault lasts."""
        return snapshot


class EncoderFreeze(_Snapshot):
    """A joint's encoder frozen: input `state` ([q; v], 12), output `state`, the same but for
    the joint's position, held at its value at the fault's time, and its velocity, zero.

    Args:
        fault: a checked FaultConfig of kind "encoder_freeze".
    """

    def __init__(self, fault: FaultConfig):
        super().__init__(2 * NUM_JOINTS, fault.time, fault.end_time, "state")
        self._joint = int(fault.joint) - 1

    def Replace(self, snapshot: np.ndarray, value: np.ndarray) -> np.ndarray:
        measured = np.array(value)
        measured[self._joint] = snapshot[self._joint]
        measured[NUM_JOINTS + self._joint] = 0.0
        return measured


class CommandDropout(_Snapshot):
    """A command channel dropping out: input `command` (6), output `command`, which while the
    dropout lasts is the command received at its start (hold "last") or zero (hold "zero").

    Args:
        fault: a checked FaultConfig of kind "command_dropout".
    """

    def __init__(self, fault: FaultConfig):
        super().__init__(NUM_JOINTS, fault.time, fault.end_time, "command")
        self._zero = fault.hold == "zero"

    def Replace(self, snapshot: np.ndarray, value: np.ndarray) -> np.ndarray:
        return np.zeros(NUM_JOINTS) if self._zero else snapshot


class EePoseFromState(LeafSystem):
    """The ee pose `[x, y, z, roll, pitch, yaw]` from a measured state's q (the closed-form fk):
    what a controller that reads a frozen encoder believes the ee to be. Input `state` (12),
    output `ee_pose` (6)."""

    def __init__(self):
        super().__init__()
        self._state = self.DeclareVectorInputPort("state", 2 * NUM_JOINTS)
        self.DeclareVectorOutputPort("ee_pose", 6, self._CalcPose,
                                     prerequisites_of_calc={self._state.ticket()})

    def _CalcPose(self, context: Context, output: BasicVector) -> None:
        q = self._state.Eval(context)[:NUM_JOINTS]
        output.SetFromVector(transform_to_pose(fk(q)))


@dataclass
class FaultPorts:
    """Where a lab connects its controller once the faults are in place.

    Attributes:
        state: the measured `[q; v]` as the controller sees it (the station's
            `arm.state_estimated`, or a frozen encoder's view of it).
        ee_pose: the measured ee pose as the controller sees it.
        command: the input the controller's command goes to (the station's command input,
            or a dropout's in front of it).
        joint_locks: the locks, for `AdvanceWithJointLocks`.
        faults: every fault, checked.
    """

    state: OutputPort
    ee_pose: OutputPort
    command: object
    joint_locks: list = field(default_factory=list)
    faults: list = field(default_factory=list)


def AddFaults(builder: DiagramBuilder, station: Diagram, faults: Sequence[FaultConfig] = (),
              command_port: str = "arm.velocity") -> FaultPorts:
    """Adds the fault systems around a station (nothing, for no faults).

    Args:
        builder: the lab's builder, the station already in it.
        station: the arm station (`MakeArmStation`).
        faults: the run's faults; checked here.
        command_port: the station's command input.

    Returns:
        The ports to connect the controller to (`FaultPorts`).

    Raises:
        ScenarioError: naming the first bad fault.
    """
    faults = list(faults)
    CheckFaults(faults)
    state = station.GetOutputPort("arm.state_estimated")
    ee_pose = station.GetOutputPort("arm.ee_pose_measured")
    command = station.GetInputPort(command_port)
    pushes = [fault for fault in faults if fault.kind == "push"]
    if pushes:
        push = builder.AddNamedSystem("fault_push", ExternalPush(station.plant(), pushes))
        builder.Connect(push.get_output_port(), station.GetInputPort("arm.applied_spatial_force"))
    freezes = [fault for fault in faults if fault.kind == "encoder_freeze"]
    for index, fault in enumerate(freezes):
        freeze = builder.AddNamedSystem(f"fault_encoder_freeze_{index}", EncoderFreeze(fault))
        builder.Connect(state, freeze.get_input_port())
        state = freeze.get_output_port()
    if freezes:
        pose = builder.AddNamedSystem("fault_ee_pose", EePoseFromState())
        builder.Connect(state, pose.get_input_port())
        ee_pose = pose.get_output_port()
    dropouts = [fault for fault in faults if fault.kind == "command_dropout"]
    for index, fault in enumerate(dropouts):
        dropout = builder.AddNamedSystem(f"fault_command_dropout_{index}", CommandDropout(fault))
        builder.Connect(dropout.get_output_port(), command)
        command = dropout.get_input_port()
    locks = sorted((float(fault.time), int(fault.joint)) for fault in faults
                    if fault.kind == "joint_lock")
    return FaultPorts(state, ee_pose, command, locks, faults)


def LockJoint(station: Diagram, root_context: Context, joint: int) -> None:
    """Locks one of the arm's joints (1 to 6) where it is, in a root context of a diagram
    holding the station (Drake's `Joint.Lock`: the joint's velocity is zero from then on)."""
    plant = station.plant()
    arm = plant.GetModelInstanceByName("anno")
    plant.GetJointByName(f"joint{joint}", arm).Lock(plant.GetMyMutableContextFromRoot(root_context))


def AdvanceWithJointLocks(advance: Callable[[float], None], station: Diagram, root_context,
                          joint_locks, end_time: float) -> None:
    """Advances a simulation to `end_time`, locking each joint at its time on the way.

    Args:
        advance: advances the simulation to a time (s), e.g. the lab's watched advance.
        station: the station in the simulated diagram.
        root_context: the simulator's context.
        joint_locks: [(time, joint)], from `AddFaults`.
        end_time: where to stop (s).
    """
    for time, joint in sorted(joint_locks):
        if time >= end_time:
            break
        if time > root_context.get_time():
            advance(time)
        LockJoint(station, root_context, joint)
    advance(end_time)
