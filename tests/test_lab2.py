"""Lab 2 simulated headlessly, closed loop and open loop."""

import numpy as np
import pytest

from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT
from anno_drake.labs.lab2_velocity import THEORETICAL_STOP


@pytest.fixture(scope="module")
def results(lab2_nominal):
    # RunLab2(), simulated once for the test process (conftest.py) and shared with
    # test_export.py and the effort-limit test in test_realism.py.
    return lab2_nominal.results


def test_stops_at_theoretical_point(results):
    # The course rounds the stop to 1e-6; the exact one is home + 0.15 m along (1, 0, -1)/sqrt(2).
    exact = np.array([0.2289, 0.0, 0.454]) + 0.15 / np.sqrt(2) * np.array([1.0, 0.0, -1.0])
    np.testing.assert_allclose(THEORETICAL_STOP, exact, atol=5e-7)
    # The README: the closed loop stops about 1e-10 m from it (measured 2.4e-11 m).
    assert np.linalg.norm(results["simulated_stop"] - exact) <= 3e-10
    assert results["stop_error"] <= 3e-10


def test_stays_on_the_line_and_within_limits(results):
    # Measured 6.0e-7 m (the README gives no figure for it): 10 times that.
    assert results["max_path_deviation"] <= 6e-6
    assert results["max_joint_speed"] <= HARDWARE_VELOCITY_LIMIT.max()
    # The line is travelled: the ee moved 0.15 m along it.
    run = results["run"]
    travelled = np.linalg.norm(run.X_WE[-1, :3, 3] - run.X_WE[0, :3, 3])
    assert travelled == pytest.approx(0.15, abs=3e-10)


def test_feedback_beats_open_loop(results):
    # The README: open loop (the course's J^-1 v) stops 9e-6 m off (measured 1.2e-5 m): the
    # command J(q)^-1 v is held over each step while J changes, and nothing corrects what that
    # leaves. Far below it the run would not be open loop; far above it, something else is wrong.
    assert 1e-6 <= results["open_loop_stop_error"] <= 1e-4
    assert results["open_loop_stop_error"] > 1e4 * results["stop_error"]
