"""Lab 5 simulated headlessly: the default scene for the full 100 s, and a moved obstacle."""

import numpy as np
import pytest
from lab5_clearance import ClearanceJitter
from lab5_scenes import OBSTACLE_BETWEEN

from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import LoadLab5Scenario, ScenarioJointTargets
from anno_drake.bell.scene import MakeLab5Geometry
from anno_drake.bell.strike_bound import ComputeStrikeBound
from anno_drake.labs.lab5_bell import RunLab5

# The README: strikes within 1e-10 m of the bell centre, 4e-11 m at 2 ms (measured 4.2e-11 m on
# the default scene): the arm is at the bell exactly at a step.
STRIKE_ERROR = 4e-10


def _clearance_agreement(results, scenario):
    """How far the monitor's least clearance may sit from the plan's dense check (m).

    The monitor samples every 10 ms, not densely (the clearance is flat at its least: measured
    5.6e-7 m apart on the default scene; 1e-6 m allowed), and SceneGraph's box-cylinder
    distance jumps under joint changes far below anything physical near the closest approach
    (about 4.5e-6 m, measured here on the plan as run; three times that allowed). A real
    difference still shows: one of the first three joints 2e-4 rad off the path there moves
    the clearance by 3e-5 to 4e-5 m.
    """
    jitter = ClearanceJitter(scenario, results["plan"])
    assert jitter < 2e-5
    return 3 * jitter + 1e-6


@pytest.fixture(scope="module")
def default_results():
    return RunLab5(LoadLab5Scenario())


def _dense_peaks(plan, scenario, samples=4001):
    """The plan's peak |qdot| and |qddot| over the limits, sampled densely (independent of the
    control-point bounds the plan reports)."""
    velocity_limit, acceleration_limit = scenario.limits.validated("limits")
    peak_velocity, peak_acceleration = 0.0, 0.0
    for segment in (plan.approach, plan.swing):
        for t in np.linspace(0.0, segment.duration, samples):
            peak_velocity = max(peak_velocity, np.max(np.abs(segment.velocity(t)) / velocity_limit))
            peak_acceleration = max(peak_acceleration,
                                    np.max(np.abs(segment.acceleration(t)) / acceleration_limit))
    return peak_velocity, peak_acceleration


def _check_strikes_follow_the_plan(results, scenario, max_error):
    """Every planned arrival at the bell within the run is one strike, each within the swing
    that arrives there, and each strike lands within max_error of the bell's centre; no run
    beats the bang-bang bound of its own targets. Returns that bound."""
    plan = results["plan"]
    arrivals = plan.StrikeTimes(results["duration"])
    assert results["strikes"] == len(arrivals)
    bound = ComputeStrikeBound(plan.targets["A"], plan.targets["B"], plan.targets["bell"],
                               *scenario.limits.validated("limits"), results["duration"])
    assert results["strikes"] <= bound.strikes
    assert arrivals[0] >= bound.first_strike - 1e-9
    assert np.all(np.diff(arrivals) >= bound.cycle - 1e-9)
    for strike, arrival in zip(results["strike_times"], arrivals, strict=True):
        assert arrival - plan.swing.duration < strike <= arrival + 1e-9
    assert max(results["strike_errors"]) <= max_error
    return bound


def _check_simulated_peaks_are_planned(results, scenario):
    """The arm moves as planned: its peak velocity and acceleration are the plan's."""
    assert results["planned_velocity_ratio"] <= 1.0
    assert results["planned_acceleration_ratio"] <= 1.0
    velocity, acceleration = _dense_peaks(results["plan"], scenario)
    # The plan's reported ratios bound its control points, so they bound the path too.
    assert velocity <= results["planned_velocity_ratio"] + 1e-12
    assert acceleration <= results["planned_acceleration_ratio"] + 1e-12
    # The simulated velocity is the mean over each step, the acceleration a difference of
    # those: measured within 1e-5 of the dense plan on the default scene.
    assert results["max_velocity_ratio"] == pytest.approx(velocity, abs=1e-4)
    assert results["max_acceleration_ratio"] == pytest.approx(acceleration, abs=1e-4)


def test_default_scene_reaches_the_bound(default_results):
    results = default_results
    scenario = LoadLab5Scenario()
    assert results["duration"] == 100.0
    # The README: 13 strikes in 100 s, the most the course's limits allow.
    assert results["strikes"] == 13
    bound = _check_strikes_follow_the_plan(results, scenario, max_error=STRIKE_ERROR)
    assert bound.strikes == 13
    assert results["collisions"] == 0
    # The README: never closer than 14 mm to the bottle (measured 14.59 mm), the plan's figure.
    assert results["min_clearance"] >= 0.014
    assert results["min_clearance"] >= scenario.clearance_margin
    assert results["min_clearance"] == pytest.approx(
        results["planned_min_clearance"], abs=_clearance_agreement(results, scenario))
    assert results["min_table_clearance"] >= scenario.clearance_margin
    # The README: peak velocity and acceleration 0.82 and 0.999 of the limits, the planned ones.
    _check_simulated_peaks_are_planned(results, scenario)
    assert results["max_velocity_ratio"] == pytest.approx(0.82, abs=0.01)
    assert results["max_acceleration_ratio"] == pytest.approx(0.999, abs=1e-3)
    # Every goal reached in time: the whole run on the C++ nominal command.
    assert results["on_schedule"] is True
    assert results["ringer_strikes"] == results["strikes"]
    # Nothing the safety stop would act on, nothing to report.
    assert results["events"] == [] and results["safety_stopped"] is False


def test_default_scene_timing_against_spec_bound(default_results):
    results = default_results
    # docs/lab5-bell.md: a swing takes at least 3.757 s (joint 1), the approach at least
    # 4.428 s (joint 2).
    assert results["swing_lower_bound"] == pytest.approx(3.757, abs=1e-3)
    assert results["approach_lower_bound"] == pytest.approx(4.428, abs=1e-3)
    # The README: each swing within 0.05 % of its bound (3.760 s against 3.757 s), then
    # stretched to whole steps (at most one step more).
    step = results["time_step"]
    assert results["swing_lower_bound"] <= results["swing_time"]
    assert results["swing_time"] <= 1.0005 * results["swing_lower_bound"] + step
    assert results["cycle_time"] == pytest.approx(2 * results["swing_time"], abs=1e-12)
    # The first approach within 3 % of its bound, plus its alignment to the steps.
    assert results["approach_time"] <= 1.03 * results["approach_lower_bound"] + step
    # Strikes come once a cycle, on the plant's steps: a slip of one step would be 2e-3 s.
    gaps = np.diff(results["strike_times"])
    np.testing.assert_allclose(gaps, results["cycle_time"], rtol=0, atol=1e-9)


def test_straight_path_would_collide_in_the_moved_scenario():
    scenario = LoadLab5Scenario(data=OBSTACLE_BETWEEN)
    targets = ScenarioJointTargets(scenario)
    geometry = MakeLab5Geometry(scenario)
    clearances = [geometry.Clearances(targets["B"] + s * (targets["bell"] - targets["B"]))[0]
                  for s in np.linspace(0.0, 1.0, 41)]
    assert min(clearances) < 0


def test_moved_obstacle_is_avoided():
    scenario = LoadLab5Scenario(data=OBSTACLE_BETWEEN)
    # Shortened to 20 s: two strikes show the swing both ways is collision-free.
    results = RunLab5(scenario, duration=20.0)
    assert results["strikes"] >= 2
    # (Measured 3.9e-12 m.)
    _check_strikes_follow_the_plan(results, scenario, max_error=STRIKE_ERROR)
    assert results["collisions"] == 0
    assert results["min_clearance"] >= scenario.clearance_margin
    assert results["min_clearance"] == pytest.approx(
        results["planned_min_clearance"], abs=_clearance_agreement(results, scenario))
    _check_simulated_peaks_are_planned(results, scenario)
    assert results["on_schedule"] is True


def test_planning_respects_the_margin_in_reasonable_time(default_results):
    # The default run's plan (as run: aligned to the steps), not a second planning.
    plan = default_results["plan"]
    # The README: about 1.5 s on this machine; 40 times that allows for a loaded machine.
    assert default_results["planning_time"] < 60.0
    assert plan.min_clearance >= Lab5Scenario().clearance_margin
    assert plan.min_table_clearance >= Lab5Scenario().clearance_margin
