"""The `anno-drake` command: the labs, the report and the benchmarks under one name.

    anno-drake lab1 ... lab5 [OPTIONS]   one lab (`anno-drake lab3 --help` for its options)
    anno-drake report [RESULTS]          the report across the labs, from their --json files
    anno-drake bench [OPTIONS]           the speed figures
    anno-drake sweep SWEEP.yaml [OPT]    a lab over a sweep file's cases, on Dask
    anno-drake grade SUBMISSION [OPT]    a submission (or a class) on a rubric, for Gradescope
    anno-drake teleop [OPTIONS]          jog the arm in Meshcat
    anno-drake --version

Each subcommand runs one of the project's scripts (`diagrams/lab1_kinematics.py` ...,
`diagrams/report.py`, `diagrams/sweep.py`, `diagrams/grade.py`, `benchmarks/run_benchmarks.py`)
with the arguments that follow it, so its options, its messages and its exit status are the
script's. The scripts live in the source tree beside the package, which is why the project is
installed from a clone (`pip install -e .`), as it is for its models. A subcommand that is a
module of the package (`teleop`, in `anno_drake.viz.teleop`) is imported only when it is asked
for, and listed only when its module is there.

The command's own exit statuses: 0 after --help or --version; 2 for a subcommand or an option
it does not know; 1 when the scripts' source tree is not where the package is; otherwise the
subcommand's (130 for Ctrl-C).
"""

import difflib
import importlib
import importlib.util
import inspect
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

from anno_drake.cli import EXIT_BAD_INPUT, EXIT_INTERRUPTED

PROG = "anno-drake"
# The source tree the package was installed from (editable): the scripts are beside it.
SOURCE_TREE = Path(__file__).resolve().parent.parent
EXIT_NO_SOURCE_TREE = 1


@dataclass(frozen=True)
class Subcommand:
    """One subcommand of `anno-drake`.

    Attributes:
        name: what is typed after `anno-drake`.
        summary: one line for the command's --help.
        script: the script it runs, relative to the source tree (its `main(argv)`, or a
            `main()` that reads `sys.argv`).
        module: instead of a script, a module of the package with `main(argv)`.
    """

    name: str
    summary: str
    script: str | None = None
    module: str | None = None

    def available(self) -> bool:
        """Whether it is there to run (a module subcommand only once its module exists)."""
        if self.module is None:
            return True
        relative = Path(*self.module.split(".")[1:]).with_suffix(".py")
        return (Path(__file__).resolve().parent / relative).exists()


SUBCOMMANDS = (
    Subcommand("lab1", "Lab 1: forward and inverse kinematics on the simulated arm",
               script="diagrams/lab1_kinematics.py"),
    Subcommand("lab2", "Lab 2: the ee along a straight line at a set speed, by the Jacobian",
               script="diagrams/lab2_velocity.py"),
    Subcommand("lab3", "Lab 3: a joint trajectory through four waypoints, within the limits",
               script="diagrams/lab3_trajectory.py"),
    Subcommand("lab4", "Lab 4: the tool turning about a fixed point, by the Jacobian",
               script="diagrams/lab4_fixed_point.py"),
    Subcommand("lab5", "Lab 5: ring the bell around an obstacle as often as the limits allow",
               script="diagrams/lab5_bell.py"),
    Subcommand("report", "the report across the labs, from the figures their --json wrote",
               script="diagrams/report.py"),
    Subcommand("bench", "the speed figures: kinematics, IK and every lab's real-time factor",
               script="benchmarks/run_benchmarks.py"),
    Subcommand("sweep", "a lab over many scenarios, profiles, seeds and replacements, on Dask",
               script="diagrams/sweep.py"),
    Subcommand("grade", "a submission, or a folder of them, run on a rubric and scored for "
               "Gradescope", script="diagrams/grade.py"),
    Subcommand("teleop", "jog the arm in Meshcat with joint and ee pose sliders",
               module="anno_drake.viz.teleop"),
)


def Available() -> dict[str, Subcommand]:
    """The subcommands there are to run, by name, in the order --help lists them."""
    return {command.name: command for command in SUBCOMMANDS if command.available()}


def Usage() -> str:
    """The command's --help: what it is, the subcommands with one line each, the options."""
    commands = Available()
    width = max(len(name) for name in commands)

    def Paragraph(text: str) -> list[str]:
        return textwrap.wrap(text, width=79)

    return "\n".join([
        f"usage: {PROG} SUBCOMMAND [ARGUMENTS ...]",
        "",
        *Paragraph("The PROBOT Anno arm and a robotics course's five labs, simulated in Drake. "
                   "Each subcommand takes the arguments that follow it; "
                   f"'{PROG} SUBCOMMAND --help' lists them."),
        "",
        "subcommands:",
        *(f"  {name.ljust(width)}  {command.summary}" for name, command in commands.items()),
        "",
        "options:",
        "  -h, --help  show this list and exit",
        "  --version   print the version and exit",
        "",
        *Paragraph("exit status: the subcommand's (see its --help); 2 an unknown subcommand "
                   "or option; 1 no source tree beside the package (install from a clone: "
                   "pip install -e .)."),
        "",
        *Paragraph("The labs, what they measure and the original reports they are compared "
                   "with: docs/README.md."),
    ])


def _Version() -> str:
    from anno_drake import __version__

    return __version__


def _Error(message: str, status: int = EXIT_BAD_INPUT) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr, flush=True)
    return status


def _Unknown(word: str) -> int:
    names = list(Available())
    if word.startswith("-"):
        return _Error(f"unknown option {word!r}: options go after the subcommand, e.g. "
                      f"'{PROG} lab1 {word}' (see {PROG} --help)")
    close = difflib.get_close_matches(word, names, n=1)
    guess = f" (did you mean {close[0]!r}?)" if close else ""
    return _Error(f"unknown subcommand {word!r}{guess}; the subcommands are "
                  f"{', '.join(names)} (see {PROG} --help)")


def _ExitStatus(code) -> int:
    """An exit status from what a script's main returned or passed to sys.exit."""
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr, flush=True)  # (sys.exit("message") prints and exits 1)
    return 1


def _LoadScript(path: Path):
    name = f"anno_drake_{path.parent.name}_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # (dataclasses and pickling look a class's module up there)
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def _Run(command: Subcommand, argv: list[str]) -> int:
    """Runs a subcommand as if its script had been started with `argv`."""
    prog = f"{PROG} {command.name}"
    if command.module is not None:
        main = importlib.import_module(command.module).main
        folder = None
    else:
        path = SOURCE_TREE / command.script
        if not path.is_file():
            return _Error(
                f"{command.name} runs {command.script} of the project's source tree, and there "
                f"is no {path}: install anno-drake from a clone of its repository with "
                "pip install -e . (the scripts and models stay in the clone)",
                EXIT_NO_SOURCE_TREE)
        folder = str(path.parent)
    saved_argv, saved_path = sys.argv, list(sys.path)
    # As `python script.py` does: argparse names the program after argv[0], and a script may
    # import the modules beside it (the benchmarks do).
    sys.argv = [prog, *argv]
    if folder is not None:
        sys.path.insert(0, folder)
    try:
        if command.module is None:
            main = _LoadScript(path).main
        try:
            parameters = inspect.signature(main).parameters
        except (TypeError, ValueError):
            parameters = {"argv": None}
        if not parameters:
            return _ExitStatus(main())  # (a main that reads sys.argv itself)
        extra = {"prog": prog} if "prog" in parameters else {}
        return _ExitStatus(main(list(argv), **extra))
    except SystemExit as exit:
        return _ExitStatus(exit.code)
    finally:
        sys.argv = saved_argv
        sys.path[:] = saved_path


def _Interrupted(error: BaseException) -> bool:
    """Whether an exception is Ctrl-C, or came from it (an extension interrupted while it
    loads raises ImportError from the KeyboardInterrupt)."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, KeyboardInterrupt):
            return True
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return False


def main(argv: list[str] | None = None) -> int:
    """The `anno-drake` console script.

    Args:
        argv: the arguments after the program's name (default `sys.argv[1:]`).

    Returns:
        The exit status (see the module docstring).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(Usage())
        return 0
    if argv[0] == "--version":
        print(f"{PROG} {_Version()}")
        return 0
    command = Available().get(argv[0])
    if command is None:
        return _Unknown(argv[0])
    try:
        return _Run(command, argv[1:])
    except BaseException as error:
        if not _Interrupted(error):
            raise
        print("interrupted", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
