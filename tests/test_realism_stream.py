"""The command stream's two implementations deliver the same commands to the bit.

A regular stream (no jitter, no control loop, a period of whole plant steps) is built of
Drake's C++ systems (`RegularCommandStream`); every other one is the Python `CommandStream`,
which is the reference here: the same station is simulated with each under a command that
changes at every step, and the commands the servos move at and the arm's own state are compared
at every step, bit for bit.
"""

import numpy as np
import pytest
import yaml
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

import anno_drake.arm.realism as realism_module
import anno_drake.arm.station as station_module
from anno_drake.arm.realism import (
    CommandStream,
    LoadRealism,
    MakeCommandStream,
    RealismConfig,
    RegularCommandStream,
)
from anno_drake.arm.station import (
    COMMAND_STREAM_NAME,
    DefaultPlantConfig,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)
from anno_drake.common.yaml_config import LoadTypedYaml

Q_START = np.array([0.322, -0.855, -0.021, 0.0, 0.877, 0.322])


def _Realism(**fields) -> RealismConfig:
    return LoadTypedYaml(RealismConfig, text=yaml.safe_dump(fields), what="realism profile")


def _Command(interface: str, duration: float) -> PiecewisePolynomial:
    """A command that changes at every step: joint velocities, or positions about Q_START."""
    times = np.linspace(0.0, duration, 23)
    wave = np.sin(np.outer(np.arange(1, 7), times) * 7.0 + 0.3)
    values = 0.8 * wave if interface == "velocity" else Q_START[:, None] + 0.2 * wave
    return PiecewisePolynomial.CubicShapePreserving(times, values)


def _Run(realism: RealismConfig, interface: str, time_step: float, duration: float,
         monkeypatch, python: bool, command: PiecewisePolynomial | None = None):
    """(the stream's class, commanded velocities, the plant's states), read at every step."""
    if python:
        monkeypatch.setattr(station_module, "MakeCommandStream", CommandStream)
    else:
        monkeypatch.setattr(station_module, "MakeCommandStream", MakeCommandStream)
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
    stream = station.GetSubsystemByName("servo").GetSubsystemByName(COMMAND_STREAM_NAME)
    return type(stream), np.array(commanded), np.array(states)


@pytest.mark.parametrize("fields, interface, time_step", [
    ({"command_rate": 100.0, "command_delay_steps": 3}, "velocity", 1e-3),  # noisy's stream
    ({"command_rate": 100.0, "command_delay_steps": 3}, "velocity", 2e-3),  # ... in Lab 5
    ({"command_rate": 100.0}, "position", 1e-3),
    ({"command_rate": 250.0, "command_delay_steps": 1}, "position", 2e-3),
    ({"command_delay_steps": 2}, "velocity", 1e-3),
])
def test_a_regular_stream_delivers_what_the_python_stream_delivers(fields, interface,
                                                                    time_step, monkeypatch):
    # 0.3 s: thirty samples of a 100 Hz stream, each delayed and held, from a moved start.
    realism = _Realism(**fields)
    kind, commanded, states = _Run(realism, interface, time_step, 0.3, monkeypatch,
                                   python=False)
    reference_kind, reference_commanded, reference_states = _Run(
        realism, interface, time_step, 0.3, monkeypatch, python=True)
    assert (kind, reference_kind) == (RegularCommandStream, CommandStream)
    assert len(commanded) == round(0.3 / time_step) + 1
    # The command does change along the way, in steps of the stream's period.
    assert len(np.unique(commanded[:, 0])) > 10
    np.testing.assert_array_equal(commanded, reference_commanded)
    np.testing.assert_array_equal(states, reference_states)


def test_which_streams_are_regular():
    assert isinstance(MakeCommandStream(LoadRealism("noisy"), 2e-3, np.zeros(6)),
                      RegularCommandStream)
    # Jitter, a control loop, or a period that is no whole number of steps: the Python stream.
    for fields in ({"command_rate": 100.0, "command_jitter": 0.002},
                   {"control_rate": 300.0}, {"command_rate": 300.0}):
        assert isinstance(MakeCommandStream(_Realism(**fields), 1e-3, np.zeros(6)),
                          CommandStream), fields
    assert isinstance(MakeCommandStream(LoadRealism("course"), 1e-3, np.zeros(6)),
                      CommandStream)
    with pytest.raises(ValueError, match="RegularCommandStream needs"):
        RegularCommandStream(_Realism(control_rate=300.0), 1e-3, np.zeros(6))


def test_a_stream_with_jitter_and_a_control_loop_delivers_the_last_sample_at_each_tick(
        monkeypatch):
    # course's stream (the Python one): the command is the time, so that what the servos move
    # at names the step it was sampled at. Sample k arrives at step round((k / r + J w_k) / h)
    # (w_k the seed's uniform draws); the loop's tick k reads the last arrival at the first
    # step on or after k / c; the servos move at it from the next step on.
    h, rate, jitter, control, seed, duration = 1e-3, 100.0, 0.002, 300.0, 3, 0.25
    realism = _Realism(command_rate=rate, command_jitter=jitter, control_rate=control,
                       seed=seed)
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.tile([[0.0, 1.0]], (6, 1)))
    kind, commanded, _ = _Run(realism, "velocity", h, duration, monkeypatch, python=False,
                              command=ramp)
    assert kind == CommandStream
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
