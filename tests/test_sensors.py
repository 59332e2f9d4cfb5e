"""The station's ee pose sensor (`anno_drake.arm.sensors.EePoseSensor`): the plant's own pose of
the ee frame, read from SceneGraph, against Drake's frame kinematics and the closed form."""

import numpy as np
import pytest

from anno_drake.arm.kinematics import fk, pose_from_rows, pose_to_transform, rotation_angle
from anno_drake.arm.sensors import _COMPOSE
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmStation, SetArmPositions, StationConfig


@pytest.fixture(scope="module")
def station():
    station = MakeArmStation(StationConfig(interface="velocity"))
    return station, station.CreateDefaultContext()


def _poses(count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-2.5, 2.5, size=(count, 6))


def test_the_measured_pose_is_the_plants_to_the_bit(station):
    # At random poses: the port against the plant's own pose of the ee frame, composed as
    # before this sensor skipped pydrake's wrapper (X_WB @ X_BF), and against
    # CalcRelativeTransform; all three the same floats. The closed form agrees to rounding.
    station, context = station
    plant = station.plant()
    plant_context = plant.GetMyContextFromRoot(context)
    frame = plant.GetFrameByName(EE_FRAME_NAME)
    port = station.GetOutputPort("arm.ee_pose_measured")
    for q in _poses(100, seed=3):
        SetArmPositions(station, context, q)
        measured = port.Eval(context).tolist()
        X_WB = plant.EvalBodyPoseInWorld(plant_context, frame.body())
        X_WE = X_WB @ frame.GetFixedPoseInBodyFrame()
        assert measured == pose_from_rows(X_WE.GetAsMatrix34().tolist())
        X_relative = plant.CalcRelativeTransform(plant_context, plant.world_frame(), frame)
        assert measured == pose_from_rows(X_relative.GetAsMatrix34().tolist())
        X_closed_form = fk(q)
        X_measured = pose_to_transform(measured)
        assert np.linalg.norm(X_measured[:3, 3] - X_closed_form[:3, 3]) < 1e-14
        assert rotation_angle(X_measured[:3, :3], X_closed_form[:3, :3]) < 1e-13


def test_the_product_it_uses_is_rigid_transforms_own(station):
    # `_COMPOSE` is RigidTransform's product without pydrake's reshaping wrapper: the same
    # transform as `@`, to the bit, and it still refuses what is not a transform.
    station, context = station
    plant = station.plant()
    plant_context = plant.GetMyContextFromRoot(context)
    frame = plant.GetFrameByName(EE_FRAME_NAME)
    SetArmPositions(station, context, _poses(1, seed=4)[0])
    X_WB = plant.EvalBodyPoseInWorld(plant_context, frame.body())
    X_BF = frame.GetFixedPoseInBodyFrame()
    assert (_COMPOSE(X_WB, X_BF).GetAsMatrix34() == (X_WB @ X_BF).GetAsMatrix34()).all()
    with pytest.raises(TypeError):
        _COMPOSE(X_WB, "not a transform")
