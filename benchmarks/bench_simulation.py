#!/usr/bin/env python3
"""Simulation speed: every lab run as `make run` runs it (its Run function, headless), timed.

For each lab: the simulated seconds (all of its simulations: Lab 1 has six, Labs 2 and 4 a
closed- and an open-loop run), the wall seconds spent advancing them (building the diagrams
and computing the figures are not counted), and the real-time factor, their ratio; for Lab 5
also the planning time, which comes before its simulation. The median of several runs.
Lab 5 is measured at its own plant step (2 ms) and, as "lab5_1ms", at the other labs' 1 ms.
"""

import argparse
import statistics
import time

from anno_drake.cli import FormatTable
from anno_drake.lab1_kinematics import RunLab1
from anno_drake.lab2_velocity import RunLab2
from anno_drake.lab3_trajectory import RunLab3
from anno_drake.lab4_fixed_point import RunLab4
from anno_drake.lab5_bell import DEFAULT_TIME_STEP, RunLab5
from anno_drake.progress import SimulationObserver, SimulationProgress
from anno_drake.scenario import LoadLab5Scenario

DEFAULT_RUNS = 3


class SimulationTimer(SimulationObserver):
    """Adds up simulated and wall time over every simulation it is shown."""

    def __init__(self):
        self.simulated = 0.0
        self.wall = 0.0
        self._context = None

    def _Close(self) -> None:
        if self._context is not None:
            self.simulated += self._context.get_time() - self._start_time
            self.wall += self._last_wall - self._start_wall
            self._context = None

    def Begin(self, simulator, time_offset: float) -> None:
        self._Close()
        self._context = simulator.get_context()
        self._start_time = self._context.get_time()
        self._start_wall = self._last_wall = time.perf_counter()

    def Sample(self, context, time_offset: float) -> None:
        self._last_wall = time.perf_counter()

    def Totals(self) -> tuple[float, float]:
        """(simulated s, wall s) so far."""
        self._Close()
        return self.simulated, self.wall


# name: (run it with a progress, its plant step in s)
LABS = {
    "lab1": (lambda progress: RunLab1(progress=progress), 1e-3),
    "lab2": (lambda progress: RunLab2(progress=progress), 1e-3),
    "lab3": (lambda progress: RunLab3(progress=progress), 1e-3),
    "lab4": (lambda progress: RunLab4(progress=progress), 1e-3),
    "lab5": (lambda progress: RunLab5(LoadLab5Scenario(), progress=progress), DEFAULT_TIME_STEP),
    "lab5_1ms": (lambda progress: RunLab5(LoadLab5Scenario(), progress=progress,
                                          time_step=1e-3), 1e-3),
}


def MeasureLab(name: str) -> dict:
    """One run of a lab: {"sim_s", "wall_s", "rtf", "step_s"} (and "planning_s" for Lab 5)."""
    timer = SimulationTimer()
    run, step = LABS[name]
    results = run(SimulationProgress(enabled=False, observers=[timer]))
    simulated, wall = timer.Totals()
    figures = {"sim_s": simulated, "wall_s": wall, "rtf": simulated / wall, "step_s": step}
    if name.startswith("lab5"):
        figures["planning_s"] = results["planning_time"]
    return figures


def Measure(runs: int = DEFAULT_RUNS, labs=tuple(LABS)) -> dict:
    """{"lab1": {"sim_s", "wall_s", "rtf", "step_s"}, ..., "lab5": {..., "planning_s"}}, each
    figure the median of `runs` runs (the real-time factor from the median wall time)."""
    figures = {}
    for name in labs:
        samples = [MeasureLab(name) for _ in range(runs)]
        wall = statistics.median(sample["wall_s"] for sample in samples)
        figures[name] = {"sim_s": samples[0]["sim_s"], "wall_s": wall,
                         "rtf": samples[0]["sim_s"] / wall, "step_s": samples[0]["step_s"]}
        if name.startswith("lab5"):
            figures[name]["planning_s"] = statistics.median(s["planning_s"] for s in samples)
    return figures


def Rows(figures: dict) -> list[list[str]]:
    """Table rows: lab, plant step ms, simulated s, wall s, real-time factor, planning s."""
    return [[name, f"{1e3 * lab['step_s']:g}", f"{lab['sim_s']:.1f}", f"{lab['wall_s']:.2f}",
             f"{lab['rtf']:.1f}", f"{lab['planning_s']:.2f}" if "planning_s" in lab else "-"]
            for name, lab in figures.items()]


HEADER = ["lab", "step (ms)", "simulated (s)", "wall (s)", "real-time factor", "planning (s)"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=DEFAULT_RUNS,
                        help="runs per lab, the median is reported (default %(default)s)")
    parser.add_argument("--labs", nargs="+", choices=tuple(LABS), default=tuple(LABS),
                        help="which labs (default all)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    print(FormatTable(HEADER, Rows(Measure(args.runs, args.labs))))


if __name__ == "__main__":
    main()
