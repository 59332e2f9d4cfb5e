"""Lab 5 simulated headlessly: the default scene for the full 100 s, and a moved obstacle."""

import numpy as np
import pytest

from anno_drake.bell_planner import PlanBellRinging
from anno_drake.lab5_bell import RunLab5
from anno_drake.lab5_scene import MakeLab5Geometry
from anno_drake.scenario import Lab5Scenario, LoadLab5Scenario, ScenarioJointTargets

# B, the bell and an obstacle elsewhere in reach, the obstacle on the straight line between B
# and the bell.
MOVED_SCENARIO = """
waypoint_b: [0.20, 0.20, 0.07]
bell:
  center: [0.32, -0.12, 0.10]
obstacle:
  center: [0.26, 0.04, 0.09]
  radius: 0.025
  height: 0.18
"""


@pytest.fixture(scope="module")
def default_results():
    return RunLab5(LoadLab5Scenario())


def test_default_scene_reaches_the_bound(default_results):
    results = default_results
    assert results["duration"] == 100.0
    assert results["strikes"] >= 13
    assert results["collisions"] == 0
    assert results["min_clearance"] >= 0.010
    assert results["min_table_clearance"] >= 0.010
    assert max(results["strike_errors"]) <= 1e-3
    assert results["planned_velocity_ratio"] <= 1.0
    assert results["planned_acceleration_ratio"] <= 1.0
    assert results["max_velocity_ratio"] <= 1.02
    assert results["max_acceleration_ratio"] <= 1.02
    # Every goal reached in time: the whole run on the C++ nominal command.
    assert results["on_schedule"] is True
    assert results["ringer_strikes"] == results["strikes"]


def test_default_scene_timing_against_spec_bound(default_results):
    results = default_results
    # SPEC.md: a swing takes at least 3.757 s (joint 1), the approach at least 4.428 s (joint 2).
    assert results["swing_lower_bound"] == pytest.approx(3.757, abs=1e-3)
    assert results["approach_lower_bound"] == pytest.approx(4.428, abs=1e-3)
    assert results["swing_lower_bound"] <= results["cycle_time"] / 2 <= 1.001 * 3.757
    # Strikes come once a cycle.
    gaps = np.diff(results["strike_times"])
    np.testing.assert_allclose(gaps, results["cycle_time"], atol=2e-3)


def test_straight_path_would_collide_in_the_moved_scenario():
    scenario = LoadLab5Scenario(data=MOVED_SCENARIO)
    targets = ScenarioJointTargets(scenario)
    geometry = MakeLab5Geometry(scenario)
    clearances = [geometry.Clearances(targets["B"] + s * (targets["bell"] - targets["B"]))[0]
                  for s in np.linspace(0.0, 1.0, 41)]
    assert min(clearances) < 0


def test_moved_obstacle_is_avoided():
    scenario = LoadLab5Scenario(data=MOVED_SCENARIO)
    # Shortened to 20 s: two strikes show the swing both ways is collision-free.
    results = RunLab5(scenario, duration=20.0)
    assert results["strikes"] >= 2
    assert results["collisions"] == 0
    assert results["min_clearance"] >= scenario.clearance_margin
    assert results["planned_acceleration_ratio"] <= 1.0
    assert results["max_acceleration_ratio"] <= 1.02
    assert max(results["strike_errors"]) <= 1e-3


def test_planning_is_fast_and_respects_the_margin():
    plan = PlanBellRinging(Lab5Scenario())
    assert plan.planning_time < 30.0
    assert plan.min_clearance >= 0.010
    assert plan.min_table_clearance >= 0.010
