"""The faults (anno_drake.arm.faults): their configs refused in one line naming the field, and
each fault's effect on a simulated station against what it must be."""

import math

import numpy as np
import pytest
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from anno_drake.arm.faults import (
    AddFaults,
    AdvanceWithJointLocks,
    CheckFaults,
    FaultConfig,
    FaultEvents,
)
from anno_drake.arm.station import MakeArmStation, StationConfig
from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError

STEP = 1e-3


@pytest.mark.parametrize("fault, message", [
    (FaultConfig(kind="shove"), "faults[0].kind must be one of 'push'"),
    (FaultConfig(kind="joint_lock", joint=7), "faults[0].joint must be a joint number 1 to 6, "
                                              "got 7"),
    (FaultConfig(kind="encoder_freeze", joint=0), "faults[0].joint must be a joint number"),
    (FaultConfig(kind="push", duration=0.1, link="link7"), "faults[0].link must be one of"),
    (FaultConfig(kind="push"), "faults[0].duration of a push must be finite"),
    (FaultConfig(kind="push", duration=0.1, force=[1.0, 2.0]), "faults[0].force must be 3"),
    (FaultConfig(kind="push", duration=0.1, torque=[0, math.nan, 0]), "faults[0].torque"),
    (FaultConfig(kind="joint_lock", duration=2.0), "faults[0].duration of a joint_lock"),
    (FaultConfig(kind="command_dropout", duration=0.5, hold="stale"), "faults[0].hold must be"),
    (FaultConfig(kind="command_dropout", time=-1.0), "faults[0].time must be a finite time"),
    (FaultConfig(kind="command_dropout", time=math.inf), "faults[0].time must be a finite"),
    (FaultConfig(kind="encoder_freeze", duration=0.0), "faults[0].duration must be a positive"),
    (FaultConfig(kind="encoder_freeze", duration=math.nan), "faults[0].duration must be"),
])
def test_a_bad_fault_is_refused_in_one_line_naming_its_field(fault, message):
    with pytest.raises(ScenarioError) as raised:
        CheckFaults([fault])
    assert message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_faults_read_from_yaml_with_their_defaults():
    # The config a realism file's `faults:` list holds: only the fields that differ.
    fault = LoadTypedYaml(FaultConfig, text="{kind: joint_lock, joint: 2, time: 20}",
                          what="fault")
    CheckFaults([fault])
    assert (fault.kind, fault.joint, fault.time, fault.duration) == ("joint_lock", 2, 20.0,
                                                                     math.inf)
    with pytest.raises(ScenarioError, match="jiont"):
        LoadTypedYaml(FaultConfig, text="{kind: joint_lock, jiont: 2}", what="fault")


def test_fault_events_are_the_faults_before_the_end_in_order():
    faults = [FaultConfig(kind="joint_lock", joint=3, time=5.0),
              FaultConfig(kind="command_dropout", time=1.0, duration=0.5, hold="zero"),
              FaultConfig(kind="encoder_freeze", joint=2, time=50.0)]
    events = FaultEvents(faults, end_time=10.0)
    assert [event["time"] for event in events] == [1.0, 5.0]
    assert events[1] == {"time": 5.0, "kind": "fault", "detail": "joint 3 locks"}
    assert "zero" in events[0]["detail"] and "0.5 s" in events[0]["detail"]


def _Run(faults, command, duration):
    """A velocity-interface station at home, its command from `command` (a constant or a
    trajectory source), through the faults; logs of the plant's state, the state as the
    faults show it, and the command the station integrated."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(StationConfig(interface="velocity")))
    ports = AddFaults(builder, station, faults)
    source = builder.AddSystem(command)
    builder.Connect(source.get_output_port(), ports.command)
    logs = {
        "true": LogVectorOutput(station.GetOutputPort("arm.state_estimated"), builder, STEP),
        "seen": LogVectorOutput(ports.state, builder, STEP),
        "commanded": LogVectorOutput(station.GetOutputPort("arm.velocity_commanded"), builder,
                                     STEP),
        "torque": LogVectorOutput(station.GetOutputPort("arm.torque_commanded"), builder, STEP),
    }
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    simulator = Simulator(diagram, context)
    AdvanceWithJointLocks(simulator.AdvanceTo, station, context, ports.joint_locks, duration)
    found = {key: log.FindLog(context) for key, log in logs.items()}
    return station, diagram, context, found["true"].sample_times(), {
        key: log.data().T for key, log in found.items()}


def _Index(times, t):
    return int(np.argmin(np.abs(times - t)))


def test_no_faults_add_no_systems():
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(StationConfig(interface="velocity")))
    ports = AddFaults(builder, station, [])
    assert ports.state is station.GetOutputPort("arm.state_estimated")
    assert ports.command is station.GetInputPort("arm.velocity")
    assert builder.GetSystems() == [station]


def test_a_locked_joint_stays_where_it_was_while_the_others_move_on():
    command = ConstantVectorSource([0.3, 0.3, 0.3, 0.0, 0.0, 0.0])
    _, _, _, times, logs = _Run([FaultConfig(kind="joint_lock", joint=2, time=0.2)], command,
                                0.5)
    q = logs["true"][:, :6]
    at_lock = _Index(times, 0.2)
    # Joint 2 at its position at the lock from then on, to the bit, and at rest.
    assert np.all(q[at_lock:, 1] == q[at_lock, 1])
    assert np.all(logs["true"][at_lock + 1:, 7] == 0.0)
    assert q[at_lock, 1] == pytest.approx(0.3 * 0.2, abs=2e-3)
    # Joint 1 is not coupled to joint 2's torque (its axis is vertical): it keeps its speed.
    assert logs["true"][-1, 6] == pytest.approx(0.3, abs=1e-3)


def test_a_frozen_encoder_shows_the_joint_standing_still_while_it_moves():
    command = ConstantVectorSource([0.3, 0.2, 0.0, 0.0, 0.0, 0.0])
    fault = FaultConfig(kind="encoder_freeze", joint=1, time=0.1, duration=0.2)
    _, _, _, times, logs = _Run([fault], command, 0.5)
    true, seen = logs["true"], logs["seen"]
    start, end = _Index(times, 0.1), _Index(times, 0.3)
    frozen = seen[start + 1:end, 0]
    assert np.all(frozen == true[start, 0])  # the value at the freeze, held
    assert np.all(seen[start + 1:end, 6] == 0.0)  # and no velocity from a frozen encoder
    assert true[end - 1, 0] - true[start, 0] == pytest.approx(0.3 * 0.2, abs=2e-3)  # it moved
    # Every other entry, and everything outside the freeze, is the plant's own.
    others = np.delete(np.arange(12), [0, 6])
    assert np.array_equal(seen[:, others], true[:, others])
    assert np.array_equal(seen[:start + 1], true[:start + 1])
    assert np.array_equal(seen[end + 1:], true[end + 1:])


@pytest.mark.parametrize("hold", ["last", "zero"])
def test_a_command_dropout_holds_the_last_command_or_zero(hold):
    # A command that changes all the time (a ramp), so that the held one is told apart.
    ramp = PiecewisePolynomial.FirstOrderHold([0.0, 1.0], np.array([[0.0] * 6, [1.0] * 6]).T)
    fault = FaultConfig(kind="command_dropout", time=0.2, duration=0.1, hold=hold)
    _, _, _, times, logs = _Run([fault], TrajectorySource(ramp), 0.4)
    commanded = logs["commanded"][:, 0]
    start, end = _Index(times, 0.2), _Index(times, 0.3)
    expected = 0.2 if hold == "last" else 0.0
    # (the station's command rate limit, 60 rad/s^2, turns the drop to zero into a 4 ms ramp)
    settled = start + 5 if hold == "zero" else start + 1
    assert np.allclose(commanded[settled:end], expected, atol=1e-12)
    # Before and well after, the ramp itself.
    assert commanded[start - 1] == pytest.approx(times[start - 1], abs=1e-9)
    assert commanded[-1] == pytest.approx(times[-1], abs=1e-9)


def test_a_push_is_the_wrench_drake_maps_through_the_links_jacobian():
    # Held long enough to settle, the servo's torque changes by exactly what resists the push:
    # tau_servo + tau_gravity + J^T F = 0 at rest, with J the plant's own Jacobian at link6.
    force, torque = np.array([0.0, 8.0, -5.0]), np.array([0.3, 0.0, 0.1])
    push = FaultConfig(kind="push", link="link6", time=0.05, duration=1.0, force=force.tolist(),
                       torque=torque.tolist())
    station, diagram, context, times, logs = _Run([push], ConstantVectorSource([0.0] * 6), 0.6)
    plant = station.plant()
    plant_context = plant.GetMyContextFromRoot(context)
    link6 = plant.GetBodyByName("link6").body_frame()
    J = plant.CalcJacobianSpatialVelocity(plant_context, JacobianWrtVariable.kV, link6,
                                          np.zeros(3), plant.world_frame(), plant.world_frame())
    gravity = plant.CalcGravityGeneralizedForces(plant_context)
    servo = logs["torque"][-1]
    residual = servo + gravity + J.T @ np.concatenate([torque, force])
    assert np.max(np.abs(logs["true"][-1, 6:])) < 1e-6  # settled at rest
    assert np.max(np.abs(residual)) < 1e-4 * np.max(np.abs(J.T @ np.concatenate([torque, force])))
    # The arm was deflected by it, and not before it.
    assert np.max(np.abs(logs["true"][_Index(times, 0.04), :6])) < 1e-12
    assert np.max(np.abs(logs["true"][-1, :6])) > 1e-4


def test_the_same_faults_give_the_same_run_to_the_bit():
    # Faults draw no random numbers: two runs with all four kinds agree exactly.
    faults = [FaultConfig(kind="push", link="link4", time=0.05, duration=0.05, force=[3, 0, 1]),
              FaultConfig(kind="encoder_freeze", joint=3, time=0.1, duration=0.05),
              FaultConfig(kind="command_dropout", time=0.15, duration=0.05, hold="last"),
              FaultConfig(kind="joint_lock", joint=5, time=0.2)]
    runs = [_Run(faults, ConstantVectorSource([0.2, -0.1, 0.3, 0.2, 0.4, 0.1]), 0.3)[4]
            for _ in range(2)]
    for key in runs[0]:
        assert np.array_equal(runs[0][key], runs[1][key]), key
