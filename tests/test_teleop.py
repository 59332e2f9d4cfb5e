"""The teleop, headless: sliders set from the test, the arm's state read from the plant.

Each test starts the teleop on a Meshcat of its own (no browser connects), moves sliders with
`SetSliderValue` as a page would, advances the simulator and checks where the arm went against
the sliders: the joints directly, the pose by the numpy forward kinematics of the measured
joints and by Drake's plant (the station's `arm.ee_pose_measured`).
"""

import math

import numpy as np
import pytest

from anno_drake.arm.kinematics import (
    FOREARM_LENGTH,
    SHOULDER_HEIGHT,
    UPPER_ARM_LENGTH,
    fk,
    ik_all,
    pose_to_transform,
    rotation_angle,
    transform_to_pose,
)
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.viz.recording import StartMeshcat
from anno_drake.viz.teleop import (
    JOINT_SLIDERS,
    MODE_SLIDER,
    POSE_SLIDERS,
    SLIDER_STEP,
    STOP_BUTTON,
    BranchOf,
    ElbowPoint,
    MakeTeleopDiagram,
    ReachExcess,
    RunTeleop,
    TeleopMode,
    WristCentre,
    main,
)

# Long enough for the position interface to finish any move here (at most 3 rad/s, then an
# exponential approach at 20/s) and hold it exactly.
SETTLE = 2.0
JOINT_TARGET = [0.3, -0.4, 0.5, 0.6, 0.7, -0.8]
POSE_TARGET = [0.25, 0.1, 0.3, 1.2, 0.2, 0.3]
# The wrist centre of this one is beyond the arm's reach (0.3475 m too far from the shoulder).
OUT_OF_REACH = {"x (m)": 0.55, "z (m)": 0.8}
# Within reach, but below the base: every branch needs |q2| > 2.0071.
BEYOND_LIMITS = [0.05, 0.0, -0.2, 0.5 * math.pi, 0.0, 0.0]


class Teleop:
    """A teleop diagram, its simulator and what a test reads from it."""

    def __init__(self, q_start=None):
        self.meshcat = StartMeshcat()
        self.parts = MakeTeleopDiagram(self.meshcat, q_start)
        self.simulator = self.parts.CreateSimulator()
        root = self.simulator.get_context()
        self._station_context = self.parts.station.GetMyContextFromRoot(root)
        self._teleop_context = self.parts.teleop.GetMyContextFromRoot(root)

    def Set(self, names, values) -> list[float]:
        """Moves sliders as a page would; returns the values they took (rounded to a step)."""
        return [self.meshcat.SetSliderValue(name, value) for name, value in zip(names, values)]

    def Advance(self, duration: float = SETTLE) -> None:
        self.simulator.AdvanceTo(self.simulator.get_context().get_time() + duration)

    def q(self) -> np.ndarray:
        return self.parts.station.GetOutputPort("arm.position_measured").Eval(
            self._station_context).copy()

    def plant_pose(self) -> np.ndarray:
        return self.parts.station.GetOutputPort("arm.ee_pose_measured").Eval(
            self._station_context).copy()

    def status(self):
        return self.parts.teleop.status(self._teleop_context)

    def Sliders(self, names) -> np.ndarray:
        return np.array([self.meshcat.GetSliderValue(name) for name in names])


def _PoseErrors(pose_a, pose_b) -> tuple[float, float]:
    X_a, X_b = pose_to_transform(pose_a), pose_to_transform(pose_b)
    return (float(np.linalg.norm(X_a[:3, 3] - X_b[:3, 3])),
            rotation_angle(X_a[:3, :3], X_b[:3, :3]))


def test_joint_mode_reaches_the_slider_angles():
    teleop = Teleop()
    assert teleop.status().mode is TeleopMode.JOINTS
    set_to = teleop.Set(JOINT_SLIDERS, JOINT_TARGET)
    teleop.Advance()
    np.testing.assert_allclose(teleop.q(), set_to, rtol=0, atol=1e-9)
    # The pose sliders follow: the ee pose of the slider angles, to the sliders' step.
    expected_pose = transform_to_pose(fk(set_to))
    np.testing.assert_allclose(teleop.Sliders(POSE_SLIDERS), expected_pose, rtol=0,
                               atol=0.5 * SLIDER_STEP + 1e-12)
    np.testing.assert_allclose(teleop.status().pose, expected_pose, rtol=0, atol=1e-12)


def test_pose_mode_reaches_the_pose_on_the_nearest_branch():
    teleop = Teleop()
    teleop.Set([MODE_SLIDER], [1.0])
    teleop.Advance(0.1)
    assert teleop.status().mode is TeleopMode.POSE
    q_before = teleop.q()
    set_to = teleop.Set(POSE_SLIDERS, POSE_TARGET)
    teleop.Advance()
    q = teleop.q()
    position_error, orientation_error = _PoseErrors(transform_to_pose(fk(q)), set_to)
    assert position_error < 1e-9 and orientation_error < 1e-9
    # Drake's plant agrees on where the ee is.
    position_error, orientation_error = _PoseErrors(teleop.plant_pose(), set_to)
    assert position_error < 1e-9 and orientation_error < 1e-9
    # Of the IK's solutions for this pose (4 within the limits), the nearest to where the arm was.
    solutions = ik_all(pose_to_transform(set_to), q_before)
    distances = np.linalg.norm(solutions - q_before, axis=1)
    assert len(solutions) > 1 and distances[1] > distances[0] + 0.1
    np.testing.assert_allclose(q, solutions[0], rtol=0, atol=1e-9)
    assert teleop.status().reachable
    # The joint sliders follow the IK's answer.
    np.testing.assert_allclose(teleop.Sliders(JOINT_SLIDERS), q, rtol=0,
                               atol=0.5 * SLIDER_STEP + 1e-12)
    assert "pose mode: target reached" in teleop.meshcat.GetButtonNames()


def test_one_slider_moves_one_coordinate():
    teleop = Teleop()
    teleop.Set([MODE_SLIDER], [1.0])
    teleop.Advance(0.1)
    pose_before = transform_to_pose(fk(teleop.q()))
    teleop.Set(["z (m)"], [0.40])
    teleop.Advance()
    pose = transform_to_pose(fk(teleop.q()))
    # The other coordinates keep their exact values, not the sliders' rounded ones.
    expected = pose_before.copy()
    expected[2] = 0.40
    position_error, orientation_error = _PoseErrors(pose, expected)
    assert position_error < 1e-9 and orientation_error < 1e-9


def test_the_other_modes_sliders_follow_the_arm():
    teleop = Teleop()
    set_to = teleop.Set(JOINT_SLIDERS, JOINT_TARGET)
    teleop.Advance(0.1)
    shown = teleop.Sliders(POSE_SLIDERS)
    # A pose slider moved by hand in joint mode snaps back and moves nothing.
    teleop.Set(["x (m)"], [0.0])
    teleop.Advance()
    np.testing.assert_allclose(teleop.Sliders(POSE_SLIDERS), shown, rtol=0, atol=0)
    np.testing.assert_allclose(teleop.q(), set_to, rtol=0, atol=1e-9)
    assert "joint mode: pose follows" in teleop.meshcat.GetButtonNames()
    # And a joint slider moved by hand in pose mode.
    teleop.Set([MODE_SLIDER], [1.0])
    teleop.Advance(0.1)
    shown = teleop.Sliders(JOINT_SLIDERS)
    teleop.Set(["q1 (rad)"], [-1.0])
    teleop.Advance(0.5)
    np.testing.assert_allclose(teleop.Sliders(JOINT_SLIDERS), shown, rtol=0, atol=0)
    np.testing.assert_allclose(teleop.q(), set_to, rtol=0, atol=1e-9)


def test_changing_mode_leaves_the_arm_where_it_is():
    # A start whose angles are not whole slider steps: the sliders show them rounded.
    q_start = np.array([0.12345, -0.23456, 0.34567, 0.45678, 0.56789, -0.67891])
    teleop = Teleop(q_start)
    for mode in (1.0, 0.0, 1.0):
        teleop.Set([MODE_SLIDER], [mode])
        teleop.Advance(0.5)
        np.testing.assert_allclose(teleop.q(), q_start, rtol=0, atol=1e-12)


@pytest.mark.parametrize("case", ["out_of_reach", "beyond_limits"])
def test_an_unreachable_pose_leaves_the_arm_still_and_says_so(case):
    teleop = Teleop()
    teleop.Set([MODE_SLIDER], [1.0])
    teleop.Advance(0.1)
    set_to = teleop.Set(POSE_SLIDERS, POSE_TARGET)
    teleop.Advance()
    q_reached = teleop.q()
    if case == "out_of_reach":
        requested = np.array(set_to)
        requested[[0, 2]] = teleop.Set(list(OUT_OF_REACH), list(OUT_OF_REACH.values()))
    else:
        requested = np.array(teleop.Set(POSE_SLIDERS, BEYOND_LIMITS))
    teleop.Advance(1.0)
    np.testing.assert_allclose(teleop.q(), q_reached, rtol=0, atol=1e-12)
    status = teleop.status()
    assert not status.reachable
    np.testing.assert_allclose(status.requested_pose, requested, rtol=0, atol=1e-12)
    np.testing.assert_allclose(status.q_command, q_reached, rtol=0, atol=1e-12)
    # What the page says, against the distance of the wrist centre from the shoulder.
    X = pose_to_transform(requested)
    wrist = X[:3, 3] + 0.055 * X[:3, 1]
    excess = np.linalg.norm(wrist - [0.0, 0.0, SHOULDER_HEIGHT]) - (UPPER_ARM_LENGTH
                                                                    + FOREARM_LENGTH)
    buttons = teleop.meshcat.GetButtonNames()
    if case == "out_of_reach":
        assert excess > 0.3
        assert f"UNREACHABLE: {excess:.3f} m out of reach" in buttons
        assert "out of reach" in status.message
    else:
        assert excess < 0 and len(ik_all(X)) == 0
        assert "UNREACHABLE: beyond the joint limits" in buttons
        assert "violates a joint limit" in status.message
    # Back within reach, the arm goes there.
    set_to = teleop.Set(POSE_SLIDERS, POSE_TARGET)
    teleop.Advance()
    position_error, orientation_error = _PoseErrors(teleop.plant_pose(), set_to)
    assert position_error < 1e-9 and orientation_error < 1e-9
    assert teleop.status().reachable
    assert "pose mode: target reached" in teleop.meshcat.GetButtonNames()


def test_joint_sliders_span_the_joint_limits():
    teleop = Teleop()
    set_to = teleop.Set(JOINT_SLIDERS, POSITION_UPPER + 1.0)
    # (clipped to the limits, less the part of a step Meshcat's rounding would overshoot)
    assert np.all(np.array(set_to) <= POSITION_UPPER)
    assert np.all(np.array(set_to) > POSITION_UPPER - SLIDER_STEP)
    set_to = teleop.Set(JOINT_SLIDERS, POSITION_LOWER - 1.0)
    assert np.all(np.array(set_to) >= POSITION_LOWER)
    assert np.all(np.array(set_to) < POSITION_LOWER + SLIDER_STEP)
    teleop.Advance(3.0)
    np.testing.assert_allclose(teleop.q(), set_to, rtol=0, atol=1e-9)
    # The line naming the joint nearest its limit: one of them is within a step of its lower.
    line = next(name for name in teleop.meshcat.GetButtonNames() if name.startswith("limit:"))
    assert line.endswith("rad from lower") and float(line.split()[2]) < SLIDER_STEP


def test_branch_names():
    assert str(BranchOf(np.zeros(6))) == "shoulder front, elbow up, wrist unflipped"
    # The eight solutions of one pose are eight differently named branches.
    pose = [-0.05, 0.047, 0.64, -2.148, -0.998, -0.928]  # (one with all 8 within the limits)
    solutions = ik_all(pose_to_transform(pose), np.zeros(6))
    assert len(solutions) == 8
    names = {BranchOf(q) for q in solutions}
    assert len(names) == 8
    # The elbow and the wrist centre are one forearm apart on every branch.
    for q in solutions:
        assert abs(np.linalg.norm(WristCentre(q) - ElbowPoint(q)) - FOREARM_LENGTH) < 1e-12
        assert abs(np.linalg.norm(ElbowPoint(q) - [0, 0, SHOULDER_HEIGHT])
                   - UPPER_ARM_LENGTH) < 1e-12


def test_reach_excess():
    # Home: the wrist centre 0.2289 m in front of and 0.225 m above the shoulder.
    home = transform_to_pose(fk(np.zeros(6)))
    assert ReachExcess(home) == pytest.approx(math.hypot(0.225, 0.2289) - 0.4539, abs=1e-12)


def test_main_prints_the_url_and_stops_after_its_duration(capsys):
    assert main(["--duration", "0.2", "--quiet"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("Meshcat: open http://localhost:") and STOP_BUTTON in out[0]
    assert out[-1] == "teleop stopped"


def _ClickButton(meshcat, name: str) -> None:
    """A click on a page's button, as the page sends it (msgpack {"type", "name"})."""
    def text(value: str) -> bytes:
        return bytes([0xa0 | len(value)]) + value.encode()

    meshcat._InjectWebsocketMessage(
        bytes([0x82]) + text("type") + text("button") + text("name") + text(name))


def test_run_reports_unreachable_targets_and_stops_at_the_button(capsys):
    teleop = Teleop()
    teleop.Set([MODE_SLIDER], [1.0])
    teleop.Advance(0.1)
    teleop.Set(list(OUT_OF_REACH), list(OUT_OF_REACH.values()))
    assert RunTeleop(teleop.parts, 0.3, realtime_rate=0.0,
                     simulator=teleop.simulator) == pytest.approx(0.3)
    teleop.Set(POSE_SLIDERS, POSE_TARGET)
    RunTeleop(teleop.parts, 0.3, realtime_rate=0.0, simulator=teleop.simulator)
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 and out[0].startswith("target unreachable, the arm stays: pose at")
    assert "out of reach" in out[0] and out[1] == "target reachable again"
    _ClickButton(teleop.meshcat, STOP_BUTTON)
    assert teleop.parts.teleop.stop_requested()
    assert RunTeleop(teleop.parts, 100.0, realtime_rate=0.0, simulator=teleop.simulator) == 0.0


@pytest.mark.parametrize("argv, words", [
    (["--duration", "inf"], ["--duration", "'inf'"]),
    (["--duration", "-1"], ["--duration", "'-1'"]),
    (["--start", "9,0,0,0,0,0"], ["--start", "q_start[0] = 9", "joint 1"]),
    (["--start", "1,2"], ["--start", "'1,2'"]),
    (["--port", "70000"], ["--port", "'70000'"]),
])
def test_bad_options_are_one_line(capsys, argv, words):
    with pytest.raises(SystemExit) as raised:
        main(argv)
    assert raised.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert all(word in err for word in words)
