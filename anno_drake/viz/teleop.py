"""Jogging the arm from Meshcat sliders, as the course's students did with RViz's markers.

`MakeTeleopDiagram` puts the arm station (position interface) and a Meshcat view in one
diagram with `TeleopSliders`, a system that reads the sliders of the Meshcat page:

- six joint sliders, each spanning its joint's limits;
- six ee pose sliders, x, y, z (m) and roll, pitch, yaw (rad), with R = Rz(yaw) Ry(pitch)
  Rx(roll) as everywhere in the project;
- a mode slider: 0 drives the arm from the joint sliders, 1 from the pose sliders through the
  closed-form IK (the branch nearest to the arm's current command, so that a pose moved a
  little moves the joints a little).

The sliders of the mode not in use follow the arm (in joint mode the pose sliders show the ee
pose, in pose mode the joint sliders show the IK's joints), and a few lines under the sliders
show the ee pose, the IK branch the arm is on, the joint nearest to its limit and whether the
pose asked for is reachable. A target the arm cannot reach leaves the arm where it is, says so
in those lines and turns the target's marker red.

`main` is the command line: `python diagrams/teleop.py` prints the page's URL and runs until
Ctrl-C, the page's Stop button, or `--duration` seconds.
"""

import argparse
import math
import sys
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem

from anno_drake.arm.kinematics import (
    FOREARM_LENGTH,
    JOINT_OFFSETS,
    SHOULDER_HEIGHT,
    TOOL_LENGTH,
    UPPER_ARM_LENGTH,
    UnreachablePoseError,
    fk,
    ik_all,
    ik_nearest,
    pose_to_transform,
    transform_to_pose,
)
from anno_drake.arm.limits import NUM_JOINTS, POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.station import (
    ARM_MODEL_NAME,
    MakeArmControlPlant,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)
from anno_drake.viz.recording import AimCamera, StartMeshcat

HOME = np.zeros(NUM_JOINTS)
# How often the sliders are read (s): quicker than a hand moves a slider, and the position
# interface smooths each new command into a move within the velocity limit.
DEFAULT_UPDATE_PERIOD = 0.02
# Slider resolution (rad for joints and angles, m for positions).
SLIDER_STEP = 1e-3

MODE_SLIDER = "mode: 0 joints, 1 pose"
JOINT_SLIDERS = tuple(f"q{joint + 1} (rad)" for joint in range(NUM_JOINTS))
POSE_SLIDERS = ("x (m)", "y (m)", "z (m)", "roll (rad)", "pitch (rad)", "yaw (rad)")
# The pose sliders' ranges: the ee stays within shoulder-to-wrist plus tool length (0.509 m)
# of the shoulder, 0.284 m above the base; roll and yaw go all the way round, pitch is in
# [-pi/2, pi/2] as `transform_to_pose` gives it.
POSE_RANGES = ((-0.55, 0.55), (-0.55, 0.55), (-0.25, 0.8),
               (-math.pi, math.pi), (-0.5 * math.pi, 0.5 * math.pi), (-math.pi, math.pi))
STOP_BUTTON = "Stop teleop"
TARGET_PATH = "/teleop/target"
TARGET_RADIUS = 0.012
# The camera keeps this much room around each body's frame origin (m), the links' size.
BODY_PADDING = 0.08
REACHABLE_COLOR = Rgba(0.1, 0.7, 0.3, 0.6)
UNREACHABLE_COLOR = Rgba(0.9, 0.1, 0.1, 0.8)
# The shoulder-to-wrist-centre distances the arm can span (the elbow between its two links).
_REACH_MAX = UPPER_ARM_LENGTH + FOREARM_LENGTH
_REACH_MIN = abs(UPPER_ARM_LENGTH - FOREARM_LENGTH)


class TeleopMode(Enum):
    """Which sliders drive the arm."""

    JOINTS = 0
    POSE = 1


@dataclass(frozen=True)
class Branch:
    """Which of the IK's eight branches a joint vector is on.

    Attributes:
        shoulder: "front" when the wrist centre is on the side joint 1 faces, else "back".
        elbow: "up" when the elbow is above the line from the shoulder to the wrist centre.
        wrist: "flipped" when sin(theta5) > 0 (theta5 = q5 - pi/2; home is "unflipped").
    """

    shoulder: str
    elbow: str
    wrist: str

    def __str__(self) -> str:
        return f"shoulder {self.shoulder}, elbow {self.elbow}, wrist {self.wrist}"


def WristCentre(q) -> np.ndarray:
    """The point where the axes of joints 4, 5 and 6 meet, in the base frame (m)."""
    X = fk(q)
    # DH z6, the tool axis, is the ee's -y; the ee is TOOL_LENGTH along it from the wrist.
    return X[:3, 3] + TOOL_LENGTH * X[:3, 1]


def ElbowPoint(q) -> np.ndarray:
    """The origin of joint 3 (the elbow), in the base frame (m)."""
    q = np.asarray(q, dtype=float)
    theta2 = q[1] + JOINT_OFFSETS[1]
    direction = np.array([math.cos(q[0]) * math.cos(theta2), math.sin(q[0]) * math.cos(theta2),
                          math.sin(theta2)])
    return np.array([0.0, 0.0, SHOULDER_HEIGHT]) + UPPER_ARM_LENGTH * direction


def BranchOf(q) -> Branch:
    """Names the IK branch of a joint vector by the arm's geometry (see `Branch`)."""
    q = np.asarray(q, dtype=float)
    shoulder = np.array([0.0, 0.0, SHOULDER_HEIGHT])
    wrist = WristCentre(q)
    elbow = ElbowPoint(q)
    facing = np.array([math.cos(q[0]), math.sin(q[0]), 0.0])
    line = wrist - shoulder
    line /= np.linalg.norm(line)
    # "Up" across the shoulder-to-wrist line: the vertical, less its part along the line.
    up = np.array([0.0, 0.0, 1.0]) - line[2] * line
    theta5 = q[4] + JOINT_OFFSETS[4]
    return Branch(
        shoulder="front" if wrist @ facing >= 0.0 else "back",
        elbow="up" if (elbow - shoulder) @ up >= 0.0 else "down",
        wrist="flipped" if math.sin(theta5) > 0.0 else "unflipped",
    )


def ReachExcess(pose) -> float:
    """How far (m) the wrist centre of an ee pose lies outside the arm's reach (<= 0 inside)."""
    X = pose_to_transform(pose)
    wrist = X[:3, 3] + TOOL_LENGTH * X[:3, 1]
    distance = float(np.linalg.norm(wrist - np.array([0.0, 0.0, SHOULDER_HEIGHT])))
    return max(distance - _REACH_MAX, _REACH_MIN - distance)


@dataclass(frozen=True)
class TeleopStatus:
    """What the teleop shows: the command, its pose and branch, and the last target's fate.

    Attributes:
        mode: which sliders drive the arm.
        q_command: the joint positions commanded (rad).
        pose: the ee pose at q_command, [x, y, z, roll, pitch, yaw] (m, rad).
        branch: the IK branch of q_command.
        branch_count: how many IK branches reach `pose` within the joint limits.
        reachable: False when the last pose asked for had no solution (the arm then stayed).
        requested_pose: the pose last asked for in pose mode (equal to `pose` once reached).
        message: why the requested pose is unreachable ("" when it is reachable).
    """

    mode: TeleopMode
    q_command: tuple
    pose: tuple
    branch: Branch
    branch_count: int
    reachable: bool
    requested_pose: tuple
    message: str = ""

    def Lines(self) -> list[str]:
        """Short lines for the page (each is the label of a button under the sliders)."""
        x, y, z, roll, pitch, yaw = (round(value, 3) + 0.0 for value in self.pose)  # no -0.000
        margins = np.minimum(np.asarray(self.q_command) - POSITION_LOWER,
                             POSITION_UPPER - np.asarray(self.q_command))
        joint = int(np.argmin(margins))
        side = ("lower" if self.q_command[joint] - POSITION_LOWER[joint]
                <= POSITION_UPPER[joint] - self.q_command[joint] else "upper")
        if self.reachable:
            target = ("pose mode: target reached" if self.mode is TeleopMode.POSE
                      else "joint mode: pose follows")
        else:
            excess = ReachExcess(self.requested_pose)
            target = (f"UNREACHABLE: {excess:.3f} m out of reach" if excess > 0.0
                      else "UNREACHABLE: beyond the joint limits")
        return [
            f"ee x {x:.3f} y {y:.3f} z {z:.3f} m",
            f"ee rpy {roll:.3f} {pitch:.3f} {yaw:.3f} rad",
            f"shoulder {self.branch.shoulder}, elbow {self.branch.elbow}",
            f"wrist {self.branch.wrist}; {self.branch_count}/8 branches in limits",
            f"limit: q{joint + 1} {margins[joint]:.3f} rad from {side}",
            target,
        ]


@dataclass(frozen=True)
class _TeleopState:
    """The system's abstract state: the mode and target, and what the sliders last showed
    (a slider counts as moved when it differs from that)."""

    status: TeleopStatus
    joint_sliders: tuple
    pose_sliders: tuple
    mode_slider: float

    def __deepcopy__(self, memo):
        # Immutable all the way down: Drake copies abstract state at every update, and a copy
        # of this would be the same value.
        return self


def _SliderRange(low: float, high: float) -> tuple[float, float]:
    """[low, high] shrunk to whole slider steps: Meshcat rounds a value to the step after
    clipping it, which would otherwise take a joint at its limit a fraction of a step past."""
    return (math.ceil(low / SLIDER_STEP - 1e-9) * SLIDER_STEP,
            math.floor(high / SLIDER_STEP + 1e-9) * SLIDER_STEP)


class TeleopSliders(LeafSystem):
    """Meshcat sliders to a joint position command for the arm's position interface.

    Output `position_command` (6, rad), from discrete state that a periodic update sets from
    the sliders (read every `update_period`). The update also keeps the page in step: the
    sliders of the mode not in use, the status lines, the target's marker.

    Args:
        meshcat: the Meshcat whose page shows the sliders (the system adds them, replacing
            any controls the page had).
        q_start: where the arm starts (rad, within the joint limits); default home.
        update_period: how often the sliders are read (s).
    """

    def __init__(self, meshcat: Meshcat, q_start=None,
                 update_period: float = DEFAULT_UPDATE_PERIOD):
        super().__init__()
        q_start = HOME if q_start is None else np.asarray(q_start, dtype=float)
        if q_start.shape != (NUM_JOINTS,) or not np.all(np.isfinite(q_start)):
            raise ValueError(f"q_start must be {NUM_JOINTS} finite joint positions, got {q_start}")
        outside = np.flatnonzero((q_start < POSITION_LOWER) | (q_start > POSITION_UPPER))
        if outside.size:
            j = int(outside[0])
            raise ValueError(f"q_start[{j}] = {q_start[j]:g} rad is outside joint {j + 1}'s "
                             f"limits [{POSITION_LOWER[j]:g}, {POSITION_UPPER[j]:g}]")
        if not (math.isfinite(update_period) and update_period > 0.0):
            raise ValueError(f"update_period must be a positive time in s, got {update_period!r}")
        self._meshcat = meshcat
        self._shown_lines: list[str] = []
        self._shown_target = None
        status = self._Status(TeleopMode.JOINTS, q_start, True, None)
        joint_sliders, pose_sliders, mode_slider = self._AddControls(status)
        initial = _TeleopState(status, joint_sliders, pose_sliders, mode_slider)
        self._command_index = self.DeclareDiscreteState(q_start)
        self._state_index = self.DeclareAbstractState(_Value(initial))
        self.DeclareStateOutputPort("position_command", self._command_index)
        self.DeclarePeriodicUnrestrictedUpdateEvent(
            period_sec=update_period, offset_sec=0.0, update=self._Update)
        self._Show(status)

    def status(self, context) -> TeleopStatus:
        """The status in a context of this system (what the page shows)."""
        return context.get_abstract_state(self._state_index).get_value().status

    def stop_requested(self) -> bool:
        """Whether the page's Stop button has been clicked."""
        return self._meshcat.GetButtonClicks(STOP_BUTTON) > 0

    # -----------------------------------------------------------------------------------------
    # The page.

    def _AddControls(self, status: TeleopStatus) -> tuple[tuple, tuple, float]:
        meshcat = self._meshcat
        # The page's controls are the teleop's: a second teleop on the same Meshcat (a notebook
        # cell run again) starts from a clean panel.
        meshcat.DeleteAddedControls()
        mode = meshcat.AddSlider(MODE_SLIDER, 0.0, 1.0, 1.0, float(status.mode.value))
        joints = tuple(
            meshcat.AddSlider(name, *_SliderRange(low, high), SLIDER_STEP, value)
            for name, low, high, value in zip(JOINT_SLIDERS, POSITION_LOWER, POSITION_UPPER,
                                              status.q_command))
        pose = tuple(
            meshcat.AddSlider(name, *_SliderRange(low, high), SLIDER_STEP, value)
            for name, (low, high), value in zip(POSE_SLIDERS, POSE_RANGES, status.pose))
        meshcat.AddButton(STOP_BUTTON, "Escape")
        return joints, pose, mode

    def _Show(self, status: TeleopStatus) -> None:
        """Puts the status lines and the target's marker on the page, where they changed."""
        lines = status.Lines()
        if lines != self._shown_lines:
            # Buttons keep the order they were added in: replace them all, so the lines stay in
            # order under the sliders.
            for line in self._shown_lines:
                self._meshcat.DeleteButton(line, strict=False)
            for line in lines:
                self._meshcat.AddButton(line)
            self._shown_lines = lines
        target = (status.mode is TeleopMode.POSE, status.reachable, status.requested_pose)
        if target != self._shown_target:
            if status.mode is TeleopMode.POSE:
                color = REACHABLE_COLOR if status.reachable else UNREACHABLE_COLOR
                self._meshcat.SetObject(TARGET_PATH, Sphere(TARGET_RADIUS), color)
                self._meshcat.SetTransform(TARGET_PATH,
                                           RigidTransform(np.array(status.requested_pose[:3])))
            else:
                self._meshcat.Delete(TARGET_PATH)
            self._shown_target = target

    # -----------------------------------------------------------------------------------------
    # The update.

    @staticmethod
    def _Status(mode: TeleopMode, q, reachable: bool, requested_pose, message: str = ""):
        q = np.asarray(q, dtype=float)
        X = fk(q)
        pose = tuple(float(value) for value in transform_to_pose(X))
        return TeleopStatus(
            mode=mode, q_command=tuple(float(value) for value in q), pose=pose,
            branch=BranchOf(q), branch_count=len(ik_all(X, q)), reachable=reachable,
            requested_pose=pose if requested_pose is None else tuple(requested_pose),
            message=message)

    def _Update(self, context, state) -> None:
        previous = context.get_abstract_state(self._state_index).get_value()
        meshcat = self._meshcat
        mode_slider = meshcat.GetSliderValue(MODE_SLIDER)
        joint_sliders = tuple(meshcat.GetSliderValue(name) for name in JOINT_SLIDERS)
        pose_sliders = tuple(meshcat.GetSliderValue(name) for name in POSE_SLIDERS)
        status = previous.status
        mode = TeleopMode.POSE if mode_slider >= 0.5 else TeleopMode.JOINTS
        if mode is not status.mode:
            # A new mode starts from where the arm is: its sliders show the command.
            status = self._Status(mode, status.q_command, True, None)
            joint_sliders, pose_sliders = self._Mirror(status, both=True)
        elif mode is TeleopMode.JOINTS:
            moved = [a != b for a, b in zip(joint_sliders, previous.joint_sliders)]
            if any(moved):
                # Only the joints whose sliders moved: the others keep their exact command
                # (a slider shows it rounded to its step).
                q = np.where(moved, joint_sliders, status.q_command)
                q = np.clip(q, POSITION_LOWER, POSITION_UPPER)
                status = self._Status(mode, q, True, None)
            if any(moved) or pose_sliders != previous.pose_sliders:
                # The pose sliders follow the arm (one moved by hand in this mode snaps back).
                pose_sliders = self._Mirror(status)[1]
        else:
            moved = [a != b for a, b in zip(pose_sliders, previous.pose_sliders)]
            if any(moved):
                requested = tuple(np.where(moved, pose_sliders, status.requested_pose))
                status = self._Solve(status, requested)
            if (any(moved) and status.reachable) or joint_sliders != previous.joint_sliders:
                joint_sliders = self._Mirror(status)[0]
        if status is previous.status and (joint_sliders, pose_sliders, mode_slider) == (
                previous.joint_sliders, previous.pose_sliders, previous.mode_slider):
            return  # nothing moved: the state stays as it is
        state.get_mutable_abstract_state(self._state_index).set_value(
            _TeleopState(status, joint_sliders, pose_sliders, mode_slider))
        state.get_mutable_discrete_state().set_value(self._command_index,
                                                     np.array(status.q_command))
        self._Show(status)

    def _Solve(self, status: TeleopStatus, requested: tuple) -> TeleopStatus:
        """The status after asking for a pose: the IK's nearest branch to the command, or the
        command unchanged and the reason when there is none."""
        try:
            q = ik_nearest(pose_to_transform(requested), np.array(status.q_command))
        except UnreachablePoseError as error:
            return replace(status, reachable=False, requested_pose=requested, message=str(error))
        return self._Status(TeleopMode.POSE, q, True, requested)

    def _Mirror(self, status: TeleopStatus, both: bool = False) -> tuple[tuple, tuple]:
        """Sets the sliders of the mode not in use (or both) to the command, and returns what
        both groups of sliders show now."""
        meshcat = self._meshcat
        joints = tuple(meshcat.GetSliderValue(name) for name in JOINT_SLIDERS)
        pose = tuple(meshcat.GetSliderValue(name) for name in POSE_SLIDERS)
        if both or status.mode is TeleopMode.POSE:
            joints = tuple(meshcat.SetSliderValue(name, value)
                           for name, value in zip(JOINT_SLIDERS, status.q_command))
        if both or status.mode is TeleopMode.JOINTS:
            pose = tuple(meshcat.SetSliderValue(name, value)
                         for name, value in zip(POSE_SLIDERS, status.pose))
        return joints, pose


def _Value(value):
    from pydrake.common.value import Value

    return Value[object](value)


@dataclass
class TeleopDiagram:
    """The teleop's diagram and the handles a caller needs.

    Attributes:
        diagram: the whole diagram.
        station: the arm station inside it (position interface).
        teleop: the `TeleopSliders` system.
        q_start: where the arm starts (rad).
    """

    diagram: Diagram
    station: Diagram
    teleop: TeleopSliders
    q_start: np.ndarray

    def CreateSimulator(self) -> Simulator:
        """A simulator of the diagram with the arm at rest at q_start, initialized."""
        simulator = Simulator(self.diagram)
        context = simulator.get_mutable_context()
        SetArmPositions(self.station, self.station.GetMyMutableContextFromRoot(context),
                        self.q_start)
        simulator.Initialize()
        return simulator


def MakeTeleopDiagram(meshcat: Meshcat, q_start=None,
                      update_period: float = DEFAULT_UPDATE_PERIOD) -> TeleopDiagram:
    """Builds the arm (position interface) shown in Meshcat and driven by its sliders.

    Args:
        meshcat: the Meshcat to show the arm in and read the sliders from.
        q_start: where the arm starts (rad); default home.
        update_period: how often the sliders are read (s).

    Returns:
        The diagram and its parts; the camera of `meshcat` is aimed so that the arm at q_start
        fills the view.
    """
    builder = DiagramBuilder()
    teleop = builder.AddNamedSystem("teleop", TeleopSliders(meshcat, q_start, update_period))
    station = builder.AddNamedSystem(
        "station", MakeArmStation(StationConfig(interface="position"), meshcat=meshcat))
    builder.Connect(teleop.GetOutputPort("position_command"),
                    station.GetInputPort("arm.position"))
    diagram = builder.Build()
    diagram.set_name("teleop")
    q_start = np.array(teleop.status(teleop.CreateDefaultContext()).q_command)
    AimCamera(meshcat, _ArmPoints(q_start))
    return TeleopDiagram(diagram, station, teleop, q_start)


def _ArmPoints(q) -> np.ndarray:
    """Points around the arm's bodies at q and its base, for framing the camera."""
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    corners = BODY_PADDING * np.array(
        [[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    points = [plant.EvalBodyPoseInWorld(context, plant.get_body(index)).translation() + corners
              for index in plant.GetBodyIndices(plant.GetModelInstanceByName(ARM_MODEL_NAME))]
    return np.vstack([*points, corners * [1.5, 1.5, 0.0]])


# ---------------------------------------------------------------------------------------------
# The command line.

# How much simulated time passes between checks for the Stop button and the status (s).
CHUNK = 0.1
EXIT_BAD_INPUT = 2


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def _Duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time in seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive, finite time in seconds")
    return value


def _Port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number in [1, 65535]")
    return value


def _Joints(text: str) -> np.ndarray:
    try:
        values = np.array([float(item) for item in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected six comma-separated angles in rad, got {text!r}") from None
    if values.shape != (NUM_JOINTS,) or not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(
            f"expected six finite comma-separated angles in rad, got {text!r}")
    return values


def MakeArgumentParser(prog: str | None = None) -> argparse.ArgumentParser:
    """The teleop's options (see `main`)."""
    parser = _ArgumentParser(
        prog=prog,
        description="Jog the simulated arm from a Meshcat page: six joint sliders (within the "
                    "joint limits), six ee pose sliders (x, y, z, roll, pitch, yaw, through the "
                    "closed-form IK, nearest branch) and a mode slider (0 joints, 1 pose). The "
                    "page shows the ee pose, the IK branch, the joint nearest its limit, and "
                    "says when a target is out of reach (the arm then stays where it is).",
        epilog="Stop with Ctrl-C or the page's 'Stop teleop' button (Escape). See "
               "docs/lab1-kinematics.md for the arm's kinematics and branches.")
    parser.add_argument("--duration", type=_Duration, metavar="S",
                        help="stop after S seconds (simulated at real time); default: run "
                             "until stopped")
    parser.add_argument("--port", type=_Port, metavar="N",
                        help="Meshcat's port on localhost (default: the first free from 7000)")
    parser.add_argument("--start", type=_Joints, metavar="Q1,...,Q6",
                        help="the joint positions to start from, rad (default: home, all 0)")
    parser.add_argument("--quiet", action="store_true",
                        help="print only the URL and errors (not each unreachable target)")
    return parser


def main(argv=None, prog: str | None = None) -> int:
    """Runs the teleop: prints the Meshcat URL and simulates at real time until stopped.

    Args:
        argv: the arguments (default sys.argv[1:]).
        prog: the program's name in messages (default: the script's).

    Returns:
        The exit status: 0 when stopped (Ctrl-C, the Stop button or --duration), 2 for bad
        input.
    """
    parser = MakeArgumentParser(prog)
    args = parser.parse_args(argv)
    try:
        meshcat = StartMeshcat(args.port)
    except RuntimeError as error:
        parser.error(f"argument --port: cannot start Meshcat on port {args.port}: "
                     f"{str(error).splitlines()[0]}")
    try:
        teleop = MakeTeleopDiagram(meshcat, args.start)
    except ValueError as error:
        parser.error(f"argument --start: {error}")
    print(f"Meshcat: open {meshcat.web_url()} to jog the arm; stop with Ctrl-C or the "
          f"page's '{STOP_BUTTON}' button", flush=True)
    RunTeleop(teleop, args.duration, quiet=args.quiet)
    print("teleop stopped", flush=True)
    return 0


def RunTeleop(teleop: TeleopDiagram, duration: float | None = None, *, quiet: bool = False,
              realtime_rate: float = 1.0, stream=None, simulator=None) -> float:
    """Simulates the teleop until the page's Stop button, Ctrl-C or `duration`.

    Prints a line when a target turns out unreachable (with the reason) and when one is
    reachable again, unless `quiet`.

    Args:
        teleop: from `MakeTeleopDiagram`.
        duration: simulated seconds to stop after (None: until stopped).
        quiet: print nothing.
        realtime_rate: the simulator's target real-time rate (0: as fast as it can).
        stream: where the lines go (default sys.stdout).
        simulator: one from `teleop.CreateSimulator()` to go on with (default: a new one,
            the arm at its start).

    Returns:
        The simulated time it ran for (s).
    """
    stream = sys.stdout if stream is None else stream
    simulator = teleop.CreateSimulator() if simulator is None else simulator
    simulator.set_target_realtime_rate(realtime_rate)
    context = teleop.teleop.GetMyContextFromRoot(simulator.get_context())
    start = simulator.get_context().get_time()
    reported = teleop.teleop.status(context).message
    try:
        while not teleop.teleop.stop_requested():
            now = simulator.get_context().get_time()
            if duration is not None and now >= start + duration - 1e-12:
                break
            end = now + CHUNK if duration is None else min(now + CHUNK, start + duration)
            simulator.AdvanceTo(end)
            message = teleop.teleop.status(context).message
            if message != reported and not quiet:
                print(f"target unreachable, the arm stays: {message}" if message
                      else "target reachable again", file=stream, flush=True)
            reported = message
    except KeyboardInterrupt:
        pass  # Ctrl-C is how a teleop session ends
    return simulator.get_context().get_time() - start

if __name__ == "__main__":
    sys.exit(main())
