#!/usr/bin/env python3
"""The report across the five labs: each figure of this simulation beside the original report's
("the seed") and, where it has one, the course's other report (docs/original-reports.md); then
each lab's headline figures under the realism profiles ideal, course and servo (and
servo_stiff or noisy when their JSON is there) beside the original report's, with what the
numbers say: how close `course` comes to the original and why they differ, and the finding on
the vendor's servo gains (docs/realism.md).

Reads the labs' JSON from RESULTS as `make run` writes them: results/lab1_kinematics.json ...
results/lab5_bell.json on the ideal arm, results/lab1_kinematics_course.json ... under each
other profile (`--realism PROFILE --json RESULTS/<lab>_<profile>.json`). Prints the tables and
writes RESULTS/report.md. A lab whose JSON is missing is listed as not run.
"""

import argparse
import sys
import textwrap
from pathlib import Path

from anno_drake.cli import EXIT_BAD_INPUT, RunScript, ScriptArgumentParser
from anno_drake.viz.report import (
    ComparisonParagraphs,
    ComparisonTable,
    ProfileFigures,
    ReportError,
    ReportTable,
    WriteReport,
)


def main(argv=None) -> int:
    parser = ScriptArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit status: 0 done; 2 a bad folder, a lab's JSON that is not its figures or "
               "that names another realism profile than its file name (the file named), or a "
               "report that cannot be written; 130 interrupted")
    parser.add_argument("results", nargs="?", type=Path, default=Path("results"),
                        metavar="RESULTS", help="folder of the labs' JSON (default %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="write the file, print nothing")
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        parser.error(f"{args.results} is not a folder")
    try:
        table = ReportTable(args.results)
        comparison = ComparisonTable(args.results)
        paragraphs = ComparisonParagraphs(ProfileFigures(args.results))
        path = WriteReport(args.results)
    except ReportError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as error:
        print(f"error: cannot write the report in {args.results}: {error.strerror}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if not args.quiet:
        print("== report: every lab against the seed (and the course's other report)")
        print(table)
        print()
        print("== the labs under the realism profiles, against the original report (Gazebo)")
        print(comparison)
        for paragraph in paragraphs:
            print()
            print(textwrap.fill(paragraph.replace("**", ""), width=100))
        print(f"(written to {path})")
    return 0


if __name__ == "__main__":
    sys.exit(RunScript(main))
