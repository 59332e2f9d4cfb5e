#!/usr/bin/env python3
"""The sweep engine's throughput: a 16-case Lab 5 sweep on 1 and on 2 embedded Dask workers.

The cases are Lab 5's default scene, full 100 s runs, with 16 different seeds (the ideal arm
draws nothing from its seed, so each case is the same run under another case id: what is
measured is the engine). Each sweep starts its own cluster and reruns every case (`force`).

Printed and returned: the wall time of each sweep (cluster start and stop included), the
speedup (the 1-worker wall over the 2-worker wall, i.e. the ratio of throughputs; the target
on a 2-core machine is at least 1.8), and the overhead per case of the 2-worker sweep beyond
the lab's own wall time, (workers x sweep wall) / cases - the mean of the children's wall
times (the target is under 1 s). The machine's other load shows in every figure.
"""

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

from anno_drake.sweep.case import SweepCase
from anno_drake.sweep.engine import RunSweep
from anno_drake.viz.table import FormatTable

DEFAULT_CASES = 16
SPEEDUP_TARGET = 1.8
OVERHEAD_TARGET_S = 1.0


def BenchCases(count: int = DEFAULT_CASES, duration: float | None = None) -> list[SweepCase]:
    """The sweep's cases: Lab 5's default scene with seeds 0 ... count - 1."""
    texts = [f"{{duration: {duration}}}"] if duration is not None else []
    return [SweepCase("lab5", seed=seed, scenario_text=texts, label=f"seed {seed}")
            for seed in range(count)]


def Overhead(workers: int, sweep_wall_s: float, child_walls_s: list[float]) -> float:
    """Seconds per case a sweep spends beyond its children's own wall time."""
    return workers * sweep_wall_s / len(child_walls_s) - statistics.fmean(child_walls_s)


def Figures(cases: int, wall_s_1_worker: float, wall_s_2_workers: float,
            child_walls_2_workers: list[float]) -> dict:
    """The figures results/bench.json holds under "sweep"."""
    return {
        "cases": cases,
        "wall_s_1_worker": wall_s_1_worker,
        "wall_s_2_workers": wall_s_2_workers,
        "speedup": wall_s_1_worker / wall_s_2_workers,
        "overhead_per_case_s": Overhead(2, wall_s_2_workers, child_walls_2_workers),
    }


def _Timed(cases: list[SweepCase], workers: int, out_dir: Path) -> tuple[float, list[float]]:
    import time

    start = time.monotonic()
    results = RunSweep(cases, out_dir, workers=workers, force=True, progress=False)
    wall = time.monotonic() - start
    failed = [f"{result.case.label}: {result.status} {result.reason}" for result in results
              if result.status != "ok"]
    if failed:
        raise RuntimeError(f"{len(failed)} bench cases failed, e.g. {failed[0]}")
    return wall, [result.wall_s for result in results]


def Measure(count: int = DEFAULT_CASES, duration: float | None = None) -> dict:
    """Runs the sweep on 1 and on 2 workers; returns Figures plus the mean child walls."""
    cases = BenchCases(count, duration)
    with tempfile.TemporaryDirectory(prefix="anno_drake_bench_sweep_") as folder:
        wall_1, children_1 = _Timed(cases, 1, Path(folder) / "one")
        wall_2, children_2 = _Timed(cases, 2, Path(folder) / "two")
    figures = Figures(count, wall_1, wall_2, children_2)
    details = {"child_wall_s_1_worker": statistics.fmean(children_1),
               "child_wall_s_2_workers": statistics.fmean(children_2),
               "overhead_per_case_s_1_worker": Overhead(1, wall_1, children_1)}
    return {**figures, **details}


def Rows(figures: dict) -> list[list[str]]:
    """The table's rows."""
    return [
        ["cases (Lab 5, 100 s each unless --duration)", f"{figures['cases']}"],
        ["sweep wall, 1 worker", f"{figures['wall_s_1_worker']:.1f} s "
                                 f"(a case {figures['child_wall_s_1_worker']:.1f} s)"],
        ["sweep wall, 2 workers", f"{figures['wall_s_2_workers']:.1f} s "
                                  f"(a case {figures['child_wall_s_2_workers']:.1f} s)"],
        ["speedup, 2 workers over 1", f"{figures['speedup']:.2f} (target >= {SPEEDUP_TARGET})"],
        ["overhead per case, 2 workers", f"{figures['overhead_per_case_s']:.2f} s "
                                         f"(target < {OVERHEAD_TARGET_S:g} s)"],
        ["overhead per case, 1 worker", f"{figures['overhead_per_case_s_1_worker']:.2f} s"],
    ]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=DEFAULT_CASES,
                        help="cases in each sweep (default %(default)s)")
    parser.add_argument("--duration", type=float,
                        help="simulated seconds per case (default: Lab 5's 100)")
    args = parser.parse_args()
    if args.cases < 2:
        parser.error("--cases must be at least 2")
    print(FormatTable(["sweep engine", "measured"], Rows(Measure(args.cases, args.duration))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
