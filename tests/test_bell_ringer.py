"""BellRinger on hand-made inputs, and the collision monitors against the planner's own
geometry."""

import numpy as np
import pytest
from pydrake.math import BsplineBasis
from pydrake.systems.analysis import Simulator
from pydrake.trajectories import BsplineTrajectory

from anno_drake.arm.kinematics import fk
from anno_drake.bell.monitor import (
    CollisionMonitor,
    CollisionMonitorConfig,
    LoggedCollisionMonitor,
)
from anno_drake.bell.planner import BellPlan, Segment
from anno_drake.bell.ringer import BellRinger, BellRingerConfig, MakeBellRinger, Mode

BELL = np.array([0.28, -0.24, 0.08])
B = np.array([0.26, 0.15, 0.08])
AWAY = np.array([0.2289, 0.0, 0.454])
TOLERANCE = 0.005


def _line(q_from, q_to, duration) -> Segment:
    """A joint-space straight line as a linear B-spline (the ringer only follows it)."""
    basis = BsplineBasis(2, 2, initial_parameter_value=0.0, final_parameter_value=duration)
    return Segment(BsplineTrajectory(basis, [np.reshape(q_from, (6, 1)),
                                             np.reshape(q_to, (6, 1))]))


def _plan() -> BellPlan:
    q_a, q_b, q_bell = np.zeros(6), np.full(6, 0.1), np.full(6, -0.1)
    return BellPlan(
        targets={"A": q_a, "B": q_b, "bell": q_bell}, approach=_line(q_a, q_b, 1.0),
        swing=_line(q_b, q_bell, 2.0), planning_time=0.0, min_clearance=1.0,
        min_table_clearance=1.0, velocity_ratio=0.5, acceleration_ratio=0.5,
        swing_lower_bound=2.0, approach_lower_bound=1.0, route="test",
    )


class _Driver:
    """Runs a BellRinger alone, its ee position set by hand."""

    def __init__(self):
        # The joints are not simulated here (the measured state stays at zero): re-timing
        # from them, which the ringer does when the arm falls behind, is turned off.
        self.ringer = BellRinger(_plan(), BELL, B, TOLERANCE, end_time=100.0,
                                 config=BellRingerConfig(resync_threshold=float("inf")))
        self.context = self.ringer.CreateDefaultContext()
        self.ringer.GetInputPort("arm_state").FixValue(self.context, np.zeros(12))
        self.simulator = Simulator(self.ringer, self.context)
        self.place(AWAY)

    def place(self, p):
        self.ringer.GetInputPort("ee_pose").FixValue(self.context, [*p, 0.0, 0.0, 0.0])

    def run_until(self, t):
        self.simulator.AdvanceTo(t)
        status = self.ringer.Status(self.context)
        return status.mode, len(status.strikes)


def test_no_strike_without_first_reaching_b():
    driver = _Driver()
    driver.place(BELL)  # at the bell from the start, never at B
    assert driver.run_until(5.0) == (Mode.TO_B, 0)


def test_strike_sequence_needs_return_to_b():
    driver = _Driver()
    assert driver.run_until(0.5) == (Mode.TO_B, 0)
    driver.place(B)
    # The approach ends at 1 s: with B reached, the swing to the bell starts.
    assert driver.run_until(1.2) == (Mode.TO_BELL, 0)
    driver.place(BELL + [0.003, 0.0, 0.0])  # within tolerance
    assert driver.run_until(1.5) == (Mode.STRIKE, 1)
    driver.place(BELL + [0.001, 0.0, 0.0])  # closer: the strike's distance improves
    # The swing ends at 3 s, the bell reached: back towards B, still one strike.
    assert driver.run_until(3.5) == (Mode.TO_B, 1)
    assert driver.run_until(6.0) == (Mode.TO_B, 1)  # waits at the bell: B not reached
    driver.place(B)
    mode, strikes = driver.run_until(6.5)
    assert (mode, strikes) == (Mode.TO_BELL, 1)
    driver.place(BELL)
    assert driver.run_until(7.0) == (Mode.STRIKE, 2)
    status = driver.ringer.Status(driver.context)
    assert status.strikes[0][1] == pytest.approx(0.001)
    assert status.strikes[1][1] == pytest.approx(0.0, abs=1e-12)
    assert driver.ringer.GetOutputPort("strike_count").Eval(driver.context)[0] == 2


def test_just_outside_tolerance_is_not_a_strike():
    driver = _Driver()
    driver.place(B)
    driver.run_until(1.2)
    driver.place(BELL + [0.0, 0.0, 1.001 * TOLERANCE])
    assert driver.run_until(2.0) == (Mode.TO_BELL, 0)


def test_done_finishes_the_segment_then_holds_still():
    plan = _plan()
    ringer = BellRinger(plan, BELL, B, TOLERANCE, end_time=0.5)
    context = ringer.CreateDefaultContext()
    ringer.GetInputPort("ee_pose").FixValue(context, [*B, 0, 0, 0])
    q_b = plan.targets["B"]
    ringer.GetInputPort("arm_state").FixValue(context, np.concatenate([q_b, np.zeros(6)]))
    simulator = Simulator(ringer, context)
    simulator.AdvanceTo(0.75)
    assert ringer.Status(context).mode == Mode.DONE
    # Still on the approach (it ends at 1 s): its planned velocity, plus feedback.
    expected = plan.approach.velocity(0.75) + 20.0 * (plan.approach.value(0.75) - q_b)
    np.testing.assert_allclose(ringer.GetOutputPort("velocity_command").Eval(context), expected)
    simulator.AdvanceTo(3.0)
    # At B and the approach over: no new swing, no command.
    assert ringer.Status(context).segment == 0
    np.testing.assert_allclose(ringer.GetOutputPort("velocity_command").Eval(context), 0.0,
                               atol=1e-15)


def test_command_is_planned_velocity_plus_feedback():
    plan = _plan()
    ringer = BellRinger(plan, BELL, B, TOLERANCE, end_time=10.0,
                        config=BellRingerConfig(position_gain=3.0))
    context = ringer.CreateDefaultContext()
    q = np.full(6, 0.02)
    ringer.GetInputPort("ee_pose").FixValue(context, [*AWAY, 0, 0, 0])
    ringer.GetInputPort("arm_state").FixValue(context, np.concatenate([q, np.zeros(6)]))
    Simulator(ringer, context).AdvanceTo(0.5)
    expected = plan.approach.velocity(0.5) + 3.0 * (plan.approach.value(0.5) - q)
    np.testing.assert_allclose(ringer.GetOutputPort("velocity_command").Eval(context), expected)


def test_collision_monitor_matches_scene_geometry():
    from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
    from anno_drake.bell.config import Lab5Scenario
    from anno_drake.bell.scenario import ScenarioJointTargets
    from anno_drake.bell.scene import AddLab5Scene, MakeLab5Geometry

    scenario = Lab5Scenario()
    targets = ScenarioJointTargets(scenario)
    # Halfway along the straight joint path from B to the bell the arm is in the bottle.
    q_inside = 0.5 * (targets["B"] + targets["bell"])
    geometry = MakeLab5Geometry(scenario)
    expected_obstacle, _ = geometry.Clearances(q_inside)
    assert expected_obstacle < 0

    ids = []
    station = MakeArmStation(StationConfig(interface="velocity"),
                             add_scene=lambda plant, parser: ids.append(
                                 AddLab5Scene(plant, parser, scenario)))
    monitor = CollisionMonitor(ids[0], CollisionMonitorConfig(max_distance=0.05))
    station_context = station.CreateDefaultContext()
    SetArmPositions(station, station_context, q_inside)
    monitor_context = monitor.CreateDefaultContext()
    monitor.GetInputPort("query_object").FixValue(
        monitor_context, station.GetOutputPort("query_object").Eval(station_context)
    )
    Simulator(monitor, monitor_context).AdvanceTo(1e-3)  # one sample, at t = 0
    status = monitor.Status(monitor_context)
    assert status.min_clearance == pytest.approx(expected_obstacle, abs=1e-12)
    assert status.penetrations and all(depth > 0 for _, _, depth in status.penetrations)
    assert any("obstacle" in names for _, names, _ in status.penetrations)
    assert fk(q_inside)[2, 3] < scenario.obstacle.height  # the ee is low, beside the bottle


def test_collision_monitor_on_a_query_only_copy_measures_the_same():
    # Lab 5's monitor measures its own copy of the scene posed at the arm's joints (not the
    # simulated plant's SceneGraph): the same record, to the bit, as the monitor
    # on the SceneGraph of a plant with the geometry, at poses in the bottle and near it.
    from anno_drake.arm.kinematics import ik_nearest, pose_to_transform
    from anno_drake.arm.station import MakeArmStation, SetArmPositions, StationConfig
    from anno_drake.bell.config import Lab5Scenario
    from anno_drake.bell.scenario import ScenarioJointTargets
    from anno_drake.bell.scene import AddLab5Scene, MakeLab5Geometry

    scenario = Lab5Scenario()
    targets = ScenarioJointTargets(scenario)
    # B, the bell, halfway between them (in the bottle) and B lowered to 2 cm above the table.
    low_b = ik_nearest(pose_to_transform([*scenario.waypoint_b[:2], 0.02, 1.57, 0.0, 0.0]),
                       targets["B"])
    poses = [targets["B"], 0.5 * (targets["B"] + targets["bell"]), targets["bell"], low_b]
    # Each twice: the copy's monitors need not measure a pose again that they proved clear.
    poses = [q for q in poses for _ in range(2)]
    ids = []
    station = MakeArmStation(StationConfig(interface="velocity"),
                             add_scene=lambda plant, parser: ids.append(
                                 AddLab5Scene(plant, parser, scenario)))
    station_context = station.CreateDefaultContext()
    geometry = MakeLab5Geometry(scenario)
    config = CollisionMonitorConfig(max_distance=0.05, period=0.01)
    on_scene_graph = CollisionMonitor(ids[0], config)
    on_copy = CollisionMonitor(geometry.obstacle_id, config, geometry=geometry)
    # (and the one Lab 5 runs: the copy's samples logged, measured when the record is read)
    logged = LoggedCollisionMonitor(geometry, config)
    assert on_copy.HasInputPort("arm_state") and not on_copy.HasInputPort("query_object")
    monitors = [on_scene_graph, on_copy, logged]
    contexts = [monitor.CreateDefaultContext() for monitor in monitors]
    simulators = [Simulator(monitor, context) for monitor, context in zip(monitors, contexts)]
    for sample, q in enumerate(poses):
        SetArmPositions(station, station_context, q)
        on_scene_graph.GetInputPort("query_object").FixValue(
            contexts[0], station.GetOutputPort("query_object").Eval(station_context))
        for monitor, context in zip(monitors[1:], contexts[1:]):
            monitor.GetInputPort("arm_state").FixValue(context, np.concatenate([q, np.zeros(6)]))
        for simulator in simulators:
            simulator.AdvanceTo((sample + 0.5) * config.period)
    expected, measured, measured_after = (
        monitor.Status(context) for monitor, context in zip(monitors, contexts))
    assert measured.samples == expected.samples == len(poses)
    assert expected.min_clearance < 0 < expected.min_table_clearance < 0.05
    assert len(expected.penetrations) > 1 and expected.collided_pairs
    assert measured == expected
    assert measured_after == expected


def test_lab5_plant_keeps_its_contact_geometry_and_the_copy_has_the_same():
    # The simulated plant keeps its collision geometry (a run into the table is held by
    # contact); the monitor's copy has the same geometries: the arm's 7, the table's and the
    # obstacle's.
    from anno_drake.bell.config import Lab5Scenario
    from anno_drake.bell.planner import PlanBellRinging
    from anno_drake.bell.scene import MakeLab5Geometry
    from anno_drake.labs.lab5_bell import MakeLab5Diagram

    scenario = Lab5Scenario()
    geometry = MakeLab5Geometry(scenario)
    lab = MakeLab5Diagram(scenario, PlanBellRinging(scenario, geometry), geometry=geometry)
    plant = lab.station.GetSubsystemByName("plant")
    assert geometry.plant.num_collision_geometries() == 9
    assert plant.num_collision_geometries() == geometry.plant.num_collision_geometries()
    # The scene is drawn: the obstacle, the bell and B are visual geometry of the plant.
    world = plant.world_body()
    assert len(plant.GetVisualGeometriesForBody(world)) == 3


@pytest.fixture(scope="module")
def default_swing():
    from anno_drake.bell.config import Lab5Scenario
    from anno_drake.bell.planner import PlanBellRinging

    scenario = Lab5Scenario()
    return scenario, PlanBellRinging(scenario).swing


def test_state_machine_samples_every_visit_several_times(default_swing):
    # DEFAULT_RINGER_PERIOD is chosen against how long the ee stays within the strike
    # tolerance of B and of the bell at each visit in the default scene (two halves: the end of
    # one swing and the start of the next), measured here on the planned path by fk.
    from anno_drake.arm.kinematics import fk_batch
    from anno_drake.bell.ringer import DEFAULT_RINGER_PERIOD

    scenario, swing = default_swing
    times = np.linspace(0.0, swing.duration, 20001)
    p = fk_batch(np.array([swing.value(t) for t in times]))[:, :3, 3]
    tolerance = scenario.strike_tolerance
    near_b = np.linalg.norm(p - scenario.waypoint_b, axis=1) <= tolerance
    near_bell = np.linalg.norm(p - scenario.bell.center, axis=1) <= tolerance
    # The swing leaves B once and arrives at the bell once.
    assert near_b[0] and near_bell[-1] and np.count_nonzero(np.diff(near_b.astype(int))) == 1
    dwell_b = 2.0 * times[np.argmin(near_b)]
    dwell_bell = 2.0 * (swing.duration - times[len(times) - np.argmin(near_bell[::-1])])
    assert dwell_b >= 8 * DEFAULT_RINGER_PERIOD and dwell_bell >= 8 * DEFAULT_RINGER_PERIOD
    # And a visit is not a stop: the swing is under way within a second of B and the bell.
    assert dwell_b < 1.0 and dwell_bell < 1.0


def test_command_source_port_is_chosen_by_the_constructor():
    from pydrake.systems.framework import InputPortIndex

    from anno_drake.bell.ringer import CommandSourcePort

    assert not BellRinger(_plan(), BELL, B, TOLERANCE, end_time=10.0).HasOutputPort(
        "command_source")
    source = CommandSourcePort(nominal=InputPortIndex(0), own=InputPortIndex(1))
    ringer = BellRinger(_plan(), BELL, B, TOLERANCE, end_time=10.0, command_source=source)
    context = ringer.CreateDefaultContext()
    ringer.GetInputPort("arm_state").FixValue(context, np.zeros(12))
    ringer.GetInputPort("ee_pose").FixValue(context, [*AWAY, 0.0, 0.0, 0.0])
    port = ringer.GetOutputPort("command_source")
    assert port.Eval(context) == InputPortIndex(0)  # on schedule
    # The approach ends at 1 s with the ee away from B: off schedule, the ringer's own command.
    Simulator(ringer, context).AdvanceTo(1.2)
    assert not ringer.Status(context).on_schedule
    assert port.Eval(context) == InputPortIndex(1)


@pytest.mark.parametrize("make, message", [
    (lambda: BellRingerConfig(period=0.0), "period must be a positive number, got 0.0"),
    (lambda: BellRingerConfig(period=float("nan")), "period must be a positive number, got nan"),
    (lambda: BellRingerConfig(position_gain=-1.0),
     "position_gain must be a number >= 0, got -1.0"),
    (lambda: BellRingerConfig(position_gain="20"), "position_gain must be a number >= 0, got '20'"),
    (lambda: BellRinger(_plan(), BELL, B, 0.0, end_time=1.0),
     "tolerance must be a positive number, got 0.0"),
    (lambda: BellRinger(_plan(), BELL, B, TOLERANCE, end_time=float("inf")),
     "end_time must be a number >= 0, got inf"),
    (lambda: BellRinger(_plan(), BELL, B, TOLERANCE, end_time=1.0, command_hold=-1e-3),
     "command_hold must be a positive number, got -0.001"),
    (lambda: BellRinger(_plan(), BELL[:2], B, TOLERANCE, end_time=1.0),
     r"bell_center must be 3 finite numbers \(m\), got array\(\[ 0.28, -0.24\]\)"),
    (lambda: BellRinger(_plan(), BELL, [0.26, float("nan"), 0.08], TOLERANCE, end_time=1.0),
     r"waypoint_b must be 3 finite numbers \(m\), got \[0.26, nan, 0.08\]"),
    (lambda: BellRinger(_plan(), BELL, B, TOLERANCE, end_time=1.0, config={"period": 0.05}),
     "config must be a BellRingerConfig, got dict"),
    (lambda: MakeBellRinger(_plan(), BELL, B, TOLERANCE, end_time=1.0, config=0.05),
     "config must be a BellRingerConfig, got float"),
    (lambda: MakeBellRinger(_plan(), BELL, B, TOLERANCE, end_time=1.0, command_hold=0),
     "command_hold must be a positive number, got 0"),
])
def test_bad_settings_are_one_line_errors_naming_the_field(make, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        make()


def test_monitor_period_finds_the_least_clearance(default_swing):
    # DEFAULT_MONITOR_PERIOD is chosen against how much of the least obstacle clearance a sample
    # at that period can miss: on the default swing, whatever the samples' phase (each swing of
    # a run starts at a different one), against a dense sampling around the closest approach.
    from anno_drake.bell.monitor import DEFAULT_MONITOR_PERIOD
    from anno_drake.bell.scene import MakeLab5Geometry

    scenario, swing = default_swing
    geometry = MakeLab5Geometry(scenario)

    def clearance(t):
        return geometry.Clearances(swing.value(t))[0]

    coarse = np.arange(0.0, swing.duration, DEFAULT_MONITOR_PERIOD)
    closest = coarse[np.argmin([clearance(t) for t in coarse])]
    fine_step = DEFAULT_MONITOR_PERIOD / 20
    fine = np.arange(closest - 4 * DEFAULT_MONITOR_PERIOD, closest + 4 * DEFAULT_MONITOR_PERIOD,
                     fine_step)
    distances = np.array([clearance(t) for t in fine])
    least = distances.min()
    assert 0 < least < scenario.clearance_margin + 0.01  # the swing passes close by
    # Every phase of a sampling at the period, on the fine grid.
    missed = max(distances[phase::20].min() - least for phase in range(20))
    assert 0 <= missed < 1e-5
    # The culling range of the default config covers every distance that matters here.
    assert CollisionMonitorConfig().max_distance > least


@pytest.mark.parametrize("field, value, message", [
    ("max_distance", 0.0, "max_distance must be a positive number, got 0.0"),
    ("period", float("nan"), "period must be a positive number, got nan"),
    ("period", None, "period must be a positive number, got None"),
])
def test_bad_monitor_settings_are_one_line_errors(field, value, message):
    with pytest.raises(ValueError, match=f"^{message}$"):
        CollisionMonitorConfig(**{field: value})
    with pytest.raises(ValueError, match="^config must be a CollisionMonitorConfig, got float$"):
        CollisionMonitor(None, 0.05)
    with pytest.raises(ValueError, match=r"^geometry must be a Lab5Geometry \(anno_drake\.bell\."
                                         r"scene\), got str$"):
        CollisionMonitor(None, CollisionMonitorConfig(), geometry="scene")


def test_the_quick_plan_check_says_within_only_where_the_plan_is(default_swing):
    # The ringer's resync check asks the plan's cubics in plain floats first
    # (`SegmentCommand.FollowedWithin`); where they say "within" the segment's own positions do
    # too, and they say it wherever the segment's lag is under the tolerance by their rounding.
    from anno_drake.bell.ringer_command import SegmentCommand

    _, swing = default_swing
    command = SegmentCommand(swing, 0.002, 20.0)
    assert command.is_piecewise_cubic
    rng = np.random.default_rng(5)
    tolerance, said = 0.05, {True: 0, False: 0}
    for t in rng.uniform(0.0, swing.duration, 200):
        planned = swing.value(t)
        for size in (0.01, 0.049, 0.0501, 0.2):
            q = planned + rng.uniform(-size, size, 6)
            within = command.FollowedWithin(t, q.tolist(), tolerance)
            lag = np.abs(planned - q).max()
            assert lag <= tolerance if within else lag > tolerance - 1e-9
            said[within] += 1
    assert min(said.values()) > 100
    assert not command.FollowedWithin(swing.duration + 0.01, swing.value(swing.duration), 1.0)
