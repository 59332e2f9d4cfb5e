"""Lab 4 simulated headlessly: the ee origin stays put while the tool turns."""

import numpy as np
import pytest

from anno_drake.lab4_fixed_point import FIXED_POINT, RunLab4
from anno_drake.limits import POSITION_LOWER, POSITION_UPPER


@pytest.fixture(scope="module")
def results():
    return RunLab4()


def test_holds_the_point_while_turning(results):
    assert results["rotation_deg"] >= 40.0
    assert results["max_drift"] <= 2e-4
    assert results["final_orientation_error"] <= 1e-6
    run = results["run"]
    np.testing.assert_allclose(run.X_WE[0, :3, 3], FIXED_POINT, atol=1e-12)
    assert np.all(run.q >= POSITION_LOWER) and np.all(run.q <= POSITION_UPPER)


def test_open_loop_drifts_more(results):
    assert results["open_loop_max_drift"] > 5 * results["max_drift"]
