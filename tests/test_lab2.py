"""Lab 2 simulated headlessly, closed loop and open loop."""

import numpy as np
import pytest

from anno_drake.lab2_velocity import THEORETICAL_STOP, RunLab2
from anno_drake.limits import HARDWARE_VELOCITY_LIMIT


@pytest.fixture(scope="module")
def results():
    return RunLab2()


def test_stops_at_theoretical_point(results):
    # SPEC rounds the stop to 1e-6; the exact one is home + 0.15 m along (1, 0, -1)/sqrt(2).
    exact = np.array([0.2289, 0.0, 0.454]) + 0.15 / np.sqrt(2) * np.array([1.0, 0.0, -1.0])
    np.testing.assert_allclose(THEORETICAL_STOP, exact, atol=5e-7)
    assert np.linalg.norm(results["simulated_stop"] - exact) <= 1e-5
    assert results["stop_error"] <= 1e-5


def test_stays_on_the_line_and_within_limits(results):
    assert results["max_path_deviation"] <= 1e-5
    assert results["max_joint_speed"] <= HARDWARE_VELOCITY_LIMIT.max()
    # The line is travelled: the ee moved 0.15 m along it.
    run = results["run"]
    travelled = np.linalg.norm(run.X_WE[-1, :3, 3] - run.X_WE[0, :3, 3])
    assert travelled == pytest.approx(0.15, abs=1e-5)


def test_feedback_beats_open_loop(results):
    assert results["open_loop_stop_error"] > 10 * results["stop_error"]
    # Open loop still follows the line roughly: the seed's own method.
    assert results["open_loop_stop_error"] < 1e-3
