"""The command line shared by the lab scripts in `diagrams/`.

Every lab script takes the same options, from `MakeLabArgumentParser`:

- `--json FILE`: the lab's figures as JSON (keys documented in each script);
- `--quiet`: print nothing but errors (no report, no status line);
- `--plots DIR`: PNG plots of the run (see `lab_visuals`);
- `--meshcat`: a live Meshcat view on localhost (URL printed), paced to real time; the
  script waits for Enter before it exits, and the run's recording can be replayed in the page;
- `--realtime RATE`: with --meshcat, simulated seconds per wall second (default 1; 0 for as
  fast as the machine goes);
- `--record FILE.html`: a standalone replay of the run (Meshcat's recording, `StaticHtml`);
- `--diagram FILE.svg`: the lab's block diagram (Drake's Graphviz text, drawn by Graphviz's
  `dot`; see `anno_drake.viz.diagram_graph`);
- `--use ROLE=module:Name` or `--use ROLE=path/to/file.py:Name`: run the lab with your own
  system for one of its roles (see `anno_drake.harness.roles`), measured and reported as usual;
- in the labs whose motion is one command stream (2 to 5), `--export-velocity FILE.csv`
  and `--export-trajectory FILE.json`: what the arm was commanded, for the real arm's
  velocity topic and trajectory controller, at `--export-rate HZ` (default 300); and
  `--replay FILE` plays such a file back in place of the lab's role (see
  `anno_drake.labs.export` and docs/real-arm.md).

A script parses them, makes a `LabSession` from the arguments, passes the session's `meshcat`
and `progress` to the lab's `Run*` function and hands the results to `LabSession.Finish`,
which prints, writes and draws what the options asked for.

Every mistake a script can find is reported in one line on stderr (an exception in your own
code adds the lines of your files it passed through), and the exit status says what kind it
was:

- 0: the run finished and its outputs were written;
- 2 (`EXIT_BAD_INPUT`): bad input, found before any simulation where it can be: an option out
  of range (a time that is not finite or outside its range, a gain the feedback loop cannot
  use), an output that cannot be written (checked before the run), a scenario or a
  replacement that cannot be loaded or does not fit its role, or a Lab 5 scene the planner
  finds no swing for;
- 3 (`EXIT_ROLE_FAILURE`): a replacement's output (NaN, or beyond the arm's limits) stopped the
  run;
- 4 (`EXIT_ROLE_ERROR`): a replacement raised an exception, in its factory, its constructor
  or its callbacks during the run; the `error:` line names the role, the exception and the
  line of your file, and the lines under it are your own frames (`file:line in function` and
  the source line), Drake's and the lab's left out. A replacement whose ports do not fit its
  role is bad input (2), found before anything is built;
- 5 (`EXIT_COLLIDED`): the run finished and its outputs were written, but the arm collided
  (the collision monitor found it in penetration: `events` and `collided_pairs` say where);
- 6 (`EXIT_SAFETY_STOP`): the run finished and its outputs were written, but the safety stop
  stopped the arm (a collision predicted ahead, or a locked joint or frozen encoder: the
  `events` say which, when and why), so the task was not done;
- 130 (`EXIT_INTERRUPTED`): interrupted (Ctrl-C).
"""

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from anno_drake.harness.progress import DEFAULT_CHUNK, SimulationProgress


def _QuietInterruptHook(kind, value, traceback) -> None:
    if issubclass(kind, KeyboardInterrupt):
        print("interrupted", file=sys.stderr, flush=True)  # (Python still exits with 130)
        return
    cause, seen = value, set()
    while cause is not None and id(cause) not in seen and not isinstance(cause, KeyboardInterrupt):
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    if isinstance(cause, KeyboardInterrupt):
        # (Ctrl-C inside an extension's initialization comes back as an ImportError)
        print("interrupted", file=sys.stderr, flush=True)
        os._exit(EXIT_INTERRUPTED)
    sys.__excepthook__(kind, value, traceback)


def _IsProjectScript(module) -> bool:
    path = getattr(module, "__file__", None)
    scripts = Path(__file__).resolve().parent.parent / "diagrams"
    return path is not None and Path(path).resolve().parent == scripts


# Ctrl-C while one of the project's own scripts is still importing numpy and Drake (a second
# or more) ends it with one line too, as RunScript does once main runs; this module imports
# nothing heavy itself, so that the hook is in place first. Only for those scripts: a program
# that merely imports this module keeps its own traceback.
if _IsProjectScript(sys.modules.get("__main__")) and sys.excepthook is sys.__excepthook__:
    sys.excepthook = _QuietInterruptHook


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
                       help="show the run live in Meshcat (a page on localhost, URL printed) "
                            "at real time; wait for Enter before exiting")
    group.add_argument("--realtime", metavar="RATE", type=RealtimeRate,
                       help="with --meshcat: simulated seconds per wall second (default "
                            f"{DEFAULT_REALTIME_RATE:g}, real time; 0: as fast as possible; "
                            "above 1: faster than real time)")
    group.add_argument("--record", metavar="FILE.html", type=Path,
                       help="write a standalone HTML replay of the run (opens offline in a "
                            "browser; it plays at real time)")
    group.add_argument("--diagram", metavar="FILE.svg", type=Path,
                       help="draw the lab's block diagram (its systems, ports and wires) into "
                            "FILE (.svg, .png or .pdf); needs Graphviz's dot (Debian package "
                            "graphviz)")


# A joint slower than this (rad/s) at the end of a run counts as at rest, for the exports.
AT_REST_SPEED = 1e-6

# A live view plays at real time unless --realtime says otherwise.
DEFAULT_REALTIME_RATE = 1.0


def RealtimeRate(text: str) -> float:
    """The argparse `type` of --realtime: a finite number >= 0 (0: as fast as possible).

    Raises:
        argparse.ArgumentTypeError: naming the value (argparse adds the option).
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate (a number >= 0), got {text!r}") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a rate: it must be a finite number >= 0 (1: real time, 0: as "
            "fast as possible)")
    return value


RealtimeRate.__name__ = "rate"  # what argparse calls the type in its messages


# The option groups every lab script takes, in the order --help shows them. A new shared
# option gets its own group function here.
SHARED_OPTION_GROUPS = [_AddOutputOptions, _AddViewingOptions]

# Exit statuses of the lab scripts besides 0 (the module docstring says when each is given).
EXIT_BAD_INPUT = 2
EXIT_ROLE_FAILURE = 3
EXIT_ROLE_ERROR = 4
EXIT_COLLIDED = 5
EXIT_SAFETY_STOP = 6
EXIT_INTERRUPTED = 130
EXIT_STATUS_EPILOG = (
    "exit status: 0 done; 2 bad input (an option, an output that cannot be written, a "
    "scenario or a replacement; found before the simulation where possible; or no plan); "
    "3 a replacement's output stopped the run; 4 a replacement raised an exception (your "
    "own frames listed under the error); 5 the run collided; 6 the safety stop stopped the arm "
    "(5 and 6 write the outputs, the JSON's events say what happened); "
    "130 interrupted"
)


def RunStatus(results: dict) -> int:
    """The exit status of a run that finished, from its results: EXIT_COLLIDED when it collided
    (its `collisions`), EXIT_SAFETY_STOP when the safety stop stopped the arm (its
    `safety_stopped`), else 0."""
    if results.get("collisions"):
        return EXIT_COLLIDED
    if results.get("safety_stopped"):
        return EXIT_SAFETY_STOP
    return 0


class ScriptArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (exit status 2).

    argparse's own errors repeat the usage first, several lines for a lab script; the one line
    names the option and the bad value, and points at --help.
    """

    def error(self, message: str):
        """Prints `prog: error: message` and exits with status 2."""
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def TimeArgument(minimum: float, maximum: float, *, include_minimum: bool = False):
    """An argparse `type` for a time in seconds: a finite number within a range.

    Args:
        minimum: the lower end (s).
        maximum: the upper end (s), included.
        include_minimum: whether `minimum` itself is allowed (else the range is open there).

    Returns:
        A function from the option's text to its value; it raises `ArgumentTypeError` (which
        argparse reports with the option's name, exit status 2) naming the value and the range.
    """
    low = "[" if include_minimum else "("

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a time in seconds, got {text!r}") from None
        below = value < minimum if include_minimum else value <= minimum
        if not math.isfinite(value) or below or value > maximum:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a time in {low}{minimum:g}, {maximum:g}] s"
                + (" (it must be finite: an endless run never reports)"
                   if math.isnan(value) or math.isinf(value) else ""))
        return value

    parse.__name__ = "time"  # what argparse calls the type in its messages
    return parse


def MaxDuration() -> float:
    """The longest simulated time a script accepts (s), the scenarios' own bound."""
    from anno_drake.bell.scenario import MAX_DURATION

    return MAX_DURATION


def CheckCoversSteps(parser: argparse.ArgumentParser, option: str, duration: float,
                     time_step: float) -> None:
    """Refuses (through `parser.error`) a duration shorter than MIN_STEPS plant steps."""
    from anno_drake.arm.scenario import MIN_STEPS

    if duration < MIN_STEPS * time_step:
        parser.error(f"argument {option}: {duration:g} s is shorter than {MIN_STEPS} plant "
                     f"steps ({MIN_STEPS * time_step:g} s at a {time_step:g} s step): nothing "
                     "would be simulated to measure")


def _AddScenarioOptions(parser: argparse.ArgumentParser, duration: bool) -> None:
    from anno_drake.arm.scenario import MAX_TIME_STEP, MIN_STEPS, MIN_TIME_STEP

    group = parser.add_argument_group(
        "scenario",
        "One scenario describes the run: the lab's inputs, the plant's MultibodyPlantConfig "
        "and the SimulatorConfig. It is read from --scenario (default: the lab's own), then "
        "each --scenario-text is laid on it in order, then --time-step"
        + (" and --duration" if duration else "") + "; --print-scenario shows the result.")
    group.add_argument("--scenario", type=Path, metavar="FILE",
                       help="the scenario, a YAML file giving the fields it changes (see "
                            "--print-scenario for every field; models/scenarios/ has examples)")
    group.add_argument("--scenario-text", action="append", default=[], metavar="YAML",
                       help="YAML laid on the scenario, e.g. "
                            "'{plant_config: {time_step: 0.001}}'; may be given more than once")
    group.add_argument("--time-step", type=TimeArgument(MIN_TIME_STEP, MAX_TIME_STEP,
                                                        include_minimum=True), metavar="S",
                       help="the plant's step, plant_config.time_step (default: the "
                            f"scenario's; at least {MIN_TIME_STEP:g})")
    if duration:
        group.add_argument("--duration", type=TimeArgument(0.0, MaxDuration()), metavar="S",
                           help="simulated seconds, the scenario's duration (at most "
                                f"{MaxDuration():g}, at least {MIN_STEPS} plant steps)")
    group.add_argument("--realism", metavar="NAME|FILE",
                       help="how real the arm is, the scenario's realism: a profile of "
                            "models/realism/ (ideal, the default; course, servo, servo_stiff, "
                            "noisy) or a YAML file of its fields (docs/realism.md)")
    group.add_argument("--seed", type=SeedArgument, metavar="N",
                       help="the seed of the realism profile's random draws (jitter, noise), "
                            "realism.seed; the same seed gives the same run")
    group.add_argument("--print-scenario", action="store_true",
                       help="print the whole scenario as YAML (every field, defaults "
                            "included) and exit: a start for a file of your own")


def SeedArgument(text: str) -> int:
    """--seed's value: a whole number in [0, 2^63)."""
    try:
        seed = int(text, 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if not 0 <= seed < 2**63:
        raise argparse.ArgumentTypeError(f"must be in [0, 2^63), got {text!r}")
    return seed


def PositiveSeconds(text: str) -> float:
    """An option's positive, finite number of seconds (a time limit); `ArgumentTypeError`
    naming the text otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text!r}")
    return value


def WholeNumber(minimum: int):
    """An option's whole number of at least `minimum` (workers, megabytes): the parser of its
    text, raising `ArgumentTypeError` naming the text otherwise."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum}, got {text!r}")
        return value

    return parse


def AddSweepEngineOptions(parser: argparse.ArgumentParser, *, time_limit_default=None,
                          memory_limit_default=None, defaults_from: str = "") -> None:
    """The options of the engine a sweep runs on (the sweep and grade scripts): --scheduler,
    --workers, --time-limit and --memory-limit. Defaults given are shown in the help; else
    `defaults_from` says where the default comes from (e.g. "the file's")."""
    from anno_drake.sweep.case import MIN_MEMORY_LIMIT_MB

    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    parser.add_argument("--workers", type=WholeNumber(1), metavar="N",
                        help="worker processes of the embedded cluster (default: one a core)")
    parser.add_argument("--time-limit", type=PositiveSeconds, default=time_limit_default,
                        metavar="S", help="each case's wall-time limit (default" + (
                            " %(default)g)" if time_limit_default is not None
                            else f": {defaults_from} time_limit_s)"))
    parser.add_argument("--memory-limit", type=WholeNumber(MIN_MEMORY_LIMIT_MB),
                        default=memory_limit_default, metavar="MB",
                        help="each case's memory limit (default" + (
                            " %(default)d)" if memory_limit_default is not None
                            else f": {defaults_from} memory_limit_mb)"))


def RealismOverride(name_or_file: str) -> str:
    """The YAML layer `--realism NAME|FILE` lays on the scenario: the profile's fields under
    `realism`, its `profile` named after the file when the file does not name it.

    Raises:
        ScenarioError: an unknown profile name, or a file that is no YAML mapping.
    """
    import yaml

    from anno_drake.arm.realism import ProfilePath, RealismConfig
    from anno_drake.arm.scenario import MIN_TIME_STEP
    from anno_drake.common.yaml_config import (
        CheckFields,
        LoadTypedYaml,
        ParseYamlText,
        ReadYamlFile,
        ScenarioError,
    )

    path = ProfilePath(name_or_file)
    fields = ParseYamlText(ReadYamlFile(path, "realism profile"), f"realism profile {path}")
    if not isinstance(fields, dict):
        raise ScenarioError(f"realism profile {path} must be a YAML mapping of fields")
    CheckFields(fields, RealismConfig, "realism", f"realism profile {path}")
    fields.setdefault("profile", path.stem)
    # The profile's own values checked here, so that an error in it names --realism (the
    # rates against the shortest plant step; the scenario checks them against its own).
    LoadTypedYaml(RealismConfig, text=yaml.safe_dump(fields), what="realism profile").check(
        MIN_TIME_STEP)
    return yaml.safe_dump({"realism": fields}, default_flow_style=True, width=1 << 20)


def ScenarioOverrides(args: argparse.Namespace) -> list[str]:
    """The YAML layers the options lay on the scenario file: each --scenario-text, then the
    shorthands --realism, --seed, --time-step and --duration."""
    overrides = list(getattr(args, "scenario_text", []))
    if getattr(args, "realism", None) is not None:
        overrides.append(RealismOverride(args.realism))
    if getattr(args, "seed", None) is not None:
        overrides.append(f"{{realism: {{seed: {args.seed}}}}}")
    if getattr(args, "time_step", None) is not None:
        overrides.append(f"{{plant_config: {{time_step: {args.time_step!r}}}}}")
    if getattr(args, "duration", None) is not None:
        overrides.append(f"{{duration: {args.duration!r}}}")
    return overrides


def LoadScenario(parser: argparse.ArgumentParser, args: argparse.Namespace, load):
    """The run's scenario from the scenario options, or the script's exit status when the run
    ends here: 0 after --print-scenario has printed it, EXIT_BAD_INPUT after a one-line error
    for a bad scenario.

    Args:
        parser: the script's parser.
        args: the parsed arguments.
        load: the lab's loader, called as `load(path, overrides=...)`; raises ScenarioError.

    Returns:
        The scenario, or an int: the status the script returns (`if isinstance(scenario, int)`).
    """
    from anno_drake.arm.scenario import ScenarioYaml
    from anno_drake.common.yaml_config import ScenarioError

    try:
        overrides = ScenarioOverrides(args)
    except ScenarioError as error:
        print(f"error: argument --realism: {error}", file=sys.stderr, flush=True)
        return EXIT_BAD_INPUT
    try:
        scenario = load(args.scenario, overrides=overrides)
    except ScenarioError as error:
        # An error about a field a shorthand option set names the option; one about the file's
        # own fields names the file.
        message, where = str(error), f"{args.scenario}: " if args.scenario is not None else ""
        for option, name, key in (("--seed", "seed", "realism.seed"),
                                  ("--time-step", "time_step", "plant_config.time_step"),
                                  ("--duration", "duration", "duration")):
            if getattr(args, name, None) is not None and message.startswith(key):
                where = f"argument {option}: "
        print(f"error: {where}{message}", file=sys.stderr, flush=True)
        return EXIT_BAD_INPUT
    if args.print_scenario:
        sys.stdout.write(ScenarioYaml(scenario))
        return 0
    return scenario


def _FirstExisting(path: Path) -> Path:
    """The path itself or its nearest ancestor that exists."""
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def CheckWritable(path: Path, option: str, folder: bool = False) -> str | None:
    """Why an output cannot be written there, or None when it can.

    Nothing is created: a missing folder is made only when the output is written, so a run
    refused or stopped later leaves nothing behind. A file that exists is opened for writing
    without truncating it; where it does not exist yet, a temporary file is made and removed
    in the nearest folder that does.

    Args:
        path: the file (or, with `folder`, the folder) to be written.
        option: the option's name, for the message.
        folder: whether `path` is a folder the output goes into.

    Returns:
        A one-line message naming the option and the path, or None.
    """
    path = Path(path)
    kind = "folder" if folder else "file"
    if path.exists():
        if folder and not path.is_dir():
            return f"{option} {path}: is a file, not a folder"
        if not folder and path.is_dir():
            return f"{option} {path}: is a folder, not a file"
        if not folder:
            try:
                with open(path, "r+b"):
                    pass
            except OSError as error:
                return f"{option} {path}: cannot write the {kind}: {error.strerror}"
            return None
    existing = _FirstExisting(path)
    if not existing.is_dir():
        return f"{option} {path}: {existing} is a file, not a folder"
    try:
        with tempfile.TemporaryFile(dir=existing):
            pass
    except OSError as error:
        return f"{option} {path}: cannot write in {existing}: {error.strerror}"
    return None


def CheckOutputs(args: argparse.Namespace) -> str | None:
    """Why one of a lab's outputs (--json, --record, --diagram, --plots) cannot be written,
    or None."""
    files = [(option, getattr(args, name, None))
             for option, name in (("--json", "json"), ("--record", "record"),
                                  ("--diagram", "diagram"),
                                  ("--export-velocity", "export_velocity"),
                                  ("--export-trajectory", "export_trajectory"))]
    problem = _ExportProblem(args)
    if problem:
        return problem
    files = [(option, Path(path)) for option, path in files if path is not None]
    for option, path in files:
        problem = CheckWritable(path, option)
        if problem:
            return problem
    for index, (option, path) in enumerate(files):
        for other, other_path in files[index + 1:]:
            if os.path.abspath(path) == os.path.abspath(other_path):
                return f"{option} and {other} both name {path}: give them different files"
    if getattr(args, "diagram", None) is not None:
        from anno_drake.viz.diagram_graph import DiagramGraphProblem

        problem = DiagramGraphProblem(args.diagram)
        if problem:
            return problem
    if getattr(args, "realtime", None) is not None and not getattr(args, "meshcat", False):
        return (f"--realtime {args.realtime:g} paces the live view: give --meshcat too (a "
                "--record replay plays at real time)")
    plots = getattr(args, "plots", None)
    if plots is not None:
        return CheckWritable(Path(plots), "--plots", folder=True)
    return None


def _ExportProblem(args: argparse.Namespace) -> str | None:
    """Why the export and replay options do not fit together, or None."""
    for option, name, suffix in (("--export-velocity", "export_velocity", ".csv"),
                                 ("--export-trajectory", "export_trajectory", ".json")):
        path = getattr(args, name, None)
        if path is not None and Path(path).suffix.lower() != suffix:
            return (f"{option} {path}: the file must end in {suffix} (a replay tells the two "
                    "kinds apart by it)")
    rate = getattr(args, "export_rate", None)
    if (rate is not None and getattr(args, "export_velocity", None) is None
            and getattr(args, "export_trajectory", None) is None):
        return (f"--export-rate {rate:g} sets the exports' rate: give --export-velocity or "
                "--export-trajectory too")
    replay = getattr(args, "replay", None)
    if replay is not None:
        if Path(replay).suffix.lower() not in (".csv", ".json"):
            return (f"--replay {replay}: plays an exported velocity stream (.csv) or joint "
                    "trajectory (.json)")
        if not Path(replay).is_file():
            return f"--replay {replay}: no such file"
    return None


class LabArgumentParser(ScriptArgumentParser):
    """The lab scripts' parser: after parsing it checks that the outputs can be written
    (one-line error, exit status 2), so that a run is not simulated for nothing."""

    def parse_args(self, args=None, namespace=None):
        """Parses the arguments (see argparse) and checks the outputs they name."""
        parsed = super().parse_args(args, namespace)
        problem = CheckOutputs(parsed)
        if problem:
            self.error(problem)
        return parsed


def _AddReplacementOptions(parser: argparse.ArgumentParser, roles: tuple[str, ...]) -> None:
    from anno_drake.harness.roles import ROLES

    lines = []
    for name in roles:
        role = ROLES[name]
        ports = ", ".join(f"{port.direction} '{port.name}' [{port.size}"
                          f"{', optional' if port.optional else ''}]" for port in role.ports)
        lines.append(f"{name}: {ports}; built-in {role.reference}")
    group = parser.add_argument_group(
        "replacing a role", "Run the lab with your own Drake system for one of its roles: "
        + "; ".join(lines) + ". Name a class or a function returning the system; see "
        "anno_drake/harness/roles.py for what a factory may take. A system whose only output "
        "port has another name (a TrajectorySource's y0) is taken when its size is the role's "
        "outputs' (the run says how).")
    group.add_argument("--use", metavar="ROLE=SPEC", action="append", default=[],
                       help=f"ROLE is {' or '.join(roles)}; SPEC is module:Name or "
                            "path/to/file.py:Name")


def ExportRate(text: str) -> float:
    """The argparse `type` of --export-rate: a rate in Hz within the exports' range."""
    from anno_drake.labs.export import CheckExportRate

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a rate in Hz, got {text!r}") from None
    problem = CheckExportRate(value)
    if problem:
        raise argparse.ArgumentTypeError(problem.replace(repr(value), repr(text), 1))
    return value


ExportRate.__name__ = "rate"  # what argparse calls the type in its messages


def _AddExportOptions(parser: argparse.ArgumentParser) -> None:
    from anno_drake.labs.export import COURSE_COMMAND_RATE

    group = parser.add_argument_group(
        "to the real arm",
        "What the arm was commanded (the servo's reference, logged at every plant step), in "
        "the forms the real Anno takes; docs/real-arm.md says how to send them.")
    group.add_argument("--export-velocity", metavar="FILE.csv", type=Path,
                       help="write the joint velocity stream for the /anno_vel_control topic: "
                            "CSV time,joint_1,...,joint_6 (s, rad/s), a row every 1/rate s")
    group.add_argument("--export-trajectory", metavar="FILE.json", type=Path,
                       help="write the joint trajectory for a FollowJointTrajectory "
                            "controller, shaped like trajectory_msgs/JointTrajectory (JSON)")
    group.add_argument("--export-rate", metavar="HZ", type=ExportRate,
                       help="the exports' rate (default "
                            f"{COURSE_COMMAND_RATE:g}, the arm's hardware loop)")
    group.add_argument("--replay", metavar="FILE", type=Path,
                       help="play an exported .csv or .json back in place of the lab's role "
                            "and measure it as usual")


def MakeLabArgumentParser(description: str, roles: tuple[str, ...] = (), *,
                          duration: bool = False,
                          exports: bool = False) -> argparse.ArgumentParser:
    """An argument parser with the options every lab script takes.

    Args:
        description: what the lab does, shown by --help.
        roles: the lab's replaceable roles (anno_drake.harness.roles), offered through --use.
        duration: whether the lab's scenario has a duration (--duration).
        exports: whether the lab offers --export-velocity, --export-trajectory, --export-rate
            and --replay (its results hold what it commanded, `commanded`).
    """
    parser = LabArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EXIT_STATUS_EPILOG,
    )
    _AddScenarioOptions(parser, duration)
    for add_group in SHARED_OPTION_GROUPS:
        add_group(parser)
    if roles:
        _AddReplacementOptions(parser, tuple(roles))
    if exports:
        _AddExportOptions(parser)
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
            from anno_drake.viz.recording import (
                BeginRecording,
                DrawGround,
                LiveTrail,
                RecordingTimeline,
                StartMeshcat,
            )

            self.meshcat = StartMeshcat()
            DrawGround(self.meshcat)
            BeginRecording(self.meshcat, live=self.live)
            observers.append(RecordingTimeline(self.meshcat))
            if self.live:
                from anno_drake.viz.recording import RealtimePacing

                rate = getattr(args, "realtime", None)
                observers.append(RealtimePacing(DEFAULT_REALTIME_RATE if rate is None
                                                else rate))
                observers.append(LiveTrail(self.meshcat))
                self._Print(f"Meshcat: open {self.meshcat.web_url()} to watch the run",
                            always=True)
        self._diagram_graph = None
        if getattr(args, "diagram", None) is not None:
            from anno_drake.viz.diagram_graph import DiagramGraphRecorder

            self._diagram_graph = DiagramGraphRecorder()
            observers.append(self._diagram_graph)
        if trace_period is not None and (args.plots is not None or self.meshcat is not None):
            from anno_drake.viz.arm_trace import ArmTrace

            self.trace = ArmTrace()
            observers.append(self.trace)
        chunk = trace_period if self.trace is not None else DEFAULT_CHUNK
        isatty = getattr(self._stream, "isatty", None)
        self.progress = SimulationProgress(
            stream=self._stream, chunk=chunk, observers=observers,
            enabled=bool(isatty and isatty()) and not args.quiet)

    def Replacements(self) -> dict:
        """The objects named by --use, by role, each checked against its role (a System, or a
        factory the lab can call).

        Raises:
            ValueError: for an unknown role, a repeated one, or a spec that cannot be loaded
                or cannot play its role (the message says which).
        """
        from anno_drake.harness.roles import CheckFactory, LoadReplacement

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
            try:
                CheckFactory(replacements[role], role)
            except ValueError as error:
                raise ValueError(f"--use {item}: {error}") from error
        return replacements

    def Replay(self, time_step: float | None = None):
        """The --replay file as (role, factory), or None without one.

        Args:
            time_step: the plant's step (s), over which the replay holds each command.

        Raises:
            ValueError: for a file that cannot be replayed, or a role --use replaces too.
        """
        path = getattr(self.args, "replay", None)
        if path is None:
            return None
        from anno_drake.arm.station import DEFAULT_TIME_STEP
        from anno_drake.labs.export import ReplayFactory

        role = self.args.lab_roles[0]
        if any(item.partition("=")[0] == role for item in getattr(self.args, "use", [])):
            raise ValueError(f"--replay {path}: plays the {role}, which --use replaces too")
        return role, ReplayFactory(path, role, time_step or DEFAULT_TIME_STEP)

    def Run(self, run, *args, **kwargs):
        """Calls a lab's Run* function with this session's meshcat and progress, and the
        --use replacements as keyword arguments named by their role (`role_arguments` maps a
        role to the Run* function's parameter when the names differ).

        What can go wrong is reported in one line on stderr, with the exit status in `status`
        (see the module docstring): bad input and a failed plan (EXIT_BAD_INPUT), a
        replacement's output out of range (EXIT_ROLE_FAILURE), an exception raised in a
        replacement's own file while the lab is built or run (EXIT_ROLE_ERROR), Ctrl-C
        (EXIT_INTERRUPTED). Any other exception is a fault of the lab and is raised.

        Returns:
            The results, or None when the run could not be made or was stopped; `status` then
            holds the script's exit status and the reason has been printed.
        """
        from anno_drake.harness.roles import (
            FormatRaised,
            RaisedBy,
            ReplacementError,
            ReportAdaptations,
            RoleContractError,
        )
        from anno_drake.harness.watch import RoleFailure, SimulatedTimeOf

        role_arguments = kwargs.pop("role_arguments", {})
        self.status = 0
        replacements = {}
        try:
            replacements = self.Replacements()
            specs = dict(item.split('=', 1) for item in getattr(self.args, "use", []))
            scenario = kwargs.get("scenario")
            replay = self.Replay(scenario.plant_config.time_step if scenario is not None
                                 else None)
            if replay is not None:
                replacements[replay[0]] = replay[1]
                specs[replay[0]] = f"the {replay[1].__qualname__}"
            for role, replacement in replacements.items():
                kwargs[role_arguments.get(role, role)] = replacement
                self._Print(f"{role}: {specs[role]} replaces the built-in")
            with ReportAdaptations(lambda note: self._Print(f"note: {note}")):
                return run(*args, meshcat=self.meshcat, progress=self.progress, **kwargs)
        except KeyboardInterrupt as error:
            time = SimulatedTimeOf(error)
            at = f" at t = {time:.3f} s simulated" if time is not None else ""
            self._Fail(EXIT_INTERRUPTED, f"interrupted{at}. No figures: the run did not finish.")
        except ReplacementError as error:
            replacement = (error.replacement if error.replacement is not None
                           else replacements.get(error.role))
            self._Fail(EXIT_ROLE_ERROR, "error: " + FormatRaised(
                error.role, replacement, error.error, error.when))
        except RoleFailure as error:
            self._Fail(EXIT_ROLE_FAILURE, f"stopped: {error}. No figures: the run did not "
                       "finish.")
        except Exception as error:
            role = RaisedBy(error, replacements)
            if role is not None:
                time = SimulatedTimeOf(error)
                when = (f"at t = {time:.3f} s simulated" if time is not None
                        else "while the lab was built")
                self._Fail(EXIT_ROLE_ERROR, "error: " + FormatRaised(
                    role, replacements[role], error, when))
            elif _IsPlanningError(error):
                self._Fail(EXIT_BAD_INPUT, f"error: planning: {error}")
            elif isinstance(error, (RoleContractError, ValueError)):
                self._Fail(EXIT_BAD_INPUT, f"error: {error}")
            else:
                raise
        return None

    def _Fail(self, status: int, message: str) -> None:
        self.progress.Finish()
        print(message, file=sys.stderr, flush=True)
        self.status = status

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
            The script's exit status: 0; EXIT_INTERRUPTED for Ctrl-C while drawing or at the
            prompt; EXIT_BAD_INPUT when an output checked writable before the run could not be
            written after all (a full disk, a folder removed meanwhile), with one line.
        """
        self.progress.Finish()
        self._Print(report)
        try:
            if self.args.json is not None:
                WriteJson(self.args.json, json_results)
            self._WriteExports(results)
            diagram_written = self._WriteDiagramGraph()
            self._WriteVisuals(make_visuals)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr, flush=True)
            return EXIT_INTERRUPTED
        except OSError as error:
            print(f"error: cannot write {error.filename or 'an output'}: {error.strerror}",
                  file=sys.stderr, flush=True)
            return EXIT_BAD_INPUT
        return 0 if diagram_written else EXIT_BAD_INPUT

    def _WriteExports(self, results: dict) -> None:
        """Writes --export-velocity and --export-trajectory from the results' `commanded`
        (the velocity labs keep it in their run's logs)."""
        outputs = [(path, kind) for path, kind in (
            (getattr(self.args, "export_velocity", None), "velocity_csv"),
            (getattr(self.args, "export_trajectory", None), "trajectory_json")) if path]
        if not outputs:
            return
        from anno_drake.labs.export import COURSE_COMMAND_RATE, ExportCommanded

        commanded = results.get("commanded")
        if commanded is None:
            commanded = getattr(results.get("run"), "commanded", None)
        rate = getattr(self.args, "export_rate", None) or COURSE_COMMAND_RATE
        for path, kind in outputs:
            with _Replacing(path) as partial:
                ExportCommanded(commanded, rate=rate, **{kind: partial})
            what = ("velocity stream for /anno_vel_control" if kind == "velocity_csv"
                    else "JointTrajectory for FollowJointTrajectory")
            self._Print(f"export: {path} ({what}, {rate:g} Hz, "
                        f"{int(commanded.duration * rate + 1e-9) + 1} samples over "
                        f"{commanded.duration:g} s)")
        moving = commanded.EndSpeeds()
        if moving.max() > AT_REST_SPEED:
            joint = int(moving.argmax())
            self._Print(f"note: the arm was still moving when the run ended (joint {joint + 1} "
                        f"at {moving[joint]:.3g} rad/s): the velocity stream's last row stops "
                        "it at once, the trajectory's last point keeps that speed", always=True)

    def _WriteDiagramGraph(self) -> bool:
        """Draws --diagram; False (the reason printed in one line) when dot failed."""
        if self._diagram_graph is None:
            return True
        from anno_drake.viz.diagram_graph import DiagramGraphError

        try:
            path = self._diagram_graph.Write(self.args.diagram)
        except DiagramGraphError as error:
            # (the format and dot itself are checked before the run: only dot failing on the
            # graph comes here, and the other outputs are still written)
            print(f"error: {error}", file=sys.stderr, flush=True)
            return False
        self._Print(f"diagram: {path}")
        return True

    def _WriteVisuals(self, make_visuals) -> None:
        visuals = make_visuals() if make_visuals is not None and self.wants_visuals else None
        if visuals is not None and self.args.plots is not None:
            written = visuals.Plot(self.args.plots)
            self._Print("plots: " + ", ".join(str(path) for path in written))
        if self.meshcat is not None:
            from anno_drake.viz.recording import LIVE_TRAIL_PATH, FinishRecording

            self.meshcat.Delete(LIVE_TRAIL_PATH)
            if visuals is not None:
                visuals.Draw(self.meshcat)
            html = None
            if self.args.record is not None:
                with _Replacing(self.args.record) as partial:
                    FinishRecording(self.meshcat, partial)
                html = self.args.record
            else:
                FinishRecording(self.meshcat, None)
            if html is not None:
                self._Print(f"replay: {html}")
            if self.live:
                self._WaitForEnter()

    def _WaitForEnter(self) -> None:
        self._Print(f"Meshcat: {self.meshcat.web_url()} shows the run and its replay; "
                    "press Enter to exit", always=True)
        try:
            input()
        except (EOFError, KeyboardInterrupt):
            pass  # (Ctrl-C at the prompt ends the script as Enter does)


def VelocityLabMain(description: str, run, report, json_keys, make_visuals, argv=None, *,
                    add_options=None, run_options=None, load=None) -> int:
    """The whole `main` of a velocity lab script (Labs 2 and 4): its options plus --gain, the
    run with an optional --use controller, and the report.

    Args:
        description: the script's docstring, for --help.
        run: the lab's Run* function (takes gain=, controller=, meshcat=, progress=,
            scenario=).
        report: results -> the report text.
        json_keys: the results written by --json.
        make_visuals: results -> the lab's visuals (see `lab_visuals`).
        argv: the arguments (default sys.argv).
        add_options: parser -> None, adds the lab's own options (Lab 4's --fixed-point).
        run_options: parsed arguments -> the keyword arguments they give `run`.
        load: the lab's scenario loader (default `LoadLabScenario`).
    """
    from anno_drake.systems.jacobian_controller import DEFAULT_GAIN

    parser = MakeLabArgumentParser(description, roles=("controller",), exports=True)
    parser.add_argument("--gain", type=float, default=DEFAULT_GAIN, metavar="K",
                        help="feedback gain on the pose error, 1/s (default %(default)s; at "
                             f"least 0, below {MaxGain():g}: K times the controller's "
                             "period must stay below 1)")
    if add_options is not None:
        add_options(parser)
    args = parser.parse_args(argv)
    problem = GainProblem(args.gain)
    if problem:
        parser.error(f"argument --gain: {problem}")
    from anno_drake.arm.scenario import LoadLabScenario

    scenario = LoadScenario(parser, args, load or LoadLabScenario)
    if isinstance(scenario, int):
        return scenario
    session = LabSession(args)
    results = session.Run(run, gain=args.gain, scenario=scenario,
                          **(run_options(args) if run_options is not None else {}))
    if results is None:
        return session.status
    # What the safety stop saw in the run reported (faults, a joint that stopped following).
    events = list(getattr(results.get("run"), "events", []))
    results = {**results, "events": events,
               "safety_stopped": bool(getattr(results.get("run"), "safety_stopped", False))}
    written = {key: results[key] for key in json_keys}
    written.update(events=events, safety_stopped=results["safety_stopped"])
    status = session.Finish(results, report(results) + EventLines(events), written,
                            lambda: make_visuals(results))
    return status or RunStatus(results)


def EventLines(events) -> str:
    """A run's events as lines to add to its report ("" for none)."""
    if not events:
        return ""
    return "\nevents:\n" + "\n".join(
        f"  {event['time']:.3f} s  {event['kind']}: {event['detail']}" for event in events)


def MaxGain() -> float:
    """The velocity labs' largest usable feedback gain, exclusive (1/s): 1 / the built-in
    controller's period."""
    from anno_drake.systems.jacobian_controller import DEFAULT_CONTROL_PERIOD

    return 1.0 / DEFAULT_CONTROL_PERIOD


def GainProblem(gain: float) -> str | None:
    """Why a feedback gain K (1/s) cannot be used by the velocity labs, or None.

    The controller samples the pose error every period h and the arm moves by h times the
    command over it: the error is multiplied by (1 - K h) at each sample. For K h >= 1 it
    changes sign at every sample (for K h >= 2 it grows): the command then chatters between
    the joints' velocity limits and means nothing, so K h must stay below 1.
    """
    from anno_drake.systems.jacobian_controller import DEFAULT_CONTROL_PERIOD

    if not (math.isfinite(gain) and gain >= 0):
        return f"{gain:g} is not a gain: it must be a finite number >= 0 (1/s)"
    if gain * DEFAULT_CONTROL_PERIOD >= 1.0:
        return (f"{gain:g} /s is too large: K times the controller's period "
                f"({DEFAULT_CONTROL_PERIOD:g} s) is {gain * DEFAULT_CONTROL_PERIOD:g}, and it "
                "must stay below 1, else the error overshoots at every sample and the command "
                f"chatters between the velocity limits (usable: 0 <= K < {MaxGain():g})")
    return None


def _IsPlanningError(error: BaseException) -> bool:
    # Only Lab 5 plans; its planner module is not imported for the other labs.
    planner = sys.modules.get("anno_drake.bell.planner")
    return planner is not None and isinstance(error, getattr(planner, "PlanningError", ()))


class _Replacing:
    """A temporary path beside `path` to write to, moved onto `path` once written, so that a
    failure part way leaves no truncated file; the folders are made as needed."""

    def __init__(self, path: Path):
        self._path = Path(path)

    def __enter__(self) -> Path:
        self._path.parent.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(dir=self._path.parent, prefix=f".{self._path.name}.",
                                        suffix=self._path.suffix)
        os.close(handle)
        self._partial = Path(name)
        return self._partial

    def __exit__(self, kind, value, traceback) -> bool:
        if kind is None:
            mode = self._path.stat().st_mode & 0o777 if self._path.exists() else None
            os.replace(self._partial, self._path)
            os.chmod(self._path, mode if mode is not None else 0o666 & ~_umask())
        else:
            self._partial.unlink(missing_ok=True)
        return False


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def RunScript(main, argv=None) -> int:
    """Runs a script's `main(argv)`; Ctrl-C outside a run (while loading, planning or
    drawing) ends it with one line and EXIT_INTERRUPTED instead of a traceback."""
    try:
        return main(argv)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED


def _to_builtin(value):
    import numpy as np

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
    """Writes results (numpy arrays allowed) as JSON, creating the folder if needed; the file
    is written whole or not at all (through a temporary file beside it)."""
    text = json.dumps(_to_builtin(results), indent=2) + "\n"
    with _Replacing(Path(path)) as partial:
        partial.write_text(text)
