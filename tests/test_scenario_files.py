"""Every scenario file the project ships, smoke-run through its lab's script; one file that sets
every field of the Lab 5 scenario to a value other than its default, run for a second; and the
way a run's scenario is composed (file, then --scenario-text in order, then the shorthands)."""

import json
from pathlib import Path

import pytest
import yaml
from lab_scripts import LoadScript

from anno_drake.arm.scenario import LabScenario, LoadLabScenario, ScenarioYaml
from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import SCENARIOS_DIR, LoadLab5Scenario, ScenarioError
from anno_drake.cli import EXIT_BAD_INPUT

EVERY_FIELD = Path(__file__).resolve().parent / "data" / "lab5_every_field.yaml"
SHIPPED = sorted(SCENARIOS_DIR.glob("*.yaml"))


def _Leaves(value, path=""):
    """{dotted path: value} for every scalar or list of a parsed YAML mapping."""
    if isinstance(value, dict):
        leaves = {}
        for key, item in value.items():
            leaves.update(_Leaves(item, f"{path}.{key}" if path else key))
        return leaves
    return {path: value}


def test_scenarios_are_shipped_for_both_kinds_of_lab():
    names = [path.name for path in SHIPPED]
    assert any(name.startswith("lab5_") for name in names)
    assert any(name.startswith("labs_") for name in names)
    # Each is named for the labs that take it.
    assert all(name.startswith(("lab5_", "labs_")) for name in names), names


@pytest.mark.parametrize("path", [path for path in SHIPPED if path.name.startswith("lab5_")],
                         ids=lambda path: path.stem)
def test_shipped_lab5_scenario_runs(path, tmp_path, capsys):
    scenario = LoadLab5Scenario(path)
    # A smoke run, shortened to 2 s of the approach from A: the scene loads, the planner finds
    # its motion, and the arm follows it on schedule without touching anything.
    out = tmp_path / "lab5.json"
    assert LoadScript("lab5_bell").main(
        ["--scenario", str(path), "--duration", "2", "--quiet", "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    assert results["duration"] == 2.0
    assert results["time_step"] == scenario.plant_config.time_step
    assert results["on_schedule"] is True
    assert results["collisions"] == 0
    assert results["least_clearance"] >= scenario.clearance_margin
    # Two seconds is inside every shipped scene's approach: no strike yet, and none allowed.
    assert results["strikes"] == results["strike_bound"] == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("path", [path for path in SHIPPED if path.name.startswith("labs_")],
                         ids=lambda path: path.stem)
def test_shipped_lab_scenario_runs(path, tmp_path):
    scenario = LoadLabScenario(path)
    # Lab 1, the shortest of Labs 1 to 4: FK and IK hold to the README's figures at the file's
    # plant step.
    out = tmp_path / "lab1.json"
    assert LoadScript("lab1_kinematics").main(
        ["--scenario", str(path), "--quiet", "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    assert scenario.plant_config.time_step != LabScenario().plant_config.time_step
    assert max(entry["position_error"] for entry in results["fk"]) < 1e-13
    assert max(entry["position_error"] for entry in results["ik"]) < 6.7e-10


def test_every_field_file_sets_every_field_to_a_non_default_value():
    given = _Leaves(yaml.safe_load(EVERY_FIELD.read_text()))
    defaults = _Leaves(yaml.safe_load(ScenarioYaml(Lab5Scenario())))
    assert set(given) == set(defaults)
    # start_time must stay 0 (the labs are timed from t = 0); every other field differs.
    same = [key for key in defaults if given[key] == defaults[key]]
    assert same == ["simulator_config.start_time"]


def test_every_field_file_runs_for_a_second(tmp_path):
    scenario = LoadLab5Scenario(EVERY_FIELD)
    loaded = _Leaves(yaml.safe_load(ScenarioYaml(scenario)))
    given = _Leaves(yaml.safe_load(EVERY_FIELD.read_text()))
    assert loaded == given
    out = tmp_path / "every.json"
    assert LoadScript("lab5_bell").main(
        ["--scenario", str(EVERY_FIELD), "--quiet", "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    assert results["duration"] == 1.0 and results["time_step"] == 0.001
    assert results["collisions"] == 0


def test_overrides_are_laid_on_the_file_in_order_then_the_shorthands(capsys):
    script = LoadScript("lab5_bell")
    argv = ["--scenario", str(SCENARIOS_DIR / "lab5_short.yaml"),
            "--scenario-text", "{duration: 30, bell: {radius: 0.02}}",
            "--scenario-text", "{duration: 40, plant_config: {time_step: 0.001}}",
            "--time-step", "0.0025", "--print-scenario"]
    assert script.main(argv) == 0
    printed = yaml.safe_load(capsys.readouterr().out)
    assert printed["duration"] == 40.0
    assert printed["bell"] == {"center": [0.28, -0.24, 0.08], "radius": 0.02}
    assert printed["plant_config"]["time_step"] == 0.0025
    # What is printed reads back as the same scenario.
    assert LoadLab5Scenario(data=yaml.safe_dump(printed)) == LoadLab5Scenario(
        SCENARIOS_DIR / "lab5_short.yaml",
        overrides=["{duration: 40, bell: {radius: 0.02}}",
                   "{plant_config: {time_step: 0.0025}}"])


@pytest.mark.parametrize("text, words", [
    ("{plant_config: {time_step: 0}}", ["plant_config.time_step", "[0.0001, 1]", "0.0"]),
    ("{plant_config: {time_stp: 0.1}}", ["unknown field 'plant_config.time_stp'", "time_step"]),
    ("{plant_config: {time_step: 0.5}}", ["plant_config.time_step 0.5 s", "servos"]),
    ("{plant_config: {use_sampled_output_ports: 1}}",
     ["plant_config.use_sampled_output_ports must be true or false"]),
    ("{plant_config: {contact_model: 3}}", ["plant_config.contact_model must be a string"]),
    ("{simulator_config: {integration_scheme: foo}}",
     ["simulator_config.integration_scheme 'foo'", "Unknown integration scheme"]),
    ("{simulator_config: {start_time: 1}}", ["simulator_config.start_time must be 0"]),
    ("{simulator_config: {target_realtime_rate: -1}}",
     ["simulator_config.target_realtime_rate", "got -1"]),
    ("{monitor_period: 0.0005}", ["monitor_period must be in [0.002", "got 0.0005"]),
    ("[1, 2]", ["--scenario-text", "must be a YAML mapping"]),
    ("{duration: [1}", ["--scenario-text", "not valid YAML"]),
])
def test_bad_overrides_are_named(text, words, capsys):
    assert LoadScript("lab5_bell").main(["--scenario-text", text, "--quiet"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: "), err
    for word in words:
        assert word in err, (word, err)


def test_labs_1_to_4_take_the_same_options(capsys):
    for name in ("lab1_kinematics", "lab2_velocity", "lab3_trajectory", "lab4_fixed_point"):
        assert LoadScript(name).main(["--time-step", "0.0005", "--print-scenario"]) == 0
        printed = yaml.safe_load(capsys.readouterr().out)
        assert printed["plant_config"]["time_step"] == 0.0005, name
        # Lab 4's scenario also holds its fixed point.
        own = {"fixed_point"} if name == "lab4_fixed_point" else set()
        assert set(printed) == {"realism", "plant_config", "simulator_config"} | own, name
    with pytest.raises(ScenarioError, match="unknown field 'duration'"):
        LoadLabScenario(data="duration: 3")
