"""Grading: the example submissions graded for real on a short rubric (Labs 1 and 2, run as a
sweep), Gradescope's results.json checked key by key, the scores against the rubric's points,
a submission whose role raises, and bad manifests and rubrics refused by field name."""

import csv
import json
import math
import textwrap
from pathlib import Path

import pytest
import yaml

from anno_drake import command
from anno_drake.common.yaml_config import ScenarioError
from anno_drake.grade.grader import GradeSubmissions
from anno_drake.grade.manifest import LoadSubmission
from anno_drake.grade.rubric import FigureRule, LoadRubric
from anno_drake.grade.scoring import FigureMissing, FigureValue, RulePoints

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples" / "grading"

# Labs 1 and 2 only, so that the test runs in about a minute on two cores: Lab 1 once (neither
# example replaces its IK, so the sweep runs the two submissions' Lab 1 as one case), Lab 2 for
# each. The hidden case reuses Lab 1's run with another figure.
RUBRIC = """\
name: test rubric
labs: [lab1, lab2]
hidden: hidden/more.yaml
cases:
  - name: "Lab 1"
    lab: lab1
    figures:
      - {figure: "fk.*.position_error", at_most: 1.0e-6, points: 2}
      - {figure: "ik.*.position_error", at_most: 1.0e-6, points: 3}
  - name: "Lab 2"
    lab: lab2
    visibility: hidden
    figures:
      - {figure: stop_error, at_most: 1.0e-6, points: 2}
      - {figure: max_path_deviation, full_at: 1.0e-5, zero_at: 1.0e-3, points: 1.5}
      - {figure: safety_stopped, at_most: 0, points: 1}
"""
HIDDEN = """\
cases:
  - name: "Lab 1, orientation"
    lab: lab1
    figures:
      - {figure: "ik.*.orientation_error", at_most: 1.0e-6, points: 4}
"""
RESULT_KEYS = {"score", "execution_time", "output", "tests"}
TEST_KEYS = {"name", "score", "max_score", "output", "visibility"}


def _WriteRubric(folder: Path, text: str = RUBRIC, hidden: str | None = HIDDEN) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "rubric.yaml").write_text(text)
    if hidden is not None:
        (folder / "hidden").mkdir(exist_ok=True)
        (folder / "hidden" / "more.yaml").write_text(hidden)
    return folder / "rubric.yaml"


def _RubricPoints() -> dict:
    """Each case's points, summed from the rubric's text (not from the loader)."""
    points = {}
    for text in (RUBRIC, HIDDEN):
        for case in yaml.safe_load(text)["cases"]:
            points[case["name"]] = sum(float(rule["points"]) for rule in case["figures"])
    return points


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("grading")
    rubric = LoadRubric(_WriteRubric(folder / "rubric"))
    out = folder / "out"
    grades = GradeSubmissions(EXAMPLES / "submissions", rubric, out, workers=2,
                              progress=False)
    return out, {grade.folder.name: grade for grade in grades}


def _CheckFormat(results: dict) -> None:
    assert set(results) == RESULT_KEYS
    assert isinstance(results["score"], float) and isinstance(results["output"], str)
    assert isinstance(results["execution_time"], int) and results["execution_time"] >= 0
    points = _RubricPoints()
    assert [test["name"] for test in results["tests"]] == list(points)
    for test in results["tests"]:
        assert set(test) == TEST_KEYS
        assert isinstance(test["name"], str) and isinstance(test["output"], str)
        assert isinstance(test["score"], float) and isinstance(test["max_score"], float)
        assert test["max_score"] == points[test["name"]]
        assert 0.0 <= test["score"] <= test["max_score"]
        assert test["visibility"] in ("visible", "hidden", "after_due_date", "after_published")
    assert results["score"] == pytest.approx(sum(test["score"] for test in results["tests"]),
                                             abs=1e-9)
    visibility = {test["name"]: test["visibility"] for test in results["tests"]}
    assert visibility == {"Lab 1": "visible", "Lab 2": "hidden",
                          "Lab 1, orientation": "after_published"}


def _Results(out: Path, name: str) -> dict:
    return json.loads((out / name / "results.json").read_text())


def test_the_builtins_score_full_marks(graded):
    out, grades = graded
    results = _Results(out, "builtins")
    _CheckFormat(results)
    assert results["score"] == sum(_RubricPoints().values()) == 13.5
    assert all(test["score"] == test["max_score"] for test in results["tests"])
    # The figures the points came from are the built-ins' own: Lab 2 stops ~2e-11 m off.
    lab2 = grades["builtins"].scores[1]
    assert lab2.status == "ok" and lab2.figures[0].value < 1e-9
    assert "stop_error: 2.35" in next(test["output"] for test in results["tests"]
                                      if test["name"] == "Lab 2")


def test_the_open_loop_controller_loses_exactly_the_stop_error_points(graded):
    out, grades = graded
    results = _Results(out, "open_loop")
    _CheckFormat(results)
    scores = {test["name"]: test["score"] for test in results["tests"]}
    assert scores == {"Lab 1": 5.0, "Lab 2": 2.5, "Lab 1, orientation": 4.0}
    assert results["score"] == 13.5 - 2.0
    # The seed's open loop stops about 4e-6 m off: past 1e-6, well within the path's 1e-5.
    stop, deviation, _ = grades["open_loop"].scores[1].figures
    assert 1e-6 < stop.value < 1e-5 and stop.points == 0.0
    assert deviation.value < 1e-5 and deviation.points == 1.5
    assert "the seed's method" in (out / "open_loop" / "report.md").read_text()


def test_the_class_table_has_both_submissions(graded):
    out, _ = graded
    with open(out / "class.csv", newline="") as table:
        rows = list(csv.DictReader(table))
    assert [row["submission"] for row in rows] == ["builtins", "open_loop"]
    assert [row["student"] for row in rows] == ["Built-ins", "Open loop (the seed's method)"]
    for row in rows:
        results = _Results(out, row["submission"])
        assert float(row["total"]) == results["score"]
        for test in results["tests"]:
            assert float(row[test["name"]]) == test["score"]
    report = (out / "builtins" / "report.md").read_text()
    assert "**13.5 of 13.5 points.**" in report
    assert all(name in report for name in _RubricPoints())


RAISER = '''\
from pydrake.systems.framework import LeafSystem


class Raiser(LeafSystem):
    def __init__(self):
        super().__init__()
        raise ValueError("my controller gave up")
'''


def test_a_role_that_raises_scores_zero_with_its_reason(tmp_path):
    rubric = LoadRubric(_WriteRubric(tmp_path / "rubric", textwrap.dedent("""\
        labs: [lab2]
        cases:
          - name: "Lab 2"
            lab: lab2
            figures:
              - {figure: stop_error, at_most: 1.0e-6, points: 2}
        """), hidden=None))
    submissions = tmp_path / "class"
    (submissions / "raises").mkdir(parents=True)
    (submissions / "raises" / "mine.py").write_text(RAISER)
    (submissions / "raises" / "manifest.yaml").write_text(
        "student: Raiser\nroles: {controller: mine.py:Raiser}\n")
    (submissions / "broken").mkdir()
    (submissions / "broken" / "manifest.yaml").write_text(
        "student: Broken\nroles: {controler: mine.py:Raiser}\n")
    out = tmp_path / "out"
    GradeSubmissions(submissions, rubric, out, workers=1, progress=False)
    raised = _Results(out, "raises")
    assert raised["score"] == 0.0
    (test,) = raised["tests"]
    assert test["score"] == 0.0 and test["max_score"] == 2.0
    assert "role_failed" in test["output"] and "my controller gave up" in test["output"]
    assert "mine.py:7" in test["output"]
    # A manifest that cannot be read: graded 0, the field named, the class goes on.
    broken = _Results(out, "broken")
    assert broken["score"] == 0.0
    assert "unknown field 'roles.controler'" in broken["tests"][0]["output"]
    assert "unknown field 'roles.controler'" in broken["output"]
    with open(out / "class.csv", newline="") as table:
        rows = {row["submission"]: row for row in csv.DictReader(table)}
    assert rows["broken"]["student"] == "broken" and rows["raises"]["total"] == "0"


@pytest.mark.parametrize("text, message", [
    ("roles: {}\n", "student must be a name on one line, got ''"),
    ("student: A\nroles: {controler: x.py:X}\n", "unknown field 'roles.controler'; known "
                                                 "fields: ik, controller, trajectory, "
                                                 "bell_ringer"),
    ("student: A\nroles: {ik: my_ik.py}\n", "roles.ik must be 'file.py:Name' or "
                                            "'module:Name', got 'my_ik.py'"),
    ("student: A\nroles: {controller: gone.py:Mine}\n", "roles.controller: gone.py is not a "
                                                        "file in the submission's folder"),
    ("student: A\nroles: {ik: 3}\n", "roles.ik must be a string, got 3"),
    ("student: [A, B]\n", "student must be a string"),
])
def test_bad_manifest_fields_are_refused_by_name(tmp_path, text, message):
    (tmp_path / "manifest.yaml").write_text(text)
    with pytest.raises(ScenarioError) as refused:
        LoadSubmission(tmp_path)
    assert message in str(refused.value)
    assert str(tmp_path / "manifest.yaml") in str(refused.value)
    assert "\n" not in str(refused.value)


def test_a_folder_without_a_manifest_is_refused(tmp_path):
    with pytest.raises(ScenarioError, match="manifest file .* does not exist"):
        LoadSubmission(tmp_path)


GOOD_CASE = """\
  - name: "A"
    lab: lab1
    figures:
      - {figure: "ik.*.position_error", at_most: 1.0e-6, points: 2}
"""


@pytest.mark.parametrize("text, message", [
    ("labs: [lab1]\ncases:\n  - {name: A, lab: lab1, figurs: []}\n",
     "unknown field 'cases[0].figurs'"),
    ("labs: [lab9]\ncases:\n" + GOOD_CASE, "labs: 'lab9' is not one of lab1, lab2"),
    ("labs: lab1\ncases:\n" + GOOD_CASE, "labs must be a list of lab names"),
    ("cases:\n" + GOOD_CASE, "labs must list the labs graded"),
    ("labs: [lab2]\ncases:\n" + GOOD_CASE, "cases[0].lab must be one of the rubric's labs "
                                           "(lab2), got 'lab1'"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace('lab: lab1', 'lab: lab1\n    visibility: '
                                                  'public'),
     "cases[0].visibility must be one of visible, hidden, after_due_date, after_published"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("at_most: 1.0e-6", "at_most: 1.0e-6, "
                                                  "at_least: 0"),
     "cases[0].figures[0] (ik.*.position_error) must have one rule"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("at_most: 1.0e-6, ", ""),
     "must have one rule: at_least, at_most, or full_at with zero_at; got none"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("points: 2", "points: 0"),
     "cases[0].figures[0].points must be a positive number, got 0"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("1.0e-6", "abc"),
     "cases[0].figures[0].at_most must be a finite number, got 'abc'"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("lab: lab1", "lab: lab1\n    seed: -1"),
     "cases[0].seed must be a whole number >= 0, got -1"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("lab: lab1", "lab: lab1\n    scenario: "
                                                  "nowhere.yaml"),
     "cases[0].scenario: nowhere.yaml does not exist"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE + GOOD_CASE, "two cases are named 'A'"),
    ("labs: [lab1]\nhidden: secret.yaml\ncases:\n" + GOOD_CASE,
     "hidden: secret.yaml does not exist"),
    ("labs: [lab1]\ncases: []\n", "cases: the rubric has no case to grade"),
    ("labs: [lab1]\ncases:\n" + GOOD_CASE.replace("at_most: 1.0e-6", "full_at: 1, zero_at: 1"),
     "cases[0].figures[0]: full_at and zero_at must differ, both are 1"),
])
def test_bad_rubric_fields_are_refused_by_name(tmp_path, text, message):
    path = tmp_path / "rubric.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as refused:
        LoadRubric(path)
    assert message in str(refused.value)
    assert str(path) in str(refused.value) and "\n" not in str(refused.value)


def test_a_hidden_file_names_its_own_bad_field(tmp_path):
    path = _WriteRubric(tmp_path, hidden=HIDDEN.replace("lab: lab1", "lab: lab3"))
    with pytest.raises(ScenarioError) as refused:
        LoadRubric(path)
    assert str(refused.value) == (f"{tmp_path / 'hidden' / 'more.yaml'}: cases[0].lab must "
                                  "be one of the rubric's labs (lab1, lab2), got 'lab3'")


def test_figures_are_read_by_their_paths():
    result = {"stop_error": 2e-11, "safety_stopped": False, "on_schedule": None,
              "ik": [{"position_error": 1e-12}, {"position_error": 7e-12}],
              "nested": {"value": [3, 4]}}
    assert FigureValue(result, "stop_error") == 2e-11
    assert FigureValue(result, "safety_stopped") == 0.0
    assert FigureValue(result, "ik.*.position_error") == 7e-12
    assert FigureValue(result, "ik.*.position_error", "min") == 1e-12
    assert FigureValue(result, "ik.1.position_error") == 7e-12
    assert FigureValue(result, "nested.value.0") == 3
    for figure, message in (("stop_eror", "the lab's JSON has no key 'stop_eror' (its keys: "),
                            ("on_schedule", "on_schedule is null, not a number"),
                            ("ik.2.position_error", "ik is a list of 2; '2' is not one of"),
                            ("stop_error.x", "stop_error is 2e-11, which has no 'x'")):
        with pytest.raises(FigureMissing) as missing:
            FigureValue(result, figure)
        assert message in str(missing.value)


def test_rule_points_against_hand_worked_values():
    at_least = FigureRule(figure="strikes", points=5, at_least=10)
    assert (RulePoints(at_least, 10), RulePoints(at_least, 9.999)) == (5, 0)
    at_most = FigureRule(figure="stop_error", points=2, at_most=1e-6)
    assert (RulePoints(at_most, 1e-6), RulePoints(at_most, 4e-6)) == (2, 0)
    assert RulePoints(at_most, math.nan) == 0
    # More is better: none at 8 strikes, all at 12; 11 strikes is 3/4 of 4 points.
    more = FigureRule(figure="strikes", points=4, full_at=12, zero_at=8)
    assert [RulePoints(more, value) for value in (7, 8, 11, 12, 20)] == [0, 0, 3, 4, 4]
    # Less is better: all at 1e-5 m, none at 1e-3; 5.05e-4 is half way.
    less = FigureRule(figure="deviation", points=2, full_at=1e-5, zero_at=1e-3)
    assert RulePoints(less, 5.05e-4) == pytest.approx(1.0, abs=1e-12)
    assert (RulePoints(less, 1e-6), RulePoints(less, 1.0)) == (2, 0)


def test_the_example_rubric_and_submissions_load():
    rubric = LoadRubric(EXAMPLES / "rubric.yaml")
    assert rubric.labs == ["lab1", "lab2", "lab3", "lab5"]
    assert [case.visibility for case in rubric.cases][-1] == "after_published"
    open_loop = LoadSubmission(EXAMPLES / "submissions" / "open_loop")
    assert open_loop.use == {
        "controller": f"{ROOT / 'examples' / 'seed_open_loop_controller.py'}:SeedController"}
    assert LoadSubmission(EXAMPLES / "submissions" / "builtins").use == {}
    # The Lab 2 threshold lies between the built-in's stop error and the open loop's.
    (stop,) = [rule for case in rubric.cases for rule in case.figures
               if rule.figure == "stop_error"]
    assert 2.35e-11 < stop.at_most < 4.0e-6


def test_the_command_refuses_a_bad_rubric_in_one_line(tmp_path, capsys):
    path = tmp_path / "rubric.yaml"
    path.write_text("labs: [lab1]\ncases: []\n")
    status = command.main(["grade", str(EXAMPLES / "submissions"), "--rubric", str(path),
                           "--out", str(tmp_path / "out")])
    assert status == 2
    error = capsys.readouterr().err
    assert error == f"error: {path}: cases: the rubric has no case to grade\n"
    assert command.main(["grade", "--help"]) == 0
    assert "Gradescope" in capsys.readouterr().out
