"""The command stream's implementations of Drake's C++ systems deliver what the Python one does.

A regular stream (no jitter, no control loop, a period of whole plant steps) is built in the
station as a sample-and-hold and a register that its servo reference carries
(`RegularStreamSteps`), every other one as `ScheduledCommandStream`; the Python
`CommandStream` is the reference here. Each test runs a reference and a C++ stream side by side
on the same commands and compares what they deliver at every step, bit for bit (the sign of a
zero included): alone, on random commands long enough to cross the schedule's table reloads,
and in the station, where the arm's own states are compared too. One test checks course's kind
of stream against arrival and tick steps computed here from the seed's draws.
"""

import numpy as np
import pytest
import yaml
from pydrake.math import BsplineBasis
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LinearSystem, LogVectorOutput, TrajectorySource
from pydrake.trajectories import BsplineTrajectory, PiecewisePolynomial

import anno_drake.arm.realism as realism_module
import anno_drake.arm.station as station_module
from anno_drake.arm.realism import (
    CommandStream,
    LoadRealism,
    RealismConfig,
    RegularStreamSteps,
    ScheduledCommandStream,
)
from anno_drake.arm.station import (
    COMMAND_STREAM_NAME,
    SERVO_INTEGRAL_NAME,
    SERVO_REFERENCE_NAME,
    DefaultPlantConfig,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)
from anno_drake.common.yaml_config import LoadTypedYaml

Q_START = np.array([0.322, -0.855, -0.021, 0.0, 0.877, 0.322])
BLOCK = 4096  # plant steps per block of the schedule's table; 4 blocks are loaded at a time
COURSE = {"command_rate": 100.0, "command_jitter": 0.002, "control_rate": 300.0}


def _Realism(**fields) -> RealismConfig:
    return LoadTypedYaml(RealismConfig, text=yaml.safe_dump(fields), what="realism profile")


def _Bits(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=float).view(np.int64)


def _RandomCommands(first_step: int, steps: int, time_step: float, seed: int):
    """A source whose value at each step's time is a random command of its own, with zeros of
    both signs among them: rows (steps, 6) from step first_step on."""
    rng = np.random.default_rng(seed)
    values = rng.uniform(-2.0, 2.0, (steps, 6))
    values[rng.random((steps, 6)) < 0.05] = 0.0
    values[rng.random((steps, 6)) < 0.05] = -0.0
    # A B-spline of order 1: piecewise constant, each value from half a step before its step to
    # half a step after, the sign of its zeros kept (a PiecewisePolynomial's would be lost).
    knots = (first_step + np.arange(steps + 1) - 0.5) * time_step
    source = TrajectorySource(BsplineTrajectory(BsplineBasis(1, knots),
                                                list(values[:, :, np.newaxis])))
    return source, values


def _SideBySide(config: RealismConfig, time_step: float, initial, first_step: int, steps: int,
                seed: int = 0, chunk: float | None = None, set_command=None):
    """(delivered by CommandStream, by ScheduledCommandStream, the commands): both fed the
    same random commands from step first_step on for `steps` steps,
    logged at every step, from a fresh stream (holding `initial`, or `set_command` after
    SetCommand)."""
    builder = DiagramBuilder()
    source, commands = _RandomCommands(first_step, steps + 1, time_step, seed)
    builder.AddSystem(source)
    logs = []
    streams = [CommandStream(config, time_step, initial),
               ScheduledCommandStream(config, time_step, initial)]
    for stream in streams:
        builder.AddSystem(stream)
        builder.Connect(source.get_output_port(), stream.get_input_port())
        logs.append(LogVectorOutput(stream.get_output_port(), builder, publish_period=time_step))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    context.SetTime(first_step * time_step)
    if set_command is not None:
        for stream in streams:
            stream.SetCommand(stream.GetMyMutableContextFromRoot(context), set_command)
    simulator = Simulator(diagram, context)
    end = (first_step + steps) * time_step
    if chunk:
        for stop in np.arange(first_step * time_step + chunk, end, chunk):
            simulator.AdvanceTo(stop)
    simulator.AdvanceTo(end)
    delivered = []
    for log in logs:
        samples = log.FindLog(context)
        logged_steps = np.round(samples.sample_times() / time_step).astype(int)
        np.testing.assert_array_equal(logged_steps, np.arange(first_step, first_step + steps + 1))
        delivered.append(samples.data().T)
    return delivered[0], delivered[1], commands


@pytest.mark.parametrize("fields, time_step, seed", [
    (COURSE, 2e-3, 0),  # course in Lab 5
    (COURSE, 1e-3, 11),  # course in the other labs
    ({**COURSE, "command_delay_steps": 3}, 2e-3, 5),
    ({"command_rate": 70.0, "command_jitter": 0.004, "control_rate": 450.0,
      "command_delay_steps": 1}, 1e-3, 2),
    ({"command_rate": 100.0, "command_jitter": 0.003}, 2e-3, 7),  # jitter and no loop
    ({"command_rate": 300.0, "command_delay_steps": 2}, 1e-3, 9),  # no whole number of steps
    ({"control_rate": 300.0, "command_delay_steps": 4}, 2e-3, 3),  # a loop and no stream
])
def test_a_scheduled_stream_delivers_what_the_python_stream_does_across_table_reloads(
        fields, time_step, seed, monkeypatch):
    # Blocks of 256 steps instead of 4096 (the draws' blocks too, in both streams), so that 13
    # blocks, across which the schedule's table is reloaded 3 times (it holds 4), take seconds;
    # the next test crosses a reload at the real size.
    monkeypatch.setattr(realism_module, "_BLOCK", 256)
    steps = 13 * 256
    realism = _Realism(**fields, seed=seed)
    assert RegularStreamSteps(realism, time_step) is None
    reference, delivered, _ = _SideBySide(realism, time_step, np.zeros(6), 0, steps, seed)
    np.testing.assert_array_equal(_Bits(delivered), _Bits(reference))
    # The delivered command does change, and holds, along the way.
    changes = np.count_nonzero(np.any(np.diff(reference, axis=0) != 0.0, axis=1))
    assert steps / 30 < changes < 0.9 * steps
    assert np.any(np.signbit(reference) & (reference == 0.0))  # some negative zeros delivered


def test_course_in_lab_5_across_a_reload_of_the_real_table():
    # 3 blocks of 4096 steps and 600 more (the table is reloaded at the third block).
    steps = 3 * BLOCK + 600
    reference, delivered, _ = _SideBySide(_Realism(**COURSE, seed=2), 2e-3, np.zeros(6),
                                          0, steps, seed=3)
    np.testing.assert_array_equal(_Bits(delivered), _Bits(reference))


@pytest.mark.parametrize("time_step", [1e-3, 2e-3])
def test_a_run_started_an_hour_in_takes_and_reads_what_is_due_as_the_python_stream_does(
        time_step):
    # A fresh stream at an hour in, as CommandStream's: at its first step everything that
    # has arrived is taken and the loop reads it; then it follows the schedule of its own steps
    # (a table loaded at initialization for that time).
    first = int(3600.0 / time_step) - 700
    for fields, set_command in ((COURSE, None),
                                ({**COURSE, "command_delay_steps": 2}, np.arange(6.0) - 2.5)):
        reference, delivered, commands = _SideBySide(
            _Realism(**fields, seed=4), time_step, np.zeros(6), first, 1500, seed=1,
            set_command=set_command)
        np.testing.assert_array_equal(_Bits(delivered), _Bits(reference))
        if "command_delay_steps" not in fields:
            # The first step's command, taken and read at once, from the next step on.
            np.testing.assert_array_equal(reference[1], commands[0])


def test_chunks_and_an_initial_command_give_the_same_deliveries():
    # Advanced in uneven chunks that end between steps, from the default state holding a
    # non-zero command (Drake's state starts at zero: the stream reads its initial command in
    # place of its stages until its first update), with a delay line.
    realism = _Realism(**COURSE, command_delay_steps=3, seed=8)
    initial = Q_START.copy()
    reference, delivered, _ = _SideBySide(realism, 1e-3, initial, 0, 3000, seed=6,
                                          chunk=0.0777)
    np.testing.assert_array_equal(_Bits(delivered), _Bits(reference))
    np.testing.assert_array_equal(reference[0], initial)


def test_the_same_seed_gives_the_same_schedule_and_another_seed_another():
    def delivered(seed):
        return _SideBySide(_Realism(**COURSE, seed=seed), 2e-3, np.zeros(6), 0, 2000)[1]

    np.testing.assert_array_equal(_Bits(delivered(3)), _Bits(delivered(3)))
    assert not np.array_equal(delivered(3), delivered(4))


def _Command(interface: str, duration: float) -> PiecewisePolynomial:
    """A command that changes at every step: joint velocities, or positions about Q_START."""
    times = np.linspace(0.0, duration, 23)
    wave = np.sin(np.outer(np.arange(1, 7), times) * 7.0 + 0.3)
    values = 0.8 * wave if interface == "velocity" else Q_START[:, None] + 0.2 * wave
    return PiecewisePolynomial.CubicShapePreserving(times, values)


def _Run(realism: RealismConfig, interface: str, time_step: float, duration: float,
         monkeypatch, python: bool, command: PiecewisePolynomial | None = None):
    """(how the station built its stream, commanded velocities, the plant's states), read at
    every step. With `python`, the station's stream is the Python CommandStream."""
    if python:
        monkeypatch.setattr(station_module, "RegularStreamSteps", lambda *args: None)
        monkeypatch.setattr(station_module, "ScheduledCommandStream", CommandStream)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(
        StationConfig(interface=interface), plant_config=DefaultPlantConfig(time_step),
        realism=realism))
    command = _Command(interface, duration) if command is None else command
    source = builder.AddSystem(TrajectorySource(command))
    builder.Connect(source.get_output_port(), station.GetInputPort(f"arm.{interface}"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    station_context = station.GetMyMutableContextFromRoot(context)
    # Not at rest on the default: every stage of the stream must take the new pose's command.
    SetArmPositions(station, station_context, Q_START)
    plant = station.plant()
    plant_context = plant.GetMyContextFromRoot(context)
    commanded, states = [], []

    def read(root_context):
        commanded.append(station.GetOutputPort("arm.velocity_commanded").Eval(
            station_context).copy())
        states.append(plant.GetPositionsAndVelocities(plant_context).copy())
        return EventStatus.DidNothing()

    simulator.set_monitor(read)
    simulator.AdvanceTo(duration)
    return _StreamKind(station), np.array(commanded), np.array(states)


def _StreamKind(station) -> tuple:
    """What the station's servo streams the command with: ("sample", its period in steps)
    and ("register", its commands) for a regular stream's parts, or the stream's class."""
    servo = station.GetSubsystemByName("servo")
    kind = []
    if servo.HasSubsystemNamed(COMMAND_STREAM_NAME):
        stream = servo.GetSubsystemByName(COMMAND_STREAM_NAME)
        if isinstance(stream, LinearSystem):
            steps = stream.time_period() / station.plant().time_step()
            kind.append(("sample", round(steps)))
        else:
            kind.append(type(stream))
    # The reference's state: [q_ref; u_prev], a pid servo's integral term, the register.
    states = servo.GetSubsystemByName(SERVO_REFERENCE_NAME).A().shape[0]
    register = states // 6 - 2 - servo.HasSubsystemNamed(SERVO_INTEGRAL_NAME)
    if register:
        kind.append(("register", register))
    return tuple(kind)


@pytest.mark.parametrize("fields, interface, time_step, kind", [
    ({"command_rate": 100.0, "command_delay_steps": 3}, "velocity", 1e-3,
     (("sample", 10), ("register", 3))),  # noisy's stream
    ({"command_rate": 100.0, "command_delay_steps": 3}, "velocity", 2e-3,
     (("sample", 5), ("register", 3))),  # ... in Lab 5
    ({"servo": "pid", "command_rate": 100.0, "command_delay_steps": 3}, "velocity", 2e-3,
     (("sample", 5), ("register", 3))),  # ... beside the pid servo's integral term
    ({"command_rate": 100.0}, "position", 1e-3, (("sample", 10),)),
    ({"command_rate": 250.0, "command_delay_steps": 1}, "position", 2e-3,
     (("sample", 2), ("register", 1))),
    ({"command_rate": 100.0, "command_delay_steps": 12}, "position", 1e-3,
     (("sample", 10), ("register", 12))),  # a delay longer than the period
    ({"command_delay_steps": 2}, "velocity", 1e-3, (("register", 3),)),
    (COURSE, "velocity", 2e-3, (ScheduledCommandStream,)),  # course in Lab 5
    (COURSE, "position", 1e-3, (ScheduledCommandStream,)),  # ... in Lab 1
    ({**COURSE, "command_delay_steps": 2, "seed": 5}, "velocity", 1e-3,
     (ScheduledCommandStream,)),
])
def test_the_station_moves_the_arm_as_with_the_python_stream(fields, interface, time_step,
                                                             kind, monkeypatch):
    # 0.3 s: thirty samples of a 100 Hz stream, each delayed and held, from a moved start.
    realism = _Realism(**fields)
    got_kind, commanded, states = _Run(realism, interface, time_step, 0.3, monkeypatch,
                                       python=False)
    reference_kind, reference_commanded, reference_states = _Run(
        realism, interface, time_step, 0.3, monkeypatch, python=True)
    assert (got_kind, reference_kind) == (kind, (CommandStream,))
    assert len(commanded) == round(0.3 / time_step) + 1
    # The command does change along the way, in steps of the stream's period.
    assert len(np.unique(commanded[:, 0])) > 10
    np.testing.assert_array_equal(_Bits(commanded), _Bits(reference_commanded))
    np.testing.assert_array_equal(_Bits(states), _Bits(reference_states))


def test_which_streams_are_regular():
    # (plant steps between samples, 0 without a rate; commands in the register).
    assert RegularStreamSteps(LoadRealism("noisy"), 2e-3) == (5, 3)
    assert RegularStreamSteps(LoadRealism("noisy"), 1e-3) == (10, 3)
    assert RegularStreamSteps(_Realism(command_rate=100.0), 1e-3) == (10, 0)
    # A delay alone takes the command at every step, one step later than it is sampled.
    assert RegularStreamSteps(_Realism(command_delay_steps=4), 1e-3) == (0, 5)
    # No stream at all, and jitter, a control loop, or a period that is no whole number of
    # steps: none (the last three a ScheduledCommandStream).
    for fields in ({}, {"command_rate": 100.0, "command_jitter": 0.002},
                   {"control_rate": 300.0}, {"command_rate": 300.0}):
        assert RegularStreamSteps(_Realism(**fields), 1e-3) is None, fields
    assert RegularStreamSteps(LoadRealism("course"), 1e-3) is None
    with pytest.raises(ValueError, match="ScheduledCommandStream needs a command_rate or a "
                                         "control_rate"):
        ScheduledCommandStream(_Realism(command_delay_steps=2), 1e-3, np.zeros(6))


def test_a_stream_with_jitter_and_a_control_loop_delivers_the_last_sample_at_each_tick(
        monkeypatch):
    # course's stream: the command is the time, so that what the servos move at names the step
    # it was sampled at. Sample k arrives at step round((k / r + J w_k) / h) (w_k the seed's
    # uniform draws); the loop's tick k reads the last arrival at the first step on or after
    # k / c; the servos move at it from the next step on.
    h, rate, jitter, control, seed, duration = 1e-3, 100.0, 0.002, 300.0, 3, 0.25
    realism = _Realism(command_rate=rate, command_jitter=jitter, control_rate=control,
                       seed=seed)
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.tile([[0.0, 1.0]], (6, 1)))
    kind, commanded, _ = _Run(realism, "velocity", h, duration, monkeypatch, python=False,
                              command=ramp)
    assert kind == (ScheduledCommandStream,)
    draws = realism_module._Uniform(seed, 1, 0)
    arrivals = [max(0, round((k / rate + jitter * draws[k]) / h)) for k in range(40)]
    ticks = sorted({int(np.ceil(k / control / h - 1e-6)) for k in range(100)})
    expected, held = [], 0.0
    for step in range(len(commanded)):
        expected.append(held)
        arrived = [arrival for arrival in arrivals if arrival <= step]
        if step in ticks and arrived:  # (before the first arrival: the initial command, 0)
            held = max(arrived) * h
    assert len(set(np.diff(arrivals))) > 1  # the jitter does move the arrivals
    np.testing.assert_allclose(commanded[:, 0], expected, rtol=0, atol=1e-15)
