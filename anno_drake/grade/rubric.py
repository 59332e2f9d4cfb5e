"""A rubric: which labs are graded, on which cases, and the points each figure earns.

    name: Anno labs
    labs: [lab1, lab2]
    hidden: hidden_cases.yaml        # optional: more cases, in a file the instructor keeps
    cases:
      - name: "Lab 2: the straight line"
        lab: lab2
        scenario: my_scene.yaml       # optional, relative to this file
        scenario_text: "{...}"        # optional, YAML laid on the scenario
        realism: course               # optional, a profile or a YAML file
        seed: 3                       # optional, the realism profile's seed
        visibility: visible           # visible | hidden | after_due_date | after_published
        figures:
          - {figure: stop_error, at_most: 1.0e-6, points: 2}
          - {figure: strikes, at_least: 10, points: 5}
          - {figure: max_path_deviation, full_at: 1.0e-6, zero_at: 1.0e-4, points: 3}

A figure is a key of the lab's JSON (`--help` lists them; a dotted path for a nested one, a
number for a list's item: `strike_errors.0`; a `*` for every item of a list: `ik.*.position_error`,
whose largest is then the figure, or its smallest with `combine: min`). Its rule is one of:

- `at_least: X`: all its points when the figure is >= X, none otherwise;
- `at_most: X`: all its points when the figure is <= X, none otherwise;
- `full_at: F, zero_at: Z`: partial credit, linear in the figure from none at Z to all at F
  (clipped to that range), in either direction (F > Z: more is better).

The hidden file has the same `cases:` (and nothing else); its cases' visibility defaults to
"after_published", the rubric's own to "visible". Gradescope shows a test by its visibility.
"""

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from anno_drake.common.yaml_config import (
    LoadTypedYaml,
    ParseYamlText,
    ReadYamlFile,
    ScenarioError,
    Shown,
)

LABS = ("lab1", "lab2", "lab3", "lab4", "lab5")
# Gradescope's test visibilities.
VISIBILITIES = ("visible", "hidden", "after_due_date", "after_published")
HIDDEN_DEFAULT_VISIBILITY = "after_published"
_RULE_BOUNDS = ("at_least", "at_most", "full_at", "zero_at")


@dataclass
class FigureRule:
    """The points one figure of a case earns.

    Attributes:
        figure: the key of the lab's JSON (dotted for nested keys).
        points: the most it earns (> 0).
        at_least, at_most: all the points when the figure is at least / at most this.
        full_at, zero_at: partial credit, linear between these two values.
        combine: with a `*` in the figure, which of the items counts: "max" or "min".
    """

    figure: str = ""
    points: float = 0.0
    combine: str = "max"
    at_least: float | None = None
    at_most: float | None = None
    full_at: float | None = None
    zero_at: float | None = None

    def Describe(self) -> str:
        """The rule in a few words ("<= 1e-06", "linear from 0 at 8 to all at 12")."""
        if self.at_least is not None:
            return f">= {self.at_least:g}"
        if self.at_most is not None:
            return f"<= {self.at_most:g}"
        return f"linear, none at {self.zero_at:g}, all at {self.full_at:g}"


@dataclass
class RubricCase:
    """One graded lab run: a Gradescope test, scored by its figures.

    Attributes:
        name: the test's name (unique in the rubric).
        lab: "lab1" ... "lab5".
        scenario: a scenario file, relative to the rubric's file ("" the lab's own).
        scenario_text: YAML laid on the scenario ("" none).
        realism: a realism profile's name or file ("" the ideal arm).
        seed: the realism profile's seed (left out: the profile's own).
        visibility: when the student sees it (VISIBILITIES).
        figures: the figures scored.
    """

    name: str = ""
    lab: str = ""
    scenario: str = ""
    scenario_text: str = ""
    realism: str = ""
    seed: int | None = None
    visibility: str = "visible"
    figures: list[FigureRule] = field(default_factory=list)

    @property
    def max_score(self) -> float:
        """The points the case is worth."""
        return float(sum(rule.points for rule in self.figures))


@dataclass
class Rubric:
    """What a rubric file holds; `LoadRubric` adds the hidden file's cases to `cases`.

    Attributes:
        name: a title for the reports.
        labs: the labs graded; every case is of one of them.
        hidden: a file of more cases (relative to the rubric's file), "" for none.
        cases: the cases, in the order they are reported.
    """

    name: str = ""
    labs: list[str] = field(default_factory=list)
    hidden: str = ""
    cases: list[RubricCase] = field(default_factory=list)

    @property
    def max_score(self) -> float:
        """The points the whole rubric is worth."""
        return float(sum(case.max_score for case in self.cases))


@dataclass
class HiddenCases:
    """What the hidden file holds: cases only."""

    cases: list[RubricCase] = field(default_factory=list)


def _IsNumber(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _CheckRawCases(raw, what: str) -> None:
    """Names a bound or a seed of the wrong kind before Drake's reader sees it (its own error
    would not name the field)."""
    if not isinstance(raw, dict) or not isinstance(raw.get("cases", []), list):
        return  # (LoadTypedYaml names these)
    for index, case in enumerate(raw.get("cases", [])):
        if not isinstance(case, dict):
            continue
        seed = case.get("seed")
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)
                                 or seed < 0):
            raise ScenarioError(f"cases[{index}].seed must be a whole number >= 0, got "
                                f"{Shown(seed)}")
        figures = case.get("figures", [])
        for number, rule in enumerate(figures if isinstance(figures, list) else []):
            if not isinstance(rule, dict):
                continue
            for key in _RULE_BOUNDS:
                value = rule.get(key)
                if key in rule and not (_IsNumber(value) and math.isfinite(value)):
                    raise ScenarioError(f"cases[{index}].figures[{number}].{key} must be a "
                                        f"finite number, got {Shown(value)}")


def _CheckRule(rule: FigureRule, name: str) -> None:
    if not rule.figure or any(not part for part in rule.figure.split(".")):
        raise ScenarioError(f"{name}.figure must name a key of the lab's JSON, got "
                            f"{Shown(rule.figure)}")
    if not (math.isfinite(rule.points) and rule.points > 0):
        raise ScenarioError(f"{name}.points must be a positive number, got {rule.points:g}")
    if rule.combine not in ("max", "min"):
        raise ScenarioError(f"{name}.combine must be max or min, got {Shown(rule.combine)}")
    given = [key for key in _RULE_BOUNDS if getattr(rule, key) is not None]
    if given not in (["at_least"], ["at_most"], ["full_at", "zero_at"]):
        raise ScenarioError(
            f"{name} ({rule.figure}) must have one rule: at_least, at_most, or full_at with "
            f"zero_at; got {', '.join(given) if given else 'none'}"
        )
    if given == ["full_at", "zero_at"] and rule.full_at == rule.zero_at:
        raise ScenarioError(f"{name}: full_at and zero_at must differ, both are "
                            f"{rule.full_at:g}")


def _CheckCase(case: RubricCase, name: str, labs: list[str], folder: Path) -> None:
    if not case.name.strip() or "\n" in case.name:
        raise ScenarioError(f"{name}.name must be a name on one line, got {Shown(case.name)}")
    if case.lab not in labs:
        raise ScenarioError(f"{name}.lab must be one of the rubric's labs "
                            f"({', '.join(labs)}), got {Shown(case.lab)}")
    if case.visibility not in VISIBILITIES:
        raise ScenarioError(f"{name}.visibility must be one of {', '.join(VISIBILITIES)}, got "
                            f"{Shown(case.visibility)}")
    if not case.figures:
        raise ScenarioError(f"{name}.figures: a case scores at least one figure")
    for number, rule in enumerate(case.figures):
        _CheckRule(rule, f"{name}.figures[{number}]")
    if case.scenario:
        path = (folder / case.scenario).resolve()
        if not path.is_file():
            raise ScenarioError(f"{name}.scenario: {case.scenario} does not exist ({path})")
        case.scenario = str(path)
    if case.scenario_text:
        text = ParseYamlText(case.scenario_text, f"{name}.scenario_text")
        if not isinstance(text, dict):
            raise ScenarioError(f"{name}.scenario_text must be a YAML mapping such as "
                                f"'{{duration: 10}}', got {Shown(case.scenario_text)}")
    if case.realism and case.realism.endswith((".yaml", ".yml")):
        path = (folder / case.realism).resolve()
        if not path.is_file():
            raise ScenarioError(f"{name}.realism: {case.realism} does not exist ({path})")
        case.realism = str(path)


def _Load(schema, path: Path, what: str):
    """A typed file and its raw values, with bounds and seeds checked by name first.

    `labs`, a list of names, is taken out before the typed read (which reads a list of plain
    values as numbers) and checked here.
    """
    text = ReadYamlFile(path, what)
    raw = ParseYamlText(text, f"the {what}")
    _CheckRawCases(raw, what)
    labs = None
    if isinstance(raw, dict) and "labs" in raw and schema is Rubric:
        raw = dict(raw)
        labs = raw.pop("labs")
        if not isinstance(labs, list) or not all(isinstance(lab, str) for lab in labs):
            raise ScenarioError(f"labs must be a list of lab names such as [lab1, lab2], got "
                                f"{Shown(labs)}")
        text = yaml.safe_dump(raw)
    loaded = LoadTypedYaml(schema, text=text, what=what)
    if labs is not None:
        loaded.labs = list(labs)
    return loaded, raw


def LoadRubric(path: str | Path) -> Rubric:
    """Reads and checks a rubric file and its hidden file, if it names one.

    Paths in a file (scenarios, realism files, the hidden file) are relative to its folder and
    come back absolute. The hidden file's cases follow the rubric's own.

    Raises:
        ScenarioError: in one line naming the file and the field: unknown fields, a lab that
            is not one of lab1 ... lab5, a case of a lab the rubric does not list, two cases of
            the same name, a visibility Gradescope does not know, a figure with no rule or
            two, points <= 0, a scenario or hidden file that is not there.
    """
    path = Path(path).resolve()
    try:
        rubric, raw = _Load(Rubric, path, "rubric")
        if not rubric.labs:
            raise ScenarioError("labs must list the labs graded, e.g. [lab1, lab2]")
        for lab in rubric.labs:
            if lab not in LABS:
                raise ScenarioError(f"labs: {Shown(lab)} is not one of {', '.join(LABS)}")
        for index, case in enumerate(rubric.cases):
            _CheckCase(case, f"cases[{index}]", rubric.labs, path.parent)
    except ScenarioError as error:
        raise ScenarioError(f"{path}: {error}") from None
    if rubric.hidden:
        hidden_path = (path.parent / rubric.hidden).resolve()
        if not hidden_path.is_file():
            raise ScenarioError(f"{path}: hidden: {rubric.hidden} does not exist "
                                f"({hidden_path})")
        try:
            hidden, hidden_raw = _Load(HiddenCases, hidden_path, "hidden cases")
            for index, case in enumerate(hidden.cases):
                if "visibility" not in hidden_raw["cases"][index]:
                    case.visibility = HIDDEN_DEFAULT_VISIBILITY
                _CheckCase(case, f"cases[{index}]", rubric.labs, hidden_path.parent)
        except ScenarioError as error:
            raise ScenarioError(f"{hidden_path}: {error}") from None
        rubric.cases += hidden.cases
        rubric.hidden = str(hidden_path)
    if not rubric.cases:
        raise ScenarioError(f"{path}: cases: the rubric has no case to grade")
    names = [case.name for case in rubric.cases]
    for name in names:
        if names.count(name) > 1:
            raise ScenarioError(f"{path}: two cases are named {name!r} (the rubric's and the "
                                "hidden file's names must all differ)")
    return rubric
