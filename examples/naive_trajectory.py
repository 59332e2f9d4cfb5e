r"""A deliberately naive Lab 3 trajectory: straight lines in joint space between the waypoints.

Each joint moves at a constant speed from one waypoint to the next, arriving at the lab's via
times. It is the first thing one tries, and the lab's report shows what is wrong with it: the
velocity jumps at every waypoint (infinite acceleration: the simulated peak is hundreds of
times the course's limit), and the arm starts and stops with a jolt.

    python diagrams/lab3_trajectory.py \
        --use trajectory=examples/naive_trajectory.py:LinearJointTrajectory
"""

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem


class LinearJointTrajectory(LeafSystem):
    """Piecewise-linear joint positions through q_points at via_times.

    The lab calls it with the two arguments it names (see `anno_drake.harness.roles`).
    """

    def __init__(self, q_points, via_times):
        super().__init__()
        self._q_points = np.asarray(q_points, dtype=float)
        self._times = np.asarray(via_times, dtype=float)
        self.DeclareVectorOutputPort("state", 12, self._Calc)

    def _Calc(self, context: Context, output: BasicVector) -> None:
        t = context.get_time()
        q = np.array([np.interp(t, self._times, joint) for joint in self._q_points.T])
        segment = int(np.clip(np.searchsorted(self._times, t, side="right") - 1, 0,
                              len(self._times) - 2))
        moving = self._times[0] <= t < self._times[-1]
        qdot = ((self._q_points[segment + 1] - self._q_points[segment])
                / (self._times[segment + 1] - self._times[segment])) if moving else np.zeros(6)
        output.SetFromVector(np.concatenate([q, qdot]))
