"""The benchmark scripts' bookkeeping (no timings are asserted: they are printed, never tested)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

import bench_simulation  # noqa: E402
import run_benchmarks  # noqa: E402


def test_simulation_timer_adds_up_every_simulation_of_a_lab():
    # Lab 1 runs six simulations of 2 s each (three FK groups, three IK targets).
    figures = bench_simulation.MeasureLab("lab1")
    assert figures["sim_s"] == pytest.approx(12.0)
    assert figures["wall_s"] > 0 and figures["rtf"] == pytest.approx(12.0 / figures["wall_s"])


def test_bench_json_has_exactly_the_issue_s_keys():
    labs = {f"lab{n}": {"sim_s": 1.0, "wall_s": 0.5, "rtf": 2.0} for n in range(1, 6)}
    labs["lab5"].update(planning_s=3.0, planning_cpu_s=2.0)
    figures = run_benchmarks.Figures(
        {"fk_us": 1.0, "jacobian_us": 2.0, "drake_fk_us": 3.0, "drake_jacobian_us": 4.0,
         "fk_batch_us": 0.5},
        {"ik_batch_poses_per_s": 1e6, "ik_nearest_us": 9.0, "ik_nearest_success": 1.0,
         "drake_ik_ms": 2.0, "drake_ik_success": 0.4},
        labs,
    )
    assert set(figures) == {"ik_batch_poses_per_s", "ik_nearest_us", "drake_ik_ms",
                            "drake_ik_success", "fk_us", "jacobian_us", "labs"}
    assert set(figures["labs"]) == {"lab1", "lab2", "lab3", "lab4", "lab5"}
    assert all(set(lab) == {"sim_s", "wall_s", "rtf"} for name, lab in figures["labs"].items()
               if name != "lab5")
    assert set(figures["labs"]["lab5"]) == {"sim_s", "wall_s", "rtf", "planning_s",
                                            "planning_cpu_s"}


def test_planning_is_timed_on_its_own_in_wall_and_cpu_seconds():
    # One run: the default scene's plan, its geometry built too.
    figures = bench_simulation.MeasurePlanning(runs=1)
    assert set(figures) == {"planning_s", "planning_cpu_s"}
    assert 0.0 < figures["planning_cpu_s"] and 0.0 < figures["planning_s"]
    row = bench_simulation.Rows({"lab5": {"sim_s": 100.0, "wall_s": 4.0, "rtf": 25.0,
                                          "step_s": 0.002, **figures}})[0]
    assert row[-1] == f"{figures['planning_s']:.2f} ({figures['planning_cpu_s']:.2f} CPU)"


def test_lab5_realism_cost_pairs_each_round_and_turns_the_order(monkeypatch):
    # Fake runs: each run's CPU seconds are given by the round and the lab, so the fractions
    # are known; the order of the runs is recorded.
    cpu = {"lab5": [2.0, 4.0, 2.0], "lab5_course": [2.5, 4.0, 4.0],
           "lab5_noisy": [4.0, 5.0, 2.0]}
    seen = []

    def FakeMeasureLab(name, duration):
        assert duration == 30.0
        seen.append(name)
        return {"cpu_s": cpu[name][sum(1 for other in seen if other == name) - 1]}

    monkeypatch.setattr(bench_simulation, "MeasureLab", FakeMeasureLab)
    figures = bench_simulation.MeasureLab5Realism(3, 30.0, profiles=("course", "noisy"))
    # Round 1 from the ideal on, round 2 from course, round 3 from noisy.
    assert seen == ["lab5", "lab5_course", "lab5_noisy", "lab5_course", "lab5_noisy", "lab5",
                    "lab5_noisy", "lab5", "lab5_course"]
    # Per round the ideal's CPU s over the profile's: course 0.8, 1.0, 0.5; noisy 0.5, 0.8, 1.
    assert figures["course"] == pytest.approx({"fraction": 0.8, "low": 0.5, "high": 1.0})
    assert figures["noisy"] == pytest.approx({"fraction": 0.8, "low": 0.5, "high": 1.0})
    assert (figures["rounds"], figures["duration_s"], figures["ideal_cpu_s"]) == (3, 30.0, 2.0)
    assert bench_simulation.RealismRows(figures) == [["course", "0.80", "0.50 to 1.00"],
                                                     ["noisy", "0.80", "0.50 to 1.00"]]
