#!/usr/bin/env python3
"""The velocity labs' speed (Labs 2 and 4), and what the harness costs a controller of one's own.

- Labs 2 and 4 as `make run` runs them (their Run functions, headless: the closed- and the
  open-loop run), with the built-in controller and reference: simulated seconds, the wall and
  the process CPU seconds of advancing the simulators, and the real-time factors of both. On a
  shared machine the CPU figure is the one that carries over.
- The harness alone: a trivial Python controller (it reads its inputs and commands zero) run
  once wired straight to the arm station and once in Lab 2's diagram in the controller's place
  (the reference, the safety stop, the loggers and the watch around it); the difference of
  their process CPU time per plant step is what the harness adds around a student's controller.
  Each is simulated `HARNESS_SECONDS`, interleaved, and the medians are compared.
- With --rates, what the built-in controller's period does to the labs' figures (1, 2, 5 and
  10 ms, the plant at 1 ms): the reason it runs at every plant step.
"""

import argparse
import functools
import statistics
import time

import numpy as np
from bench_simulation import SimulationTimer
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource

from anno_drake.arm.limits import NUM_JOINTS
from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
from anno_drake.harness.progress import SimulationProgress
from anno_drake.labs import velocity
from anno_drake.labs.lab2_velocity import HOME, MakeLab2Diagram, RunLab2
from anno_drake.labs.lab4_fixed_point import RunLab4
from anno_drake.systems.jacobian_controller import (
    JacobianControllerConfig,
    JacobianVelocityController,
)
from anno_drake.viz.table import FormatTable

DEFAULT_RUNS = 3
HARNESS_SECONDS = 5.0
RATE_PERIODS = (1e-3, 2e-3, 5e-3, 1e-2)
LABS = {"lab2": RunLab2, "lab4": RunLab4}


def MeasureLab(name: str) -> dict:
    """One run of a lab: {"sim_s", "wall_s", "cpu_s", "rtf", "cpu_rtf"}."""
    timer = SimulationTimer()
    LABS[name](progress=SimulationProgress(enabled=False, observers=[timer]))
    simulated, wall, cpu = timer.TotalsWithCpu()
    return {"sim_s": simulated, "wall_s": wall, "cpu_s": cpu, "rtf": simulated / wall,
            "cpu_rtf": simulated / cpu}


def MeasureLabs(runs: int = DEFAULT_RUNS, labs=tuple(LABS)) -> dict:
    """{"lab2": {...}, "lab4": {...}} as `MeasureLab`, medians of `runs` runs (the real-time
    factors from the median times)."""
    figures = {}
    for name in labs:
        samples = [MeasureLab(name) for _ in range(runs)]
        simulated = samples[0]["sim_s"]
        wall = statistics.median(sample["wall_s"] for sample in samples)
        cpu = statistics.median(sample["cpu_s"] for sample in samples)
        figures[name] = {"sim_s": simulated, "wall_s": wall, "cpu_s": cpu,
                         "rtf": simulated / wall, "cpu_rtf": simulated / cpu}
    return figures


class TrivialController(LeafSystem):
    """The controller role at its cheapest: reads `V_WE_desired` and `arm_state`, commands 0."""

    def __init__(self):
        super().__init__()
        self._V_port = self.DeclareVectorInputPort("V_WE_desired", 6)
        self._state_port = self.DeclareVectorInputPort("arm_state", 2 * NUM_JOINTS)
        self._zero = np.zeros(NUM_JOINTS)
        self.DeclareVectorOutputPort("velocity_command", NUM_JOINTS, self._Calc)

    def _Calc(self, context, output) -> None:
        self._V_port.Eval(context)
        self._state_port.Eval(context)
        output.SetFromVector(self._zero)


def _Direct():
    """The trivial controller wired straight to the station (its V_WE_desired a constant)."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(StationConfig(interface="velocity")))
    controller = builder.AddNamedSystem("controller", TrivialController())
    desired = builder.AddNamedSystem("V_WE_desired", ConstantVectorSource(np.zeros(6)))
    builder.Connect(desired.get_output_port(), controller.GetInputPort("V_WE_desired"))
    builder.Connect(station.GetOutputPort("arm.state_estimated"),
                    controller.GetInputPort("arm_state"))
    builder.Connect(controller.GetOutputPort("velocity_command"),
                    station.GetInputPort("arm.velocity"))
    return builder.Build(), station


def _InLab2():
    """The trivial controller in Lab 2's diagram."""
    lab = MakeLab2Diagram(controller=TrivialController)
    return lab.diagram, lab.station


def _BuiltInLab2():
    """Lab 2's own diagram (the built-in controller, closed loop)."""
    lab = MakeLab2Diagram()
    return lab.diagram, lab.station


def _CpuPerStep(make, seconds: float) -> float:
    diagram, station = make()
    simulator = Simulator(diagram)
    SetArmPositions(station, station.GetMyMutableContextFromRoot(simulator.get_mutable_context()),
                    HOME)
    simulator.Initialize()
    start = time.process_time()
    simulator.AdvanceTo(seconds)
    step = station.GetSubsystemByName("plant").time_step()
    return (time.process_time() - start) / (seconds / step)


def MeasureHarness(runs: int = DEFAULT_RUNS, seconds: float = HARNESS_SECONDS) -> dict:
    """{"direct_us", "in_lab_us", "harness_us", "built_in_us"}: process CPU microseconds per
    plant step of the trivial controller wired straight to the station and in Lab 2's diagram,
    their difference, and of Lab 2 with its built-in controller (medians of `runs` interleaved
    runs of `seconds` each)."""
    samples = {"direct_us": [], "in_lab_us": [], "built_in_us": []}
    for _ in range(runs):
        for key, make in (("direct_us", _Direct), ("in_lab_us", _InLab2),
                          ("built_in_us", _BuiltInLab2)):
            samples[key].append(1e6 * _CpuPerStep(make, seconds))
    figures = {key: statistics.median(values) for key, values in samples.items()}
    figures["harness_us"] = figures["in_lab_us"] - figures["direct_us"]
    return figures


def MeasureStationCpuRtf(runs: int = DEFAULT_RUNS, seconds: float = HARNESS_SECONDS) -> float:
    """The station alone (computed-torque servos, 1 ms, commanded zero) as bench_simulation's
    reference times it, but by process CPU: its CPU real-time factor, the median of `runs`,
    to set beside the labs' CPU figures measured in the same minutes."""
    def station():
        builder = DiagramBuilder()
        station = builder.AddNamedSystem(
            "station", MakeArmStation(StationConfig(interface="velocity")))
        zero = builder.AddNamedSystem("zero", ConstantVectorSource(np.zeros(NUM_JOINTS)))
        builder.Connect(zero.get_output_port(), station.GetInputPort("arm.velocity"))
        return builder.Build(), station

    step = MakeArmStation(StationConfig()).GetSubsystemByName("plant").time_step()
    return statistics.median(step / _CpuPerStep(station, seconds) for _ in range(runs))


def MeasureRates(periods=RATE_PERIODS) -> list[dict]:
    """The labs' figures with the built-in controller sampling every `period` (the plant at
    1 ms): [{"period_s", "lab2_stop_error", "lab2_open_loop_stop_error", "lab4_max_drift",
    "lab4_open_loop_max_drift"}]."""
    rows = []
    built_in = velocity.JacobianVelocityController
    try:
        for period in periods:
            velocity.JacobianVelocityController = functools.partial(
                JacobianVelocityController, config=JacobianControllerConfig(period=period))
            lab2, lab4 = RunLab2(), RunLab4()
            rows.append({"period_s": period, "lab2_stop_error": lab2["stop_error"],
                         "lab2_open_loop_stop_error": lab2["open_loop_stop_error"],
                         "lab4_max_drift": lab4["max_drift"],
                         "lab4_open_loop_max_drift": lab4["open_loop_max_drift"]})
    finally:
        velocity.JacobianVelocityController = built_in
    return rows


HEADER = ["lab", "simulated (s)", "wall (s)", "real-time factor", "CPU (s)",
          "real-time factor (CPU)"]


def Rows(figures: dict) -> list[list[str]]:
    """Table rows: lab, simulated s, wall s, real-time factor, CPU s, CPU real-time factor."""
    return [[name, f"{lab['sim_s']:.1f}", f"{lab['wall_s']:.2f}", f"{lab['rtf']:.1f}",
             f"{lab['cpu_s']:.2f}", f"{lab['cpu_rtf']:.1f}"] for name, lab in figures.items()]


HARNESS_HEADER = ["trivial Python controller", "CPU per plant step (us)"]


def HarnessRows(harness: dict) -> list[list[str]]:
    """Table rows: the trivial controller straight on the station, in Lab 2, the difference."""
    return [["wired straight to the station", f"{harness['direct_us']:.1f}"],
            ["in Lab 2's harness", f"{harness['in_lab_us']:.1f}"],
            ["the harness adds", f"{harness['harness_us']:.1f}"],
            ["Lab 2's built-in controller in its place", f"{harness['built_in_us']:.1f}"]]


RATE_HEADER = ["controller period (ms)", "Lab 2 stop (m)", "open loop (m)",
               "Lab 4 drift (m)", "open loop (m)"]


def RateRows(rows: list[dict]) -> list[list[str]]:
    """Table rows of `MeasureRates`."""
    return [[f"{1e3 * row['period_s']:g}", f"{row['lab2_stop_error']:.3g}",
             f"{row['lab2_open_loop_stop_error']:.3g}", f"{row['lab4_max_drift']:.3g}",
             f"{row['lab4_open_loop_max_drift']:.3g}"] for row in rows]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=DEFAULT_RUNS,
                        help="runs of each, the median is reported (default %(default)s)")
    parser.add_argument("--labs", nargs="*", choices=tuple(LABS), default=tuple(LABS),
                        help="which labs (default both; none: only the harness)")
    parser.add_argument("--no-harness", action="store_true", help="skip the harness figure")
    parser.add_argument("--rates", action="store_true",
                        help="also the figures at controller periods of 1, 2, 5 and 10 ms "
                             "(both labs, four times: minutes)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    if args.labs:
        print(FormatTable(HEADER, Rows(MeasureLabs(args.runs, args.labs))))
        print(f"the station alone, for scale: CPU real-time factor "
              f"{MeasureStationCpuRtf(args.runs):.1f}")
    if not args.no_harness:
        print(FormatTable(HARNESS_HEADER, HarnessRows(MeasureHarness(args.runs))))
    if args.rates:
        print(FormatTable(RATE_HEADER, RateRows(MeasureRates())))


if __name__ == "__main__":
    main()
