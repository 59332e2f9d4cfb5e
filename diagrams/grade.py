#!/usr/bin/env python3
"""Grading: a submission (or a folder of them) run on a rubric's cases, scored for Gradescope.

SUBMISSION is a folder with a manifest.yaml naming the student and the files that play the
labs' roles (ik, controller, trajectory, bell_ringer; a role left out is the built-in), or a
folder whose subfolders each are one. The rubric (YAML) lists the labs, the cases (lab,
scenario, realism, seed, visibility) and, per case, the figures of the lab's JSON that score
and how (at_least, at_most, or partial credit from zero_at to full_at); it may name a hidden
file of more cases that the instructor keeps. docs/grading.md has every field.

Every case of every submission runs as one sweep (anno_drake.sweep: a child process per case
under the time and memory limits, on an embedded Dask cluster or --scheduler's). A case whose
run fails in any way (a collision, a safety stop, a replacement that raises, a time limit)
scores 0 on its figures, the reason in its output. OUT gets results.json (Gradescope's
format) and report.md; for a folder of submissions OUT/<folder>/results.json and report.md for
each and OUT/class.csv. The sweep's records stay in OUT/sweep/, so a rerun runs only what is
not done.

A submission's code runs with the grader's rights. The limits stop a case that hangs or eats
memory; they do not keep it from the file system or the network: grade untrusted code in a
container or a virtual machine of its own.
"""

import argparse
import sys
from pathlib import Path

from anno_drake.cli import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    AddSweepEngineOptions,
    RunScript,
    ScriptArgumentParser,
)
from anno_drake.common.yaml_config import ScenarioError
from anno_drake.grade.grader import GradeSubmissions
from anno_drake.grade.rubric import LoadRubric
from anno_drake.sweep.case import DEFAULT_MEMORY_LIMIT_MB, DEFAULT_TIME_LIMIT_S
from anno_drake.sweep.engine import SweepError


def MakeArgumentParser(prog: str | None = None) -> argparse.ArgumentParser:
    """The script's options."""
    parser = ScriptArgumentParser(
        prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit status: 0 graded (the scores are in the files, whatever they are); 2 a "
               "bad rubric, submission path or option, or no scheduler at --scheduler; 130 "
               "interrupted (the runs recorded so far stay: run it again to go on)")
    parser.add_argument("submission", type=Path, metavar="SUBMISSION",
                        help="a submission folder (with manifest.yaml) or a folder of them")
    parser.add_argument("--rubric", type=Path, required=True, metavar="RUBRIC.yaml",
                        help="the rubric (examples/grading/rubric.yaml is one)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="where results.json, report.md (and class.csv) go")
    AddSweepEngineOptions(parser, time_limit_default=DEFAULT_TIME_LIMIT_S,
                          memory_limit_default=DEFAULT_MEMORY_LIMIT_MB)
    parser.add_argument("--quiet", action="store_true",
                        help="print nothing but errors (no progress line, no totals)")
    return parser


def main(argv=None, prog: str | None = None) -> int:
    parser = MakeArgumentParser(prog)
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        parser.error(f"--out {args.out} is a file, not a folder")
    try:
        rubric = LoadRubric(args.rubric)
        grades = GradeSubmissions(args.submission, rubric, args.out, scheduler=args.scheduler,
                                  workers=args.workers, time_limit_s=args.time_limit,
                                  memory_limit_mb=args.memory_limit,
                                  progress=not args.quiet)
    except (ScenarioError, SweepError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted: the runs recorded so far stay; run it again to go on",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    if not args.quiet:
        width = max(len(grade.student) for grade in grades)
        for grade in grades:
            failed = sum(score.status != "ok" for score in grade.scores)
            note = f", {failed} case(s) failed" if failed else ""
            print(f"{grade.student.ljust(width)}  {grade.total:g} of {rubric.max_score:g} "
                  f"points{note}  ({grade.out_dir / 'report.md'})")
        if len(grades) > 1 or grades[0].out_dir != args.out.resolve():
            print(f"class table: {args.out.resolve() / 'class.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(RunScript(main))
