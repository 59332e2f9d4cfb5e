#!/usr/bin/env python3
"""Every benchmark (bench_kinematics.py, bench_ik.py, bench_simulation.py, bench_lab5.py,
bench_sweep.py, bench_velocity.py) in one run, as `make bench` runs them: one table, and with
--json the figures in one file:

    {"ik_batch_poses_per_s", "ik_nearest_us", "drake_ik_ms", "drake_ik_success", "fk_us",
     "jacobian_us", "labs": {"lab1": {"sim_s", "wall_s", "rtf", "step_s"}, ..., "lab5": {"sim_s",
     "wall_s", "rtf", "step_s", "planning_s", "planning_cpu_s"}, "lab5_1ms": {"sim_s", "wall_s",
     "rtf", "step_s"}}, "references": {"plant_pd_servos_1ms_rtf", "station_1ms_rtf"},
     "sweep": {"cases", "wall_s_1_worker", "wall_s_2_workers", "speedup",
     "overhead_per_case_s"}, "lab5_process_s", "lab5_process_cpu_s", "lab5_import_s",
     "lab5_shares": {"sim_s", "sim_cpu_s", "rtf_cpu", "shares": {"safety_stop",
     "ringer_state_machine", "ee_pose_sensor", "drake"}, "monitor_after_run_cpu_s"},
     "velocity_labs": {"lab2": {"sim_s", "wall_s", "cpu_s", "rtf", "cpu_rtf"}, "lab4": {...},
     "station_cpu_rtf"},
     "velocity_harness": {"direct_us", "in_lab_us", "harness_us", "built_in_us"},
     "lab5_realism": {"rounds", "duration_s", "ideal_cpu_s", "course": {"fraction", "low",
     "high"}, "servo": {...}, "servo_stiff": {...}, "noisy": {...}}}

(microseconds, milliseconds and seconds as the names say; successes as fractions;
"planning_s" and "planning_cpu_s" are the wall and process CPU seconds of planning Lab 5's
default scene, its planning geometry included; "sweep" is a 16-case Lab 5 sweep on 1 and on 2
Dask workers, see bench_sweep.py, which --skip-sweep leaves out: it takes several minutes;
"lab5_process_s" is one whole Lab 5 process, the figure a sweep pays per case, and
"lab5_shares" where its simulation's CPU time goes, see bench_lab5.py).
The labs are run in turn, one run of each per round (bench_simulation.py --interleave); then
Lab 5 again for what each realism profile costs it, in 9 paired rounds of 30 s
("lab5_realism", bench_simulation.MeasureLab5Realism: each profile's CPU real-time factor over
the ideal's of its round, the median and the range over the rounds). The
machine's other load shows in every figure: the ratios and the CPU seconds are what carry
over.
"""

import argparse
import json
import sys
from pathlib import Path

import bench_ik
import bench_kinematics
import bench_lab5
import bench_simulation
import bench_sweep
import bench_velocity

from anno_drake.viz.table import FormatTable

SWEEP_KEYS = ("cases", "wall_s_1_worker", "wall_s_2_workers", "speedup", "overhead_per_case_s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", metavar="FILE", type=Path, help="also write the figures here")
    parser.add_argument("--runs", type=int, default=bench_simulation.DEFAULT_RUNS,
                        help="runs per lab, the median is reported (default %(default)s)")
    parser.add_argument("--skip-sweep", action="store_true",
                        help="leave out the sweep engine's benchmark (bench_sweep.py)")
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    kinematics = bench_kinematics.Measure()
    ik = bench_ik.Measure()
    # The labs in turn, one run of each per round: each profile's fraction of its ideal lab's
    # then compares runs that met the same machine speed (run back to back, the profiles
    # after the ideal, a change of speed between them moved the fractions by 0.2).
    labs = bench_simulation.Measure(args.runs, interleave=True)
    lab5_realism = bench_simulation.MeasureLab5Realism()
    references = bench_simulation.MeasureReferences(args.runs)
    velocity_labs = bench_velocity.MeasureLabs(args.runs)
    velocity_labs["station_cpu_rtf"] = bench_velocity.MeasureStationCpuRtf(args.runs)
    harness = bench_velocity.MeasureHarness(args.runs)
    lab5_process = bench_lab5.Measure(args.runs)
    sweep = None if args.skip_sweep else bench_sweep.Measure()
    print(FormatTable(["kinematics and IK", "measured"],
                      bench_kinematics.Rows(kinematics) + bench_ik.Rows(ik)))
    print()
    print(f"simulation, median of {args.runs} run(s) (wall: advancing the simulators only)")
    print(FormatTable(bench_simulation.HEADER, bench_simulation.Rows(labs)))
    print(FormatTable(bench_simulation.REFERENCE_HEADER,
                      bench_simulation.ReferenceRows(references)))
    print(FormatTable(bench_simulation.RealismHeader(lab5_realism),
                      bench_simulation.RealismRows(lab5_realism)))
    print()
    print(f"the velocity labs, wall and process CPU, median of {args.runs} run(s)")
    print(FormatTable(bench_velocity.HEADER, bench_velocity.Rows(
        {name: lab for name, lab in velocity_labs.items() if name != "station_cpu_rtf"})))
    print(f"the station alone, for scale: CPU real-time factor "
          f"{velocity_labs['station_cpu_rtf']:.1f}")
    print(FormatTable(bench_velocity.HARNESS_HEADER, bench_velocity.HarnessRows(harness)))
    print()
    print(FormatTable(["Lab 5, default scene, ideal", "measured"], bench_lab5.Rows(lab5_process)))
    if sweep is not None:
        print()
        print(FormatTable(["sweep engine", "measured"], bench_sweep.Rows(sweep)))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps(Figures(kinematics, ik, labs, references, sweep, lab5_process,
                               velocity_labs, harness, lab5_realism), indent=2)
            + "\n")
    return 0


def Figures(kinematics: dict, ik: dict, labs: dict, references: dict | None = None,
            sweep: dict | None = None, lab5_process: dict | None = None,
            velocity_labs: dict | None = None, harness: dict | None = None,
            lab5_realism: dict | None = None) -> dict:
    """The JSON figures from the benchmarks' measurements (the sweep's: the issue's five;
    `lab5_process`: bench_lab5's, at the top level; `velocity_labs` and `harness`:
    bench_velocity's; `lab5_realism`: bench_simulation.MeasureLab5Realism's)."""
    return {
        "ik_batch_poses_per_s": ik["ik_batch_poses_per_s"],
        "ik_nearest_us": ik["ik_nearest_us"],
        "drake_ik_ms": ik["drake_ik_ms"],
        "drake_ik_success": ik["drake_ik_success"],
        "fk_us": kinematics["fk_us"],
        "jacobian_us": kinematics["jacobian_us"],
        "labs": {name: dict(figures) for name, figures in labs.items()},
        **({"references": dict(references)} if references else {}),
        **({"velocity_labs": dict(velocity_labs)} if velocity_labs else {}),
        **({"velocity_harness": dict(harness)} if harness else {}),
        **({"sweep": {key: sweep[key] for key in SWEEP_KEYS}} if sweep else {}),
        **(dict(lab5_process) if lab5_process else {}),
        **({"lab5_realism": dict(lab5_realism)} if lab5_realism else {}),
    }


if __name__ == "__main__":
    sys.exit(main())
