"""The station's ports, and its servo's, against a table: names, directions, sizes, in order.

The tables are written out here rather than read from the station, so that renaming, resizing
or reordering a port is a visible change to this file (and to every caller that uses it).
"""

import pytest
from pydrake.systems.framework import PortDataType

from anno_drake.arm.station import MakeArmStation, StationConfig

ABSTRACT = "abstract"

# (name, size or ABSTRACT) in port order; the command input depends on the interface.
STATION_OUTPUTS = [
    ("arm.state_estimated", 12),
    ("arm.position_measured", 6),
    ("arm.velocity_estimated", 6),
    ("arm.ee_pose_measured", 6),
    ("arm.position_commanded", 6),
    ("arm.velocity_commanded", 6),
    ("arm.desired_state", 12),
    ("arm.torque_commanded", 6),
    ("arm.torque_measured", 6),
    ("arm.state_true", 12),
    ("body_poses", ABSTRACT),
    ("query_object", ABSTRACT),
]
STATION_INPUTS = {
    "position": [("arm.position", 6), ("arm.applied_spatial_force", ABSTRACT)],
    "velocity": [("arm.velocity", 6), ("arm.applied_spatial_force", ABSTRACT)],
}
SERVO_INPUTS = [("command", 6), ("state_estimated", 12)]
SERVO_OUTPUTS = [("generalized_force", 6), ("desired_state", 12), ("velocity_commanded", 6),
                 ("torque_commanded", 6)]


def _table(ports) -> list[tuple[str, object]]:
    return [(port.get_name(),
             ABSTRACT if port.get_data_type() == PortDataType.kAbstractValued else port.size())
            for port in ports]


def _inputs(system):
    return _table(system.get_input_port(i) for i in range(system.num_input_ports()))


def _outputs(system):
    return _table(system.get_output_port(i) for i in range(system.num_output_ports()))


@pytest.fixture(scope="module", params=["position", "velocity"])
def station_and_interface(request):
    return MakeArmStation(StationConfig(interface=request.param)), request.param


def test_station_ports_match_the_table(station_and_interface):
    station, interface = station_and_interface
    assert _inputs(station) == STATION_INPUTS[interface]
    assert _outputs(station) == STATION_OUTPUTS


def test_servo_ports_match_the_table(station_and_interface):
    station, _ = station_and_interface
    servo = station.GetSubsystemByName("servo")
    assert servo.get_name() == "servo"
    assert _inputs(servo) == SERVO_INPUTS
    assert _outputs(servo) == SERVO_OUTPUTS


def test_the_servo_closes_the_loop_on_the_plant(station_and_interface):
    # The servo's generalized force is the plant's actuation and its estimated state the
    # plant's state: the connections, not just the names.
    station, _ = station_and_interface
    plant, servo = station.plant(), station.GetSubsystemByName("servo")
    arm = plant.GetModelInstanceByName("anno")
    connections = station.connection_map()
    actuation = (plant, plant.get_actuation_input_port(arm).get_index())
    state_input = (servo, servo.GetInputPort("state_estimated").get_index())
    assert connections[actuation] == (servo, servo.GetOutputPort("generalized_force").get_index())
    assert connections[state_input] == (plant, plant.get_state_output_port(arm).get_index())
