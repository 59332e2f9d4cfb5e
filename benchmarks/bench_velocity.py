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
  On a loaded machine a process's CPU time per step changes by several times from minute to
  minute, so the two are timed in many short interleaved rounds with the bare station beside
  them (`MeasureHarness`): the median of the rounds' differences, its quartiles, and the same
  scaled to an idle machine by the bare station's speed in each round.
- With --cpp-chain, the built-in controller's own cost a step against the same law as a chain
  of Drake's C++ systems (`anno_drake.systems.jacobian_controller_cpp`), in interleaved rounds
  as the harness: the chain costs more (README, Speed), which is why the labs keep the Python
  controller.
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
from anno_drake.harness.watch import AdvanceWatched
from anno_drake.labs import velocity
from anno_drake.labs.lab2_velocity import HOME, MakeLab2Diagram, RunLab2
from anno_drake.labs.lab4_fixed_point import RunLab4
from anno_drake.systems.jacobian_controller import (
    JacobianControllerConfig,
    JacobianVelocityController,
)
from anno_drake.systems.jacobian_controller_cpp import MakeCppJacobianVelocityController
from anno_drake.viz.table import FormatTable

DEFAULT_RUNS = 3
# The harness figure: rounds of short runs, many of them, so that each round's load is nearly
# the same on both sides of its difference.
HARNESS_SECONDS = 0.5
HARNESS_REPEATS_PER_RUN = 7
# The bare station's step (us) on an idle machine: the README's Speed table, the station alone
# at a real-time factor of 33.4 in the faster hour, when nothing else ran.
IDLE_STATION_US = 1e3 / 33.4
# The station alone for MeasureStationCpuRtf (s simulated a run).
STATION_SECONDS = 5.0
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


def _StationAloneDiagram():
    """The bare station, commanded zero: the machine's speed, for scaling the figures."""
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", MakeArmStation(StationConfig(interface="velocity")))
    zero = builder.AddNamedSystem("zero", ConstantVectorSource(np.zeros(NUM_JOINTS)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("arm.velocity"))
    return builder.Build(), station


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


class _Timed:
    """One diagram, simulated afresh from home for each timing; `advance(simulator, end)`
    advances it as its caller does (the lab's own chunked, watched advance for a lab)."""

    def __init__(self, diagram, station, advance=None):
        self._diagram, self._station = diagram, station
        self._advance = advance or (lambda simulator, end: simulator.AdvanceTo(end))
        self._step = station.GetSubsystemByName("plant").time_step()

    def CpuPerStep(self, seconds: float) -> float:
        """Process CPU seconds per plant step of `seconds` simulated from rest at home
        (building the context and initializing are not counted)."""
        context = self._diagram.CreateDefaultContext()
        SetArmPositions(self._station, self._station.GetMyMutableContextFromRoot(context), HOME)
        simulator = Simulator(self._diagram, context)
        simulator.Initialize()
        start = time.process_time()
        self._advance(simulator, seconds)
        return (time.process_time() - start) / (seconds / self._step)


def _Lab2Timed(controller=None) -> _Timed:
    """Lab 2's diagram (with `controller` in the controller's place, or the built-in),
    advanced as the lab advances it: in chunks, its watch checking between them."""
    lab = MakeLab2Diagram(controller=controller)

    def advance(simulator, end):
        AdvanceWatched(simulator, end, lab.watches, SimulationProgress(enabled=False),
                       total_time=end)

    return _Timed(lab.diagram, lab.station, advance)


def _Quartiles(values) -> tuple[float, float, float]:
    """(first quartile, median, third quartile)."""
    first, median, third = statistics.quantiles(values, n=4, method="inclusive")
    return first, median, third


def _InterleavedRounds(timed: dict, rounds: int, seconds: float) -> dict:
    """{key: [us of process CPU a plant step, one a round]}: each `_Timed` simulated `seconds`
    from rest in turn, `rounds` times, every other round in the reverse order (so that a load
    rising or falling through a round weighs on both sides of a difference alike)."""
    order = list(timed)
    for one in timed.values():
        one.CpuPerStep(min(seconds, 0.1))  # (untimed: the first run of each warms caches)
    samples = {key: [] for key in order}
    for index in range(rounds):
        for key in (order if index % 2 == 0 else order[::-1]):
            samples[key].append(1e6 * timed[key].CpuPerStep(seconds))
    return samples


def MeasureHarness(runs: int = DEFAULT_RUNS, seconds: float = HARNESS_SECONDS,
                   repeats_per_run: int = HARNESS_REPEATS_PER_RUN,
                   idle_station_us: float = IDLE_STATION_US) -> dict:
    """What Lab 2's harness adds per plant step around a trivial Python controller, by process
    CPU, made to hold on a loaded machine.

    The bare station, the trivial controller wired straight to it, the same controller in
    Lab 2's diagram (advanced as the lab advances it, its watch included) and Lab 2 with its
    built-in controller are each simulated `seconds` from rest, one after the other, and that
    round is repeated `runs * repeats_per_run` times, every other round in the reverse order
    (so that a load rising or falling through a round weighs on both sides alike). Each
    round gives one difference, in Lab 2's harness minus wired straight; the machine's speed in
    that round is the bare station's, and the difference over the bare station's step in the
    same round, times the bare station's step on an idle machine (`idle_station_us`), is the
    figure scaled to an idle machine.

    Returns:
        {"station_us", "direct_us", "in_lab_us", "built_in_us"}: the medians (us of process
        CPU a plant step); "harness_us": the median difference, "harness_quartiles_us" its
        first and third quartiles; "harness_idle_us" and "harness_idle_quartiles_us": the same
        scaled to an idle machine; "idle_station_us"; "rounds"; "seconds".
    """
    timed = {"station_us": _Timed(*_StationAloneDiagram()), "direct_us": _Timed(*_Direct()),
             "in_lab_us": _Lab2Timed(TrivialController), "built_in_us": _Lab2Timed()}
    rounds = runs * repeats_per_run
    samples = _InterleavedRounds(timed, rounds, seconds)
    differences = [lab - direct for lab, direct in zip(samples["in_lab_us"],
                                                        samples["direct_us"])]
    idle = [idle_station_us * difference / station
            for difference, station in zip(differences, samples["station_us"])]
    figures = {key: statistics.median(values) for key, values in samples.items()}
    first, figures["harness_us"], third = _Quartiles(differences)
    figures["harness_quartiles_us"] = [first, third]
    first, figures["harness_idle_us"], third = _Quartiles(idle)
    figures["harness_idle_quartiles_us"] = [first, third]
    figures.update(idle_station_us=idle_station_us, rounds=rounds, seconds=seconds)
    return figures


def MeasureCppChain(runs: int = DEFAULT_RUNS, seconds: float = HARNESS_SECONDS,
                    repeats_per_run: int = HARNESS_REPEATS_PER_RUN,
                    idle_station_us: float = IDLE_STATION_US) -> dict:
    """The built-in controller's own cost a plant step in Lab 2's diagram, the Python
    `JacobianVelocityController` against the same law as a chain of Drake's C++ systems
    (`anno_drake.systems.jacobian_controller_cpp`), by process CPU in interleaved rounds.

    Each round simulates the bare station, Lab 2 with the trivial Python controller, Lab 2 with
    the Python controller and Lab 2 with the chain, `seconds` each from rest; a controller's
    own cost is its Lab 2 minus the trivial one's in the same round, scaled to an idle machine
    by that round's bare station step.

    Returns:
        {"station_us", "trivial_us", "python_us", "chain_us"}: medians (us of process CPU a
        plant step, as measured); "python_own_idle_us", "chain_own_idle_us": each controller's
        own cost scaled to an idle machine, [first quartile, median, third quartile];
        "ratio": the Python controller's own cost over the chain's, round by round, the same
        quartiles; "rounds"; "seconds".
    """
    timed = {"station_us": _Timed(*_StationAloneDiagram()),
             "trivial_us": _Lab2Timed(TrivialController), "python_us": _Lab2Timed(),
             "chain_us": _Lab2Timed(MakeCppJacobianVelocityController)}
    rounds = runs * repeats_per_run
    samples = _InterleavedRounds(timed, rounds, seconds)
    figures = {key: statistics.median(values) for key, values in samples.items()}
    own = {}
    for key in ("python", "chain"):
        own[key] = [idle_station_us * (lab - trivial) / station for lab, trivial, station
                    in zip(samples[f"{key}_us"], samples["trivial_us"], samples["station_us"])]
        figures[f"{key}_own_idle_us"] = list(_Quartiles(own[key]))
    figures["ratio"] = list(_Quartiles([python / chain for python, chain
                                        in zip(own["python"], own["chain"])]))
    figures.update(rounds=rounds, seconds=seconds)
    return figures


def MeasureStationCpuRtf(runs: int = DEFAULT_RUNS, seconds: float = STATION_SECONDS) -> float:
    """The station alone (computed-torque servos, 1 ms, commanded zero) as bench_simulation's
    reference times it, but by process CPU: its CPU real-time factor, the median of `runs`,
    to set beside the labs' CPU figures measured in the same minutes."""
    station = _Timed(*_StationAloneDiagram())
    step = MakeArmStation(StationConfig()).GetSubsystemByName("plant").time_step()
    return statistics.median(step / station.CpuPerStep(seconds) for _ in range(runs))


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


HARNESS_HEADER = ["process CPU per plant step (us), medians", "measured", "on an idle machine"]


def HarnessRows(harness: dict) -> list[list[str]]:
    """Table rows: the bare station, the trivial controller straight on it and in Lab 2, the
    difference (with its quartiles), and Lab 2's built-in controller; each as measured and
    scaled to an idle machine by the bare station's speed."""
    scale = harness["idle_station_us"] / harness["station_us"]

    def row(label, key):
        return [label, f"{harness[key]:.1f}", f"{scale * harness[key]:.1f}"]

    def spread(key):
        low, high = harness[key]
        return f"{low:.1f} to {high:.1f}"

    return [row("the bare station (commanded zero)", "station_us"),
            row("a trivial controller wired straight to the station", "direct_us"),
            row("the same in Lab 2's harness", "in_lab_us"),
            ["the harness adds (median of the rounds' differences)",
             f"{harness['harness_us']:.1f}", f"{harness['harness_idle_us']:.1f}"],
            ["  its quartiles", spread("harness_quartiles_us"),
             spread("harness_idle_quartiles_us")],
            row("Lab 2's built-in controller in its place", "built_in_us"),
            [f"({harness['rounds']} interleaved rounds of {harness['seconds']:g} s each)", "",
             ""]]


CHAIN_HEADER = ["Lab 2's built-in controller", "process CPU a plant step (us), median",
                "its own, on an idle machine (us): quartiles"]


def ChainRows(chain: dict) -> list[list[str]]:
    """Table rows of `MeasureCppChain`."""

    def spread(key):
        return " / ".join(f"{value:.1f}" for value in chain[key])

    return [["the bare station (commanded zero)", f"{chain['station_us']:.1f}", ""],
            ["a trivial Python controller in Lab 2", f"{chain['trivial_us']:.1f}", ""],
            ["JacobianVelocityController (Python)", f"{chain['python_us']:.1f}",
             spread("python_own_idle_us")],
            ["the same law as Drake C++ systems", f"{chain['chain_us']:.1f}",
             spread("chain_own_idle_us")],
            ["Python's own over the chain's (per round)", "", spread("ratio")],
            [f"({chain['rounds']} interleaved rounds of {chain['seconds']:g} s each)", "", ""]]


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
    parser.add_argument("--cpp-chain", action="store_true",
                        help="also the built-in controller's own cost against the same law as "
                             "a chain of Drake's C++ systems (about a minute)")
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
    if args.cpp_chain:
        print(FormatTable(CHAIN_HEADER, ChainRows(MeasureCppChain(args.runs))))
    if args.rates:
        print(FormatTable(RATE_HEADER, RateRows(MeasureRates())))


if __name__ == "__main__":
    main()
