"""Grading submissions: every rubric case of every submission run as one sweep, then scored.

`GradeSubmissions` turns each (submission, case) into a `SweepCase` (the case's lab, scenario,
realism and seed, with the submission's file in the lab's role when it replaces it), runs them
all with `RunSweep` (cases that are the same run, such as a lab no submission replaces, run
once), scores each case from its record and writes, per submission, Gradescope's
`results.json` and a `report.md`; for a class, `class.csv` beside them.

A submission's code runs with the grader's rights: the sweep's time and memory limits stop a
runaway case, but nothing keeps a submission from reading or writing files or using the
network. Grade untrusted code in a container or a virtual machine of its own.
"""

import json
import os
from dataclasses import dataclass
from pathlib import Path

from anno_drake.common.yaml_config import ScenarioError
from anno_drake.grade.manifest import IsSubmission, LoadSubmission, Submission
from anno_drake.grade.rubric import Rubric
from anno_drake.grade.scoring import (
    CaseScore,
    ClassTable,
    GradescopeResults,
    ReportMarkdown,
    ScoreCase,
)
from anno_drake.harness.roles import ROLES
from anno_drake.sweep.case import DEFAULT_MEMORY_LIMIT_MB, DEFAULT_TIME_LIMIT_S, SweepCase
from anno_drake.sweep.engine import RunSweep

# The role each lab hands to a replacement (anno_drake.harness.roles).
LAB_ROLES = {lab: role.name for role in ROLES.values() for lab in role.labs}


@dataclass(frozen=True)
class SubmissionGrade:
    """One submission's grade.

    Attributes:
        folder: the submission's folder.
        student: the manifest's name (the folder's name when the manifest is unreadable).
        scores: each case's score, in the rubric's order.
        problem: why nothing ran ("" when the manifest was read).
        out_dir: where its results.json and report.md are.
    """

    folder: Path
    student: str
    scores: list[CaseScore]
    problem: str
    out_dir: Path

    @property
    def total(self) -> float:
        """The points earned."""
        return sum(score.score for score in self.scores)


def SubmissionFolders(path: str | Path) -> tuple[list[Path], bool]:
    """The submissions a path holds: itself when it has a manifest, else its subfolders that
    have one (a class).

    Returns:
        (folders, whether it is a class).

    Raises:
        ScenarioError: a path that is no folder, or a folder with neither a manifest nor a
            subfolder with one.
    """
    path = Path(path).resolve()
    if not path.is_dir():
        raise ScenarioError(f"submission {path} is not a folder")
    if IsSubmission(path):
        return [path], False
    folders = sorted(item for item in path.iterdir() if item.is_dir() and IsSubmission(item))
    if not folders:
        raise ScenarioError(f"{path} has no manifest.yaml, and none of its subfolders has one: "
                            "it is neither a submission nor a folder of submissions")
    return folders, True


def CaseFor(submission: Submission, case) -> SweepCase:
    """The sweep case that runs one rubric case on one submission."""
    role = LAB_ROLES[case.lab]
    use = {role: submission.use[role]} if role in submission.use else {}
    return SweepCase(lab=case.lab, scenario=case.scenario or None,
                     scenario_text=[case.scenario_text] if case.scenario_text else [],
                     realism=case.realism or None, seed=case.seed, use=use,
                     label=f"{submission.student}: {case.name}")


def _UnusedRoles(submission: Submission, rubric: Rubric) -> list[str]:
    used = {LAB_ROLES[lab] for lab in rubric.labs}
    return sorted(role for role in submission.use if role not in used)


def _WriteJson(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(temporary, path)


def GradeSubmissions(path: str | Path, rubric: Rubric, out_dir: str | Path, *,
                     scheduler: str | None = None, workers: int | None = None,
                     time_limit_s: float = DEFAULT_TIME_LIMIT_S,
                     memory_limit_mb: int = DEFAULT_MEMORY_LIMIT_MB,
                     progress: bool | None = True) -> list[SubmissionGrade]:
    """Grades a submission folder, or a folder of them, on a rubric.

    Writes `out_dir/results.json` and `out_dir/report.md` for one submission; for a class,
    `out_dir/<submission folder>/results.json` and `report.md` for each, and
    `out_dir/class.csv`. The sweep's own records are kept in `out_dir/sweep/` (a rerun skips
    the runs already done there).

    A submission whose manifest cannot be read is graded 0 on every case with the manifest's
    error as the reason (a class goes on with the others).

    Args:
        path: the submission folder (with manifest.yaml) or a folder of them.
        rubric: the loaded rubric (`LoadRubric`).
        out_dir: where the grades go.
        scheduler, workers, time_limit_s, memory_limit_mb, progress: as `RunSweep` takes them.

    Returns:
        Each submission's grade.

    Raises:
        ScenarioError: a path that holds no submission.
        SweepError: bad sweep arguments, or no scheduler at `scheduler`.
    """
    folders, is_class = SubmissionFolders(path)
    out_dir = Path(out_dir).resolve()
    loaded = []
    for folder in folders:
        try:
            loaded.append((folder, LoadSubmission(folder), ""))
        except ScenarioError as error:
            loaded.append((folder, None, f"the submission's manifest cannot be used: {error}"))
    plan = [(submission, [CaseFor(submission, case) for case in rubric.cases])
            for _, submission, _ in loaded if submission is not None]
    cases = [case for _, submission_cases in plan for case in submission_cases]
    records = RunSweep(cases, out_dir / "sweep", scheduler=scheduler, workers=workers,
                       time_limit_s=time_limit_s, memory_limit_mb=memory_limit_mb,
                       progress=progress) if cases else []
    records = iter(records)
    grades = []
    for folder, submission, problem in loaded:
        if submission is None:
            scores = [ScoreCase(case, "bad_input", problem, None) for case in rubric.cases]
            student = folder.name
            note = problem
        else:
            scores = []
            for case in rubric.cases:
                record = next(records)
                scores.append(ScoreCase(case, record.status, record.reason, record.result,
                                        record.wall_s))
            student = submission.student
            unused = _UnusedRoles(submission, rubric)
            note = (f"Not graded by this rubric (none of its labs takes them): "
                    f"{', '.join(unused)}." if unused else "")
        where = out_dir / folder.name if is_class else out_dir
        grade = SubmissionGrade(folder=folder, student=student, scores=scores,
                                problem=problem, out_dir=where)
        _WriteJson(where / "results.json", GradescopeResults(scores, note))
        where.mkdir(parents=True, exist_ok=True)
        (where / "report.md").write_text(ReportMarkdown(student, rubric, scores, note))
        grades.append(grade)
    if is_class:
        rows = [(grade.student, grade.folder.name, grade.scores) for grade in grades]
        (out_dir / "class.csv").write_text(ClassTable(rubric, rows))
    return grades
