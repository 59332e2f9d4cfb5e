"""Lab 1 simulated headlessly: FK groups and IK targets read back from the plant."""

import json

import numpy as np
import pytest
from lab_scripts import LoadScript
from pydrake.systems.analysis import Simulator

from anno_drake.arm.kinematics import UnreachablePoseError, fk, ik_nearest, pose_to_transform
from anno_drake.labs.lab1_kinematics import FK_GROUPS, IK_TARGETS
from anno_drake.systems.ik import IkSystem


@pytest.fixture(scope="module")
def lab1_results(lab1_nominal):
    # The default run, simulated once for the test process (conftest.py): the effort-limit
    # test in test_realism.py reads the same run's torques.
    return lab1_nominal.results


def test_fk_groups_reach_computed_pose(lab1_results):
    for q, entry in zip(FK_GROUPS, lab1_results["fk"], strict=True):
        np.testing.assert_allclose(entry["computed"][:3], fk(q)[:3, 3], atol=1e-15)
        # The README: position errors about 1e-13 m (measured 7e-16 to 1e-15), orientation
        # errors below 1e-9 rad (measured 2e-15 for these): a commanded joint position is held
        # exactly, so what is left is rounding.
        assert entry["position_error"] <= 1e-13
        assert entry["orientation_error"] <= 1e-13
        # The simulated pose is read from the plant, independently of fk.
        assert np.linalg.norm(entry["simulated"][:3] - fk(q)[:3, 3]) <= 1e-13


def test_ik_targets_reached(lab1_results):
    for target, entry in zip(IK_TARGETS, lab1_results["ik"], strict=True):
        # The README: IK targets reached to about 7e-12 m and below 1e-9 rad (measured at most
        # 6.7e-12 m and 1.2e-10 rad, the IK's own rounding at these poses).
        assert entry["position_error"] <= 7e-11
        assert entry["orientation_error"] <= 1e-9
        assert np.linalg.norm(entry["simulated"][:3] - target[:3]) <= 7e-11
        # The IK role chose the branch nearest home, one of all the solutions listed.
        np.testing.assert_allclose(
            entry["q"], ik_nearest(pose_to_transform(target), np.zeros(6)), atol=1e-12
        )
        assert any(np.allclose(entry["q"], s, atol=1e-12) for s in entry["solutions"])


def test_script_writes_documented_json(tmp_path):
    module = LoadScript("lab1_kinematics")
    out = tmp_path / "lab1.json"
    # Settling shortened to 0.2 s (from 2 s; the arm has not arrived by then): this test
    # checks the file, not the accuracy, which the tests above check on the full run.
    assert module.main(["--json", str(out), "--quiet", "--settle-time", "0.2"]) == 0
    data = json.loads(out.read_text())
    assert set(data) == {"fk", "ik", "realism", "seed"}
    assert set(data["fk"][0]) == {"q", "computed", "simulated", "position_error",
                                  "orientation_error"}
    assert set(data["ik"][0]) == {"target", "q", "solutions", "simulated", "position_error",
                                  "orientation_error"}
    assert len(data["fk"]) == 3 and len(data["ik"]) == 3


def test_ik_system_rejects_unreachable_pose_with_clear_error():
    from anno_drake.labs.lab1_kinematics import MakeLab1Diagram

    lab = MakeLab1Diagram("pose")
    context = lab.diagram.CreateDefaultContext()
    lab.diagram.GetInputPort("ee_pose_command").FixValue(context, [0.9, 0, 0.3, 0, 0, 0])
    with pytest.raises(UnreachablePoseError, match="out of reach"):
        Simulator(lab.diagram, context).Initialize()


def test_ik_system_output_matches_ik_nearest():
    system = IkSystem()
    context = system.CreateDefaultContext()
    q_near = np.array([0.1, -0.2, 0.3, 0.0, 0.5, 0.0])
    pose = IK_TARGETS[2]
    system.GetInputPort("ee_pose").FixValue(context, pose)
    system.GetInputPort("position_measured").FixValue(context, q_near)
    Simulator(system, context).Initialize()
    np.testing.assert_allclose(
        system.GetOutputPort("position_command").Eval(context),
        ik_nearest(pose_to_transform(pose), q_near),
        atol=0,
    )


@pytest.mark.parametrize("period", [0.0, -0.01, float("nan"), float("inf"), "0.01", None])
def test_ik_system_refuses_a_bad_period_in_one_line(period):
    with pytest.raises(ValueError, match=r"^period must be a positive number of seconds, got "):
        IkSystem(period)
