#!/usr/bin/env python3
"""The report across the five labs: each figure of this simulation beside the seed's and, where
SPEC.md has it, the course's other report.

Reads the labs' JSON from RESULTS (as `make run` writes them: results/lab1_kinematics.json ...
results/lab5_bell.json), prints the table and writes RESULTS/report.md. A lab whose JSON is
missing is listed as not run.
"""

import argparse
import sys
from pathlib import Path

from anno_drake.report import ReportTable, WriteReport


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", nargs="?", type=Path, default=Path("results"),
                        metavar="RESULTS", help="folder of the labs' JSON (default %(default)s)")
    parser.add_argument("--quiet", action="store_true", help="write the file, print nothing")
    args = parser.parse_args(argv)
    if not args.results.is_dir():
        parser.error(f"{args.results} is not a folder")
    path = WriteReport(args.results)
    if not args.quiet:
        print("== report: every lab against the seed (and the course's other report)")
        print(ReportTable(args.results))
        print(f"(written to {path})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
