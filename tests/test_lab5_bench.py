"""benchmarks/bench_lab5.py's bookkeeping (its timings are printed, never tested)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import bench_lab5  # noqa: E402
import run_benchmarks  # noqa: E402

from anno_drake.arm.sensors import EePoseSensor  # noqa: E402
from anno_drake.bell.monitor import LoggedCollisionMonitor  # noqa: E402
from anno_drake.bell.ringer import BellRinger  # noqa: E402


def test_shares_time_the_python_callbacks_and_leave_them_as_they_were():
    originals = (BellRinger._Update, EePoseSensor._CalcEePose, LoggedCollisionMonitor.Status)
    # 2 s instead of 100: the approach, with every callback called many times (the safety
    # stop 100 times, the ringer 40, its ee pose read as often); the shares are of this run's
    # CPU, and the monitor's 200 samples are measured after it.
    figures = bench_lab5.MeasureShares(duration=2.0)
    assert (BellRinger._Update, EePoseSensor._CalcEePose,
            LoggedCollisionMonitor.Status) == originals
    shares = figures["shares"]
    assert set(shares) == {"safety_stop", "ringer_state_machine", "ee_pose_sensor", "drake"}
    assert all(0.0 < share < 1.0 for share in shares.values())
    assert sum(shares.values()) == pytest.approx(1.0, abs=1e-12)
    assert figures["sim_s"] == 2.0
    assert figures["rtf_cpu"] == pytest.approx(2.0 / figures["sim_cpu_s"])
    assert 0.0 < figures["monitor_after_run_cpu_s"] < figures["sim_cpu_s"]
    # Every 20 ms and 50 ms from 0 to 2 s (not at 2 s itself: the run ends there), the ee pose
    # read once per update of the state machine (on schedule its Python command is not used).
    assert figures["calls"] == {"safety_stop": 100, "ringer_state_machine": 40,
                                "ee_pose_sensor": 40}
    measuring = figures["safety_stop_measuring"]
    assert 1 <= measuring["calls"] < 100  # the memo certifies some checks, not all
    assert 0.0 < measuring["share"] < shares["safety_stop"]


def test_a_timed_call_inside_another_counts_for_itself_only():
    class Outer:
        def Run(self):
            Inner().Run()
            _Spin(0.02)

    class Inner:
        def Run(self):
            _Spin(0.03)

    module = type(sys)("timed_for_the_test")
    module.Outer, module.Inner = Outer, Inner
    sys.modules[module.__name__] = module
    try:
        callbacks = (("outer", module.__name__, "Outer", "Run"),
                     ("inner", module.__name__, "Inner", "Run"))
        with bench_lab5._CallbackTimer(callbacks) as timer:
            Outer().Run()
    finally:
        del sys.modules[module.__name__]
    assert timer.seconds["inner"] == pytest.approx(0.03, abs=0.01)
    assert timer.seconds["outer"] == pytest.approx(0.02, abs=0.01)


def _Spin(seconds: float) -> None:
    # Burns process CPU for `seconds` (the timer counts CPU, not wall time).
    import time

    end = time.process_time() + seconds
    while time.process_time() < end:
        pass


def test_rows_and_the_bench_json_carry_the_process_figures():
    figures = {"lab5_process_s": 12.5, "lab5_process_cpu_s": 11.0, "lab5_import_s": 1.5,
               "lab5_shares": {"sim_s": 100.0, "sim_cpu_s": 4.0, "rtf_cpu": 25.0,
                               "shares": {"safety_stop": 0.25, "drake": 0.75}}}
    rows = bench_lab5.Rows(figures)
    assert rows[0] == ["one whole Lab 5 process, wall (CPU) s", "12.50 (11.00)"]
    assert rows[2][1] == "4.00 (25.0)"
    assert rows[3:] == [["  share: safety stop", "25.0 %"], ["  share: drake", "75.0 %"]]
    figures["lab5_shares"]["calls"] = {"safety_stop": 5000}
    figures["lab5_shares"]["safety_stop_measuring"] = {"calls": 1637, "share": 0.125}
    assert bench_lab5.Rows(figures)[3:] == [
        ["  share: safety stop (5000 calls)", "25.0 %"], ["  share: drake", "75.0 %"],
        ["    of the safety stop's: its 1637 clearance queries", "12.5 %"]]
    figures["lab5_shares"]["monitor_after_run_cpu_s"] = 0.125
    assert bench_lab5.Rows(figures)[-1] == [
        "the collision monitor's log measured after the run, CPU s", "0.125"]
    written = run_benchmarks.Figures({"fk_us": 1.0, "jacobian_us": 2.0},
                                     {"ik_batch_poses_per_s": 1.0, "ik_nearest_us": 1.0,
                                      "drake_ik_ms": 1.0, "drake_ik_success": 1.0},
                                     {}, lab5_process=figures)
    assert {key: written[key] for key in figures} == figures
