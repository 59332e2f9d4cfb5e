"""benchmarks/bench_lab5.py's bookkeeping (its timings are printed, never tested)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import bench_lab5  # noqa: E402
import run_benchmarks  # noqa: E402

from anno_drake.bell.monitor import CollisionMonitor  # noqa: E402


def test_shares_time_the_python_callbacks_and_leave_them_as_they_were():
    original = CollisionMonitor._Sample
    # 2 s instead of 100: the approach, with every callback called many times (the monitor
    # 200 times, the safety stop 100, the ringer 40); the shares are of this run's CPU.
    figures = bench_lab5.MeasureShares(duration=2.0)
    assert CollisionMonitor._Sample is original
    shares = figures["shares"]
    assert set(shares) == {"collision_monitor", "safety_stop", "ringer_state_machine", "drake"}
    assert all(0.0 < share < 1.0 for share in shares.values())
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-12)
    assert figures["sim_s"] == 2.0
    assert figures["rtf_cpu"] == pytest.approx(2.0 / figures["sim_cpu_s"])


def test_rows_and_the_bench_json_carry_the_process_figures():
    figures = {"lab5_process_s": 12.5, "lab5_process_cpu_s": 11.0, "lab5_import_s": 1.5,
               "lab5_shares": {"sim_s": 100.0, "sim_cpu_s": 4.0, "rtf_cpu": 25.0,
                               "shares": {"collision_monitor": 0.25, "drake": 0.75}}}
    rows = bench_lab5.Rows(figures)
    assert rows[0] == ["one whole Lab 5 process, wall (CPU) s", "12.50 (11.00)"]
    assert rows[2][1] == "4.00 (25.0)"
    assert rows[3:] == [["  share: collision monitor", "25.0 %"], ["  share: drake", "75.0 %"]]
    written = run_benchmarks.Figures({"fk_us": 1.0, "jacobian_us": 2.0},
                                     {"ik_batch_poses_per_s": 1.0, "ik_nearest_us": 1.0,
                                      "drake_ik_ms": 1.0, "drake_ik_success": 1.0},
                                     {}, lab5_process=figures)
    assert {key: written[key] for key in figures} == figures
