"""QuinticTrajectorySource: a QuinticTrajectory as a system of time (the role "trajectory")."""

from pydrake.systems.framework import BasicVector, Context, LeafSystem

from anno_drake.systems.quintic import QuinticTrajectory


class QuinticTrajectorySource(LeafSystem):
    """Outputs a joint trajectory as pure functions of the context time.

    Ports:
        output `state`: `[q; qdot]` (2n; rad, rad/s).
        output `acceleration`: `qddot` (n; rad/s^2).

    Before the start it holds the first point, after the end the last point, at rest.
    """

    def __init__(self, trajectory: QuinticTrajectory):
        super().__init__()
        self._trajectory = trajectory
        # Both outputs come from one evaluation; the trajectory is a pure function of time, so
        # remembering the last time's result is safe across contexts.
        self._last_time = None
        self._last_value = None
        n = trajectory.num_joints()
        self.DeclareVectorOutputPort("state", 2 * n, self._CalcState,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("acceleration", n, self._CalcAcceleration,
                                     prerequisites_of_calc={self.time_ticket()})

    @property
    def trajectory(self) -> QuinticTrajectory:
        return self._trajectory

    def via_times(self):
        """The trajectory's via times (s): declared, so that Lab 3 measures the ee at them when
        this source plays the trajectory role."""
        return self._trajectory.via_times()

    def _Evaluate(self, time: float):
        if time != self._last_time:
            self._last_value = self._trajectory.value(time)
            self._last_time = time
        return self._last_value

    def _CalcState(self, context: Context, output: BasicVector) -> None:
        q, qd, _ = self._Evaluate(context.get_time())
        n = self._trajectory.num_joints()
        output.get_mutable_value()[:n] = q
        output.get_mutable_value()[n:] = qd

    def _CalcAcceleration(self, context: Context, output: BasicVector) -> None:
        _, _, qdd = self._Evaluate(context.get_time())
        output.SetFromVector(qdd)
