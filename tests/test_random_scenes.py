"""Random Lab 5 scenes: seeded, valid by the loader's own checks, within their documented ranges,
and carrying the scene's strike bound."""

import math
import re
from collections import Counter

import numpy as np
import pytest
import yaml

from anno_drake.arm.kinematics import fk
from anno_drake.bell.random_scenes import (
    MAX_DRAWS_PER_SCENE,
    DrawScene,
    RandomLab5Scenarios,
    RejectionReason,
    SampleLab5Scenario,
    SceneRanges,
)
from anno_drake.bell.scenario import LoadLab5Scenario, ScenarioJointTargets, ScenarioStrikeBound
from anno_drake.common.yaml_config import ScenarioError


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """Three scenes of seed 11 (each accepted scene builds the loader's clearance geometry,
    about a second, so the module shares them)."""
    folder = tmp_path_factory.mktemp("scenes")
    rejections = Counter()
    paths = RandomLab5Scenarios(3, 11, folder, rejections=rejections)
    return paths, rejections


def test_the_same_seed_gives_byte_identical_files(scenes, tmp_path):
    paths, _ = scenes
    again = RandomLab5Scenarios(3, 11, tmp_path / "again")
    assert [path.name for path in again] == ["scene_000.yaml", "scene_001.yaml",
                                             "scene_002.yaml"]
    assert [path.read_bytes() for path in again] == [path.read_bytes() for path in paths]
    other = RandomLab5Scenarios(1, 12, tmp_path / "other")
    assert other[0].read_bytes() != paths[0].read_bytes()


def test_every_file_loads_and_passes_the_loaders_checks(scenes):
    paths, _ = scenes
    for path in paths:
        scenario = LoadLab5Scenario(path)
        # Only the drawn fields are in the file: the rest is the default scene.
        assert set(yaml.safe_load(path.read_text())) == {"waypoint_b", "bell", "obstacle"}
        assert scenario.duration == 100.0 and scenario.clearance_margin == 0.01
        bound = ScenarioStrikeBound(scenario)
        assert f"Strike bound in 100 s: {bound.strikes} " in path.read_text()


def _Joint6Turns(q, turn):
    turned = np.array(q, dtype=float)
    turned[5] += turn
    return turned


def test_the_strike_bound_is_the_least_over_the_tool_yaw_choices(scenes):
    """The bound of docs/lab5-bell.md: bang-bang rest-to-rest times of every joint under both
    limits, for the approach and the swing, the least over the tool's turns about its axis
    (joint 6)."""
    paths, _ = scenes
    scenario = LoadLab5Scenario(paths[0])
    targets = ScenarioJointTargets(scenario)
    bound = ScenarioStrikeBound(scenario)
    velocity, acceleration = scenario.limits.validated("limits")

    def BangBang(distance, v_max, a_max):
        # Written out again here: accelerate, coast if the top speed is reached, brake.
        if distance * a_max <= v_max**2:
            return 2.0 * math.sqrt(distance / a_max)
        return distance / v_max + v_max / a_max

    def Segment(q_from, q_to):
        return max(BangBang(abs(b - a), v, acc)
                   for a, b, v, acc in zip(q_from, q_to, velocity, acceleration))

    most = 0
    for turn_b in np.linspace(-math.pi, math.pi, 13):
        for turn_bell in np.linspace(-math.pi, math.pi, 13):
            q_b = _Joint6Turns(targets["B"], turn_b)
            q_bell = _Joint6Turns(targets["bell"], turn_bell)
            # A turn of joint 6 keeps the ee origin and the tool axis where they were.
            for q, q_turned in ((targets["B"], q_b), (targets["bell"], q_bell)):
                X, X_turned = fk(q), fk(q_turned)
                assert np.allclose(X[:3, 3], X_turned[:3, 3], atol=1e-12)
                axis = np.argmax([abs(X[:3, i] @ X_turned[:3, i]) for i in range(3)])
                assert abs(X[:3, axis] @ X_turned[:3, axis]) == pytest.approx(1.0, abs=1e-12)
            approach, swing = Segment(targets["A"], q_b), Segment(q_b, q_bell)
            # Swings out and back at 2 x swing after the first strike at approach + swing.
            strikes = int(math.floor((scenario.duration - approach - swing) / (2 * swing))) + 1
            most = max(most, strikes)
            assert approach >= bound.approach - 1e-12 and swing >= bound.swing - 1e-12
    assert most == bound.strikes
    # No turn at all (joint 6 as at A) is the best choice, and that is the bound's.
    assert bound.swing == pytest.approx(Segment(targets["B"], targets["bell"]), rel=1e-12)
    assert targets["B"][5] == targets["bell"][5] == targets["A"][5]


def _Parsed(text):
    fields = yaml.safe_load(text)
    return (np.array(fields["waypoint_b"]), np.array(fields["bell"]["center"]),
            fields["obstacle"])


def test_the_draws_keep_to_their_ranges():
    ranges = SceneRanges()
    rng = np.random.default_rng(2)
    placements = Counter()
    for _ in range(400):
        text, placement = DrawScene(rng, ranges)
        placements[placement] += 1
        b, bell, obstacle = _Parsed(text)
        rounding = 1e-4
        azimuths = []
        for point in (b, bell):
            reach = math.hypot(point[0], point[1])
            assert ranges.reach[0] - rounding <= reach <= ranges.reach[1] + rounding
            assert ranges.height[0] - rounding <= point[2] <= ranges.height[1] + rounding
            azimuths.append(math.degrees(math.atan2(point[1], point[0])))
            assert abs(azimuths[-1]) <= ranges.azimuth + 0.1
        separation = abs(azimuths[0] - azimuths[1])
        assert ranges.separation[0] - 0.1 <= separation <= ranges.separation[1] + 0.1
        radius, height = obstacle["radius"], obstacle["height"]
        assert ranges.obstacle_radius[0] - 5e-4 <= radius <= ranges.obstacle_radius[1] + 5e-4
        assert ranges.obstacle_height[0] - 5e-4 <= height <= ranges.obstacle_height[1] + 5e-4
        center = np.array(obstacle["center"])
        assert center[2] == pytest.approx(0.5 * height, abs=1e-12)
        if placement == "between":
            line = bell[:2] - b[:2]
            along = (center[:2] - b[:2]) @ line / (line @ line)
            offset = center[:2] - b[:2]
            aside = abs(line[0] * offset[1] - line[1] * offset[0]) / np.linalg.norm(line)
            assert ranges.along[0] - 1e-3 <= along <= ranges.along[1] + 1e-3
            assert aside <= ranges.aside + 2e-4
            assert "between B and the bell" in text
        else:
            reach = math.hypot(center[0], center[1])
            assert ranges.elsewhere_reach[0] - 2e-4 <= reach <= ranges.elsewhere_reach[1] + 2e-4
    # 0.85 of the draws between B and the bell: 3 standard deviations of 400 draws are 0.054.
    assert abs(placements["between"] / 400 - ranges.between_probability) < 0.054


def test_a_refused_draw_is_counted_by_its_reason():
    # B and the bell beyond the arm's reach: every draw is refused at B.
    far = SceneRanges(reach=(0.60, 0.70))
    rejections = Counter()
    rng = np.random.default_rng(0)
    assert SampleLab5Scenario(rng, far, rejections) is None
    assert SampleLab5Scenario(rng, far, rejections) is None
    assert rejections == Counter({"waypoint_b: out of reach": 2})
    # The obstacle on joint 1's axis stands on the arm's base.
    on_base = SceneRanges(between_probability=0.0, elsewhere_reach=(0.0, 0.0))
    rejections = Counter()
    assert SampleLab5Scenario(np.random.default_rng(0), on_base, rejections) is None
    assert rejections == Counter({"obstacle.center: obstacle on the base": 1})


@pytest.mark.parametrize("text, reason", [
    ("{waypoint_b: [0.6, 0.3, 0.08]}", "waypoint_b: out of reach"),
    ("{bell: {center: [0.05, 0.05, 0.08]}}", "bell.center: too close to the base"),
    ("{waypoint_b: [0.27, 0.0, 0.225]}", "waypoint_b: too close to the obstacle"),
    ("{waypoint_b: [0.27, 0.0, 0.08]}", "waypoint_b: inside the obstacle"),
    ("{waypoint_b: [0.3, 0.2, 0.005]}", "waypoint_b: too close to the table"),
    ("{obstacle: {center: [0.18, 0.0, 0.11]}}", "obstacle.center: obstacle too close to the "
                                                "base"),
    ("{waypoint_b: [0.28, -0.235, 0.08]}", "strike_tolerance: B too close to the "
                                            "bell"),
])
def test_each_loader_refusal_has_its_own_reason(text, reason):
    with pytest.raises(ScenarioError) as refused:
        LoadLab5Scenario(data=text)
    assert RejectionReason(str(refused.value)) == reason


def test_ranges_that_leave_nothing_valid_fail_instead_of_drawing_forever(tmp_path):
    with pytest.raises(ValueError, match=rf"only 0 valid scenes in {MAX_DRAWS_PER_SCENE} draws"):
        RandomLab5Scenarios(1, 0, tmp_path, ranges=SceneRanges(reach=(0.60, 0.70)))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("count, seed, message", [
    (0, 1, "count must be between 1 and 100000, got 0"),
    (-3, 1, "count must be between 1 and 100000, got -3"),
    (2.5, 1, "count must be a whole number of scenes, got 2.5"),
    (True, 1, "count must be a whole number of scenes, got True"),
    (2, -1, "seed must be a whole number >= 0, got -1"),
    (2, 1.5, "seed must be a whole number >= 0, got 1.5"),
    (2, "7", "seed must be a whole number >= 0, got '7'"),
    (2, None, "seed must be a whole number >= 0, got None"),
])
def test_a_bad_count_or_seed_is_a_one_line_error(count, seed, message, tmp_path):
    with pytest.raises(ValueError) as refused:
        RandomLab5Scenarios(count, seed, tmp_path)
    assert str(refused.value) == message


def test_an_out_dir_that_is_a_file_is_refused(tmp_path):
    path = tmp_path / "file"
    path.write_text("")
    with pytest.raises(ValueError, match=re.escape(f"out_dir {path} is a file, not a folder")):
        RandomLab5Scenarios(1, 0, path)


def test_sampling_needs_a_numpy_generator():
    with pytest.raises(TypeError, match="rng must be a numpy Generator"):
        SampleLab5Scenario(np.random.RandomState(0))
