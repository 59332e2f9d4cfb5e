"""The command line shared by the lab scripts in `diagrams/`.

Every lab script takes the same options, from `MakeLabArgumentParser`:

- `--json FILE`: the lab's figures as JSON (keys documented in each script);
- `--quiet`: print nothing but errors (no report, no status line);
- `--plots DIR`: PNG plots of the run (see `lab_visuals`);
- `--meshcat`: a live Meshcat view on localhost (URL printed); the script waits for Enter
  before it exits, and the run's recording can be replayed in the page;
- `--record FILE.html`: a standalone replay of the run (Meshcat's recording, `StaticHtml`);
- `--use ROLE=module:Name` or `--use ROLE=path/to/file.py:Name`: run the lab with your own
  system for one of its roles (see `anno_drake.roles`), measured and reported as usual.

A script parses them, makes a `LabSession` from the arguments, passes the session's `meshcat`
and `progress` to the lab's `Run*` function and hands the results to `LabSession.Finish`,
which prints, writes and draws what the options asked for.
"""

import argparse
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from anno_drake.progress import DEFAULT_CHUNK, SimulationProgress


def _AddOutputOptions(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("output")
    group.add_argument("--json", metavar="FILE", type=Path,
                       help="also write the lab's figures to FILE as JSON")
    group.add_argument("--quiet", action="store_true",
                       help="print nothing but errors (no report, no progress line)")
    group.add_argument("--plots", metavar="DIR", type=Path,
                       help="write PNG plots of the run into DIR: joints against their limits, "
                            "the ee path in 3-D, the lab's errors over time")


def _AddViewingOptions(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("viewing")
    group.add_argument("--meshcat", action="store_true",
                       help="show the run live in Meshcat (a page on localhost, URL printed); "
                            "wait for Enter before exiting")
    group.add_argument("--record", metavar="FILE.html", type=Path,
                       help="write a standalone HTML replay of the run (opens offline in a "
                            "browser)")


# The option groups every lab script takes, in the order --help shows them. A new shared
# option gets its own group function here.
SHARED_OPTION_GROUPS = [_AddOutputOptions, _AddViewingOptions]

# Exit statuses of the lab scripts besides 0: bad input (a malformed scenario or replacement,
# found before any simulation), and a run stopped by a replacement's output.
EXIT_BAD_INPUT = 2
EXIT_ROLE_FAILURE = 3


def _AddReplacementOptions(parser: argparse.ArgumentParser, roles: tuple[str, ...]) -> None:
    from anno_drake.roles import ROLES

    lines = []
    for name in roles:
        role = ROLES[name]
        ports = ", ".join(f"{port.direction} '{port.name}' [{port.size}"
                          f"{', optional' if port.optional else ''}]" for port in role.ports)
        lines.append(f"{name}: {ports}; built-in {role.reference}")
    group = parser.add_argument_group(
        "replacing a role", "Run the lab with your own Drake system for one of its roles: "
        + "; ".join(lines) + ". Name a class or a function returning the system; see "
        "anno_drake/roles.py for what a factory may take.")
    group.add_argument("--use", metavar="ROLE=SPEC", action="append", default=[],
                       help=f"ROLE is {' or '.join(roles)}; SPEC is module:Name or "
                            "path/to/file.py:Name")


def MakeLabArgumentParser(description: str, roles: tuple[str, ...] = ()) -> argparse.ArgumentParser:
    """An argument parser with the options every lab script takes.

    Args:
        description: what the lab does, shown by --help.
        roles: the lab's replaceable roles (anno_drake.roles), offered through --use.
    """
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    for add_group in SHARED_OPTION_GROUPS:
        add_group(parser)
    if roles:
        _AddReplacementOptions(parser, tuple(roles))
    parser.set_defaults(lab_roles=tuple(roles))
    return parser


class LabSession:
    """The shared options at work around one run of a lab.

    Made from the parsed arguments before the run; gives the lab's `Run*` function a Meshcat
    (when --meshcat or --record asked for one, else None) and a `SimulationProgress` (a status
    line of simulated time on a terminal, unless --quiet).

    Args:
        args: the parsed arguments of `MakeLabArgumentParser`'s parser.
        trace_period: for labs without loggers (Lab 1): sample the arm every this many
            simulated seconds into `trace` when plots or a view are asked for.
        stream: where the report and messages go (default sys.stdout).
    """

    def __init__(self, args: argparse.Namespace, trace_period: float | None = None,
                 stream=None):
        self.args = args
        self._stream = stream if stream is not None else sys.stdout
        self.live = bool(args.meshcat)
        self.meshcat = None
        self.trace = None
        observers = []
        if args.meshcat or args.record is not None:
            from anno_drake.visualization import (
                BeginRecording,
                LiveTrail,
                RecordingTimeline,
                StartMeshcat,
            )

            self.meshcat = StartMeshcat()
            BeginRecording(self.meshcat, live=self.live)
            observers.append(RecordingTimeline(self.meshcat))
            if self.live:
                observers.append(LiveTrail(self.meshcat))
                self._Print(f"Meshcat: open {self.meshcat.web_url()} to watch the run",
                            always=True)
        if trace_period is not None and (args.plots is not None or self.meshcat is not None):
            from anno_drake.arm_trace import ArmTrace

            self.trace = ArmTrace()
            observers.append(self.trace)
        chunk = trace_period if self.trace is not None else DEFAULT_CHUNK
        isatty = getattr(self._stream, "isatty", None)
        self.progress = SimulationProgress(
            stream=self._stream, chunk=chunk, observers=observers,
            enabled=bool(isatty and isatty()) and not args.quiet)

    def Replacements(self) -> dict:
        """The objects named by --use, by role.

        Raises:
            ValueError: for an unknown role, a repeated one, or a spec that cannot be loaded
                (the message says which).
        """
        from anno_drake.roles import LoadReplacement

        replacements = {}
        for item in getattr(self.args, "use", []):
            role, separator, spec = item.partition("=")
            if not separator or not spec:
                raise ValueError(f"--use {item!r}: expected ROLE=module:Name")
            if role not in self.args.lab_roles:
                raise ValueError(f"--use {item!r}: this lab's roles are "
                                 f"{', '.join(self.args.lab_roles) or 'none'}, not {role!r}")
            if role in replacements:
                raise ValueError(f"--use {item!r}: {role} is replaced twice")
            replacements[role] = LoadReplacement(spec)
        return replacements

    def Run(self, run, *args, **kwargs):
        """Calls a lab's Run* function with this session's meshcat and progress, and the
        --use replacements as keyword arguments named by their role (`role_arguments` maps a
        role to the Run* function's parameter when the names differ).

        Returns:
            The results, or None when the run could not be made or was stopped; `status` then
            holds the script's exit status and the reason has been printed.
        """
        from anno_drake.harness import RoleFailure
        from anno_drake.roles import RoleContractError

        role_arguments = kwargs.pop("role_arguments", {})
        self.status = 0
        try:
            for role, replacement in self.Replacements().items():
                kwargs[role_arguments.get(role, role)] = replacement
                self._Print(f"{role}: {dict(item.split('=', 1) for item in self.args.use)[role]}"
                            " replaces the built-in")
            return run(*args, meshcat=self.meshcat, progress=self.progress, **kwargs)
        except (RoleContractError, ValueError) as error:
            self.progress.Finish()
            print(f"error: {error}", file=sys.stderr)
            self.status = EXIT_BAD_INPUT
        except RoleFailure as error:
            self.progress.Finish()
            print(f"stopped: {error}. No figures: the run did not finish.", file=sys.stderr)
            self.status = EXIT_ROLE_FAILURE
        return None

    @property
    def wants_visuals(self) -> bool:
        """Whether plots or a Meshcat view were asked for."""
        return self.args.plots is not None or self.meshcat is not None

    def _Print(self, text: str, always: bool = False) -> None:
        if always or not self.args.quiet:
            print(text, file=self._stream, flush=True)

    def Finish(self, results: dict, report: str, json_results: dict,
               make_visuals: Callable[[], object] | None = None) -> int:
        """Prints the report, writes the JSON, the plots and the replay, and (with --meshcat)
        waits for Enter.

        Args:
            results: what the lab's Run* returned.
            report: the lab's report as text.
            json_results: what --json writes.
            make_visuals: builds the lab's visuals (an object with `Plot(folder)` and
                `Draw(meshcat)`, see `lab_visuals`); called only when plots or a view were
                asked for.

        Returns:
            The script's exit status (0).
        """
        self.progress.Finish()
        self._Print(report)
        if self.args.json is not None:
            WriteJson(self.args.json, json_results)
        visuals = make_visuals() if make_visuals is not None and self.wants_visuals else None
        if visuals is not None and self.args.plots is not None:
            written = visuals.Plot(self.args.plots)
            self._Print("plots: " + ", ".join(str(path) for path in written))
        if self.meshcat is not None:
            from anno_drake.visualization import LIVE_TRAIL_PATH, FinishRecording

            self.meshcat.Delete(LIVE_TRAIL_PATH)
            if visuals is not None:
                visuals.Draw(self.meshcat)
            html = FinishRecording(self.meshcat, self.args.record)
            if html is not None:
                self._Print(f"replay: {html}")
            if self.live:
                self._WaitForEnter()
        return 0

    def _WaitForEnter(self) -> None:
        self._Print(f"Meshcat: {self.meshcat.web_url()} shows the run and its replay; "
                    "press Enter to exit", always=True)
        try:
            input()
        except EOFError:
            pass


def VelocityLabMain(description: str, run, report, json_keys, make_visuals, argv=None) -> int:
    """The whole `main` of a velocity lab script (Labs 2 and 4): its options plus --gain, the
    run with an optional --use controller, and the report.

    Args:
        description: the script's docstring, for --help.
        run: the lab's Run* function (takes gain=, controller=, meshcat=, progress=).
        report: results -> the report text.
        json_keys: the results written by --json.
        make_visuals: results -> the lab's visuals (see `lab_visuals`).
        argv: the arguments (default sys.argv).
    """
    from anno_drake.jacobian_controller import DEFAULT_GAIN

    parser = MakeLabArgumentParser(description, roles=("controller",))
    parser.add_argument("--gain", type=float, default=DEFAULT_GAIN, metavar="K",
                        help="feedback gain on the pose error, 1/s (default %(default)s)")
    args = parser.parse_args(argv)
    if not args.gain >= 0:
        parser.error(f"--gain must be >= 0, got {args.gain}")
    session = LabSession(args)
    results = session.Run(run, gain=args.gain)
    if results is None:
        return session.status
    return session.Finish(results, report(results), {key: results[key] for key in json_keys},
                          lambda: make_visuals(results))


def _to_builtin(value):
    if isinstance(value, dict):
        return {key: _to_builtin(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_builtin(item) for item in value]
    if isinstance(value, np.ndarray):
        return _to_builtin(value.tolist())
    if isinstance(value, (np.floating, float)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    return value


def WriteJson(path: Path, results: dict) -> None:
    """Writes results (numpy arrays allowed) as JSON, creating the folder if needed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_to_builtin(results), indent=2) + "\n")


def FormatTable(header: list[str], rows: list[list[str]]) -> str:
    """Formats rows of strings as a plain-text table with aligned columns."""
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    lines = ["  ".join(str(cell).ljust(width) for cell, width in zip(header, widths))]
    lines.append("  ".join("-" * width for width in widths))
    for row in rows:
        lines.append("  ".join(str(cell).ljust(width) for cell, width in zip(row, widths)))
    return "\n".join(lines)
