r"""A Lab 3 trajectory made the Drake way: a PiecewisePolynomial played by a TrajectorySource.

The spline is Drake's cubic through the lab's joint waypoints at the lab's via times, at rest
at both ends, its acceleration continuous through the two inner waypoints. A `TrajectorySource`
with `output_derivative_order=2` outputs the positions and their first two derivatives stacked,
[q; qdot; qddot] (18). Its port is called `y0`, not `state`: the lab takes a system's only
output under any name when its size is the role's, and says so when it runs. 18 is the
trajectory role's `state` (12) and `acceleration` (6) together, so the lab splits it; with
`output_derivative_order=1` the 12 entries are `state` alone, and the lab then tracks the plan
without the acceleration feed-forward, less closely.

    anno-drake lab3 --use trajectory=examples/trajectory_source.py:CubicSplineTrajectory

(or `python diagrams/lab3_trajectory.py --use ...`). The report shows what the cubic costs
against the built-in minimum-jerk quintic at the same via times: it passes the waypoints as
closely and a little slower, but its acceleration jumps at the start and the end (a cubic at
rest at its ends still accelerates there) and peaks above the course's limit, because the lab's
via times were chosen for the quintic.
"""

import numpy as np
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial


def CubicSplineTrajectory(q_points, via_times):
    """The trajectory role from a cubic spline through the waypoints.

    The lab calls it with the two arguments it names (see `anno_drake.harness.roles`).

    Args:
        q_points: the joint waypoints, one row per waypoint (4, 6), rad.
        via_times: when to pass them (4,), s.

    Returns:
        A TrajectorySource whose output is [q; qdot; qddot] of the spline.
    """
    q_points = np.asarray(q_points, dtype=float)
    at_rest = np.zeros(q_points.shape[1])
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
        np.asarray(via_times, dtype=float), q_points.T, at_rest, at_rest)
    return TrajectorySource(spline, output_derivative_order=2)
