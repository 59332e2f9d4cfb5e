"""A replacement that outputs NaN or commands beyond the limits stops the lab with a report."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from anno_drake.arm.station import SetArmPositions
from anno_drake.harness.progress import SimulationProgress
from anno_drake.harness.watch import AdvanceWatched, RoleFailure
from anno_drake.labs.lab2_velocity import MakeLab2Diagram


class _BadAfter(LeafSystem):
    """A controller that behaves (zero command) until `start`, then outputs `value` on joint 2."""

    def __init__(self, start, value):
        super().__init__()
        self._start, self._value = start, value
        self.DeclareVectorInputPort("V_WE_desired", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        command = np.zeros(6)
        if context.get_time() >= self._start:
            command[2] = self._value
        output.SetFromVector(command)


def _run(controller, duration=1.0):
    lab = MakeLab2Diagram(controller=controller)
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), np.zeros(6))
    simulator = Simulator(lab.diagram, context)
    AdvanceWatched(simulator, duration, lab.watches, None)
    return simulator


def test_nan_stops_the_run_with_time_and_port():
    with pytest.raises(RoleFailure, match=r"t = 0\.300 s.*'velocity_command'\[2\].*nan"):
        _run(_BadAfter(0.3, float("nan")))


def test_command_beyond_the_limit_stops_the_run():
    with pytest.raises(RoleFailure, match=r"t = 0\.500 s.*asked 10.*velocity limit"):
        _run(_BadAfter(0.5, 10.0))


def test_good_controller_runs_through():
    simulator = _run(_BadAfter(10.0, 0.0), duration=0.5)
    assert simulator.get_context().get_time() == pytest.approx(0.5)


def test_a_bad_sample_inside_a_later_chunk_is_found_at_its_time():
    # The lab's watch shares the log at every step with the exports' record and skips what it
    # has checked: a NaN at 0.347 s, in the fourth 0.1 s chunk, is found there, at its step.
    progress = SimulationProgress(enabled=False, chunk=0.1)
    lab = MakeLab2Diagram(controller=_BadAfter(0.347, float("nan")))
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), np.zeros(6))
    with pytest.raises(RoleFailure, match=r"t = 0\.347 s.*'velocity_command'\[2\].*nan"):
        AdvanceWatched(Simulator(lab.diagram, context), 1.0, lab.watches, progress)


def test_a_second_run_of_the_same_diagram_is_checked_from_its_start():
    # The watch checked 0.5 s of a good run; a new context of the same diagram whose command is
    # bad from 0.2 s is read from its first sample, not from where the first run's check ended.
    controller = _BadAfter(10.0, 0.0)
    lab = MakeLab2Diagram(controller=controller)
    for duration in (0.5, 1.0):
        context = lab.diagram.CreateDefaultContext()
        SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context),
                        np.zeros(6))
        if duration == 1.0:
            controller._start, controller._value = 0.2, 10.0
            with pytest.raises(RoleFailure, match=r"t = 0\.200 s.*asked 10"):
                AdvanceWatched(Simulator(lab.diagram, context), duration, lab.watches, None)
        else:
            AdvanceWatched(Simulator(lab.diagram, context), duration, lab.watches, None)


def test_the_log_at_every_step_holds_the_command_reaching_the_arm():
    # One logger at every step: the station's desired state (12, for the exports) and the
    # command through the safety stop (6), one sample a plant step from 0.
    lab = MakeLab2Diagram(controller=_BadAfter(0.1, 0.25))
    context = lab.diagram.CreateDefaultContext()
    SetArmPositions(lab.station, lab.station.GetMyMutableContextFromRoot(context), np.zeros(6))
    Simulator(lab.diagram, context).AdvanceTo(0.2)
    log = lab.loggers["commanded"].FindLog(context)
    np.testing.assert_allclose(log.sample_times(), np.arange(201) * 1e-3, atol=1e-12)
    command = log.data()[12:18]
    expected = np.zeros((6, 201))
    expected[2, 100:] = 0.25  # (from the step at 0.1 s on)
    np.testing.assert_array_equal(command, expected)
    # The desired state's velocity half is the station's command after its rate limit: it
    # reaches 0.25 rad/s on joint 3, and no other joint moves.
    assert log.data()[6 + 2, -1] == pytest.approx(0.25)
    np.testing.assert_array_equal(np.delete(log.data()[6:12], 2, axis=0), 0.0)
