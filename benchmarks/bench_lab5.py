#!/usr/bin/env python3
"""Lab 5 as a sweep pays for it: one whole process, and where its simulation's time goes.

- "lab5_process_s" (and "lab5_process_cpu_s"): the wall (and CPU) seconds of one whole
  `diagrams/lab5_bell.py --quiet --json FILE` process, the default scene under `ideal`:
  starting Python, importing Drake and the project, building the scene, planning, building the
  diagram, simulating 100 s and writing the JSON; "lab5_import_s" the same for a process that
  only imports what the script imports. The median of several runs.
- "lab5_shares": the simulation's process CPU seconds ("sim_cpu_s", its real-time factor
  "rtf_cpu") and the fractions of them spent in the Python systems that run during it, each
  timed around its own callback: the safety stop's checks, the ringer's state machine and the
  station's ee pose sensor (Python, evaluated when the state machine reads the ee pose; its
  time is not counted in the state machine's); "drake" is the rest, Drake's own: the plant's
  step, the servo's computed torque, the loggers (the collision monitor's among them), the
  nominal command's C++ systems and the event dispatch. "monitor_after_run_cpu_s": the CPU
  seconds of measuring the collision monitor's log after the run (`LoggedCollisionMonitor`'s
  `Status`), which was a Python sample every 10 ms of the simulation before. "calls": how often
  each timed callback ran; "safety_stop_measuring": the safety stop's checks that asked
  SceneGraph for the clearance (those its memo did not certify), their count and the fraction
  of the simulation's CPU they took (within the safety stop's share). From one in-process run
  of `RunLab5`. The timers' own cost, two clock readings and a few Python operations a call,
  is counted in the callbacks' shares, so those are a little high.

On a shared machine the CPU seconds are the figures to compare, beside the references of
bench_simulation.py measured in the same hour.
"""

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "diagrams" / "lab5_bell.py"
DEFAULT_RUNS = 3
# What diagrams/lab5_bell.py imports before it parses its arguments.
IMPORTS = ("import anno_drake.bell.scenario, anno_drake.cli, anno_drake.labs.lab5_bell, "
           "anno_drake.viz.table")
# The Python callbacks timed in the simulation: (share name, module, class, method).
CALLBACKS = (
    ("safety_stop", "anno_drake.bell.safety", "SafetySupervisor", "_Update"),
    ("ringer_state_machine", "anno_drake.bell.ringer", "BellRinger", "_Update"),
    ("ee_pose_sensor", "anno_drake.arm.sensors", "EePoseSensor", "_CalcEePose"),
)
# The safety stop's checks that measure (timed apart: within the safety stop's own share).
MEASURING = (("safety_stop_measuring", "anno_drake.bell.safety", "SafetySupervisor",
              "_MeasureClearance"),)
# The collision monitor's measurement, after the run.
AFTER_RUN = (("monitor_after_run", "anno_drake.bell.monitor", "LoggedCollisionMonitor",
              "Status"),)


def _Process(arguments: list[str]) -> tuple[float, float]:
    """(wall s, CPU s) of one child process running `python arguments...`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, *arguments], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def MeasureProcess(runs: int = DEFAULT_RUNS) -> dict:
    """{"lab5_process_s", "lab5_process_cpu_s", "lab5_import_s"}: medians of `runs` runs."""
    walls, cpus, imports = [], [], []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(runs):
            imports.append(_Process(["-c", IMPORTS])[0])
            wall, cpu = _Process([str(SCRIPT), "--quiet", "--json",
                                  str(Path(folder) / "lab5.json")])
            walls.append(wall)
            cpus.append(cpu)
    return {"lab5_process_s": statistics.median(walls),
            "lab5_process_cpu_s": statistics.median(cpus),
            "lab5_import_s": statistics.median(imports)}


class _CallbackTimer:
    """Adds up the process CPU seconds spent in some methods while installed; a timed method
    called from inside another (the ee pose sensor, evaluated by the ringer's update) counts
    for itself only, not for its caller."""

    def __init__(self, callbacks=CALLBACKS):
        self.seconds = {name: 0.0 for name, *_ in callbacks}
        self.calls = {name: 0 for name, *_ in callbacks}
        self._callbacks = callbacks
        self._originals = []
        # Per timed call in progress, the seconds of the timed calls nested in it.
        self._nested = []

    def __enter__(self):
        import importlib

        for name, module_name, class_name, method_name in self._callbacks:
            owner = getattr(importlib.import_module(module_name), class_name)
            original = getattr(owner, method_name)
            self._originals.append((owner, method_name, original))
            setattr(owner, method_name, self._Timed(name, original))
        return self

    def _Timed(self, name: str, original):
        seconds, calls, clock, nested = self.seconds, self.calls, time.process_time, self._nested

        def timed(*arguments):
            calls[name] += 1
            nested.append(0.0)
            start = clock()
            try:
                return original(*arguments)
            finally:
                elapsed = clock() - start
                seconds[name] += elapsed - nested.pop()
                if nested:
                    nested[-1] += elapsed

        return timed

    def __exit__(self, *_):
        for owner, method_name, original in self._originals:
            setattr(owner, method_name, original)


class _SimulationCpu:
    """A SimulationObserver adding up the process CPU seconds between its first and last call
    (the simulation's AdvanceTo, nothing before or after it)."""

    def __init__(self):
        self.start = self.end = None

    def Begin(self, simulator, time_offset: float) -> None:
        self.start = time.process_time()

    def Sample(self, context, time_offset: float) -> None:
        self.end = time.process_time()


def MeasureShares(duration: float | None = None) -> dict:
    """{"sim_s", "sim_cpu_s", "rtf_cpu", "shares": {callback: fraction, ..., "drake": the
    rest}, "calls": {callback: count}, "safety_stop_measuring": {"calls", "share"},
    "monitor_after_run_cpu_s"} of one run of the default Lab 5 (at 2 ms, `ideal`), `duration`
    simulated seconds (default the scenario's 100)."""
    from anno_drake.bell.scenario import LoadLab5Scenario
    from anno_drake.harness.progress import SimulationProgress
    from anno_drake.labs.lab5_bell import RunLab5

    observer = _SimulationCpu()
    with (_CallbackTimer() as timer, _CallbackTimer(MEASURING) as measuring,
          _CallbackTimer(AFTER_RUN) as after):
        results = RunLab5(LoadLab5Scenario(), duration,
                          progress=SimulationProgress(enabled=False, observers=[observer]))
    total = observer.end - observer.start
    shares = {name: seconds / total for name, seconds in timer.seconds.items()}
    shares["drake"] = 1.0 - sum(shares.values())
    name = MEASURING[0][0]
    return {"sim_s": results["duration"], "sim_cpu_s": total,
            "rtf_cpu": results["duration"] / total, "shares": shares, "calls": timer.calls,
            name: {"calls": measuring.calls[name], "share": measuring.seconds[name] / total},
            "monitor_after_run_cpu_s": after.seconds["monitor_after_run"]}


def Measure(runs: int = DEFAULT_RUNS) -> dict:
    """MeasureProcess's figures and "lab5_shares" (MeasureShares)."""
    return {**MeasureProcess(runs), "lab5_shares": MeasureShares()}


def Rows(figures: dict) -> list[list[str]]:
    """Table rows: what, measured."""
    shares = figures["lab5_shares"]
    rows = [
        ["one whole Lab 5 process, wall (CPU) s",
         f"{figures['lab5_process_s']:.2f} ({figures['lab5_process_cpu_s']:.2f})"],
        ["of which a process that only imports, wall s", f"{figures['lab5_import_s']:.2f}"],
        ["Lab 5's simulation, CPU s (real-time factor)",
         f"{shares['sim_cpu_s']:.2f} ({shares['rtf_cpu']:.1f})"],
    ]
    calls = shares.get("calls", {})
    rows += [[f"  share: {name.replace('_', ' ')}"
              + (f" ({calls[name]} calls)" if name in calls else ""), f"{100 * share:.1f} %"]
             for name, share in shares["shares"].items()]
    if "safety_stop_measuring" in shares:
        measuring = shares["safety_stop_measuring"]
        rows.append([f"    of the safety stop's: its {measuring['calls']} clearance queries",
                     f"{100 * measuring['share']:.1f} %"])
    if "monitor_after_run_cpu_s" in shares:
        rows.append(["the collision monitor's log measured after the run, CPU s",
                     f"{shares['monitor_after_run_cpu_s']:.3f}"])
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=DEFAULT_RUNS,
                        help="whole processes timed, the median is reported "
                             "(default %(default)s)")
    parser.add_argument("--json", metavar="FILE", type=Path, help="also write the figures here")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    from anno_drake.viz.table import FormatTable

    figures = Measure(args.runs)
    print(FormatTable(["Lab 5, default scene, ideal", "measured"], Rows(figures)))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
