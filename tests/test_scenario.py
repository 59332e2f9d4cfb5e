"""Lab 5 scenario files: defaults, and every kind of bad input named by its field."""

import dataclasses

import pytest
from lab_scripts import LoadScript

from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import (
    LoadLab5Scenario,
    ScenarioError,
    ScenarioJointTargets,
)


def test_default_scenario_is_the_course_scene():
    assert LoadLab5Scenario(data="{}") == Lab5Scenario()
    scenario = LoadLab5Scenario()
    assert scenario.bell.center == [0.28, -0.24, 0.08]
    assert scenario.waypoint_b == [0.26, 0.15, 0.08]
    assert scenario.obstacle.center == [0.27, 0.0, 0.11]


def test_partial_file_keeps_defaults():
    scenario = LoadLab5Scenario(data="bell: {radius: 0.02}\nduration: 30\n")
    assert scenario.bell.radius == 0.02
    assert scenario.bell.center == [0.28, -0.24, 0.08]
    assert scenario.duration == 30.0


def test_spec_joint_targets():
    targets = ScenarioJointTargets(Lab5Scenario())
    # docs/lab5-bell.md (joint 6 is free: it keeps A's value).
    assert targets["B"][:5] == pytest.approx([0.5234, -1.2835, 0.0904, 0.0, 1.1927], abs=2e-3)
    assert targets["bell"][:5] == pytest.approx([-0.7085, -1.4472, 0.5651, 0.0, 0.8826],
                                                abs=2e-3)
    assert targets["B"][5] == targets["bell"][5] == targets["A"][5]


@pytest.mark.parametrize(
    "text, field_name",
    [
        ("bel: {radius: 0.02}", "bel"),
        ("bell: {radus: 0.02}", "bell.radus"),
        ("limits: {velocty: [1, 1, 1, 1, 1, 1]}", "limits.velocty"),
        ("duration: fast", "duration"),
        ("free_tool_yaw: 3", "free_tool_yaw"),
        ("waypoint_b: [0.26, 0.15]", "waypoint_b"),
        ("bell: {center: [0.28, -0.24, nan]}", "bell.center"),
        ("obstacle: {radius: -0.03}", "obstacle.radius"),
        ("obstacle: {height: 0}", "obstacle.height"),
        ("bell: {radius: -1}", "bell.radius"),
        ("strike_tolerance: -0.005", "strike_tolerance"),
        ("clearance_margin: 0", "clearance_margin"),
        ("duration: -100", "duration"),
        ("limits: {velocity: [0.7854, 0.6981, 0.0, 0.9599, 0.9599, 0.9599]}", "limits.velocity"),
        ("limits: {acceleration: [0.3, 0.2, 0.3, -0.4, 0.4, 0.4]}", "limits.acceleration"),
        ("bell: {center: [0.7, 0.0, 0.1]}", "bell.center"),
        ("waypoint_b: [0.0, 0.6, 0.08]", "waypoint_b"),
        ("obstacle: {center: [0.1, 0.05, 0.11]}", "obstacle.center"),
        ("obstacle: {center: [0.27, 0.0, 0.3]}", "obstacle.center"),
        ("bell: {center: [0.27, 0.0, 0.08]}", "bell.center"),
        ("- just a list", "scenario"),
        ("bell: [1, 2, 3]", "bell"),
    ],
)
def test_bad_scenario_names_the_field(text, field_name):
    with pytest.raises(ScenarioError) as error:
        LoadLab5Scenario(data=text)
    assert field_name in str(error.value)


def test_bad_yaml_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="YAML"):
        LoadLab5Scenario(data="bell: {center: [1, 2")
    with pytest.raises(ScenarioError, match="does not exist"):
        LoadLab5Scenario(tmp_path / "missing.yaml")


def test_out_of_reach_message_says_how_far():
    with pytest.raises(ScenarioError, match=r"bell\.center cannot be reached.*out of reach"):
        LoadLab5Scenario(data="bell: {center: [0.8, 0.0, 0.1]}")


def test_script_reports_bad_scenario_before_simulating(tmp_path, capsys):
    module = LoadScript("lab5_bell")
    bad = tmp_path / "bad.yaml"
    bad.write_text("bell:\n  center: [0.9, 0.0, 0.1]\n")
    assert module.main(["--scenario", str(bad), "--quiet"]) == 2
    assert "bell.center" in capsys.readouterr().err


def test_dataclass_fields_are_documented():
    doc = Lab5Scenario.__doc__
    for item in dataclasses.fields(Lab5Scenario):
        assert item.name in doc


@pytest.mark.parametrize("text, name, value", [
    ("strike_tolerance: 5e-3", "strike_tolerance", 0.005),
    ("duration: 1e3", "duration", 1000.0),
    ("duration: 1E+2", "duration", 100.0),
    ("clearance_margin: .012", "clearance_margin", 0.012),
    ("duration: 30", "duration", 30.0),
])
def test_numbers_as_people_write_them(text, name, value):
    # YAML 1.1 reads an exponent without a dot as a string; these are numbers to anyone.
    assert getattr(LoadLab5Scenario(data=text), name) == value


def test_drake_loads_the_numbers_the_check_read():
    # Values without a short decimal form: what yaml_load_typed gets must be the same double.
    center = [0.1 + 0.2, -0.24 + 1e-13, 0.08 * (1 + 2**-40)]
    scenario = LoadLab5Scenario(data=f"bell: {{center: [{center[0]!r}, {center[1]!r}, "
                                     f"{center[2]!r}]}}\nstrike_tolerance: 4.9999999999e-3\n")
    assert scenario.bell.center == center
    assert scenario.strike_tolerance == 4.9999999999e-3


@pytest.mark.parametrize("text, message", [
    ("duration: 10\nduration: 20\n", "field 'duration' is given twice (lines 1 and 2)"),
    ("bell:\n  radius: 0.02\n  center: [0.28, -0.24, 0.08]\n  radius: 0.03\n",
     "field 'bell.radius' is given twice (lines 2 and 4)"),
    ("limits:\n  velocity: [1, 1, 1, 1, 1, 1]\n  velocity: [1, 1, 1, 1, 1, 1]\n",
     "field 'limits.velocity' is given twice"),
    ("", "the scenario is empty"),
    ("# nothing but a comment\n\n", "the scenario is empty"),
    ("bell:\n", "bell is given no value"),
    ("duration: 30\nobstacle:\n  radius:\n", "obstacle.radius is given no value"),
    ("[" * 5000 + "]" * 5000, "nested more than 16 deep"),
    ("".join("  " * i + "a:\n" for i in range(5000)), "nested more than 16 deep"),
    ("bell: {center: [1, 2", "not valid YAML: expected ',' or ']'"),
])
def test_malformed_text_is_one_line_error(text, message):
    with pytest.raises(ScenarioError) as error:
        LoadLab5Scenario(data=text)
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_an_empty_mapping_is_the_default_scene():
    assert LoadLab5Scenario(data="{}") == Lab5Scenario()


def test_files_that_are_not_yaml_text(tmp_path):
    cases = {
        tmp_path: "is a directory",
        tmp_path / "binary.yaml": "is not UTF-8 text (byte 0x80 at offset 128)",
        tmp_path / "utf16.yaml": "is UTF-16 text; save it as UTF-8",
        tmp_path / "nul.yaml": "contains NUL bytes",
        tmp_path / "deep.yaml": "nested more than 16 deep",
    }
    (tmp_path / "binary.yaml").write_bytes(bytes(range(256)))
    (tmp_path / "utf16.yaml").write_text("duration: 10\n", encoding="utf-16")
    (tmp_path / "nul.yaml").write_bytes(b"duration: 10\0\n")
    (tmp_path / "deep.yaml").write_text("a: " + "[" * 5000 + "]" * 5000 + "\n")
    for path, message in cases.items():
        with pytest.raises(ScenarioError) as error:
            LoadLab5Scenario(path)
        assert message in str(error.value) and "\n" not in str(error.value), path
    # A UTF-8 byte-order mark is fine.
    (tmp_path / "bom.yaml").write_bytes("duration: 10\n".encode("utf-8-sig"))
    assert LoadLab5Scenario(tmp_path / "bom.yaml").duration == 10.0


def test_duration_is_bounded():
    from anno_drake.bell.scenario import MAX_DURATION

    assert LoadLab5Scenario(data=f"duration: {MAX_DURATION!r}").duration == MAX_DURATION
    with pytest.raises(ScenarioError, match=r"duration must be at most 3600 s, got 1e\+09"):
        LoadLab5Scenario(data="duration: 1e9")


def test_aliases_are_read_once_and_shown_short():
    # A value shared by an alias loads as written out in full.
    scenario = LoadLab5Scenario(data="tool_rpy_at_b: &down [1.57, 0.0, 0.1]\n"
                                     "tool_rpy_at_bell: *down\nfree_tool_yaw: false\n")
    assert scenario.tool_rpy_at_bell == scenario.tool_rpy_at_b == [1.57, 0.0, 0.1]
    # Nine levels of nine aliases (9^9 leaves if walked naively) and a self-reference: quick,
    # and the error quotes the value cut short.
    nested = "[&l0 [1, 2, 3, 4, 5, 6, 7, 8, 9], " + ", ".join(
        f"&l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]" for i in range(1, 10)) + "]"
    for text in (f"waypoint_b: {nested}", "waypoint_b: &x [0.26, *x, 0.08]",
                 "duration: '" + "x" * 100_000 + "'"):
        with pytest.raises(ScenarioError) as error:
            LoadLab5Scenario(data=text)
        assert len(str(error.value)) < 200 and "\n" not in str(error.value)
