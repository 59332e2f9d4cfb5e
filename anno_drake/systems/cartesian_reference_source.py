"""CartesianReferenceSource: a `CartesianReference` as a system of time (Labs 2 and 4)."""

from pydrake.systems.framework import BasicVector, Context, LeafSystem

from anno_drake.arm.kinematics import pose_from_transform
from anno_drake.systems.cartesian_reference import CartesianReference


class CartesianReferenceSource(LeafSystem):
    """A `CartesianReference` as a system of time alone.

    Ports:
        output `V_WE`: reference spatial velocity `[w; v]` of the ee in the world (rad/s, m/s).
        output `X_WE`: the reference pose `[x, y, z, roll, pitch, yaw]` (m, rad).
    """

    def __init__(self, reference: CartesianReference):
        super().__init__()
        self._reference = reference
        # Both outputs come from one evaluation; the reference is a pure function of time, so
        # remembering the last time's result is safe across contexts.
        self._last_time = None
        self._last_value = None
        self.DeclareVectorOutputPort("V_WE", 6, self._CalcVelocity,
                                     prerequisites_of_calc={self.time_ticket()})
        self.DeclareVectorOutputPort("X_WE", 6, self._CalcPose,
                                     prerequisites_of_calc={self.time_ticket()})

    @property
    def reference(self) -> CartesianReference:
        return self._reference

    def _Evaluate(self, time: float):
        if time != self._last_time:
            X, V = self._reference.evaluate(time)
            self._last_value = (pose_from_transform(X), V)
            self._last_time = time
        return self._last_value

    def _CalcVelocity(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time())[1])

    def _CalcPose(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._Evaluate(context.get_time())[0])
