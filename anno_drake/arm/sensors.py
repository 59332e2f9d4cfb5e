"""Sensors that read the simulated arm."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import BasicVector, LeafSystem

from anno_drake.arm.kinematics import pose_from_rows

# RigidTransform's own product (Drake's C++, the pose to the bit that `X_WB @ X_BF` gives),
# without pydrake's Python wrapper around it, which only reshapes products with arrays.
_COMPOSE = getattr(RigidTransform.multiply, "__wrapped__", RigidTransform.multiply)


class EePoseSensor(LeafSystem):
    """Reads the pose of a frame of the plant from SceneGraph.

    Input `query_object` (SceneGraph's query port, which the plant keeps posed); output
    `ee_pose`, the frame's pose in the world as `[x, y, z, roll, pitch, yaw]`
    (R = Rz(yaw) Ry(pitch) Rx(roll)). (The plant's `body_poses` port would give the same pose,
    but only inside a Python list of every body's pose, built anew at each evaluation.)

    SceneGraph's poses are the plant's own kinematics at the current state, computed once per
    state for the plant's contact queries too; what an evaluation costs beyond that is
    Python's: a few calls into Drake (the query, the pose, the product) and the angles.

    Args:
        plant: the plant the frame belongs to, registered with SceneGraph.
        frame: the frame whose pose is read, fixed to a body with geometry frames in
            SceneGraph.
    """

    def __init__(self, plant: MultibodyPlant, frame: Frame):
        super().__init__()
        self._frame_id = plant.GetBodyFrameIdOrThrow(frame.body().index())
        self._X_BF = frame.GetFixedPoseInBodyFrame()
        self._query_port = self.DeclareAbstractInputPort(
            "query_object", AbstractValue.Make(QueryObject())
        )
        self.DeclareVectorOutputPort("ee_pose", 6, self._CalcEePose,
                                     prerequisites_of_calc={self._query_port.ticket()})

    def _CalcEePose(self, context, output: BasicVector) -> None:
        X_WB = self._query_port.Eval(context).GetPoseInWorld(self._frame_id)
        output.SetFromVector(pose_from_rows(_COMPOSE(X_WB, self._X_BF).GetAsMatrix34().tolist()))


def ee_transform(plant: MultibodyPlant, plant_context, frame: Frame) -> np.ndarray:
    """Returns the (4, 4) pose of `frame` in the world, computed by the plant."""
    return plant.CalcRelativeTransform(plant_context, plant.world_frame(), frame).GetAsMatrix4()
