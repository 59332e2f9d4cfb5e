#!/usr/bin/env python3
"""A sweep: one lab run over the cross product of a sweep file's axes, on Dask.

The sweep file (YAML) names the lab and the axes: scenario files, random Lab 5 scenes,
realism profiles, seeds, replacements, scenario overrides (docs/sweeps.md has every field).
Each case runs the lab's script in a child process, exactly as `anno-drake LAB --quiet --json`
with the case's options would, under the file's time and memory limits. By default the cases
run on a Dask cluster started for the sweep on this machine (one single-threaded worker
process per core, or --workers); --scheduler runs them on an existing cluster instead (`dask
scheduler`, and `dask worker ADDRESS` on each machine), whose workers must all see OUT at the
same path.

OUT gets one record per case (cases/<case id>.json: the case, its status, the reason, the
child's wall time and the lab's JSON), each child's output (logs/), summary.csv, summary.md
and plots/ (outcomes by kind; for Lab 5 strikes against each scene's bound and the least
clearance per case). A rerun with the same OUT runs only the cases that have no record (after
Ctrl-C or a crash), unless --force; a case whose scenario or replacement file was edited has a
new id and runs again.

A case's status: ok, collided (the lab's exit status 5), safety_stop (6), bad_input (2),
role_failed (3 or 4), timeout, memory, crashed (a signal), error (anything else).
"""

import argparse
import os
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
from anno_drake.sweep.config import LoadSweepFile, SweepCases
from anno_drake.sweep.engine import RunSweep, SweepError
from anno_drake.sweep.summary import TextTable, WriteSummary


def MakeArgumentParser(prog: str | None = None) -> argparse.ArgumentParser:
    """The script's options."""
    parser = ScriptArgumentParser(
        prog=prog, description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="exit status: 0 the sweep ran (its cases' statuses are in the table); 2 a bad "
               "sweep file or option, or no scheduler at --scheduler; 130 interrupted (the "
               "records written so far stay: run it again to go on)")
    parser.add_argument("sweep_file", type=Path, metavar="SWEEP.yaml",
                        help="the sweep file (models/sweeps/ has examples)")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="the output folder (default: results/sweeps/<sweep file's name>)")
    AddSweepEngineOptions(parser, defaults_from="the file's")
    parser.add_argument("--force", action="store_true",
                        help="run every case again, records or not")
    parser.add_argument("--print-cases", action="store_true",
                        help="list the cases (label and id) and exit without running them")
    parser.add_argument("--no-plots", action="store_true", help="write no plots")
    output = parser.add_mutually_exclusive_group()
    output.add_argument("--progress", action="store_true",
                        help="draw the status line even when stderr is not a terminal")
    output.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


def main(argv=None, prog: str | None = None) -> int:
    """Runs a sweep (see the module docstring); returns the exit status."""
    parser = MakeArgumentParser(prog)
    args = parser.parse_args(argv)
    if args.scheduler is not None and args.workers is not None:
        parser.error("--workers is for the embedded cluster; with --scheduler the cluster "
                     "has the workers started for it")
    out_dir = args.out or Path("results") / "sweeps" / args.sweep_file.stem
    try:
        sweep = LoadSweepFile(args.sweep_file)
        cases = SweepCases(sweep, out_dir)
    except ScenarioError as error:
        print(f"error: {args.sweep_file}: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.print_cases:
        try:
            for case in cases:
                print(f"{case.case_id()}  {case.Describe()}", flush=True)
        except BrokenPipeError:
            # The reader went away (`--print-cases | head`): nothing more to say. Point stdout
            # at nothing so that Python's flush at exit does not fail on the closed pipe.
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    progress = False if args.quiet else ("always" if args.progress else True)
    try:
        results = RunSweep(
            cases, out_dir, scheduler=args.scheduler, workers=args.workers,
            time_limit_s=args.time_limit or sweep.time_limit_s,
            memory_limit_mb=args.memory_limit or sweep.memory_limit_mb,
            progress=progress, force=args.force)
    except SweepError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"interrupted: the records written so far are in {out_dir / 'cases'}; run the "
              "same command again to go on", file=sys.stderr)
        return EXIT_INTERRUPTED
    try:
        written = WriteSummary(results, out_dir, plots=not args.no_plots)
    except OSError as error:
        print(f"error: cannot write the summary in {out_dir}: {error.strerror}",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if not args.quiet:
        print(TextTable(results))
        print(f"(written to {out_dir}: {', '.join(path.name for path in written[:2])}, "
              f"plots/, cases/)")
    return 0


if __name__ == "__main__":
    sys.exit(RunScript(main))
