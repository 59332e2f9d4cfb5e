"""What a lab commanded, in the forms the real arm takes, and replays of those files.

Two files come out of a run, both read from the station's `arm.desired_state` (the servo's
reference position at every plant step, which the velocity command is integrated into):

- a velocity stream for the course's `/anno_vel_control` topic, CSV with the header
  `time,joint_1,...,joint_6`: one row every 1 / rate seconds from t = 0, each row the joint
  velocities (rad/s) to hold until the next row. A row is the mean commanded velocity over its
  interval (the reference's change over it divided by its length), not the command at its
  start, so that a stream held row by row reaches the commanded position at every row's time
  exactly; the last row, at the end of the run, is zero (stop).
- a joint trajectory shaped like ROS's `trajectory_msgs/JointTrajectory`, JSON: `joint_names`
  (joint_1 ... joint_6) and `points`, each with `positions` (rad), `velocities` (rad/s),
  `accelerations` (rad/s^2) and `time_from_start` as `{"secs", "nsecs"}`, one point every
  1 / rate seconds, for the vendor's FollowJointTrajectory controller.

The default rate is the course's 300 Hz: the vendor's hardware loop runs at 300 Hz and the
velocity messages it receives are integrated into its position commands once a cycle, so a
faster stream is never read whole on the real arm, and a slower one leaves it holding each
velocity longer than the simulation did (the position between rows then differs by up to
a T^2 / 8 for a joint accelerating at a, T = 1 / rate).

Replays play a file back into a lab in place of its role: `VelocityStreamReplay` (a CSV, as
the controller of Labs 2 and 4, the trajectory of Lab 3 or the bell ringer of Lab 5) and
`JointTrajectoryReplay` (a JSON, as the same roles). Both turn the file into a position
function of time, the CSV's integral or the JSON's quintic through each pair of points, and
send each plant step the mean velocity that takes the reference from one step's position to
the next's.
"""

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.station import DEFAULT_TIME_STEP
from anno_drake.harness.logs import LogPeriodically

JOINT_NAMES = tuple(f"joint_{index}" for index in range(1, NUM_JOINTS + 1))
CSV_HEADER = ("time",) + JOINT_NAMES
# The course's command rate (Hz): the vendor's hardware loop.
COURSE_COMMAND_RATE = 300.0
# A rate above this (Hz) is finer than any plant step the scenarios allow (1e-4 s).
MAX_EXPORT_RATE = 10000.0
# Rows or points closer than this to a sample time (s) count as on it (rounding of t = k / rate).
_TIME_TOLERANCE = 1e-9
NANOSECONDS = 1_000_000_000


class ExportError(ValueError):
    """A file that cannot be exported or replayed; the one-line message names the file, the
    row or point, and the bad value."""


@dataclass(frozen=True)
class CommandedMotion:
    """The station's reference over a run: what the lab commanded.

    Attributes:
        times: (N,) the plant's steps from 0 (s).
        positions: (N, 6) the servo reference at each (rad); the reference moves linearly
            between steps, at the velocity command held over each.
    """

    times: np.ndarray
    positions: np.ndarray

    @property
    def duration(self) -> float:
        """The last logged time (s)."""
        return float(self.times[-1])

    def EndSpeeds(self) -> np.ndarray:
        """The joint speeds over the last step (6,), rad/s: zero when the run ended at rest."""
        return np.abs(self.positions[-1] - self.positions[-2]) / (self.times[-1]
                                                                  - self.times[-2])

    def PositionAt(self, times) -> np.ndarray:
        """The reference at `times` (M,), (M, 6): linear between steps, exact for a command
        held over each step."""
        times = np.asarray(times, dtype=float)
        return np.stack([np.interp(times, self.times, self.positions[:, joint])
                         for joint in range(NUM_JOINTS)], axis=-1)


def LogCommanded(builder: DiagramBuilder, station, time_step: float):
    """Logs the station's `arm.desired_state` at every plant step; `CommandedFromLog` reads
    the log back.

    Args:
        builder: the lab's builder, the station in it.
        station: the arm station.
        time_step: the plant's step (s).
    """
    logger = LogPeriodically(station.GetOutputPort("arm.desired_state"), builder, time_step)
    logger.set_name("log_commanded")
    return logger


def CommandedFromLog(log) -> CommandedMotion:
    """The commanded motion from the VectorLog of `LogCommanded`."""
    # (LogPeriodically samples each time once: no forced publish adds a repeat)
    times, data = np.asarray(log.sample_times()), np.asarray(log.data())
    return CommandedMotion(times.copy(), data[:NUM_JOINTS].T.copy())


def CheckExportRate(rate: float) -> str | None:
    """Why `rate` (Hz) cannot be an export rate, or None."""
    if not (isinstance(rate, (int, float)) and math.isfinite(rate)
            and 0 < rate <= MAX_EXPORT_RATE):
        return (f"{rate!r} is not an export rate: it must be a number in (0, "
                f"{MAX_EXPORT_RATE:g}] Hz")
    return None


def _SampleTimes(duration: float, rate: float) -> np.ndarray:
    count = int(math.floor(duration * rate + 1e-9))
    if count < 1:
        raise ExportError(f"the run lasts {duration:g} s, less than one sample at {rate:g} Hz")
    # On whole nanoseconds, the resolution of a ROS time, so that a point's time_from_start
    # is the time its position was read at.
    return np.round(np.arange(count + 1) / rate * NANOSECONDS) / NANOSECONDS


def VelocityStream(commanded: CommandedMotion, rate: float = COURSE_COMMAND_RATE):
    """The commanded motion as a velocity stream at `rate`.

    Returns:
        (times (K,), velocities (K, 6)): row k holds over [t_k, t_k+1) the mean velocity that
        takes the reference from its position at t_k to that at t_k+1; the last row is zero.
    """
    problem = CheckExportRate(rate)
    if problem:
        raise ExportError(problem)
    times = _SampleTimes(commanded.duration, rate)
    positions = commanded.PositionAt(times)
    velocities = np.zeros_like(positions)
    velocities[:-1] = np.diff(positions, axis=0) / np.diff(times)[:, None]
    return times, velocities


def JointTrajectoryPoints(commanded: CommandedMotion, rate: float = COURSE_COMMAND_RATE):
    """The commanded motion as trajectory points at `rate`.

    Velocities and accelerations are central differences of the reference over its plant
    steps (second order in the step), read at each point's time; positions between steps are
    read on the cubic that matches the steps' positions and velocities.

    Returns:
        (times (K,), positions, velocities, accelerations (K, 6)).
    """
    problem = CheckExportRate(rate)
    if problem:
        raise ExportError(problem)
    times = _SampleTimes(commanded.duration, rate)
    if len(commanded.times) < 3:
        raise ExportError("the run logged fewer than 3 plant steps: nothing to differentiate")
    steps, positions = commanded.times, commanded.positions
    # (second-order one-sided differences at the two ends: a run cut short ends in motion)
    velocity = np.gradient(positions, steps, axis=0, edge_order=2)
    acceleration = np.gradient(velocity, steps, axis=0, edge_order=2)
    # Between steps the positions are read on the cubic through the two steps' positions and
    # velocities: the reference's own straight line between steps is off the smooth motion by
    # up to a h^2 / 8, and a point that far off the velocities beside it would make the
    # trajectory's quintics between points ring.
    index = np.clip(np.searchsorted(steps, times, side="right") - 1, 0, len(steps) - 2)
    h = (steps[index + 1] - steps[index])[:, None]
    s = ((times - steps[index])[:, None]) / h
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    at_times = (h00 * positions[index] + h10 * h * velocity[index]
                + h01 * positions[index + 1] + h11 * h * velocity[index + 1])

    def at(values):
        return np.stack([np.interp(times, steps, values[:, joint])
                         for joint in range(NUM_JOINTS)], axis=-1)

    return times, at_times, at(velocity), at(acceleration)


def WriteVelocityCsv(path, times, velocities) -> None:
    """Writes a velocity stream as CSV: header `time,joint_1,...,joint_6`, one row a sample.

    Numbers are written with 17 significant digits, so that they read back to the bit.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_HEADER)
        for time, row in zip(times, velocities):
            writer.writerow([repr(float(time))] + [repr(float(value)) for value in row])


def _TimeFromStart(time: float) -> dict:
    nanoseconds = int(round(time * NANOSECONDS))
    return {"secs": nanoseconds // NANOSECONDS, "nsecs": nanoseconds % NANOSECONDS}


def JointTrajectoryMessage(times, positions, velocities, accelerations) -> dict:
    """Trajectory points as a dict shaped like `trajectory_msgs/JointTrajectory`."""
    return {
        "joint_names": list(JOINT_NAMES),
        "points": [
            {"positions": [float(value) for value in q],
             "velocities": [float(value) for value in v],
             "accelerations": [float(value) for value in a],
             "time_from_start": _TimeFromStart(float(time))}
            for time, q, v, a in zip(times, positions, velocities, accelerations)
        ],
    }


def WriteJointTrajectoryJson(path, times, positions, velocities, accelerations) -> None:
    """Writes trajectory points as JSON shaped like `trajectory_msgs/JointTrajectory`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    message = JointTrajectoryMessage(times, positions, velocities, accelerations)
    path.write_text(json.dumps(message, indent=1) + "\n")


def ExportCommanded(commanded: CommandedMotion, *, velocity_csv=None, trajectory_json=None,
                    rate: float = COURSE_COMMAND_RATE) -> list[Path]:
    """Writes the commanded motion to the files given (either may be None).

    Returns:
        The files written.
    """
    written = []
    if velocity_csv is not None:
        WriteVelocityCsv(velocity_csv, *VelocityStream(commanded, rate))
        written.append(Path(velocity_csv))
    if trajectory_json is not None:
        WriteJointTrajectoryJson(trajectory_json, *JointTrajectoryPoints(commanded, rate))
        written.append(Path(trajectory_json))
    return written


def _CheckTimes(path, times: np.ndarray, labels: list[str], what: str) -> None:
    if times.size == 0:
        raise ExportError(f"{path}: no {what}s")
    if times[0] < 0:
        raise ExportError(f"{path}: {labels[0]}: time {float(times[0])!r} is before the start "
                          "(0 s)")
    steps = np.flatnonzero(np.diff(times) <= 0)
    if steps.size:
        index = int(steps[0]) + 1
        raise ExportError(f"{path}: {labels[index]}: time {float(times[index])!r} does not "
                          f"come after the one before ({float(times[index - 1])!r})")


def _Number(path, where: str, text) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ExportError(f"{path}: {where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ExportError(f"{path}: {where}: {text!r} is not a finite number")
    return value


def ReadVelocityCsv(path):
    """Reads a velocity stream written by `WriteVelocityCsv` (or by hand, same header).

    Returns:
        (times (K,), velocities (K, 6)).

    Raises:
        ExportError: naming the file, the row and the bad value.
    """
    try:
        with open(path, newline="") as stream:
            rows = list(csv.reader(stream))
    except OSError as error:
        raise ExportError(f"{path}: cannot read the file: {error.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as error:
        raise ExportError(f"{path}: not a CSV file ({error})") from None
    if not rows or tuple(cell.strip() for cell in rows[0]) != CSV_HEADER:
        found = ",".join(rows[0]) if rows else "an empty file"
        raise ExportError(f"{path}: the header must be {','.join(CSV_HEADER)}, got {found!r}")
    values, labels = [], []
    for number, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        labels.append(f"row {number}")
        if len(row) != len(CSV_HEADER):
            raise ExportError(f"{path}: row {number} has {len(row)} values, not "
                              f"{len(CSV_HEADER)} ({','.join(CSV_HEADER)})")
        values.append([_Number(path, f"row {number}, {name}", cell)
                       for name, cell in zip(CSV_HEADER, row)])
    values = np.array(values, dtype=float).reshape(-1, len(CSV_HEADER))
    _CheckTimes(path, values[:, 0], labels, "row")
    return values[:, 0], values[:, 1:]


def ReadJointTrajectoryJson(path):
    """Reads a joint trajectory written by `WriteJointTrajectoryJson`.

    Every point must give positions and velocities for the six joints; accelerations may be
    left out (then zero) or given for all six.

    Returns:
        (times, positions, velocities, accelerations), (K,) and (K, 6).

    Raises:
        ExportError: naming the file, the point, the field and the bad value.
    """
    try:
        message = json.loads(Path(path).read_text())
    except OSError as error:
        raise ExportError(f"{path}: cannot read the file: {error.strerror}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ExportError(f"{path}: not a JSON file ({error})") from None
    if not isinstance(message, dict):
        raise ExportError(f"{path}: expected an object with joint_names and points")
    names = message.get("joint_names")
    if names != list(JOINT_NAMES):
        raise ExportError(f"{path}: joint_names must be {list(JOINT_NAMES)}, got {names!r}")
    points = message.get("points")
    if not isinstance(points, list) or not points:
        raise ExportError(f"{path}: points must be a non-empty list, got {points!r}")
    times, fields = [], {"positions": [], "velocities": [], "accelerations": []}
    for number, point in enumerate(points, start=1):
        where = f"point {number}"
        if not isinstance(point, dict):
            raise ExportError(f"{path}: {where} is not an object")
        stamp = point.get("time_from_start")
        if not isinstance(stamp, dict) or set(stamp) != {"secs", "nsecs"}:
            raise ExportError(f"{path}: {where}: time_from_start must be {{secs, nsecs}}, got "
                              f"{stamp!r}")
        times.append(_Number(path, f"{where}, time_from_start.secs", stamp["secs"])
                     + _Number(path, f"{where}, time_from_start.nsecs", stamp["nsecs"])
                     / NANOSECONDS)
        for name, values in fields.items():
            entry = point.get(name, [] if name == "accelerations" else None)
            if name == "accelerations" and entry == []:
                entry = [0.0] * NUM_JOINTS
            if not isinstance(entry, list) or len(entry) != NUM_JOINTS:
                raise ExportError(f"{path}: {where}: {name} must list {NUM_JOINTS} numbers, "
                                  f"got {entry!r}")
            values.append([_Number(path, f"{where}, {name}[{index}]", value)
                           for index, value in enumerate(entry)])
    times = np.array(times)
    _CheckTimes(path, times, [f"point {number}" for number in range(1, len(times) + 1)],
                "point")
    return (times,) + tuple(np.array(values) for values in fields.values())


class _ReplayBase(LeafSystem):
    """A replay's ports: the role's inputs (unused: a replay plays what was commanded) and its
    velocity output, the mean velocity of the position function over the coming plant step
    (for the controller and the bell ringer; the trajectory role's state holds it)."""

    def __init__(self, role: str, time_step: float, label: str, gain: float = 0.0):
        super().__init__()
        if not (math.isfinite(time_step) and time_step > 0):
            raise ExportError(f"time_step must be a positive number of seconds, got "
                              f"{time_step!r}")
        if not (math.isfinite(gain) and gain >= 0):
            raise ExportError(f"gain must be a finite number >= 0 (1/s), got {gain!r}")
        self._h, self._gain = float(time_step), float(gain)
        self._role = role
        if role in ("controller", "bell_ringer"):
            self.DeclareVectorInputPort("V_WE_desired" if role == "controller" else "ee_pose",
                                        6)
            self._arm_state = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
            # With feedback the command reads the measured state; without, only the time.
            arm_state = {self._arm_state.ticket()} if self._gain > 0 else set()
            self.DeclareVectorOutputPort(
                "velocity_command", NUM_JOINTS, self._CalcVelocity,
                prerequisites_of_calc={self.time_ticket()} | arm_state)
        elif role == "trajectory":
            self.DeclareVectorOutputPort("state", 2 * NUM_JOINTS, self._CalcState,
                                         prerequisites_of_calc={self.time_ticket()})
        else:
            raise ExportError(f"a replay plays the controller, the trajectory or the "
                              f"bell_ringer role, not {role!r}")
        self.set_name(label)

    def PositionAt(self, time: float) -> np.ndarray:
        """The replayed position at `time` (rad)."""
        raise NotImplementedError

    def _MeanVelocity(self, time: float) -> np.ndarray:
        return (self.PositionAt(time + self._h) - self.PositionAt(time)) / self._h

    def _StateVelocity(self, time: float) -> np.ndarray:
        # Without an acceleration output the trajectory's follower sends this velocity as it
        # is, so it is the step's mean.
        return self._MeanVelocity(time)

    def _CalcVelocity(self, context: Context, output: BasicVector) -> None:
        time = context.get_time()
        command = self._MeanVelocity(time)
        if self._gain > 0:
            measured = self._arm_state.Eval(context)[:NUM_JOINTS]
            command = command + self._gain * (self.PositionAt(time) - measured)
        output.SetFromVector(command)

    def _CalcState(self, context: Context, output: BasicVector) -> None:
        time = context.get_time()
        output.SetFromVector(np.concatenate([self.PositionAt(time),
                                             self._StateVelocity(time)]))


class VelocityStreamReplay(_ReplayBase):
    """Plays a velocity stream (rows held until the next, zero after the last) into a lab.

    Args:
        times: (K,) the rows' times (s), increasing from >= 0.
        velocities: (K, 6) the rows' joint velocities (rad/s).
        start: the joint positions at t = 0 (rad), which the stream's integral starts from;
            needed for the trajectory role, whose `state` holds positions.
        role: "controller" (inputs V_WE_desired, arm_state; output velocity_command),
            "bell_ringer" (inputs ee_pose, arm_state; output velocity_command) or
            "trajectory" (output state: the integral and the mean velocity).
        time_step: the plant step over which each command is held (s).
        label: the system's name, which the lab's report shows.
    """

    def __init__(self, times, velocities, start=None, *, role: str = "controller",
                 time_step: float = DEFAULT_TIME_STEP, label: str = "velocity stream replay"):
        super().__init__(role, time_step, label)
        self._times = np.asarray(times, dtype=float)
        self._velocities = np.asarray(velocities, dtype=float).reshape(-1, NUM_JOINTS)
        start = np.zeros(NUM_JOINTS) if start is None else np.asarray(start, dtype=float)
        # The integral at each row's time; the first row starts from `start` at t = 0.
        increments = np.diff(self._times)[:, None] * self._velocities[:-1]
        self._positions = start + np.vstack([np.zeros(NUM_JOINTS),
                                             np.cumsum(increments, axis=0)])

    @classmethod
    def FromCsv(cls, path, start=None, **kwargs) -> "VelocityStreamReplay":
        """A replay of a CSV file of `WriteVelocityCsv` (keywords as the constructor's)."""
        times, velocities = ReadVelocityCsv(path)
        kwargs.setdefault("label", f"replay of {Path(path).name}")
        return cls(times, velocities, start, **kwargs)

    def PositionAt(self, time: float) -> np.ndarray:
        """The stream's integral at `time` (the start before the first row)."""
        index = int(np.searchsorted(self._times, time, side="right")) - 1
        if index < 0:
            return self._positions[0].copy()
        held = self._velocities[index] if index < len(self._times) - 1 else 0.0
        return self._positions[index] + (time - self._times[index]) * held


class JointTrajectoryReplay(_ReplayBase):
    """Plays trajectory points into a lab: between two points the quintic that matches both
    points' positions, velocities and accelerations; the first point before it, the last one
    (at rest) after it.

    As the controller or the bell ringer it may also correct the arm's position towards the
    trajectory's, as a trajectory controller on the arm does (`gain`); a velocity stream has
    no such feedback.

    Args:
        times, positions, velocities, accelerations: the points, (K,) and (K, 6).
        role: "controller" (inputs V_WE_desired, arm_state; output velocity_command),
            "bell_ringer" (inputs ee_pose, arm_state; output velocity_command) or
            "trajectory" (outputs state and acceleration, the quintic's).
        time_step: the plant step over which each command is held (s).
        label: the system's name, which the lab's report shows.
        gain: K (1/s) of the position feedback, for the controller and the bell ringer: the
            command is the trajectory's mean velocity over the step plus K (q_trajectory -
            q_measured); 0 sends the trajectory alone.
    """

    def __init__(self, times, positions, velocities, accelerations, *,
                 role: str = "controller", time_step: float = DEFAULT_TIME_STEP,
                 label: str = "joint trajectory replay", gain: float = 0.0):
        super().__init__(role, time_step, label, gain if role != "trajectory" else 0.0)
        self._times = np.asarray(times, dtype=float)
        q, v, a = (np.asarray(values, dtype=float).reshape(-1, NUM_JOINTS)
                   for values in (positions, velocities, accelerations))
        self._q_end = q[-1]
        # Per segment, coefficients c0..c5 (in s = t - t_k) of the quintic Hermite.
        T = np.diff(self._times)[:, None]
        q0, v0, a0, q1, v1, a1 = q[:-1], v[:-1], a[:-1], q[1:], v[1:], a[1:]
        dq = q1 - q0 - v0 * T - 0.5 * a0 * T**2
        dv = v1 - v0 - a0 * T
        da = a1 - a0
        c3 = (10 * dq - 4 * dv * T + 0.5 * da * T**2) / T**3
        c4 = (-15 * dq + 7 * dv * T - da * T**2) / T**4
        c5 = (6 * dq - 3 * dv * T + 0.5 * da * T**2) / T**5
        self._coefficients = np.stack([q0, v0, 0.5 * a0, c3, c4, c5], axis=1) \
            if len(T) else np.zeros((0, 6, NUM_JOINTS))
        if role == "trajectory":
            self.DeclareVectorOutputPort("acceleration", NUM_JOINTS, self._CalcAcceleration,
                                         prerequisites_of_calc={self.time_ticket()})
        self._first = q[0]

    @classmethod
    def FromJson(cls, path, **kwargs) -> "JointTrajectoryReplay":
        """A replay of a JSON file of `WriteJointTrajectoryJson` (keywords as the
        constructor's)."""
        kwargs.setdefault("label", f"replay of {Path(path).name}")
        return cls(*ReadJointTrajectoryJson(path), **kwargs)

    def _Evaluate(self, time: float, order: int) -> np.ndarray:
        index = int(np.searchsorted(self._times, time, side="right")) - 1
        if index < 0 or index >= len(self._coefficients):
            if order > 0:
                return np.zeros(NUM_JOINTS)
            return (self._first if index < 0 else self._q_end).copy()
        s = time - self._times[index]
        c = self._coefficients[index]
        if order == 0:
            return c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
        if order == 1:
            return c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
        return 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))

    def PositionAt(self, time: float) -> np.ndarray:
        """The quintic's position at `time`."""
        return self._Evaluate(time, 0)

    def _StateVelocity(self, time: float) -> np.ndarray:
        # With the acceleration output the follower adds half a step of it itself.
        return self._Evaluate(time, 1)

    def _CalcAcceleration(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time(), 2))


def MakeReplay(path, role: str, *, start=None, time_step: float = DEFAULT_TIME_STEP,
               gain: float = 0.0):
    """A replay of an exported file for a lab's role, by the file's kind (.csv or .json).

    Args:
        path: a velocity CSV or a joint trajectory JSON.
        role: "controller", "trajectory" or "bell_ringer".
        start: the positions a CSV's integral starts from (the trajectory role needs them).
        time_step: the plant's step (s).
        gain: a trajectory's position feedback (1/s), see `JointTrajectoryReplay`.

    Raises:
        ExportError: for a file of another kind or one that cannot be read (the message names
            the file and what is wrong).
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        if role == "trajectory" and start is None:
            raise ExportError(f"{path}: a velocity stream played as a trajectory needs the "
                              "start positions")
        return VelocityStreamReplay.FromCsv(path, start, role=role, time_step=time_step)
    if suffix == ".json":
        return JointTrajectoryReplay.FromJson(path, role=role, time_step=time_step,
                                              gain=gain)
    raise ExportError(f"{path}: a replay plays a velocity stream (.csv) or a joint trajectory "
                      f"(.json), not a {suffix or 'file without a suffix'}")


def ReplayFactory(path, role: str, time_step: float = DEFAULT_TIME_STEP):
    """A factory for a lab's role (see `anno_drake.harness.roles`) that replays a file.

    The file is read here, so that a bad one is refused before anything is built; the
    factory takes the trajectory role's `q_points` for where a velocity stream starts, the
    bell ringer's `command_hold` for the plant's step, and the controller's `gain` for a
    trajectory's position feedback (the lab's --gain, as its own controller has).

    Raises:
        ExportError: for a file that cannot be replayed (the message names it).
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        times, velocities = ReadVelocityCsv(path)
    elif suffix == ".json":
        points = ReadJointTrajectoryJson(path)
    else:
        MakeReplay(path, role)  # (raises the one-line error for any other kind)
    label = f"replay of {Path(path).name}"

    def factory(q_points=None, command_hold=None, gain=None):
        step = time_step if command_hold is None else command_hold
        if suffix == ".csv":
            start = None if q_points is None else np.asarray(q_points)[0]
            return VelocityStreamReplay(times, velocities, start, role=role, time_step=step,
                                        label=label)
        return JointTrajectoryReplay(*points, role=role, time_step=step, label=label,
                                     gain=0.0 if gain is None else gain)

    factory.__qualname__ = factory.__name__ = label
    return factory
