"""One case of a sweep: a lab run in a child process, as a user would start it, and its record.

`RunCase` starts `python diagrams/<lab script> --quiet --json FILE` with the case's options in
a child process of its own (its own session, so that a timeout kills its whole process group),
under an address-space limit (RLIMIT_AS) and a wall-time limit, and turns what happened into a
`CaseResult`: the lab's exit status read as a kind ("ok", "collided", ...), the last line of its
errors, the child's wall time and the lab's JSON. The record is written atomically to
`out_dir/cases/<case_id>.json`, so a folder of them is the sweep's progress: a case whose file
is there is done.

The child is started through a few lines of Python run with `-S` that set the limit, ask Linux
to kill the child when the thread that started it dies (so that a worker that is shut down or
lost leaves no lab running), and exec the lab. Doing that in the child itself rather than in a
`preexec_fn` keeps Python code out of the fork of a process with threads (a Dask worker).

A case's id is a hash of everything that decides its run: the lab, the options, the contents
of the scenario file, the realism profile's file and each replacement's file (so an edited file
runs again), and the package's version. It leaves out the label, which is for tables only, and
the code a replacement file imports from elsewhere.
"""

import dataclasses
import hashlib
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

# The repository the package lives in: the labs' scripts and models are read from it, and the
# child runs there, so relative paths in a case are relative to it.
REPOSITORY_ROOT = Path(__file__).resolve().parent.parent.parent

LAB_SCRIPTS = {
    "lab1": "diagrams/lab1_kinematics.py",
    "lab2": "diagrams/lab2_velocity.py",
    "lab3": "diagrams/lab3_trajectory.py",
    "lab4": "diagrams/lab4_fixed_point.py",
    "lab5": "diagrams/lab5_bell.py",
}

# The labs' exit statuses (anno_drake.cli's EXIT_*, which this layer sits below) as kinds.
EXIT_KINDS = {
    0: "ok",
    2: "bad_input",
    3: "role_failed",
    4: "role_failed",
    5: "collided",
    6: "safety_stop",
}
# Every kind a case can end as: the exit statuses', a time limit or a memory limit reached, a
# signal, and anything else ("error": another exit status, or the case could not be run).
KINDS = ("ok", "collided", "safety_stop", "bad_input", "role_failed", "timeout", "memory",
         "crashed", "error")
# Kinds whose run finished and wrote the lab's JSON.
FINISHED_KINDS = ("ok", "collided", "safety_stop")

DEFAULT_TIME_LIMIT_S = 600.0
DEFAULT_MEMORY_LIMIT_MB = 4000
# pydrake and a lab need a few hundred MB of address space before they do anything.
MIN_MEMORY_LIMIT_MB = 500
ID_LENGTH = 16
_REASON_LENGTH = 300

# What a child's errors say when it ran out of memory: Python's MemoryError (numpy's
# _ArrayMemoryError is one), C++'s std::bad_alloc, or the C library's ENOMEM.
_MEMORY_SIGNS = ("MemoryError", "bad_alloc", "Cannot allocate memory", "out of memory")

# Run with `python -S -c`: argv is [limit in bytes, the parent's pid, program, arguments...].
_LAUNCHER = """\
import os, resource, sys
limit = int(sys.argv[1])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
try:
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, 9)  # PR_SET_PDEATHSIG, SIGKILL (Linux)
except Exception:
    pass
if os.getppid() != int(sys.argv[2]):
    sys.exit(1)  # the starter died before the request above was in place
os.execv(sys.argv[3], sys.argv[3:])
"""


@dataclass
class SweepCase:
    """One lab run of a sweep: the options it is started with.

    Attributes:
        lab: "lab1" ... "lab5".
        scenario: a scenario YAML file (the script's --scenario); relative to the repository.
        scenario_text: YAML laid on the scenario, in order (each a --scenario-text).
        realism: a realism profile's name or a YAML file (--realism).
        seed: the realism profile's seed (--seed).
        use: ROLE -> SPEC, each given as --use ROLE=SPEC (SPEC `file.py:Name` or
            `package.module:Name`; a file relative to the repository).
        label: a name for the tables only; not part of the case's id.
    """

    lab: str
    scenario: str | None = None
    scenario_text: list[str] = field(default_factory=list)
    realism: str | None = None
    seed: int | None = None
    use: dict[str, str] = field(default_factory=dict)
    label: str = ""

    def __post_init__(self):
        if self.lab not in LAB_SCRIPTS:
            raise ValueError(f"lab must be one of {', '.join(LAB_SCRIPTS)}, got {self.lab!r}")
        if self.seed is not None and (isinstance(self.seed, bool)
                                      or not isinstance(self.seed, int)):
            raise ValueError(f"seed must be a whole number, got {self.seed!r}")
        if isinstance(self.scenario_text, str):
            raise ValueError("scenario_text must be a list of YAML texts, got one string "
                             f"{self.scenario_text!r}")
        for role, spec in self.use.items():
            if not isinstance(spec, str) or ":" not in spec:
                raise ValueError(f"use[{role!r}] must be 'file.py:Name' or 'module:Name', "
                                 f"got {spec!r}")

    def Arguments(self) -> list[str]:
        """The script's options for this case, after `--quiet --json FILE`."""
        arguments = []
        if self.scenario is not None:
            arguments += ["--scenario", str(self.scenario)]
        for text in self.scenario_text:
            arguments += ["--scenario-text", text]
        if self.realism is not None:
            arguments += ["--realism", self.realism]
        if self.seed is not None:
            arguments += ["--seed", str(self.seed)]
        for role, spec in self.use.items():
            arguments += ["--use", f"{role}={spec}"]
        return arguments

    def case_id(self) -> str:
        """A short hash of everything that decides the run (see the module docstring)."""
        identity = {
            "version": _PackageVersion(),
            "lab": self.lab,
            "scenario": _FileIdentity(self.scenario),
            "scenario_text": list(self.scenario_text),
            "realism": _RealismIdentity(self.realism),
            "seed": self.seed,
            "use": {role: _ReplacementIdentity(spec) for role, spec in sorted(self.use.items())},
        }
        text = json.dumps(identity, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:ID_LENGTH]

    def Describe(self) -> str:
        """The label, or the options when there is none (for tables and messages)."""
        return self.label or " ".join([self.lab, *self.Arguments()])

    @staticmethod
    def FromJson(data: dict) -> "SweepCase":
        """The case a CaseResult's JSON holds."""
        return SweepCase(**data)


def _PackageVersion() -> str:
    """The installed project's version (read here: the package's own `__version__` is in the
    top layer, which this one may not import)."""
    try:
        return metadata.version("anno-drake")
    except metadata.PackageNotFoundError:
        return "not installed"


def _InRepository(path: str) -> Path:
    path = Path(path).expanduser()
    return path if path.is_absolute() else REPOSITORY_ROOT / path


def _FileIdentity(path: str | None):
    """A path and the hash of its contents (None when there is no file to read)."""
    if path is None:
        return None
    try:
        digest = hashlib.sha256(_InRepository(path).read_bytes()).hexdigest()
    except OSError:
        digest = None  # (the lab will say what is wrong with it)
    return [str(path), digest]


def _RealismIdentity(realism: str | None):
    if realism is None:
        return None
    if realism.endswith((".yaml", ".yml")) or "/" in realism:
        return _FileIdentity(realism)
    profile = REPOSITORY_ROOT / "models" / "realism" / f"{realism}.yaml"
    return [realism, _FileIdentity(str(profile))[1]]


def _ReplacementIdentity(spec: str):
    """A replacement's spec and the hash of the file it names (a module: its source file, when
    it is one of the repository's)."""
    target = spec.rsplit(":", 1)[0]
    if target.endswith(".py") or "/" in target:
        return [spec, _FileIdentity(target)[1]]
    relative = Path(*target.split("."))
    for candidate in (relative.with_suffix(".py"), relative / "__init__.py"):
        if (REPOSITORY_ROOT / candidate).is_file():
            return [spec, _FileIdentity(str(candidate))[1]]
    return [spec, None]


@dataclass
class CaseResult:
    """What became of a case.

    Attributes:
        case: the case.
        case_id: its id (`SweepCase.case_id`).
        status: one of KINDS: "ok", "collided" (exit status 5), "safety_stop" (6), "bad_input"
            (2), "role_failed" (3, 4), "timeout", "memory", "crashed" (killed by a signal),
            "error" (anything else).
        exit_code: the child's exit status (negative: the signal that killed it; None when it
            was not started).
        reason: one line: why it failed (the last line of the child's errors, or the limit it
            reached); empty for "ok".
        wall_s: the child's wall time, s.
        result: the lab's --json output, when it wrote one.
    """

    case: SweepCase
    case_id: str
    status: str
    exit_code: int | None
    reason: str
    wall_s: float
    result: dict | None = None

    def to_json(self) -> dict:
        """The record as JSON values (what `out_dir/cases/<case_id>.json` holds)."""
        return {
            "case": dataclasses.asdict(self.case),
            "case_id": self.case_id,
            "status": self.status,
            "exit_code": self.exit_code,
            "reason": self.reason,
            "wall_s": self.wall_s,
            "result": self.result,
        }

    @staticmethod
    def FromJson(data: dict) -> "CaseResult":
        """The record `to_json` wrote."""
        values = dict(data)
        values["case"] = SweepCase.FromJson(values["case"])
        return CaseResult(**values)

    @property
    def failed(self) -> bool:
        """Whether the case did not end "ok"."""
        return self.status != "ok"


def CasePath(out_dir: Path, case_id: str) -> Path:
    """Where a case's record is written."""
    return Path(out_dir) / "cases" / f"{case_id}.json"


def ReadCaseResult(out_dir: Path, case_id: str) -> CaseResult | None:
    """A case's record from an earlier run, or None when there is none (or it is unreadable,
    e.g. written by another version of this module: the case then runs again)."""
    path = CasePath(out_dir, case_id)
    try:
        result = CaseResult.FromJson(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError, KeyError):
        return None
    return result if result.case_id == case_id else None


def WriteJsonAtomically(path: Path, data) -> None:
    """Writes JSON so that a reader sees the whole file or none (a crash leaves no half)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(data, indent=1, allow_nan=True) + "\n")
    os.replace(temporary, path)


def _LastLine(text: str) -> str:
    """The child's last error line: the lab's own one-line error ("error: ...", "stopped:
    ...", or the script's "prog: error: ...") when there is one (the lines under it are the
    user's frames), else its last line."""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if not lines:
        return ""
    errors = [line for line in lines if re.match(r"^(\S+: )?(error|stopped):", line)]
    line = (errors or lines)[-1]
    return line if len(line) <= _REASON_LENGTH else line[:_REASON_LENGTH - 3] + "..."


def _SignalName(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f"signal {number}"


def _Classify(exit_code: int, errors: str, timed_out: bool, time_limit_s: float,
              memory_limit_mb: int) -> tuple[str, str]:
    """(status, reason) from how the child ended."""
    last = _LastLine(errors)
    if timed_out:
        return "timeout", f"still running after the time limit of {time_limit_s:g} s (killed)"
    if exit_code != 0 and any(sign in errors for sign in _MEMORY_SIGNS):
        return "memory", (f"ran out of memory under the limit of {memory_limit_mb} MB: "
                          f"{last}").rstrip(": ")
    if exit_code < 0:
        name = _SignalName(-exit_code)
        return "crashed", f"killed by {name}" + (f": {last}" if last else "")
    kind = EXIT_KINDS.get(exit_code)
    if kind is None:
        return "error", f"exit status {exit_code}" + (f": {last}" if last else "")
    return kind, "" if kind == "ok" else last


def CheckLimits(time_limit_s: float, memory_limit_mb: int) -> None:
    """Refuses a time limit that is not a positive number and a memory limit below the least
    pydrake needs, with a ValueError naming the value."""
    if isinstance(time_limit_s, bool) or not isinstance(time_limit_s, (int, float)) or not (
            math.isfinite(time_limit_s) and time_limit_s > 0):
        raise ValueError(f"time_limit_s must be a positive number of seconds, "
                         f"got {time_limit_s!r}")
    if isinstance(memory_limit_mb, bool) or not isinstance(memory_limit_mb, int) or (
            memory_limit_mb < MIN_MEMORY_LIMIT_MB):
        raise ValueError(f"memory_limit_mb must be a whole number of MB, at least "
                         f"{MIN_MEMORY_LIMIT_MB} (pydrake's own need), got {memory_limit_mb!r}")


def RunCase(case: SweepCase, out_dir: Path, *, time_limit_s: float = DEFAULT_TIME_LIMIT_S,
            memory_limit_mb: int = DEFAULT_MEMORY_LIMIT_MB) -> CaseResult:
    """Runs one case's lab script in a child process and records what became of it.

    The child is `python diagrams/<lab>.py --quiet --json FILE` plus the case's options, run in
    the repository with this interpreter. Its output goes to `out_dir/logs/<case_id>.log`; the
    record to `out_dir/cases/<case_id>.json` (written atomically).

    Args:
        case: the case.
        out_dir: the sweep's output folder (on a filesystem the worker shares).
        time_limit_s: wall seconds after which the child's process group is killed.
        memory_limit_mb: the child's address-space limit (RLIMIT_AS), MB.

    Returns:
        The case's record.

    Raises:
        ValueError: a limit that is not a positive number (at least MIN_MEMORY_LIMIT_MB).
    """
    CheckLimits(time_limit_s, memory_limit_mb)
    out_dir = Path(out_dir).resolve()
    case_id = case.case_id()
    json_path = out_dir / "runs" / f"{case_id}.json"
    log_path = out_dir / "logs" / f"{case_id}.log"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.unlink(missing_ok=True)
    script = REPOSITORY_ROOT / LAB_SCRIPTS[case.lab]
    command = [sys.executable, "-S", "-c", _LAUNCHER, str(memory_limit_mb << 20),
               str(os.getpid()), sys.executable, str(script), "--quiet", "--json",
               str(json_path), *case.Arguments()]
    timed_out = False
    start = time.monotonic()
    with open(log_path, "w+b") as log:
        process = subprocess.Popen(command, cwd=REPOSITORY_ROOT, stdin=subprocess.DEVNULL,
                                   stdout=log, stderr=subprocess.STDOUT,
                                   start_new_session=True)
        try:
            exit_code = process.wait(timeout=time_limit_s)
        except subprocess.TimeoutExpired:
            timed_out = True
        finally:
            # Whatever stopped the wait (the time limit, Ctrl-C, a worker shutting down), no part
            # of the case may go on running.
            if process.returncode is None:
                _KillGroup(process)
        exit_code = process.wait()
        wall_s = time.monotonic() - start
        log.seek(0)
        errors = log.read().decode("utf-8", "replace")
    status, reason = _Classify(exit_code, errors, timed_out, time_limit_s, memory_limit_mb)
    lab_json = None
    if json_path.exists():
        try:
            lab_json = json.loads(json_path.read_text())
        except ValueError as error:
            status, reason = "error", f"the lab's JSON is not readable: {error}"
        json_path.unlink()
    elif status in FINISHED_KINDS:
        status, reason = "error", f"exit status {exit_code} but the lab wrote no JSON"
    result = CaseResult(case=case, case_id=case_id, status=status, exit_code=exit_code,
                        reason=reason, wall_s=wall_s, result=lab_json)
    WriteJsonAtomically(CasePath(out_dir, case_id), result.to_json())
    return result


def _KillGroup(process: subprocess.Popen) -> None:
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
