"""The sweep's pieces that run no lab: the sweep file, case ids, the table and the status line.

Nothing here starts a child process or a cluster; tests/test_sweep.py runs sweeps for real.
"""

import dataclasses
import io
import sys

import pytest
from lab_scripts import LoadScript

from anno_drake.common.yaml_config import ScenarioError
from anno_drake.sweep import case as case_module
from anno_drake.sweep.case import CaseResult, SweepCase
from anno_drake.sweep.config import LoadSweepFile, SweepCases
from anno_drake.sweep.progress import SweepProgress
from anno_drake.sweep.summary import CsvText, Lab5Line, Row, TextTable

ROOT = case_module.REPOSITORY_ROOT


def _Write(folder, text, name="sweep.yaml"):
    path = folder / name
    path.write_text(text)
    return path


def test_the_cases_are_the_cross_product_of_the_axes(tmp_path):
    (tmp_path / "near.yaml").write_text("duration: 20\n")
    (tmp_path / "ringer.py").write_text("")
    path = _Write(tmp_path, """
lab: lab5
scenarios: [near.yaml, models/scenarios/lab5_short.yaml]
realism: [ideal, course, models/realism/noisy.yaml]
seeds: [0, 7]
use: [{}, {bell_ringer: ringer.py:Mine}]
overrides: ["{duration: 10}", {monitor_period: 0.01}]
scenario_text: ["{strike_tolerance: 0.004}"]
time_limit_s: 30
memory_limit_mb: 1500
""")
    sweep = LoadSweepFile(path)
    assert (sweep.time_limit_s, sweep.memory_limit_mb) == (30.0, 1500)
    cases = SweepCases(sweep, tmp_path / "out")
    assert len(cases) == 2 * 3 * 2 * 2 * 2
    # A relative path from the sweep file's folder first, then from the repository's root.
    assert {case.scenario for case in cases} == {
        str(tmp_path / "near.yaml"), str(ROOT / "models/scenarios/lab5_short.yaml")}
    assert {case.realism for case in cases} == {
        "ideal", "course", str(ROOT / "models/realism/noisy.yaml")}
    assert {case.seed for case in cases} == {0, 7}
    assert {tuple(case.use.items()) for case in cases} == {
        (), (("bell_ringer", f"{tmp_path / 'ringer.py'}:Mine"),)}
    # scenario_text on every case, then the case's override (a mapping written as YAML text).
    assert {tuple(case.scenario_text) for case in cases} == {
        ("{strike_tolerance: 0.004}", "{duration: 10}"),
        ("{strike_tolerance: 0.004}", "{monitor_period: 0.01}")}
    assert len({case.case_id() for case in cases}) == len(cases)
    assert cases[0].label == "near ideal seed=0 built-in {duration: 10}"
    assert len({case.label for case in cases}) == len(cases)


def test_an_axis_left_out_is_the_labs_default(tmp_path):
    cases = SweepCases(LoadSweepFile(_Write(tmp_path, "lab: lab1\n")), tmp_path / "out")
    assert cases == [SweepCase("lab1", label="lab1")]
    assert cases[0].Arguments() == []


@pytest.mark.parametrize("text, words", [
    ("lab: lab7", "lab must be one of lab1, lab2, lab3, lab4, lab5, got 'lab7'"),
    ("seeds: [0]", "lab is missing"),
    ("{lab: lab5, sceanrios: [a.yaml]}", "unknown field 'sceanrios'; known fields: lab,"),
    ("{lab: lab5, seeds: [1, 2.5]}", "seeds[1] must be a whole number, at least 0, got 2.5"),
    ("{lab: lab5, seeds: [-1]}", "seeds[0] must be a whole number, at least 0, got -1"),
    ("{lab: lab5, seeds: 3}", "seeds must be a list of numbers, got 3"),
    ("{lab: lab5, realism: ideal}", "realism must be a list, got 'ideal'"),
    ("{lab: lab5, realism: []}", "realism is an empty list"),
    ("{lab: lab5, scenarios: [7]}", "scenarios[0] must be a non-empty string, got 7"),
    ("{lab: lab5, scenarios: [no_such.yaml]}", "scenarios[0]: no file no_such.yaml"),
    ("{lab: lab5, realism: [no_such.yaml]}", "realism[0]: no file no_such.yaml"),
    ("{lab: lab5, use: [{bell_ringr: a:B}]}",
     "unknown field 'use[0].bell_ringr'; known fields: ik, controller, trajectory, bell_ringer"),
    ("{lab: lab5, use: [{bell_ringer: nocolon}]}",
     "use[0].bell_ringer must be 'file.py:Name' or 'module:Name', got 'nocolon'"),
    ("{lab: lab5, use: [{bell_ringer: gone.py:B}]}", "use[0].bell_ringer: no file gone.py"),
    ("{lab: lab2, use: [{bell_ringer: a:B}]}", "use[0].bell_ringer: lab2 has no role bell_ringer"),
    ("{lab: lab5, random_scenes: {count: -2}}", "random_scenes.count must be a whole number"),
    ("{lab: lab5, random_scenes: {cont: 2}}", "unknown field 'random_scenes.cont'"),
    ("{lab: lab1, random_scenes: {count: 2}}", "random_scenes draws Lab 5 scenes"),
    ("{lab: lab5, time_limit_s: 0}", "time_limit_s must be a positive number of seconds, got 0"),
    ("{lab: lab5, time_limit_s: .inf}", "time_limit_s must be a positive number of seconds"),
    ("{lab: lab5, time_limit_s: soon}", "time_limit_s must be a number, got 'soon'"),
    ("{lab: lab5, memory_limit_mb: 100}", "memory_limit_mb must be a whole number, at least 500"),
    ("{lab: lab5, overrides: ['']}", "overrides[0] must be a non-empty string"),
    ("{lab: lab5, lab: lab4}", "field 'lab' is given twice"),
    ("[lab5]", "the sweep file must be a mapping of fields"),
    ("", "is empty"),
])
def test_a_bad_field_is_refused_in_one_line_naming_it(tmp_path, text, words):
    with pytest.raises(ScenarioError) as error:
        SweepCases(LoadSweepFile(_Write(tmp_path, text + "\n")), tmp_path / "out")
    message = str(error.value)
    assert words in message
    assert "\n" not in message


def test_random_scenes_say_when_their_generator_is_missing(tmp_path, monkeypatch):
    # (None in sys.modules makes the import fail as it would without the module.)
    monkeypatch.setitem(sys.modules, "anno_drake.bell.random_scenes", None)
    sweep = LoadSweepFile(_Write(tmp_path, "{lab: lab5, random_scenes: {count: 2}}\n"))
    with pytest.raises(ScenarioError, match="random scenes are not available yet"):
        SweepCases(sweep, tmp_path / "out")


def test_the_script_refuses_a_bad_sweep_file_in_one_line(tmp_path, capsys):
    path = _Write(tmp_path, "{lab: lab5, seeds: [x]}\n")
    assert LoadScript("sweep").main([str(path), "--out", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.strip().splitlines() == [
        f"error: {path}: seeds[0] must be a whole number, at least 0, got 'x'"]
    assert not (tmp_path / "out").exists()


def test_the_case_id_covers_what_decides_the_run_and_not_the_label(tmp_path):
    scenario = tmp_path / "scene.yaml"
    scenario.write_text("duration: 20\n")
    ringer = tmp_path / "ringer.py"
    ringer.write_text("# one\n")
    case = SweepCase("lab5", scenario=str(scenario), use={"bell_ringer": f"{ringer}:A"},
                     label="first")
    same = dataclasses.replace(case, label="another label")
    assert case.case_id() == same.case_id()
    assert len(case.case_id()) == case_module.ID_LENGTH
    others = [
        dataclasses.replace(case, lab="lab1"),
        dataclasses.replace(case, seed=1),
        dataclasses.replace(case, realism="course"),
        dataclasses.replace(case, scenario_text=["{duration: 10}"]),
        dataclasses.replace(case, use={"bell_ringer": f"{ringer}:B"}),
    ]
    assert len({case.case_id()} | {other.case_id() for other in others}) == 1 + len(others)
    # Two texts in the other order are another run.
    texts = ["{duration: 10}", "{duration: 20}"]
    assert (dataclasses.replace(case, scenario_text=texts).case_id()
            != dataclasses.replace(case, scenario_text=texts[::-1]).case_id())
    # An edited file is another run, and the same contents again the same one.
    before = case.case_id()
    scenario.write_text("duration: 30\n")
    assert case.case_id() != before
    scenario.write_text("duration: 20\n")
    assert case.case_id() == before
    ringer.write_text("# two\n")
    assert case.case_id() != before


@pytest.mark.parametrize("values, words", [
    ({"lab": "lab6"}, "lab must be one of"),
    ({"lab": "lab1", "seed": 1.5}, "seed must be a whole number, got 1.5"),
    ({"lab": "lab1", "scenario_text": "{duration: 1}"}, "scenario_text must be a list"),
    ({"lab": "lab1", "use": {"ik": "nothing"}}, "use['ik'] must be 'file.py:Name'"),
])
def test_a_bad_case_is_refused_naming_the_value(values, words):
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("(", r"\(")):
        SweepCase(**values)


def test_a_record_reads_back_as_it_was_written():
    record = CaseResult(case=SweepCase("lab5", seed=3, use={"bell_ringer": "a.py:B"}, label="x"),
                        case_id="0123456789abcdef", status="collided", exit_code=5,
                        reason="the arm collided", wall_s=12.5, result={"strikes": 4})
    assert CaseResult.FromJson(record.to_json()) == record


def _Lab5Record(label, strikes, bound, clearance, status="ok"):
    result = {"strikes": strikes, "strike_bound": bound, "min_clearance": clearance,
              "collisions": 0}
    return CaseResult(case=SweepCase("lab5", label=label), case_id=label * 4, status=status,
                      exit_code=0, reason="", wall_s=40.0, result=result)


def test_the_table_reads_each_labs_figures_from_its_json():
    lab1 = CaseResult(
        case=SweepCase("lab1", label="one"), case_id="b" * 16, status="ok", exit_code=0,
        reason="", wall_s=20.0,
        result={"fk": [{"position_error": 1e-15}, {"position_error": 3e-15}],
                "ik": [{"position_error": 2e-12, "orientation_error": 1e-10},
                       {"position_error": 7e-12, "orientation_error": 4e-11}]})
    failed = CaseResult(case=SweepCase("lab5", label="hung"), case_id="c" * 16,
                        status="timeout", exit_code=-9, reason="still running", wall_s=60.0)
    records = [_Lab5Record("a", 13, 13, 0.015), _Lab5Record("b", 9, 12, 0.012), lab1, failed]
    row = Row(records[1])
    assert row["strikes_per_bound"] == 9 / 12
    assert (row["strikes"], row["strike_bound"], row["min_clearance_m"]) == (9, 12, 0.012)
    assert Row(lab1)["fk_position_error_m"] == 3e-15
    assert Row(lab1)["ik_position_error_m"] == 7e-12
    assert Row(lab1)["ik_orientation_error_rad"] == 1e-10
    assert Row(failed)["strikes"] is None
    lines = CsvText(records).splitlines()
    assert lines[0].split(",")[:5] == ["label", "case_id", "status", "reason", "wall_s"]
    assert len(lines) == 1 + len(records)
    assert lines[2].startswith("b,bbbb,ok,,40.0,")
    assert lines[2].split(",")[-5:] == ["9", "12", repr(9 / 12), "0.012", "0"]
    assert Lab5Line(records) == ("Lab 5: strikes / bound 0.750 to 1.000 (median 0.875), 1 of 2 "
                                 "at the bound; least clearance 0.0120 m")
    text = TextTable(records)
    assert "4 cases: 3 ok, 1 timeout" in text


def test_the_status_line_counts_and_estimates_the_time_left():
    line = SweepProgress(10, enabled=False)
    line.Update(done=3, failed=1, running=2)
    # 3 done in 60 s: 3 a minute, the 7 left in 140 s.
    assert line.Line(60.0) == ("sweep: 3/10 done, 1 failed, 2 running, 3.0 cases/min, "
                               "about 2 min left")
    line.Update(done=0, failed=0, running=2)
    assert line.Line(5.0) == "sweep: 0/10 done, 0 failed, 2 running, 5 s so far"
    assert line.Line(0.0) == "sweep: 0/10 done, 0 failed, 2 running, 0 s so far"


def test_the_status_line_is_redrawn_in_place_and_ended_once():
    stream = io.StringIO()
    line = SweepProgress(4, stream=stream, enabled=True)
    line.Update(done=1, failed=0, running=2, force=True)
    line.Update(done=2, failed=1, running=1, force=True)
    line.Close()
    text = stream.getvalue()
    assert text.count("\r") == 2 and text.endswith("\n") and text.count("\n") == 1
    assert text.split("\r")[2].startswith("sweep: 2/4 done, 1 failed, 1 running, ")
    # Not a terminal, and not asked for: nothing is drawn.
    quiet = io.StringIO()
    SweepProgress(4, stream=quiet).Update(done=1, failed=0, running=1, force=True)
    assert quiet.getvalue() == ""


def test_the_sweep_bench_reports_the_issues_figures():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_sweep
        import run_benchmarks
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    cases = bench_sweep.BenchCases(16)
    assert len({case.case_id() for case in cases}) == 16
    assert all(case.lab == "lab5" and case.scenario_text == [] for case in cases)
    assert bench_sweep.BenchCases(2, duration=20)[0].scenario_text == ["{duration: 20}"]
    # 16 cases of 14 s each: one worker in 230 s spends 230 / 16 - 14 = 0.375 s a case on
    # its own; two in 120 s, 2 * 120 / 16 - 14 = 1 s.
    figures = bench_sweep.Figures(16, 230.0, 120.0, [14.0] * 16)
    assert figures == {"cases": 16, "wall_s_1_worker": 230.0, "wall_s_2_workers": 120.0,
                       "speedup": 230.0 / 120.0, "overhead_per_case_s": 1.0}
    assert bench_sweep.Overhead(1, 230.0, [14.0] * 16) == 230.0 / 16 - 14.0
    measured = {**figures, "child_wall_s_1_worker": 14.0, "child_wall_s_2_workers": 14.0,
                "overhead_per_case_s_1_worker": 0.375}
    json_figures = run_benchmarks.Figures({"fk_us": 1.0, "jacobian_us": 2.0},
                                          {"ik_batch_poses_per_s": 1.0, "ik_nearest_us": 1.0,
                                           "drake_ik_ms": 1.0, "drake_ik_success": 1.0},
                                          {}, sweep=measured)
    assert json_figures["sweep"] == figures
    assert len(bench_sweep.Rows(measured)) == 6
