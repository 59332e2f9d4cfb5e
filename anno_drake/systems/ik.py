"""IkSystem: ee pose in, joint position command out (the Lab 1 role "ik")."""

import math

from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from anno_drake.arm.kinematics import ik_nearest, pose_to_transform
from anno_drake.arm.limits import NUM_JOINTS

DEFAULT_IK_PERIOD = 0.01


class IkSystem(LeafSystem):
    """Closed-form inverse kinematics as a system, sampled at a fixed rate.

    Ports:
        input `ee_pose`: desired ee pose `[x, y, z, roll, pitch, yaw]` in the base frame (m, rad).
        input `position_measured`: the arm's six joint positions (rad); the branch nearest to
            them is chosen, so the arm does not flip between branches.
        output `position_command`: six joint positions (rad), within the joint limits, held
            between samples.

    The command is solved at initialization and then every `period` seconds; a position command
    needs no more (it is slewed to at the velocity limit anyway). An unreachable pose raises
    `UnreachablePoseError` naming the pose and the reason.

    Args:
        period: the sampling period (s), a positive finite number.

    Raises:
        ValueError: naming the period, when it is not a positive finite number.
    """

    def __init__(self, period: float = DEFAULT_IK_PERIOD):
        super().__init__()
        is_number = isinstance(period, (int, float)) and not isinstance(period, bool)
        if not (is_number and math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive number of seconds, got {period!r}")
        self._ee_pose_port = self.DeclareVectorInputPort("ee_pose", 6)
        self._position_measured_port = self.DeclareVectorInputPort(
            "position_measured", NUM_JOINTS
        )
        state = self.DeclareDiscreteState(NUM_JOINTS)
        self.DeclareInitializationDiscreteUpdateEvent(self._Solve)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=period, offset_sec=0.0, update=self._Solve
        )
        self.DeclareVectorOutputPort(
            "position_command", NUM_JOINTS, self._CopyCommand,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._state_index = state

    def _Solve(self, context: Context, discrete_state: DiscreteValues) -> None:
        X_BE = pose_to_transform(self._ee_pose_port.Eval(context))
        q_measured = self._position_measured_port.Eval(context)
        discrete_state.set_value(self._state_index, ik_nearest(X_BE, q_measured))

    def _CopyCommand(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._state_index).value())
