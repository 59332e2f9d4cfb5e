"""A replacement that outputs NaN or commands beyond the limits stops the lab with a report."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from anno_drake.arm.station import SetArmPositions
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
