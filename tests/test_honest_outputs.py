"""A lab run with a replacement reports on the replacement: its name, its own plan, its own via
times when it declares them, and the built-in-only rows labelled as such."""

import functools

import numpy as np
import pytest
from lab_scripts import LoadScript

from anno_drake.arm.limits import COURSE_ACCELERATION_LIMIT, COURSE_VELOCITY_LIMIT, MotionLimits
from anno_drake.harness.roles import RoleContractError
from anno_drake.labs.lab3_trajectory import (
    BUILT_IN_LABEL,
    SETTLE_TIME,
    Lab3JointWaypoints,
    MakeLab3Trajectory,
    RunLab3,
)
from anno_drake.systems.quintic import QuinticTrajectory
from anno_drake.systems.quintic_source import QuinticTrajectorySource

# The built-in's via times stretched by this: a trajectory with timing of its own.
STRETCH = 1.25
# Lab 3 on twice the course's speed limits and four times its acceleration limits: the course's
# path in half its time (4.5 s instead of 9.0), which is all these tests need. They check what
# the lab reports of a replacement; test_lab3.py checks the course's own figures.
FASTER = MotionLimits(velocity=(2 * COURSE_VELOCITY_LIMIT).tolist(),
                      acceleration=(4 * COURSE_ACCELERATION_LIMIT).tolist())


@functools.cache
def _BuiltIn():
    """The built-in quintic timed to FASTER (timing it takes about a second)."""
    return MakeLab3Trajectory(FASTER)


class SlowQuintic(QuinticTrajectorySource):
    """The built-in quintic's shape, 25 % slower; its via times declared unless not `declare`."""

    def __init__(self, declare: bool):
        built_in = _BuiltIn()
        self._trajectory = QuinticTrajectory(
            Lab3JointWaypoints(), STRETCH * built_in.via_times(),
            velocities=built_in.via_velocities() / STRETCH,
            accelerations=built_in.via_accelerations() / STRETCH**2)
        super().__init__(self._trajectory)
        if not declare:
            # QuinticTrajectorySource declares its trajectory's via times; this one hides them.
            self.via_times = None


@pytest.fixture(scope="module")
def declared():
    return RunLab3(FASTER, source=SlowQuintic(declare=True))


@pytest.fixture(scope="module")
def undeclared():
    return RunLab3(FASTER, source=SlowQuintic(declare=False))


def test_declared_via_times_are_where_the_lab_measures(declared):
    times = STRETCH * _BuiltIn().via_times()
    assert declared["via_times_declared"] is True
    np.testing.assert_allclose(declared["via_times"], times, rtol=1e-12)
    assert [entry["time"] for entry in declared["waypoints"]] == pytest.approx(times[1:])
    # At its own times the slower quintic passes the waypoints as closely as the built-in
    # (1e-8 m in the README); the lab's measurement must see that.
    assert max(entry["error"] for entry in declared["waypoints"]) < 1e-6
    assert declared["duration"] == pytest.approx(times[-1] - times[0])
    assert declared["trajectory_label"] == "your SlowQuintic"


def test_undeclared_timing_is_measured_at_the_built_in_times_and_said(undeclared):
    built_in = _BuiltIn().via_times()
    assert built_in[-1] == pytest.approx(8.975 / 2, abs=1e-3)
    assert undeclared["via_times_declared"] is False
    np.testing.assert_allclose(undeclared["via_times"], built_in)
    # At the built-in's times the slower arm is centimetres short of the waypoints.
    assert min(entry["error"] for entry in undeclared["waypoints"][:2]) > 1e-2
    # The run ends a settling second after the built-in's last via time, before the slower
    # trajectory's own end: it is still moving, and the figures say so.
    assert undeclared["still_moving_at_end"] is True
    assert undeclared["motion_end"] == pytest.approx(built_in[-1] + SETTLE_TIME, abs=2e-3)
    assert undeclared["duration"] == undeclared["motion_end"]


def test_planned_curves_are_the_replacements_own(declared):
    # The logged plan is the slow quintic, not the built-in: compare with its closed form.
    times, planned = np.asarray(declared["planned_times"]), np.asarray(declared["planned_q"])
    q_slow, _, _ = SlowQuintic(declare=False)._trajectory.value(times)
    np.testing.assert_allclose(planned, q_slow, atol=1e-12)
    q_built_in, _, _ = _BuiltIn().value(np.minimum(times, 0.9 * _BuiltIn().end_time()))
    assert np.max(np.abs(planned - q_built_in)) > 0.1
    assert declared["max_joint_tracking_error"] < 1e-6
    # Peaks are the replacement's: 1/STRETCH and 1/STRETCH^2 of the built-in's.
    assert declared["planned_velocity_ratio"] < 0.999 / STRETCH + 1e-3
    assert declared["planned_acceleration_ratio"] < 0.999 / STRETCH**2 + 1e-2


def test_bad_declared_via_times_are_refused():
    source = SlowQuintic(declare=False)
    source.via_times = lambda: [0.0, 2.0, 1.0, 3.0]
    with pytest.raises(RoleContractError, match=r"via_times must be 4 increasing times"):
        RunLab3(source=source)


def test_lab3_report_names_the_replacement_and_its_timing(undeclared):
    report = LoadScript("lab3_trajectory").Report(undeclared)
    assert "your SlowQuintic through the via points" in report
    assert "quintic trajectory through" not in report.splitlines()[0].replace(
        BUILT_IN_LABEL, "")
    assert "measured at the built-in trajectory's via times" in report
    assert "still moving when the run ended" in report


def test_velocity_lab_reports_say_which_controller_ran(capsys):
    script = LoadScript("lab2_velocity")
    built_in = {"controller_label": "the built-in controller, closed loop (K = 1)",
                "theoretical_stop": np.zeros(3), "simulated_stop": np.zeros(3),
                "stop_error": 0.0, "max_path_deviation": 0.0, "max_joint_speed": 0.0,
                "open_loop_stop_error": 0.0}
    assert "open loop (K = 0) stop error" in script.Report(built_in)
    mine = dict(built_in, controller_label="your MyController")
    report = script.Report(mine)
    assert "controller: your MyController" in report
    assert "for comparison, the built-in open loop (K = 0): stop error" in report
