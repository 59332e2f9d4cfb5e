"""Lab 5's safety stop (anno_drake.bell.safety), simulated: a ringer that drives into the table
is stopped before contact, a joint locked during a swing is detected and the arm stopped, a push
during a swing is ridden out, and a nominal run is not touched at all; Lab 2 with a locked joint
stops and says so too.

Runs are shortened to what each case needs (the first strike comes at 8.06 s, the third swing
starts at 19.3 s); the planner runs for each, as in the lab.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from lab_scripts import LoadScript

from anno_drake.arm.faults import FaultConfig
from anno_drake.bell.safety import EVENT_KINDS, SafetyConfig
from anno_drake.bell.scenario import LoadLab5Scenario
from anno_drake.cli import EXIT_COLLIDED, EXIT_SAFETY_STOP, RealismOverride, RunStatus
from anno_drake.labs.lab2_velocity import RunLab2
from anno_drake.labs.lab5_bell import RunLab5

RECKLESS = '''
from pydrake.systems.framework import LeafSystem


class RecklessRinger(LeafSystem):
    """Tilts the arm forward and down at 1.5 rad/s on joints 2 and 3, whatever it sees."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("ee_pose", 6)
        self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context, output):
        output.SetFromVector([0.0, 1.5, 1.5, 0.0, 0.0, 0.0])
'''


def _Scenario(duration: float):
    return LoadLab5Scenario(data=f"{{duration: {duration}}}")


def _Reckless(tmp_path: Path) -> Path:
    path = tmp_path / "reckless.py"
    path.write_text(RECKLESS)
    return path


def _LoadReckless(path: Path):
    namespace = {}
    exec(compile(path.read_text(), str(path), "exec"), namespace)
    return namespace["RecklessRinger"]


def _Kinds(results) -> list[str]:
    return [event["kind"] for event in results["events"]]


@pytest.fixture(scope="module")
def reckless_runs(tmp_path_factory):
    # 3 s: the reckless ringer reaches the table in about 1.3 s.
    path = _Reckless(tmp_path_factory.mktemp("reckless"))
    ringer = _LoadReckless(path)
    scenario = _Scenario(3.0)
    unguarded = RunLab5(scenario, ringer=ringer, safety=SafetyConfig(enabled=False))
    guarded = RunLab5(scenario, ringer=ringer)
    return path, unguarded, guarded


def test_the_reckless_ringer_collides_without_the_safety_stop(reckless_runs):
    # What the stop prevents: without it the arm goes into the table.
    _, unguarded, _ = reckless_runs
    assert unguarded["collisions"] > 0
    assert unguarded["least_clearance"] < 0
    # The plant's contact holds the arm at the table: one link in, one collision event.
    assert _Kinds(unguarded) == ["collision"]
    assert "table" in unguarded["events"][0]["detail"]
    assert RunStatus(unguarded) == EXIT_COLLIDED


def test_the_reckless_ringer_is_stopped_before_contact(reckless_runs):
    _, unguarded, guarded = reckless_runs
    assert guarded["collisions"] == 0
    assert guarded["collided_pairs"] == []
    # Stopped well clear: at least the margin from every monitored geometry.
    assert guarded["least_clearance"] >= 0.01
    (stop,) = guarded["events"]
    assert stop["kind"] == "safety_stop"
    assert "table" in stop["detail"] and "link" in stop["detail"]
    assert "under the margin 0.01 m" in stop["detail"]
    # Before the unguarded arm's first contact, and the arm at rest after it.
    first_contact = unguarded["events"][0]["time"]
    assert stop["time"] < first_contact
    assert np.max(np.abs(guarded["v"][-1])) < 1e-9
    # The stop itself kept within the arm's limits (3 rad/s; the station's 60 rad/s^2 on the
    # command): the peak speed is the reckless ringer's own 1.5 rad/s.
    times = guarded["times"]
    after = times >= stop["time"]
    assert np.max(np.abs(guarded["v"][after])) <= 1.5 + 1e-9
    acceleration = np.diff(guarded["v"][after], axis=0) / np.diff(times[after])[:, None]
    assert np.max(np.abs(acceleration)) <= 60.0 * (1 + 1e-6)
    assert guarded["safety_stopped"] is True
    assert RunStatus(guarded) == EXIT_SAFETY_STOP


def test_the_lab_script_exits_with_the_safety_stop_status_and_writes_the_events(
        reckless_runs, tmp_path, capsys):
    path, _, _ = reckless_runs
    json_path = tmp_path / "lab5.json"
    status = LoadScript("lab5_bell").main([
        "--use", f"bell_ringer={path}:RecklessRinger", "--duration", "3", "--json",
        str(json_path), "--quiet"])
    assert status == EXIT_SAFETY_STOP == 6

    written = json.loads(json_path.read_text())
    assert [event["kind"] for event in written["events"]] == ["safety_stop"]
    assert written["safety_stopped"] is True and written["collisions"] == 0


def test_a_joint_locked_at_20_s_ends_in_a_safety_stop_naming_the_joint():
    # 21 s: the lock at 20 s comes during the third swing; a second covers its detection.
    lock = FaultConfig(kind="joint_lock", joint=2, time=20.0)
    results = RunLab5(_Scenario(21.0), faults=[lock])
    assert _Kinds(results) == ["fault", "joint_fault"]
    fault, detected = results["events"]
    assert fault == {"time": 20.0, "kind": "fault", "detail": "joint 2 locks"}
    assert detected["detail"].startswith("joint 2: measured at 0.000 rad/s")
    # Detected within a few of its checks, then stopped: no collision, the arm at rest.
    assert 20.0 < detected["time"] <= 20.0 + 0.2
    assert results["collisions"] == 0
    assert np.max(np.abs(results["v"][-1])) < 1e-9
    # Joint 2 never moved again.
    after = results["times"] >= 20.0 + 0.002
    assert np.ptp(results["q"][after, 1]) == 0.0
    # The strikes before it stand.
    assert results["strikes"] == 2
    assert RunStatus(results) == EXIT_SAFETY_STOP


def test_a_push_during_a_swing_is_ridden_out():
    # 17 s: the push at 9.5 s on the way back from the first strike; the second strike at 15.6.
    push = FaultConfig(kind="push", link="link6", time=9.5, duration=0.1, force=[0.0, 60.0, 0.0])
    results = RunLab5(_Scenario(17.0), faults=[push])
    assert _Kinds(results) == ["fault"]
    assert results["collisions"] == 0 and not results["safety_stopped"]
    assert results["strikes"] == 2
    assert results["strike_times"] == pytest.approx([8.064, 15.584], abs=1e-9)
    assert results["min_clearance"] > 0.01
    assert RunStatus(results) == 0


def test_a_nominal_run_is_untouched_by_the_safety_stop():
    # 9 s: past the first strike, all of the approach and most of a swing.
    scenario = _Scenario(9.0)
    guarded = RunLab5(scenario)
    unguarded = RunLab5(scenario, safety=SafetyConfig(enabled=False))
    assert guarded["events"] == [] and guarded["safety_stopped"] is False
    assert guarded["on_schedule"] is True and guarded["strikes"] == 1
    # The same run to the bit: the stop's switch passes the ringer's command unchanged.
    assert np.array_equal(guarded["q"], unguarded["q"])
    assert np.array_equal(guarded["v"], unguarded["v"])
    assert RunStatus(guarded) == 0


def test_every_event_kind_is_documented():
    assert set(EVENT_KINDS) == {"fault", "safety_stop", "joint_fault", "resync", "collision"}


@pytest.mark.parametrize("field, value", [
    ("period", 0.0), ("horizon", -1.0), ("stop_deceleration", float("inf")),
    ("fault_velocity_threshold", float("nan")), ("fault_time", "0.1"),
])
def test_a_bad_safety_setting_is_refused_naming_it(field, value):
    with pytest.raises(ValueError, match=f"safety.{field} must be a positive number"):
        SafetyConfig(**{field: value})


def test_lab2_with_a_locked_joint_stops_and_says_so(tmp_path, capsys, monkeypatch):
    # Lab 2 is 5 s long; the lock at 1 s is in the middle of its line. The script's own run
    # is the one checked: what RunLab2 returned to it is kept (instead of a second call of
    # RunLab2 here, which would simulate the same two runs again).
    text = "{realism: {faults: [{kind: joint_lock, joint: 2, time: 1.0}]}}"
    script, returned = LoadScript("lab2_velocity"), []

    def run_lab2(*args, **kwargs):
        returned.append(RunLab2(*args, **kwargs))
        return returned[-1]

    monkeypatch.setattr(script, "RunLab2", run_lab2)
    json_path = tmp_path / "lab2.json"
    status = script.main(["--scenario-text", text, "--json", str(json_path)])
    (results,) = returned
    run = results["run"]
    assert [event["kind"] for event in run.events] == ["fault", "joint_fault"]
    assert run.events[1]["detail"].startswith("joint 2: measured at 0.000 rad/s")
    assert 1.0 < run.events[1]["time"] <= 1.5
    assert run.safety_stopped
    assert np.max(np.abs(run.v[-1])) < 1e-9  # stopped, at rest
    # The script: the stop error is reported with the events, and the status is 6, not 0.
    assert status == EXIT_SAFETY_STOP
    out = capsys.readouterr().out
    assert "joint_fault: joint 2" in out
    written = json.loads(json_path.read_text())
    assert written["safety_stopped"] is True
    assert written["stop_error"] > 0.1  # the line was not finished, and that is not hidden


def test_a_command_dropout_is_ridden_out_by_re_timing_the_swing():
    # 17 s: the dropout at 9.5 s on the way back from the first strike; the second strike
    # comes at 15.58 s in the nominal run.
    dropout = FaultConfig(kind="command_dropout", time=9.5, duration=0.5, hold="zero")
    results = RunLab5(_Scenario(17.0), faults=[dropout])
    kinds = _Kinds(results)
    assert kinds[0] == "fault" and set(kinds[1:]) == {"resync"}
    # Re-timed while the arm stood still, not after the dropout.
    assert all(9.5 < event["time"] <= 10.0 for event in results["events"][1:])
    assert "behind its plan" in results["events"][1]["detail"]
    assert results["collisions"] == 0 and not results["safety_stopped"]
    assert results["on_schedule"] is False
    # The swing finished later by about the time the arm stood, and the bell was rung on.
    assert results["strikes"] == 2
    assert 15.584 + 0.2 < results["strike_times"][1] < 15.584 + 0.6
    assert results["strike_errors"][1] < 5e-3


def test_under_the_noisy_profile_a_push_during_a_swing_is_ridden_out():
    # 10 s: the push at 6 s, halfway through the first swing to the bell (the approach ends
    # at 4.3 s); the strike, at 8.04 s without it, comes after it. Soft PID servos, encoder
    # noise, a late and slow command: the ringer's feedback and the fault check's patience
    # follow the servos.
    push = FaultConfig(kind="push", link="link6", time=6.0, duration=0.1, force=[0.0, 10.0, 0.0])
    scenario = LoadLab5Scenario(data="{duration: 10}", overrides=[RealismOverride("noisy")])
    results = RunLab5(scenario, faults=[push])
    # The push throws the soft servos behind their plan: the ringer re-times the swing.
    kinds = _Kinds(results)
    assert kinds[0] == "fault" and set(kinds[1:]) <= {"resync"}
    assert results["collisions"] == 0 and not results["safety_stopped"]
    assert results["strikes"] == 1
    assert 8.04 < results["strike_times"][0] < 9.5
    assert results["strike_errors"][0] < 5e-3
    assert results["min_clearance"] > 0.01


def test_a_frozen_encoder_is_found_and_the_arm_stopped():
    # 10.5 s: the freeze at 10 s, on the way back from the first strike.
    freeze = FaultConfig(kind="encoder_freeze", joint=1, time=10.0)
    results = RunLab5(_Scenario(10.5), faults=[freeze])
    stops = [event for event in results["events"] if event["kind"] in ("joint_fault",
                                                                       "safety_stop")]
    assert [event["kind"] for event in stops] == ["joint_fault"]
    assert stops[0]["detail"].startswith("joint 1: measured at 0.000 rad/s")
    assert 10.0 < stops[0]["time"] <= 10.2
    assert results["collisions"] == 0
    # The arm itself (its true state, logged) brought to rest.
    assert np.max(np.abs(results["v"][-1])) < 1e-9
    assert RunStatus(results) == EXIT_SAFETY_STOP
