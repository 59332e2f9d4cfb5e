"""Sensors that read the simulated arm."""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import BasicVector, LeafSystem

from anno_drake.kinematics import _pose_from_transform


class EePoseSensor(LeafSystem):
    """Reads the pose of a frame from the plant's body poses.

    Input `body_poses` (the plant's output of the same name); output `ee_pose`, the frame's pose
    in the world as `[x, y, z, roll, pitch, yaw]` (R = Rz(yaw) Ry(pitch) Rx(roll)).
    """

    def __init__(self, plant: MultibodyPlant, frame: Frame):
        super().__init__()
        self._body_index = int(frame.body().index())
        self._X_BF = frame.GetFixedPoseInBodyFrame()
        self._body_poses_port = self.DeclareAbstractInputPort(
            "body_poses", plant.get_body_poses_output_port().Allocate()
        )
        self.DeclareVectorOutputPort("ee_pose", 6, self._CalcEePose)

    def _CalcEePose(self, context, output: BasicVector) -> None:
        X_WB: RigidTransform = self._body_poses_port.Eval(context)[self._body_index]
        X_WF = X_WB @ self._X_BF
        output.SetFromVector(_pose_from_transform(X_WF.GetAsMatrix4()))


def ee_transform(plant: MultibodyPlant, plant_context, frame: Frame) -> np.ndarray:
    """Returns the (4, 4) pose of `frame` in the world, computed by the plant."""
    return plant.CalcRelativeTransform(plant_context, plant.world_frame(), frame).GetAsMatrix4()
