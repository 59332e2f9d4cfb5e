"""Lab 4 simulated headlessly: the ee origin stays put while the tool turns."""

import numpy as np
import pytest

from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.labs.lab4_fixed_point import FIXED_POINT


@pytest.fixture(scope="module")
def results(lab4_nominal):
    # RunLab4(), simulated once for the test process (conftest.py) and shared with the
    # effort-limit test in test_realism.py.
    return lab4_nominal.results


def test_holds_the_point_while_turning(results):
    # The tool tilts 45 degrees, to the reference's tracking (measured 45.002).
    assert results["rotation_deg"] == pytest.approx(45.0, abs=0.02)
    # The README: largest drift about 4e-6 m (measured 5.4e-6 m); 2e-4 m is the open loop's.
    assert results["max_drift"] <= 4e-5
    # Back where the reference ends: measured 9e-10 rad.
    assert results["final_orientation_error"] <= 1e-8
    run = results["run"]
    np.testing.assert_allclose(run.X_WE[0, :3, 3], FIXED_POINT, atol=1e-12)
    assert np.all(run.q >= POSITION_LOWER) and np.all(run.q <= POSITION_UPPER)


def test_open_loop_drifts_more(results):
    # The README: open loop 2e-4 m (measured 2.6e-4 m), the integration error nothing corrects.
    assert 2e-5 <= results["open_loop_max_drift"] <= 2e-3
    assert results["open_loop_max_drift"] > 10 * results["max_drift"]
