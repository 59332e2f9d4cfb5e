"""The simulated arm station: servo interfaces, scene, configuration errors."""

import numpy as np
import pytest
from pydrake.multibody.plant import DiscreteContactApproximation, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia
from pydrake.planning import RobotDiagram
from pydrake.systems.analysis import Simulator

from anno_drake.arm.kinematics import fk, pose_to_transform, rotation_angle
from anno_drake.arm.limits import HARDWARE_VELOCITY_LIMIT
from anno_drake.arm.station import (
    CheckPlantConfig,
    DefaultPlantConfig,
    MakeArmStation,
    SetArmPositions,
    StationConfig,
)

Q_TEST = np.array([0.322, -0.855, -0.021, 0.0, 0.877, 0.322])


def _simulate(station, context, duration):
    simulator = Simulator(station, context)
    simulator.AdvanceTo(duration)
    return simulator


def test_position_interface_settles_on_command():
    station = MakeArmStation(StationConfig(interface="position"))
    context = station.CreateDefaultContext()
    SetArmPositions(station, context, np.zeros(6))
    station.GetInputPort("arm.position").FixValue(context, Q_TEST)
    _simulate(station, context, 2.0)
    q = station.GetOutputPort("arm.position_measured").Eval(context)
    # The README: the command is approached and then held exactly (measured 2.4e-15 rad off).
    np.testing.assert_allclose(q, Q_TEST, rtol=0, atol=1e-13)
    # The measured ee pose comes from the plant and must agree with the closed form (measured
    # 7e-16 m and 5e-16 rad).
    X_measured = pose_to_transform(station.GetOutputPort("arm.ee_pose_measured").Eval(context))
    X_expected = fk(Q_TEST)
    assert np.linalg.norm(X_measured[:3, 3] - X_expected[:3, 3]) < 1e-13
    assert rotation_angle(X_measured[:3, :3], X_expected[:3, :3]) < 1e-13


def test_position_interface_respects_velocity_limit():
    station = MakeArmStation(StationConfig(interface="position"))
    context = station.CreateDefaultContext()
    station.GetInputPort("arm.position").FixValue(context, Q_TEST)
    simulator = Simulator(station, context)
    peak_reference, peak_measured = np.zeros(6), np.zeros(6)
    for step in range(1, 1001):
        simulator.AdvanceTo(0.001 * step)
        commanded = station.GetOutputPort("arm.velocity_commanded").Eval(context)
        peak_reference = np.maximum(peak_reference, np.abs(commanded))
        measured = station.GetOutputPort("arm.velocity_estimated").Eval(context)
        peak_measured = np.maximum(peak_measured, np.abs(measured))
    assert np.all(peak_reference <= HARDWARE_VELOCITY_LIMIT + 1e-12)
    # The reference's acceleration is limited too, so the servos' torque stays within the
    # effort limits and the arm follows it without overshooting the speed limit.
    assert np.all(peak_measured <= HARDWARE_VELOCITY_LIMIT + 1e-9)
    # The largest move (joint 5, 0.877 rad) is limited, so the reference reaches the limit.
    assert peak_reference[4] == pytest.approx(HARDWARE_VELOCITY_LIMIT[4])


def test_velocity_interface_holds_still_under_zero_command():
    station = MakeArmStation(StationConfig(interface="velocity"))
    context = station.CreateDefaultContext()
    SetArmPositions(station, context, Q_TEST)
    station.GetInputPort("arm.velocity").FixValue(context, np.zeros(6))
    _simulate(station, context, 3.0)
    # An arm on its reference stays on it to rounding (measured 6e-19 rad and 4e-17 rad/s).
    q = station.GetOutputPort("arm.position_measured").Eval(context)
    np.testing.assert_allclose(q, Q_TEST, rtol=0, atol=1e-15)
    v = station.GetOutputPort("arm.velocity_estimated").Eval(context)
    assert np.abs(v).max() < 1e-14


def test_velocity_interface_constant_command_gives_constant_speed():
    station = MakeArmStation(StationConfig(interface="velocity"))
    context = station.CreateDefaultContext()
    SetArmPositions(station, context, np.zeros(6))
    command = np.array([0.1, -0.05, 0.08, 0.2, -0.1, 0.3])
    station.GetInputPort("arm.velocity").FixValue(context, command)
    simulator = _simulate(station, context, 0.5)
    q_start = station.GetOutputPort("arm.position_measured").Eval(context).copy()
    simulator.AdvanceTo(1.5)
    q_end = station.GetOutputPort("arm.position_measured").Eval(context)
    # The computed torque gives the plant's step exactly the reference's acceleration, so once
    # the command's first step is taken the speed is constant to rounding.
    np.testing.assert_allclose((q_end - q_start) / 1.0, command, atol=1e-12)
    v = station.GetOutputPort("arm.velocity_estimated").Eval(context)
    np.testing.assert_allclose(v, command, atol=1e-12)


def test_velocity_command_beyond_limit_is_clipped_visibly():
    limit = [0.5] * 6
    # (The command's change limit raised out of the way: from rest it would show 0.06 here.)
    station = MakeArmStation(StationConfig(interface="velocity", velocity_limit=limit,
                                           command_acceleration_limit=1e9))
    context = station.CreateDefaultContext()
    command = np.array([2.0, -2.0, 0.1, 0.0, 0.6, -0.4])
    station.GetInputPort("arm.velocity").FixValue(context, command)
    commanded = station.GetOutputPort("arm.velocity_commanded").Eval(context)
    np.testing.assert_array_equal(commanded, [0.5, -0.5, 0.1, 0.0, 0.5, -0.4])


# Model directives for a scene of one's own: the table the arm stands on.
TABLE_DIRECTIVES = """
directives:
- add_model:
    name: table
    file: package://anno_drake/table.sdf
- add_weld:
    parent: world
    child: table::top
"""


@pytest.fixture
def table_directives(tmp_path):
    path = tmp_path / "table.dmd.yaml"
    path.write_text(TABLE_DIRECTIVES)
    return f"file://{path}"


def test_scene_loads_and_arm_self_collisions_are_filtered(table_directives):
    station = MakeArmStation(StationConfig(scene_directives=table_directives))
    plant = station.GetSubsystemByName("plant")
    assert plant.HasModelInstanceNamed("table")
    context = station.CreateDefaultContext()
    query = station.GetOutputPort("query_object").Eval(context)
    inspector = query.inspector()
    arm = plant.GetModelInstanceByName("anno")
    pairs = inspector.GetCollisionCandidates()
    arm_geometries = {
        geometry
        for body in plant.GetBodyIndices(arm)
        for geometry in plant.GetCollisionGeometriesForBody(plant.get_body(body))
    }
    assert len(arm_geometries) == 7
    assert pairs, "the arm must still be checked against the scene"
    for first, second in pairs:
        assert not (first in arm_geometries and second in arm_geometries)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("interface", "torque", "interface"),
        ("velocity_limit", [1.0] * 5, "velocity_limit"),
        ("initial_positions", [0.0] * 5, r"initial_positions must be 6 .* shape \(5,\)"),
        # Joint 3's upper limit is 3.8397 rad.
        ("initial_positions", [0.0, 0.0, 3.9, 0.0, 0.0, 0.0],
         r"initial_positions\[2\] \(joint 3\) .* \[-0.6981, 3.8397\] rad, got 3.9"),
        ("initial_positions", [0.0, float("nan"), 0.0, 0.0, 0.0, 0.0],
         r"initial_positions\[1\] \(joint 2\) must be finite .* got nan"),
        ("servo_frequency", -1.0, "servo_frequency"),
        # omega h = 0.6 at 1 ms: the explicit PD loop would ring or diverge.
        ("servo_frequency", 600.0, "too stiff"),
    ],
)
def test_bad_station_config_is_rejected(field, value, words):
    config = StationConfig()
    setattr(config, field, value)
    with pytest.raises(ValueError, match=words):
        MakeArmStation(config)


def test_set_arm_positions_rejects_wrong_size():
    station = MakeArmStation()
    context = station.CreateDefaultContext()
    with pytest.raises(ValueError, match="q must be 6"):
        SetArmPositions(station, context, np.zeros(5))


def test_plant_config_is_applied():
    station = MakeArmStation(plant_config=DefaultPlantConfig(2e-3))
    assert isinstance(station, RobotDiagram)
    plant = station.plant()
    assert plant is station.GetSubsystemByName("plant")
    assert station.scene_graph() is station.GetSubsystemByName("scene_graph")
    assert plant.time_step() == 2e-3
    assert plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kSap
    assert not plant.has_sampled_output_ports()
    # Any of Drake's settings passes through as given.
    other = MultibodyPlantConfig(time_step=5e-4, discrete_contact_approximation="lagged",
                                 use_sampled_output_ports=True)
    plant = MakeArmStation(plant_config=other).plant()
    assert plant.time_step() == 5e-4
    assert plant.get_discrete_contact_approximation() == DiscreteContactApproximation.kLagged
    assert plant.has_sampled_output_ports()


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("time_step", 0.0, r"time_step must be positive and finite \(the servo is discrete\)"),
        ("time_step", float("inf"), "time_step .* got inf"),
        ("time_step", -1e-3, "time_step .* got -0.001"),
        ("discrete_contact_approximation", "tamsi", "discrete_contact_approximation .* 'tamsi'"),
        ("discrete_contact_approximation", "", "discrete_contact_approximation .* got ''"),
        ("contact_model", "springs", "contact_model .* got 'springs'"),
        ("contact_surface_representation", "mesh", "contact_surface_representation"),
        ("penetration_allowance", -1.0, "penetration_allowance .* got -1.0"),
        ("stiction_tolerance", float("nan"), "stiction_tolerance .* got nan"),
        ("sap_near_rigid_threshold", -1.0, "sap_near_rigid_threshold .* got -1.0"),
    ],
)
def test_bad_plant_config_is_one_line_naming_the_field(field, value, words):
    # Drake itself aborts the process on some of these (a NaN stiction tolerance, a negative
    # near-rigid threshold): they must be refused before it sees them.
    plant_config = DefaultPlantConfig()
    setattr(plant_config, field, value)
    with pytest.raises(ValueError, match=words) as error:
        CheckPlantConfig(plant_config)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match=words):
        MakeArmStation(plant_config=plant_config)


def test_plant_config_must_be_drakes():
    with pytest.raises(ValueError, match="plant_config must be a MultibodyPlantConfig, got dict"):
        MakeArmStation(plant_config={"time_step": 1e-3})


def test_servo_too_stiff_for_the_plant_step():
    # omega h = 1.5 at 10 ms.
    with pytest.raises(ValueError, match="too stiff for time step 0.01 s"):
        MakeArmStation(plant_config=DefaultPlantConfig(0.01))


@pytest.mark.parametrize("interface", ["position", "velocity"])
def test_default_context_is_at_rest_on_its_reference(interface, table_directives):
    station = MakeArmStation(StationConfig(interface=interface, initial_positions=Q_TEST.tolist(),
                                           scene_directives=table_directives))
    context = station.CreateDefaultContext()
    np.testing.assert_array_equal(
        station.GetOutputPort("arm.state_estimated").Eval(context),
        np.concatenate([Q_TEST, np.zeros(6)]))
    np.testing.assert_array_equal(
        station.GetOutputPort("arm.desired_state").Eval(context),
        np.concatenate([Q_TEST, np.zeros(6)]))
    command = Q_TEST if interface == "position" else np.zeros(6)
    station.GetInputPort(f"arm.{interface}").FixValue(context, command)
    # Still and on its reference, the computed torque is gravity's alone: tau = -g(q).
    plant = station.plant()
    gravity = plant.CalcGravityGeneralizedForces(plant.GetMyContextFromRoot(context))
    np.testing.assert_allclose(station.GetOutputPort("arm.torque_commanded").Eval(context),
                               -gravity, rtol=0, atol=1e-12)
    assert np.abs(gravity).max() > 0.1  # (so the check above is not of zeros)
    _simulate(station, context, 1.0)
    q = station.GetOutputPort("arm.position_measured").Eval(context)
    np.testing.assert_allclose(q, Q_TEST, rtol=0, atol=1e-12)
    assert np.abs(station.GetOutputPort("arm.velocity_estimated").Eval(context)).max() < 1e-12


def test_scene_adding_degrees_of_freedom_is_refused():
    def add_free_ball(plant, parser):
        plant.AddRigidBody("ball", plant.AddModelInstance("ball"),
                           SpatialInertia.SolidSphereWithMass(0.1, 0.01))

    # A free body adds 7 positions (a quaternion and a point) to the arm's 6.
    with pytest.raises(ValueError, match="must not add degrees of freedom .* got 13 positions"):
        MakeArmStation(add_scene=add_free_ball)
