"""Scoring a case's run against its rubric, and writing the grade down: Gradescope's
`results.json`, a short markdown report per submission, and a class table.

A case is scored from the lab's JSON (the sweep's record of the run): each figure's value is
looked up by its path and earns the points its rule gives it. A case whose run did not end "ok"
(it collided, the safety stop stopped it, the replacement raised, it ran out of time, ...)
earns nothing on any of its figures, and its output says why.

`results.json` keeps to the keys Gradescope's autograder specification documents: at the top
`score`, `execution_time`, `output` and `tests`; each test `name`, `score`, `max_score`,
`output` and `visibility`.
"""

import csv
import io
import math
from dataclasses import dataclass

from anno_drake.grade.rubric import FigureRule, Rubric, RubricCase

# Points are reported to this many decimals (partial credit is a fraction of a rule's points).
POINTS_DECIMALS = 4


class FigureMissing(ValueError):
    """The lab's JSON has no such figure, or it is not a number; the message says which."""


def _Number(value, path: str) -> float:
    if isinstance(value, bool):
        return float(value)
    if isinstance(value, (int, float)):
        return float(value)
    raise FigureMissing(f"{path} is {_Brief(value)}, not a number")


def _Brief(value) -> str:
    if value is None:
        return "null"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _Values(data, parts: list[str], walked: str) -> list:
    if not parts:
        return [data]
    part, rest = parts[0], parts[1:]
    here = f"{walked}.{part}" if walked else part
    if part == "*":
        if not isinstance(data, list) or not data:
            raise FigureMissing(f"{walked} is not a list with items, so {here} has no value")
        values = []
        for index, item in enumerate(data):
            values += _Values(item, rest, f"{walked}.{index}")
        return values
    if isinstance(data, dict):
        if part not in data:
            keys = ", ".join(sorted(data))
            where = f"{walked} has" if walked else "the lab's JSON has"
            raise FigureMissing(f"{where} no key {part!r} (its keys: {keys})")
        return _Values(data[part], rest, here)
    if isinstance(data, list):
        if not part.isdigit() or int(part) >= len(data):
            raise FigureMissing(f"{walked} is a list of {len(data)}; {part!r} is not one of "
                                "its indices")
        return _Values(data[int(part)], rest, here)
    raise FigureMissing(f"{walked} is {_Brief(data)}, which has no {part!r}")


def FigureValue(result: dict, figure: str, combine: str = "max") -> float:
    """A figure of a lab's JSON by its dotted path; with `*` items, their largest (or smallest).

    Raises:
        FigureMissing: no such key or index, or a value that is not a number (true/false count
            as 1/0).
    """
    values = [_Number(value, figure) for value in _Values(result, figure.split("."), "")]
    return max(values) if combine == "max" else min(values)


def RulePoints(rule: FigureRule, value: float) -> float:
    """The points a figure's value earns under its rule (NaN earns none)."""
    if math.isnan(value):
        return 0.0
    if rule.at_least is not None:
        return rule.points if value >= rule.at_least else 0.0
    if rule.at_most is not None:
        return rule.points if value <= rule.at_most else 0.0
    fraction = (value - rule.zero_at) / (rule.full_at - rule.zero_at)
    return rule.points * min(max(fraction, 0.0), 1.0)


@dataclass(frozen=True)
class FigureScore:
    """One figure's score.

    Attributes:
        rule: the rubric's rule.
        value: the figure's value (None when the run failed or the figure is missing).
        points: the points earned.
        why: one line: the value against the rule, or why nothing was earned.
    """

    rule: FigureRule
    value: float | None
    points: float
    why: str


@dataclass(frozen=True)
class CaseScore:
    """One case's score: a Gradescope test.

    Attributes:
        case: the rubric's case.
        status: the run's status ("ok", "collided", ..., see anno_drake.sweep.case.KINDS).
        reason: the run's one-line reason when it failed ("" when ok).
        figures: each figure's score.
        wall_s: the run's wall time (s).
    """

    case: RubricCase
    status: str
    reason: str
    figures: tuple[FigureScore, ...]
    wall_s: float = 0.0

    @property
    def score(self) -> float:
        """The points earned, rounded to POINTS_DECIMALS."""
        return round(sum(figure.points for figure in self.figures), POINTS_DECIMALS)

    @property
    def output(self) -> str:
        """What the student reads under the test: why it earned what it did."""
        lines = []
        if self.status != "ok":
            lines.append(f"The run did not finish normally ({self.status}): "
                         f"{self.reason or 'no reason given'}. Each figure scores 0.")
        for figure in self.figures:
            lines.append(f"{figure.rule.figure}: {figure.why}")
        return "\n".join(lines)


def _Points(value: float) -> str:
    return f"{round(value, POINTS_DECIMALS):g}"


def ScoreFigure(rule: FigureRule, result: dict) -> FigureScore:
    """A figure's score from the lab's JSON."""
    try:
        value = FigureValue(result, rule.figure, rule.combine)
    except FigureMissing as error:
        return FigureScore(rule, None, 0.0, f"0 of {_Points(rule.points)} points: {error}")
    points = round(RulePoints(rule, value), POINTS_DECIMALS)
    which = f" ({rule.combine} over the items)" if "*" in rule.figure else ""
    return FigureScore(rule, value, points,
                       f"{value:.6g}{which}, rule {rule.Describe()}: {_Points(points)} of "
                       f"{_Points(rule.points)} points")


def ScoreCase(case: RubricCase, status: str, reason: str, result: dict | None,
              wall_s: float = 0.0) -> CaseScore:
    """A case's score from its run: the figures from the lab's JSON when the run was "ok",
    nothing otherwise."""
    if status == "ok" and isinstance(result, dict):
        figures = tuple(ScoreFigure(rule, result) for rule in case.figures)
    else:
        if status == "ok":
            status, reason = "error", "the lab wrote no figures"
        figures = tuple(
            FigureScore(rule, None, 0.0, f"0 of {_Points(rule.points)} points (the run "
                                         f"failed: {status})")
            for rule in case.figures)
    return CaseScore(case=case, status=status, reason=reason, figures=figures, wall_s=wall_s)


def GradescopeResults(scores: list[CaseScore], output: str = "") -> dict:
    """Gradescope's results.json for one submission: the total is the tests' sum."""
    tests = [{
        "name": score.case.name,
        "score": score.score,
        "max_score": score.case.max_score,
        "output": score.output,
        "visibility": score.case.visibility,
    } for score in scores]
    return {
        "score": round(sum(test["score"] for test in tests), POINTS_DECIMALS),
        "execution_time": int(math.ceil(sum(score.wall_s for score in scores))),
        "output": output,
        "tests": tests,
    }


def _Cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def ReportMarkdown(student: str, rubric: Rubric, scores: list[CaseScore],
                   note: str = "") -> str:
    """A short report: the total, a line per case, then each case's figures and why."""
    total = round(sum(score.score for score in scores), POINTS_DECIMALS)
    title = f" ({rubric.name})" if rubric.name else ""
    lines = [f"# Grade: {student}{title}", "",
             f"**{_Points(total)} of {_Points(rubric.max_score)} points.**", ""]
    if note:
        lines += [note, ""]
    lines += ["| case | lab | visibility | run | points |", "|---|---|---|---|---|"]
    for score in scores:
        lines.append(f"| {_Cell(score.case.name)} | {score.case.lab} | "
                     f"{score.case.visibility} | {score.status} | {_Points(score.score)} / "
                     f"{_Points(score.case.max_score)} |")
    for score in scores:
        lines += ["", f"## {score.case.name}", ""]
        if score.status != "ok":
            lines += [f"The run failed ({score.status}): {score.reason or 'no reason given'}",
                      ""]
        lines += ["| figure | value | rule | points | note |", "|---|---|---|---|---|"]
        for figure in score.figures:
            value = "" if figure.value is None else f"{figure.value:.6g}"
            # (A value scored by its rule needs no note; a missing one says why.)
            note = _Cell(figure.why) if figure.value is None else ""
            lines.append(f"| `{figure.rule.figure}` | {value} | {_Cell(figure.rule.Describe())} "
                         f"| {_Points(figure.points)} / {_Points(figure.rule.points)} | "
                         f"{note} |")
    return "\n".join(lines) + "\n"


def ClassTable(rubric: Rubric, rows: list[tuple[str, str, list[CaseScore]]]) -> str:
    """The class's CSV: student, submission folder, total, then each case's points.

    Args:
        rubric: the rubric (its cases name the columns).
        rows: (student, submission folder's name, the case scores) per submission.
    """
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["student", "submission", "total", *(case.name for case in rubric.cases)])
    for student, folder, scores in rows:
        total = round(sum(score.score for score in scores), POINTS_DECIMALS)
        writer.writerow([student, folder, _Points(total),
                         *(_Points(score.score) for score in scores)])
    return buffer.getvalue()
