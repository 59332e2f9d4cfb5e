#!/usr/bin/env python3
"""Simulation speed: every lab run as `make run` runs it (its Run function, headless), timed.

For each lab: the simulated seconds (all of its simulations: Lab 1 has six, Labs 2 and 4 a
closed- and an open-loop run), the wall seconds spent advancing them (building the diagrams
and computing the figures are not counted), and the real-time factor, their ratio; for Lab 5
also the planning time, measured on its own: `PlanBellRinging` of the default scene with the
geometry it plans in, wall and process CPU seconds (the CPU figure is the one that carries over
on a shared machine). The median of several runs.
Lab 5 is measured at its own plant step (2 ms) and, as "lab5_1ms", at the other labs' 1 ms
(for its 100 s, or `--lab5-duration S`); and Labs 2, 4 and 5, as "lab2_course", ...,
"lab5_noisy", under the realism profiles course, servo, servo_stiff and noisy
(models/realism/), each real-time factor also given as a fraction of the same lab's under the
ideal profile. Beside the wall seconds, the process CPU seconds of the same
stretches ("cpu_s") and the real-time factor they give ("rtf_cpu"): on a shared machine the CPU
figures are the ones to compare, and the fractions are taken from them.

For scale on a machine whose speed varies, two references without any lab: the arm's plant
alone with the plant's own PD servos (SAP, 1 ms, no Python in the loop: what the issue's
reference figures measured), and the station alone (computed-torque servos, 1 ms).
"""

import argparse
import statistics
import time

import numpy as np
import yaml
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from anno_drake.arm.realism import ProfilePath
from anno_drake.arm.scenario import LoadLabScenario
from anno_drake.arm.station import (
    AddAnnoArm,
    ApplyArmCollisionFilters,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)
from anno_drake.bell.config import LAB5_TIME_STEP
from anno_drake.bell.planner import PlanBellRinging
from anno_drake.bell.scenario import SCENARIOS_DIR, LoadLab5Scenario
from anno_drake.harness.progress import SimulationObserver, SimulationProgress
from anno_drake.labs.lab1_kinematics import RunLab1
from anno_drake.labs.lab2_velocity import RunLab2
from anno_drake.labs.lab3_trajectory import RunLab3
from anno_drake.labs.lab4_fixed_point import LoadLab4Scenario, RunLab4
from anno_drake.labs.lab5_bell import RunLab5
from anno_drake.viz.table import FormatTable

DEFAULT_RUNS = 3
REFERENCE_SECONDS = 10.0
# A pose away from the joint limits, held by the servos.
REFERENCE_Q = np.array([0.3, -0.8, 0.4, 0.2, 0.6, 0.1])


class SimulationTimer(SimulationObserver):
    """Adds up simulated, wall and process CPU time over every simulation it is shown."""

    def __init__(self):
        self.simulated = 0.0
        self.wall = 0.0
        self.cpu = 0.0
        self._context = None

    def _Close(self) -> None:
        if self._context is not None:
            self.simulated += self._context.get_time() - self._start_time
            self.wall += self._last_wall - self._start_wall
            self.cpu += self._last_cpu - self._start_cpu
            self._context = None

    def Begin(self, simulator, time_offset: float) -> None:
        self._Close()
        self._context = simulator.get_context()
        self._start_time = self._context.get_time()
        self._start_wall = self._last_wall = time.perf_counter()
        self._start_cpu = self._last_cpu = time.process_time()

    def Sample(self, context, time_offset: float) -> None:
        self._last_wall = time.perf_counter()
        self._last_cpu = time.process_time()

    def Totals(self) -> tuple[float, float]:
        """(simulated s, wall s) so far."""
        return self.TotalsWithCpu()[:2]

    def TotalsWithCpu(self) -> tuple[float, float, float]:
        """(simulated s, wall s, process CPU s) so far."""
        self._Close()
        return self.simulated, self.wall, self.cpu

    def CpuTotal(self) -> float:
        """Process CPU seconds so far."""
        self._Close()
        return self.cpu


# name: (run it with a progress and Lab 5's duration in s (None: its own), its plant step in s)
LABS = {
    "lab1": (lambda progress, duration: RunLab1(progress=progress), 1e-3),
    "lab2": (lambda progress, duration: RunLab2(progress=progress), 1e-3),
    "lab3": (lambda progress, duration: RunLab3(progress=progress), 1e-3),
    "lab4": (lambda progress, duration: RunLab4(progress=progress), 1e-3),
    "lab5": (lambda progress, duration: RunLab5(LoadLab5Scenario(), duration,
                                                progress=progress), LAB5_TIME_STEP),
    "lab5_1ms": (lambda progress, duration: RunLab5(
        LoadLab5Scenario(SCENARIOS_DIR / "lab5_one_ms.yaml"), duration, progress=progress),
        1e-3),
}
REALISM_PROFILES = ("course", "servo", "servo_stiff", "noisy")
# The labs measured under each realism profile beside their ideal runs.
REALISM_LABS = ("lab2", "lab4", "lab5")


def _ProfileOverrides(profile: str) -> list[str]:
    text = ProfilePath(profile).read_text()
    return [yaml.safe_dump({"realism": yaml.safe_load(text)})]


def _Under(lab: str, profile: str):
    """Runs `lab` (2, 4 or 5) under a realism profile, as `--realism profile` does."""
    overrides = _ProfileOverrides(profile)
    if lab == "lab5":
        return lambda progress, duration: RunLab5(LoadLab5Scenario(overrides=overrides),
                                                  duration, progress=progress)
    if lab == "lab4":
        return lambda progress, duration: RunLab4(
            progress=progress, scenario=LoadLab4Scenario(overrides=overrides))
    return lambda progress, duration: RunLab2(progress=progress,
                                              scenario=LoadLabScenario(overrides=overrides))


LABS.update({f"{lab}_{profile}": (_Under(lab, profile), LABS[lab][1])
             for lab in REALISM_LABS for profile in REALISM_PROFILES})


def MeasureLab(name: str, lab5_duration: float | None = None) -> dict:
    """One run of a lab: {"sim_s", "wall_s", "rtf", "cpu_s", "rtf_cpu", "step_s"} (Lab 5's
    runs for `lab5_duration` s, or their own 100 s)."""
    timer = SimulationTimer()
    run, step = LABS[name]
    run(SimulationProgress(enabled=False, observers=[timer]), lab5_duration)
    simulated, wall = timer.Totals()
    cpu = timer.CpuTotal()
    return {"sim_s": simulated, "wall_s": wall, "rtf": simulated / wall, "cpu_s": cpu,
            "rtf_cpu": simulated / cpu, "step_s": step}


def MeasurePlanning(runs: int = DEFAULT_RUNS) -> dict:
    """{"planning_s", "planning_cpu_s"}: wall and process CPU seconds of `PlanBellRinging` on
    the default scene, building its planning geometry included, medians of `runs` runs."""
    walls, cpus = [], []
    for _ in range(runs):
        scenario = LoadLab5Scenario()
        wall, cpu = time.perf_counter(), time.process_time()
        PlanBellRinging(scenario)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return {"planning_s": statistics.median(walls), "planning_cpu_s": statistics.median(cpus)}


def Measure(runs: int = DEFAULT_RUNS, labs=tuple(LABS), lab5_duration: float | None = None,
            interleave: bool = False) -> dict:
    """{"lab1": {"sim_s", "wall_s", "rtf", "step_s"}, ..., "lab5": {..., "planning_s",
    "planning_cpu_s"}}, each figure the median of `runs` runs (the real-time factor from the
    median wall time; the planning from `MeasurePlanning`). Lab 5's runs last `lab5_duration`
    s (None: their own 100 s). `interleave` runs the labs in turn, once each per round, instead
    of each lab's runs back to back: on a machine whose load drifts, the labs compared then
    meet the same load."""
    order = ([name for _ in range(runs) for name in labs] if interleave
             else [name for name in labs for _ in range(runs)])
    measured = {name: [] for name in labs}
    for name in order:
        measured[name].append(MeasureLab(name, lab5_duration))
    figures = {}
    for name in labs:
        samples = measured[name]
        wall = statistics.median(sample["wall_s"] for sample in samples)
        cpu = statistics.median(sample["cpu_s"] for sample in samples)
        simulated = samples[0]["sim_s"]
        figures[name] = {"sim_s": simulated, "wall_s": wall, "rtf": simulated / wall,
                         "cpu_s": cpu, "rtf_cpu": simulated / cpu,
                         "step_s": samples[0]["step_s"]}
        if name == "lab5":
            figures[name].update(MeasurePlanning(runs))
    return figures


# Lab 5's realism cost (`MeasureLab5Realism`): rounds of this many simulated seconds each.
REALISM_ROUNDS = 9
REALISM_LAB5_SECONDS = 30.0


def MeasureLab5Realism(rounds: int = REALISM_ROUNDS, duration: float = REALISM_LAB5_SECONDS,
                       profiles=REALISM_PROFILES) -> dict:
    """What each realism profile costs Lab 5, by paired runs: `rounds` rounds, each running
    Lab 5 for `duration` simulated s on the ideal arm and under every profile, once each, in
    an order that turns by one from round to round (so that no profile always runs first or
    last). A profile's figure in a round is its CPU real-time factor over the ideal's of the
    same round (the ideal's process CPU s over its own); over the rounds {"fraction": the
    median, "low", "high": the least and the largest}. Also "rounds", "duration_s" and
    "ideal_cpu_s" (the ideal's median).

    On this machine one run's CPU seconds move by up to a quarter from run to run with
    nothing changed, so a fraction of two medians of three runs moves by 0.1 or more (Lab 5
    under noisy: 0.71 and 1.07 in two `make bench` runs of the same code); pairs measured
    seconds apart, and more of them, pin it down better.
    """
    names = ["lab5"] + [f"lab5_{profile}" for profile in profiles]
    cpu = {name: [] for name in names}
    for round_index in range(rounds):
        turn = round_index % len(names)
        for name in names[turn:] + names[:turn]:
            cpu[name].append(MeasureLab(name, duration)["cpu_s"])
    figures = {"rounds": rounds, "duration_s": duration,
               "ideal_cpu_s": statistics.median(cpu["lab5"])}
    for profile in profiles:
        ratios = [ideal / other for ideal, other in zip(cpu["lab5"], cpu[f"lab5_{profile}"])]
        figures[profile] = {"fraction": statistics.median(ratios), "low": min(ratios),
                            "high": max(ratios)}
    return figures


def RealismRows(figures: dict) -> list[list[str]]:
    """Table rows of `MeasureLab5Realism`'s figures: profile, median fraction, range."""
    return [[profile, f"{figures[profile]['fraction']:.2f}",
             f"{figures[profile]['low']:.2f} to {figures[profile]['high']:.2f}"]
            for profile in REALISM_PROFILES if profile in figures]


def RealismHeader(figures: dict) -> list[str]:
    """The header of `RealismRows`' table, naming the rounds and their length."""
    return [f"Lab 5 under a profile, {figures['rounds']} rounds of {figures['duration_s']:g} s",
            "of the ideal's CPU RTF (median)", "the rounds' range"]


def _Rtf(diagram, set_state) -> float:
    simulator = Simulator(diagram)
    set_state(simulator.get_mutable_context())
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(REFERENCE_SECONDS)
    return REFERENCE_SECONDS / (time.perf_counter() - start)


def _PlantWithPdServos():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder)
    arm = AddAnnoArm(plant)
    for index in plant.GetJointActuatorIndices():
        plant.get_mutable_joint_actuator(index).set_controller_gains(
            PdControllerGains(p=100.0, d=5.0))
    plant.Finalize()
    ApplyArmCollisionFilters(plant, scene_graph)
    target = builder.AddSystem(ConstantVectorSource(np.concatenate([REFERENCE_Q, np.zeros(6)])))
    builder.Connect(target.get_output_port(), plant.get_desired_state_input_port(arm))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(zero.get_output_port(), plant.get_actuation_input_port(arm))
    diagram = builder.Build()

    def set_state(context):
        plant.SetPositions(plant.GetMyMutableContextFromRoot(context), REFERENCE_Q)
    return diagram, set_state


def _StationAlone():
    builder = DiagramBuilder()
    station = builder.AddSystem(MakeArmStation(StationConfig(interface="velocity")))
    zero = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
    builder.Connect(zero.get_output_port(), station.GetInputPort("arm.velocity"))
    diagram = builder.Build()

    def set_state(context):
        SetArmPositions(station, station.GetMyMutableContextFromRoot(context), REFERENCE_Q)
    return diagram, set_state


def MeasureReferences(runs: int = DEFAULT_RUNS) -> dict:
    """{"plant_pd_servos_1ms_rtf", "station_1ms_rtf"}: medians of `runs` runs of 10 s."""
    return {name: statistics.median(_Rtf(*make()) for _ in range(runs))
            for name, make in (("plant_pd_servos_1ms_rtf", _PlantWithPdServos),
                               ("station_1ms_rtf", _StationAlone))}


REFERENCE_NAMES = {
    "plant_pd_servos_1ms_rtf": "the arm's plant alone, its own PD servos (SAP, 1 ms)",
    "station_1ms_rtf": "the station alone, computed-torque servos (1 ms)",
}


REFERENCE_HEADER = ["reference, no lab", "real-time factor"]


def ReferenceRows(references: dict) -> list[list[str]]:
    """Table rows: what was simulated, its real-time factor."""
    return [[REFERENCE_NAMES[key], f"{value:.1f}"] for key, value in references.items()]


def _Planning(lab: dict) -> str:
    if "planning_s" not in lab:
        return "-"
    return f"{lab['planning_s']:.2f} ({lab['planning_cpu_s']:.2f} CPU)"


def _FractionOfIdeal(name: str, figures: dict) -> str:
    """A realism run's CPU real-time factor over its lab's ideal one ("-" for an ideal run, or
    when the ideal one was not measured)."""
    lab, _, profile = name.partition("_")
    if profile not in REALISM_PROFILES or "rtf_cpu" not in figures.get(lab, {}):
        return "-"
    return f"{figures[name]['rtf_cpu'] / figures[lab]['rtf_cpu']:.2f}"


def _Cpu(lab: dict, key: str, digits: int) -> str:
    return f"{lab[key]:.{digits}f}" if key in lab else "-"


def Rows(figures: dict) -> list[list[str]]:
    """Table rows: lab, plant step ms, simulated s, wall s, real-time factor, CPU s, real-time
    factor by CPU, a realism run's fraction of its ideal lab's (by CPU), planning s (wall, and
    CPU)."""
    return [[name, f"{1e3 * lab['step_s']:g}", f"{lab['sim_s']:.1f}", f"{lab['wall_s']:.2f}",
             f"{lab['rtf']:.1f}", _Cpu(lab, "cpu_s", 2), _Cpu(lab, "rtf_cpu", 1),
             _FractionOfIdeal(name, figures), _Planning(lab)]
            for name, lab in figures.items()]


def RealismCostLines(figures: dict) -> list[str]:
    """One line per realism run measured beside its ideal lab: its real-time factor (by CPU) as
    a fraction of the ideal's."""
    return [f"{lab} under {profile}: real-time factor {figures[name]['rtf_cpu']:.1f} by CPU, "
            f"{_FractionOfIdeal(name, figures)} of the ideal's {figures[lab]['rtf_cpu']:.1f}"
            for lab in REALISM_LABS for profile in REALISM_PROFILES
            if (name := f"{lab}_{profile}") in figures and lab in figures]


HEADER = ["lab", "step (ms)", "simulated (s)", "wall (s)", "real-time factor", "CPU (s)",
          "RTF by CPU", "of ideal", "planning (s)"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=DEFAULT_RUNS,
                        help="runs per lab, the median is reported (default %(default)s)")
    parser.add_argument("--labs", nargs="+", choices=tuple(LABS), default=tuple(LABS),
                        help="which labs (default all)")
    parser.add_argument("--lab5-duration", type=float, default=None, metavar="S",
                        help="Lab 5's simulated seconds (default its own 100)")
    parser.add_argument("--interleave", action="store_true",
                        help="run the labs in turn, one run of each per round (default: each "
                             "lab's runs back to back)")
    parser.add_argument("--no-references", action="store_true",
                        help="leave out the two references without a lab")
    parser.add_argument("--realism-rounds", type=int, default=0, metavar="N",
                        help="also measure Lab 5's realism cost in N paired rounds of "
                             f"{REALISM_LAB5_SECONDS:g} s (or --lab5-duration S) each "
                             "(make bench: %d)" % REALISM_ROUNDS)
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    if args.lab5_duration is not None and not args.lab5_duration > 0:
        parser.error(f"--lab5-duration must be a positive number of seconds, got "
                     f"{args.lab5_duration:g}")
    figures = Measure(args.runs, args.labs, args.lab5_duration, args.interleave)
    print(FormatTable(HEADER, Rows(figures)))
    for line in RealismCostLines(figures):
        print(line)
    if args.realism_rounds > 0:
        realism = MeasureLab5Realism(args.realism_rounds,
                                     args.lab5_duration or REALISM_LAB5_SECONDS)
        print(FormatTable(RealismHeader(realism), RealismRows(realism)))
    if not args.no_references:
        print(FormatTable(REFERENCE_HEADER, ReferenceRows(MeasureReferences(args.runs))))


if __name__ == "__main__":
    main()
