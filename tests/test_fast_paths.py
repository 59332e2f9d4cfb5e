"""The speed-ups of the per-step systems against the straightforward computations they replace:
the ee pose sensor (read from SceneGraph) against the plant, the bell ringer's command (one
cubic per piece) against the plan's B-spline, its state machine against the schedule, the
C++ nominal command against the state machine's own, and updates that change nothing leaving
the state as it is."""

import math

import numpy as np
import pytest
from pydrake.math import BsplineBasis
from pydrake.systems.analysis import Simulator
from pydrake.trajectories import BsplineTrajectory

from anno_drake.arm.kinematics import pose_to_transform, rotation_angle
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmStation, SetArmPositions, StationConfig
from anno_drake.bell.planner import AlignPlanToSteps, BellPlan, Segment
from anno_drake.bell.ringer import (
    DEFAULT_RINGER_PERIOD,
    BellRinger,
    BellRingerConfig,
    MakeBellRinger,
    Mode,
)
from anno_drake.bell.ringer_command import SegmentCommand

# The ringer on its own with a measured state fixed by hand (no joints follow its command):
# re-timing from the measured state, which it does when the arm falls behind, is turned off.
NO_RESYNC = BellRingerConfig(resync_threshold=math.inf)

BELL = np.array([0.28, -0.24, 0.08])
B = np.array([0.26, 0.15, 0.08])
AWAY = np.array([0.2289, 0.0, 0.454])
TOLERANCE = 0.005


def test_ee_pose_sensor_matches_the_plant():
    station = MakeArmStation(StationConfig(interface="velocity"))
    context = station.CreateDefaultContext()
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    ee = plant.GetFrameByName(EE_FRAME_NAME)
    rng = np.random.default_rng(21)
    for q in rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(20, 6)):
        SetArmPositions(station, station.GetMyMutableContextFromRoot(context), q)
        X_plant = plant.CalcRelativeTransform(plant_context, plant.world_frame(), ee)
        X = pose_to_transform(station.GetOutputPort("arm.ee_pose_measured").Eval(context))
        np.testing.assert_allclose(X[:3, 3], X_plant.translation(), rtol=0, atol=1e-15)
        assert rotation_angle(X[:3, :3], X_plant.rotation().matrix()) <= 1e-12


def _cubic(q_from, q_to, duration, count=9, seed=0, still_start=False) -> Segment:
    """A clamped cubic B-spline (like the planner's) from q_from to q_to with random interior
    control points; with still_start, starting at rest with zero acceleration (like the
    planner's approach)."""
    rng = np.random.default_rng(seed)
    points = np.linspace(q_from, q_to, count) + np.concatenate(
        [np.zeros((2, 6)), rng.normal(scale=0.05, size=(count - 4, 6)), np.zeros((2, 6))])
    if still_start:
        points[1] = points[2] = points[0]
    basis = BsplineBasis(4, count, initial_parameter_value=0.0, final_parameter_value=duration)
    return Segment(BsplineTrajectory(basis, [point.reshape(6, 1) for point in points]))


def _polyline(points, duration) -> Segment:
    """A linear B-spline through several points: C0 only, so not one cubic per piece."""
    basis = BsplineBasis(2, len(points), initial_parameter_value=0.0,
                         final_parameter_value=duration)
    return Segment(BsplineTrajectory(basis, [np.reshape(p, (6, 1)) for p in points]))


def _direct(segment: Segment, t: float, step: float, gain: float) -> np.ndarray:
    """The command's planned part written out: the mean velocity over the step, plus K q."""
    return (segment.value(t + step) - segment.value(t)) / step + gain * segment.value(t)


@pytest.mark.parametrize("reverse", [False, True])
def test_segment_command_rebuilds_the_cubic_plan(reverse):
    segment = _cubic(np.zeros(6), np.full(6, 0.4), 3.7)
    segment = segment.Reversed() if reverse else segment
    command = SegmentCommand(segment, 1e-3, 20.0)
    assert command.is_piecewise_cubic  # the one-cubic-per-piece path
    breaks, _ = segment.pieces()
    # In a piece's last step the command runs the piece on, where the written-out form mixes
    # in the next piece (their jerks differ): compared outside those steps.
    def clear_of_breaks(t):
        return all(not (b - 1e-3 < t < b) for b in breaks[1:]) and t <= breaks[-1] - 1e-3

    times = [t for t in [*breaks, *np.linspace(0.0, segment.duration, 301)] if clear_of_breaks(t)]
    assert len(times) > 250
    for t in times:
        expected = _direct(segment, t, 1e-3, 20.0)
        np.testing.assert_allclose(command(t), expected, rtol=0, atol=1e-11)
    # Past its end the segment holds its last point at rest.
    np.testing.assert_allclose(command(segment.duration + 0.1),
                               20.0 * segment.value(segment.duration), rtol=0, atol=0)


def test_segment_command_falls_back_where_the_plan_has_corners():
    points = [np.zeros(6), np.full(6, 0.3), np.full(6, 0.1), np.full(6, 0.5)]
    segment = _polyline(points, 3.0)
    command = SegmentCommand(segment, 1e-3, 20.0)
    assert not command.is_piecewise_cubic  # checked, and evaluated term by term instead
    for t in np.linspace(0.0, 3.0 - 1e-3, 97):
        np.testing.assert_allclose(command(t), _direct(segment, t, 1e-3, 20.0), atol=1e-15)
    # In its last step the segment is run on at its final speed (0.4 rad/s), not stopped.
    np.testing.assert_allclose(command(3.0 - 0.5e-3), 0.4 + 20.0 * (0.5 - 0.4 * 0.5e-3))
    # Across a corner the mean velocity mixes the two pieces' speeds.
    corner = 1.0
    np.testing.assert_allclose(command(corner - 0.5e-3),
                               0.5 * (0.3 + (0.1 - 0.3)) + 20.0 * 0.3 * (corner - 0.5e-3),
                               rtol=1e-9)


def _plan(approach_duration: float, swing_duration: float, still_start=False) -> BellPlan:
    q_a, q_b, q_bell = np.zeros(6), np.full(6, 0.1), np.full(6, -0.1)
    return BellPlan(
        targets={"A": q_a, "B": q_b, "bell": q_bell},
        approach=_cubic(q_a, q_b, approach_duration, seed=1, still_start=still_start),
        swing=_cubic(q_b, q_bell, swing_duration, seed=2), planning_time=0.0,
        min_clearance=1.0, min_table_clearance=1.0, velocity_ratio=0.5, acceleration_ratio=0.5,
        swing_lower_bound=swing_duration, approach_lower_bound=approach_duration, route="test",
    )


def test_segments_start_on_schedule_between_state_machine_updates():
    # Segment ends that fall between the state machine's updates: the next segment still starts
    # at the planned time, and until the update switches to it the command already follows it.
    approach, swing = 1.0013, 2.0027
    plan = _plan(approach, swing)
    ringer = BellRinger(plan, BELL, B, TOLERANCE, end_time=100.0, config=NO_RESYNC)
    context = ringer.CreateDefaultContext()
    q = np.full(6, 0.05)
    ringer.GetInputPort("arm_state").FixValue(context, np.concatenate([q, np.zeros(6)]))
    ringer.GetInputPort("ee_pose").FixValue(context, [*B, 0.0, 0.0, 0.0])
    simulator = Simulator(ringer, context)
    first_update = math.ceil(approach / DEFAULT_RINGER_PERIOD) * DEFAULT_RINGER_PERIOD
    before = first_update - 0.5 * (first_update - approach)  # past the end, before the update
    simulator.AdvanceTo(before)
    status = ringer.Status(context)
    assert (status.segment, status.mode) == (0, Mode.TO_B)
    expected = _direct(plan.swing, before - approach, 1e-3, 20.0) - 20.0 * q
    np.testing.assert_allclose(ringer.GetOutputPort("velocity_command").Eval(context), expected,
                               atol=1e-12)
    after = first_update + 0.001
    simulator.AdvanceTo(after)
    status = ringer.Status(context)
    assert (status.segment, status.mode) == (1, Mode.TO_BELL)
    assert status.segment_start == approach  # on schedule, not the update's time
    assert status.on_schedule
    np.testing.assert_allclose(ringer.GetOutputPort("velocity_command").Eval(context),
                               _direct(plan.swing, after - approach, 1e-3, 20.0) - 20.0 * q,
                               atol=1e-12)


def _drive_bell_ringer(plan, positions, end_time=100.0, gain=20.0):
    """Runs MakeBellRinger's diagram with the ee placed by hand: `positions` is a list of
    (from time, ee position). Yields (t, the diagram's command, the state machine's own
    command, its status) every 10 ms."""
    diagram = MakeBellRinger(plan, BELL, B, TOLERANCE, end_time=end_time,
                             config=BellRingerConfig(position_gain=gain,
                                                     resync_threshold=math.inf))
    ringer = diagram.GetSubsystemByName("state_machine")
    context = diagram.CreateDefaultContext()
    ringer_context = ringer.GetMyContextFromRoot(context)
    rng = np.random.default_rng(5)
    simulator = Simulator(diagram, context)
    for t in np.arange(0.0, 9.0, 0.01):
        p = [p for start, p in positions if start <= t][-1]
        diagram.GetInputPort("ee_pose").FixValue(context, [*p, 0.0, 0.0, 0.0])
        diagram.GetInputPort("arm_state").FixValue(context, rng.normal(scale=0.1, size=12))
        simulator.AdvanceTo(t + 0.0037)  # between updates and between the 10 ms samples
        yield (context.get_time(), diagram.GetOutputPort("velocity_command").Eval(context),
               ringer.GetOutputPort("velocity_command").Eval(ringer_context),
               ringer.Status(ringer_context))


def test_nominal_command_is_the_state_machine_command_on_schedule():
    # Goals reached on time (the approach ends at 1.0013 s at B, swings of 2.0027 s): the
    # command comes from the C++ path, and agrees with the state machine's own.
    plan = _plan(1.0013, 2.0027)
    at_goal = [(0.0, B), (1.1, BELL), (3.1, B), (5.1, BELL), (7.1, B)]
    for t, command, own, status in _drive_bell_ringer(plan, at_goal):
        assert status.on_schedule, t
        np.testing.assert_allclose(command, own, rtol=0, atol=1e-12, err_msg=f"t = {t}")
    assert len(status.strikes) == 2


def test_missed_goal_switches_to_the_state_machine_command():
    # B is reached only at 2 s, long after the approach's end: off schedule, the state machine
    # waits for B and restarts from then, and its command is the one passed on.
    plan = _plan(1.0013, 2.0027)
    late = [(0.0, AWAY), (2.0, B), (2.5, BELL)]
    seen_off = False
    for t, command, own, status in _drive_bell_ringer(plan, late):
        if not status.on_schedule:
            seen_off = True
            np.testing.assert_array_equal(command, own)
        if t > 1.0013 + DEFAULT_RINGER_PERIOD + 0.001:
            assert not status.on_schedule, t
    assert seen_off
    assert status.segment >= 1 and status.segment_start >= 2.0


def test_an_update_that_changes_nothing_keeps_the_state():
    ringer = BellRinger(_plan(1.0, 2.0), BELL, B, TOLERANCE, end_time=100.0, config=NO_RESYNC)
    context = ringer.CreateDefaultContext()
    ringer.GetInputPort("arm_state").FixValue(context, np.zeros(12))
    ringer.GetInputPort("ee_pose").FixValue(context, [*AWAY, 0.0, 0.0, 0.0])
    simulator = Simulator(ringer, context)
    simulator.AdvanceTo(0.01)
    status = ringer.Status(context)
    simulator.AdvanceTo(0.9)  # 178 updates, nothing to do: the same status object
    assert ringer.Status(context) is status
    ringer.GetInputPort("ee_pose").FixValue(context, [*B, 0.0, 0.0, 0.0])
    simulator.AdvanceTo(0.95)  # at B: armed, a new status
    assert ringer.Status(context) is not status and ringer.Status(context).armed


@pytest.mark.parametrize("step", [1e-3, 2e-3])
def test_aligned_plan_is_on_the_step_grid_and_the_same_path(step):
    plan = _plan(1.0013, 2.0027, still_start=True)
    aligned = AlignPlanToSteps(plan, step)
    for segment in (aligned.approach, aligned.swing):
        steps = segment.duration / step
        assert abs(steps - round(steps)) < 1e-9
    factor = aligned.swing.duration / plan.swing.duration
    assert 1.0 <= factor < 1.0 + step / plan.swing.duration + 1e-12
    rest = aligned.approach.duration - factor * plan.approach.duration
    assert 0.0 <= rest < step
    for t in np.linspace(0.0, plan.swing.duration, 41):
        np.testing.assert_allclose(aligned.swing.value(factor * t), plan.swing.value(t),
                                   atol=1e-14)
        np.testing.assert_allclose(aligned.swing.velocity(factor * t),
                                   plan.swing.velocity(t) / factor, atol=1e-13)
        np.testing.assert_allclose(aligned.swing.acceleration(factor * t),
                                   plan.swing.acceleration(t) / factor**2, atol=1e-12)
        np.testing.assert_allclose(aligned.approach.value(rest + factor * t * 1.0013 / 2.0027),
                                   plan.approach.value(t * 1.0013 / 2.0027), atol=1e-14)
    # At rest at A before the approach moves; the swing back the same path reversed.
    for t in np.linspace(0.0, rest, 5):
        np.testing.assert_array_equal(aligned.approach.value(t), plan.approach.value(0.0))
        np.testing.assert_array_equal(aligned.approach.velocity(t), np.zeros(6))
    back = aligned.swing.Reversed()
    np.testing.assert_allclose(back.value(0.3), aligned.swing.value(aligned.swing.duration - 0.3),
                               atol=1e-15)
    assert aligned.velocity_ratio == pytest.approx(plan.velocity_ratio / factor)
    assert aligned.acceleration_ratio == pytest.approx(plan.acceleration_ratio / factor**2)
    # The rest is a piece of its own, and the command still one cubic per piece.
    breaks, _ = aligned.approach.pieces()
    assert breaks[0] == 0.0 and breaks[1] == pytest.approx(rest)
    assert SegmentCommand(aligned.approach, step, 20.0).is_piecewise_cubic


def test_aligning_an_aligned_plan_changes_nothing():
    once = AlignPlanToSteps(_plan(1.0013, 2.0027, still_start=True), 2e-3)
    twice = AlignPlanToSteps(once, 2e-3)
    assert twice.swing.duration == pytest.approx(once.swing.duration, abs=1e-12)
    assert twice.approach.duration == pytest.approx(once.approach.duration, abs=1e-12)
    with pytest.raises(ValueError, match="step"):
        AlignPlanToSteps(once, 0.0)
    # An approach that starts moving cannot wait at A.
    with pytest.raises(ValueError, match="start at rest"):
        AlignPlanToSteps(_plan(1.0013, 2.0027), 2e-3)


def test_bell_ringer_without_a_cubic_plan_uses_its_own_command():
    # A swing with corners is not one cubic per piece: no nominal path, the state machine's
    # command throughout.
    q_b, q_bell = np.full(6, 0.1), np.full(6, -0.1)
    plan = _plan(1.0013, 2.0027)
    plan.swing = _polyline([q_b, np.full(6, 0.3), q_bell], 2.0)
    diagram = MakeBellRinger(plan, BELL, B, TOLERANCE, end_time=10.0, config=NO_RESYNC)
    assert not diagram.HasSubsystemNamed("command_switch")
    ringer = diagram.GetSubsystemByName("state_machine")
    assert ringer.NominalPlannedCommand() is None
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("ee_pose").FixValue(context, [*B, 0.0, 0.0, 0.0])
    diagram.GetInputPort("arm_state").FixValue(context, np.full(12, 0.01))
    Simulator(diagram, context).AdvanceTo(1.5)
    np.testing.assert_array_equal(
        diagram.GetOutputPort("velocity_command").Eval(context),
        ringer.GetOutputPort("velocity_command").Eval(ringer.GetMyContextFromRoot(context)))
