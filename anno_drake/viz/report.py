"""The report across the labs: each lab's figures, read from its JSON, beside the original
report's ("the seed") and, where it has them, the course's other report (both described in
docs/original-reports.md).

`make run` writes every lab's JSON into results/ and then `diagrams/report.py`, which prints
`ReportTable` and writes `results/report.md` (the same table in Markdown, the plots found
beside the JSON shown in the page, lab by lab, and links to the replays).
"""

import functools
import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from anno_drake.arm.realism import LoadRealism
from anno_drake.arm.station import MakeArmControlPlant
from anno_drake.bell.safety import STOP_KINDS
from anno_drake.labs.lab1_kinematics import (
    SEED_FK_POSITION_ERRORS,
    SEED_IK_POSITION_ERRORS,
    SEED_MAX_ORIENTATION_ERROR,
)
from anno_drake.labs.lab2_velocity import (
    SEED_ACTUAL_ERROR,
    SEED_REPORTED_ERROR,
    SEED_SIMULATED_STOP,
)
from anno_drake.labs.lab3_trajectory import SEED_ERRORS, SEED_SPEEDS
from anno_drake.labs.lab4_fixed_point import SEED_MAX_DRIFT
from anno_drake.labs.lab5_bell import OTHER_REPORT_STRIKES, SEED_STRIKES, STRIKE_BOUND
from anno_drake.systems.jacobian_controller import DEFAULT_GAIN
from anno_drake.viz.table import FormatTable

# The JSON file of each lab, as `make run` names them (after the scripts).
LAB_FILES = {
    "Lab 1": "lab1_kinematics.json",
    "Lab 2": "lab2_velocity.json",
    "Lab 3": "lab3_trajectory.json",
    "Lab 4": "lab4_fixed_point.json",
    "Lab 5": "lab5_bell.json",
}
HEADER = ["lab", "metric", "this simulation", "seed", "other report"]
# Lab 5: the seed reached the bell within 3.2 mm; the course's other report had each
# point within 2 mm and quintic segments of 2.79 s.
SEED_STRIKE_DISTANCE = 3.2e-3
OTHER_REPORT_POINT_ERROR = 2e-3
OTHER_REPORT_SEGMENT = 2.79
NONE = "-"
# Lab 1, IK target 1: the position the seed lists as reached, and the target. Its arithmetic
# gave 1.1e-3 m; the distance between the two is 1.1e-4 m.
SEED_IK1_TARGET = (0.2, 0.2, 0.2007)
SEED_IK1_REACHED = (0.199957, 0.199950, 0.200793)
# The plots of each lab, in the order report.md shows them (the rest follow, by name).
PLOT_ORDER = ["joints", "ee_path", "tool_path", "errors", "clearance", "strikes"]


def _join(values, fmt: str) -> str:
    return " / ".join(format(value, fmt) for value in values)


def _point(values) -> str:
    return "(" + ", ".join(f"{value:.6f}" for value in values) + ")"


def SeedIk1Distance() -> float:
    """The distance between the seed's IK target 1 and the position it lists as reached (m)."""
    return math.dist(SEED_IK1_TARGET, SEED_IK1_REACHED)


def _seed_ik_errors() -> str:
    first, *rest = SEED_IK_POSITION_ERRORS
    return (f"{first:.1e} (its coordinates give {SeedIk1Distance():.1e}) / "
            + _join(rest, ".1e"))


def _lab1_rows(data: dict) -> list[list[str]]:
    orientation = max(entry["orientation_error"] for entry in data["fk"] + data["ik"])
    return [
        ["FK ee position error, groups 1/2/3 (m)",
         _join([entry["position_error"] for entry in data["fk"]], ".1e"),
         _join(SEED_FK_POSITION_ERRORS, ".1e"), NONE],
        ["IK reached-position error, targets 1/2/3 (m)",
         _join([entry["position_error"] for entry in data["ik"]], ".1e"),
         _seed_ik_errors(), NONE],
        ["largest orientation error (rad)", f"{orientation:.1e}",
         f"{SEED_MAX_ORIENTATION_ERROR:.1e}", NONE],
    ]


def _lab2_rows(data: dict) -> list[list[str]]:
    return [
        ["ee stop error (m)", f"{data['stop_error']:.2e}",
         f"{SEED_ACTUAL_ERROR:.2e} (it reported {SEED_REPORTED_ERROR:.0e})", NONE],
        ["ee stop (m)", _point(data["simulated_stop"]), _point(SEED_SIMULATED_STOP), NONE],
        ["largest deviation from the line (m)", f"{data['max_path_deviation']:.2e}", NONE,
         NONE],
    ]


def _lab3_rows(data: dict) -> list[list[str]]:
    points = data["waypoints"]
    return [
        ["ee position error at points 2/3/4 (m)",
         _join([entry["error"] for entry in points], ".2e"), _join(SEED_ERRORS, ".2e"), NONE],
        ["ee speed through points 2/3 (m/s)",
         _join([entry["speed"] for entry in points[:2]], ".3f"), _join(SEED_SPEEDS, ".3f"),
         NONE],
        ["trajectory duration (s)", f"{data['duration']:.3f}", NONE, NONE],
    ]


def _lab4_rows(data: dict) -> list[list[str]]:
    return [
        ["largest drift of the ee from the fixed point (m)", f"{data['max_drift']:.2e}",
         f"{SEED_MAX_DRIFT:.2e}", NONE],
        ["largest rotation from the start (deg)", f"{data['rotation_deg']:.1f}",
         ">= 40 (the task)", NONE],
    ]


def _clearance(data: dict, key: str) -> str:
    # A figure at the monitor's range means no pair came closer: the true one is at least that.
    value = data[key]
    monitor_range = data.get("monitor_range")
    if monitor_range is not None and value >= monitor_range:
        return f">= {monitor_range:.3f}"
    return f"{value:.4f}"


def _lab5_rows(data: dict) -> list[list[str]]:
    duration = data.get("duration", 100.0)
    errors = data["strike_errors"]
    # Each scene against its own bound; the seed's figures are for the default scene, whose
    # bound is STRIKE_BOUND.
    bound = data.get("strike_bound")
    scene_bound = NONE if bound is None else f"at most {bound} in this scene"
    rows = [
        [f"strikes in {duration:g} s ({scene_bound} under its limits)",
         str(data["strikes"]), f"{SEED_STRIKES} (default scene, at most {STRIKE_BOUND})",
         str(OTHER_REPORT_STRIKES)],
        ["largest strike distance from the bell centre (m)",
         f"{max(errors):.1e}" if errors else NONE, f"{SEED_STRIKE_DISTANCE:.1e}",
         f"<= {OTHER_REPORT_POINT_ERROR:.0e} (every point)"],
        ["B -> bell swing (s)", f"{data['cycle_time'] / 2:.4f}", NONE,
         f"{OTHER_REPORT_SEGMENT} (a quintic segment)"],
        ["least clearance to the obstacle (m)", _clearance(data, "min_clearance"), NONE, NONE],
        ["collisions (monitor samples in penetration)", str(data["collisions"]), NONE, NONE],
    ]
    if "least_clearance" in data:
        rows.insert(-1, ["least clearance, every monitored pair (m)",
                         _clearance(data, "least_clearance"), NONE, NONE])
    for pair in data.get("collided_pairs", []):
        rows.append([f"collided: {' - '.join(pair['pair'])} (first at {pair['first_time']:.2f} "
                     "s)", f"deepest {pair['max_depth']:.4f} m", NONE, NONE])
    return rows


_ROWS = {"Lab 1": _lab1_rows, "Lab 2": _lab2_rows, "Lab 3": _lab3_rows, "Lab 4": _lab4_rows,
         "Lab 5": _lab5_rows}


class ReportError(ValueError):
    """A lab's JSON cannot be read as its figures; the message names the file and what is
    wrong (not JSON, not an object, a missing key, a value of the wrong kind)."""


def _ReadJson(path: Path, lab: str) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ReportError(f"{path}: cannot be read: {error.strerror}") from error
    except UnicodeDecodeError as error:
        raise ReportError(f"{path}: not text (UTF-8): {error.reason} at byte "
                          f"{error.start}") from error
    except json.JSONDecodeError as error:
        raise ReportError(f"{path}: not JSON: {error.msg} at line {error.lineno} column "
                          f"{error.colno}") from error
    except RecursionError as error:
        raise ReportError(f"{path}: not JSON figures: nested too deeply") from error
    if not isinstance(data, dict):
        raise ReportError(f"{path}: expected the figures of {lab} as a JSON object, got a "
                          f"{type(data).__name__}")
    return data


def _Figures(path: Path, lab: str, read: Callable[[dict], object], data: dict | None = None):
    """read(the lab's JSON), its errors turned into a ReportError naming the file."""
    if data is None:
        data = _ReadJson(path, lab)
    try:
        return read(data)
    except KeyError as error:
        raise ReportError(f"{path}: missing key {error.args[0]!r} for {lab}") from error
    except (TypeError, ValueError, IndexError, AttributeError) as error:
        raise ReportError(f"{path}: not the figures of {lab}: a value of the wrong kind "
                          f"({error})") from error


def _ReadFigures(path: Path, lab: str) -> list[list[str]]:
    return _Figures(path, lab, _ROWS[lab])


def ReportRows(results_dir: Path) -> list[list[str]]:
    """One row per figure: [lab, metric, this simulation, seed, other report]. A lab whose JSON
    is missing gets one row saying so.

    Raises:
        ReportError: for a JSON file that is not the lab's figures, naming the file.
    """
    rows = []
    for lab, filename in LAB_FILES.items():
        path = Path(results_dir) / filename
        if not path.exists():
            rows.append([lab, f"not run ({filename} missing)", NONE, NONE, NONE])
            continue
        rows.extend([lab] + row for row in _ReadFigures(path, lab))
    return rows


def ReportTable(results_dir: Path) -> str:
    """The report as a plain-text table."""
    return FormatTable(HEADER, ReportRows(results_dir))


def _markdown_table(header, rows) -> str:
    def line(cells):
        return "| " + " | ".join(str(cell).replace("|", "\\|") for cell in cells) + " |"

    return "\n".join([line(header), line(["---"] * len(header))] + [line(row) for row in rows])


def _PlotLab(image: Path) -> str:
    """"Lab N" for a plot named labN_..., else "Other plots"."""
    stem = image.stem
    if stem.startswith("lab") and stem[3:4].isdigit():
        return f"Lab {stem[3]}"
    return "Other plots"


def _PlotKey(image: Path):
    lab = _PlotLab(image)
    kind = image.stem.split("_", 1)[1] if "_" in image.stem else image.stem
    order = PLOT_ORDER.index(kind) if kind in PLOT_ORDER else len(PLOT_ORDER)
    return (lab == "Other plots", lab, order, image.name, str(image))


def _MarkdownPath(target: str) -> str:
    # A path with spaces or parentheses is written in angle brackets, as CommonMark allows.
    return f"<{target}>" if any(c in target for c in " ()<>") else target


def _ComparisonMarkdown(results_dir: Path) -> list[str]:
    figures = ProfileFigures(results_dir)
    parts = [
        "Each lab's headline figures on the ideal arm and under the realism profiles "
        "(docs/realism.md: `course` the course's Gazebo, `servo` the vendor's PID gains), read "
        "from `<lab>.json` and `<lab>_<profile>.json`, beside the original report's, which "
        "ran in Gazebo. A run that the safety stop ended or that collided still has its "
        "figures; the last row of each lab says how it ended.",
        "",
        _markdown_table(ComparisonHeader(figures), ComparisonRows(figures)),
    ]
    missing = MissingLines(figures)
    if missing:
        parts += [""] + [f"- {line}" for line in missing]
    for paragraph in ComparisonParagraphs(figures):
        parts += ["", paragraph]
    return parts


def WriteReport(results_dir: Path, path: Path | None = None) -> Path:
    """Writes the report as Markdown (default results_dir/report.md) and returns its path."""
    results_dir = Path(results_dir)
    path = Path(path) if path is not None else results_dir / "report.md"
    parts = [
        "# anno-drake: the five labs against the original report",
        "",
        "Each figure is this simulation's, read from the lab's JSON, beside the original "
        "report's (\"seed\") and, where it has one, the course's other report's; "
        "docs/original-reports.md says what the two reports are, and each lab's page in docs/ "
        "how its figures are measured. Units: m, rad, s. This first table is the ideal "
        "arm's; the labs under the other realism profiles follow it.",
        "",
        _markdown_table(HEADER, ReportRows(results_dir)),
    ]
    parts += ["", "## Under the realism profiles", ""] + _ComparisonMarkdown(results_dir)
    replays = sorted(results_dir.glob("*.html"))
    if replays:
        parts += ["", "## Replays", "",
                  "Standalone Meshcat replays: open one in a browser (works offline).", ""]
        parts += [f"- [{replay.name}]"
                  f"({_MarkdownPath(os.path.relpath(replay, path.parent).replace(os.sep, '/'))})"
                  for replay in replays]
    images = sorted(results_dir.rglob("*.png"), key=_PlotKey)
    if images:
        parts += ["", "## Plots"]
        lab = None
        for image in images:
            name = image.relative_to(results_dir).as_posix()
            image_lab = _PlotLab(image)
            if image_lab != lab:
                lab = image_lab
                parts += ["", f"### {lab}"]
            # Markdown images, shown in the page; the path is relative to report.md.
            target = os.path.relpath(image, path.parent).replace(os.sep, "/")
            parts += ["", f"![{name}]({_MarkdownPath(target)})"]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts) + "\n")
    return path


# --- the labs under the realism profiles ---------------------------------------------------

# The profiles the comparison always has a column for (`make run` runs every lab under each),
# and those given a column only when some lab's JSON under them is there.
PROFILES = ("ideal", "course", "servo")
OPTIONAL_PROFILES = ("servo_stiff", "noisy")
ORIGINAL_COLUMN = "the original report (Gazebo)"
# A figure within this factor of the original's (either way) is said to come close to it.
CLOSE_FACTOR = 2.0
# The joint whose servo rings under the vendor's gains: the shoulder (joint 2), which carries
# the most inertia.
RESONANT_JOINT = 2


def ProfileFile(lab: str, profile: str) -> str:
    """The JSON file `make run` writes for a lab under a realism profile: the lab's own name
    under ideal (lab2_velocity.json), with the profile added under the others
    (lab2_velocity_course.json)."""
    filename = LAB_FILES[lab]
    if profile == "ideal":
        return filename
    return filename.removesuffix(".json") + f"_{profile}.json"


def _sci(value) -> str:
    return NONE if value is None else f"{value:.1e}"


def _general(value) -> str:
    return f"{value:.3g}"


def _RunEnd(data: dict) -> str:
    """How a run ended, from its JSON: finished, stopped by the safety stop, or collided."""
    if data.get("collisions"):
        return f"collided ({data['collisions']} monitor samples)"
    events = data.get("events", [])
    if data.get("safety_stopped"):
        stops = [event for event in events if event["kind"] in STOP_KINDS]
        if stops:
            return f"safety stop at {stops[0]['time']:.2f} s ({stops[0]['kind']})"
        return "safety stop"
    resyncs = sum(event["kind"] == "resync" for event in events)
    if resyncs:
        return f"finished, {resyncs} re-sync{'s' if resyncs > 1 else ''}"
    return "finished"


@dataclass(frozen=True)
class _Headline:
    """One figure of the comparison: its name, how it is read from a lab's JSON and written,
    and the original report's (`original`, a number the sentences compare with, None where
    the report has none; `original_text`, what its column shows)."""

    metric: str
    read: Callable[[dict], object]
    write: Callable[[object], str] = _sci
    original: float | None = None
    original_text: str = NONE


def _largest(key: str, entries: str) -> Callable[[dict], float]:
    return lambda data: max(entry[key] for entry in data[entries])


# Lab 1's IK figure of the original: the largest by its own coordinates (target 1's printed
# 1.1e-3 is ten times its data, SeedIk1Distance).
_SEED_IK_ERROR = max([SeedIk1Distance()] + SEED_IK_POSITION_ERRORS[1:])
_RUN_END = _Headline("how the run ended", _RunEnd, str)
HEADLINES = {
    "Lab 1": [
        _Headline("largest FK position error (m)", _largest("position_error", "fk"),
                  original=max(SEED_FK_POSITION_ERRORS),
                  original_text=f"{max(SEED_FK_POSITION_ERRORS):.1e}"),
        _Headline("largest IK position error (m)", _largest("position_error", "ik"),
                  original=_SEED_IK_ERROR,
                  original_text=f"{_SEED_IK_ERROR:.1e} (it printed "
                                f"{max(SEED_IK_POSITION_ERRORS):.1e})"),
        _Headline("largest orientation error (rad)",
                  lambda data: max(entry["orientation_error"]
                                   for entry in data["fk"] + data["ik"]),
                  original=SEED_MAX_ORIENTATION_ERROR,
                  original_text=f"{SEED_MAX_ORIENTATION_ERROR:.1e} (angle differences)"),
    ],
    "Lab 2": [
        _Headline("stop error, closed loop (m)", lambda data: data["stop_error"]),
        _Headline("stop error, open loop (m)", lambda data: data["open_loop_stop_error"],
                  original=SEED_ACTUAL_ERROR,
                  original_text=f"{SEED_ACTUAL_ERROR:.2e} (open loop; it reported "
                                f"{SEED_REPORTED_ERROR:.0e})"),
        _Headline("largest deviation from the line (m)",
                  lambda data: data["max_path_deviation"]),
    ],
    "Lab 3": [
        _Headline("largest via error (m)", _largest("error", "waypoints"),
                  original=max(SEED_ERRORS),
                  original_text=f"{max(SEED_ERRORS):.2e} (open loop)"),
        _Headline("ee speed through points 2/3 (m/s)",
                  lambda data: [entry["speed"] for entry in data["waypoints"][:2]],
                  lambda speeds: _join(speeds, ".2g"), original_text=_join(SEED_SPEEDS, ".2g")),
        _Headline("peak acceleration / limit", lambda data: data["max_acceleration_ratio"],
                  _general),
    ],
    "Lab 4": [
        _Headline("largest drift, closed loop (m)", lambda data: data["max_drift"]),
        _Headline("largest drift, open loop (m)", lambda data: data["open_loop_max_drift"],
                  original=SEED_MAX_DRIFT,
                  original_text=f"{SEED_MAX_DRIFT:.2e} (open loop)"),
    ],
    "Lab 5": [
        _Headline("strikes", lambda data: data["strikes"], str, SEED_STRIKES,
                  f"{SEED_STRIKES} (the bound {STRIKE_BOUND})"),
        _Headline("largest strike distance (m)",
                  lambda data: max(data["strike_errors"]) if data["strike_errors"] else None,
                  original=SEED_STRIKE_DISTANCE,
                  original_text=f"{SEED_STRIKE_DISTANCE:.1e}"),
        _Headline("least clearance to the obstacle (m)",
                  lambda data: _clearance(data, "min_clearance"), str),
        _Headline("collisions (monitor samples)", lambda data: data["collisions"], str),
        _Headline("peak velocity / limit", lambda data: data["max_velocity_ratio"], _general),
        _Headline("peak acceleration / limit", lambda data: data["max_acceleration_ratio"],
                  _general),
    ],
}
for _headlines in HEADLINES.values():
    _headlines.append(_RUN_END)


class ProfileFigures:
    """Every lab's JSON under each profile the comparison shows, read from a results folder.

    `profiles` lists the profiles with a column (PROFILES, then those of OPTIONAL_PROFILES
    some lab has a file for); `value(lab, profile, metric)` is a headline figure, None when
    the lab was not run under the profile.

    Raises:
        ReportError: for a file that is not the lab's figures, or whose `realism` names
            another profile than its name, naming the file.
    """

    def __init__(self, results_dir: Path):
        self.results_dir = Path(results_dir)
        present = [profile for profile in OPTIONAL_PROFILES
                   if any((self.results_dir / ProfileFile(lab, profile)).exists()
                          for lab in LAB_FILES)]
        self.profiles = list(PROFILES) + present
        self._values = {}
        self.missing = []
        for lab in LAB_FILES:
            for profile in self.profiles:
                path = self.results_dir / ProfileFile(lab, profile)
                if not path.exists():
                    self.missing.append((lab, profile))
                    continue
                data = _ReadJson(path, lab)
                named = data.get("realism", "ideal")
                if named != profile:
                    raise ReportError(f"{path}: the figures of {lab} under realism {named!r}, "
                                      f"but the file's name says {profile!r}")
                # Each figure read and written here, so that a value of the wrong kind is
                # found with its file named.
                self._values[lab, profile] = _Figures(path, lab, lambda data, lab=lab: {
                    headline.metric: _ReadAndWrite(headline, data)
                    for headline in HEADLINES[lab]}, data)

    def ran(self, lab: str, profile: str) -> bool:
        """Whether the lab's JSON under the profile was there."""
        return (lab, profile) in self._values

    def value(self, lab: str, profile: str, metric: str):
        """A headline figure of the lab under the profile (None when not run)."""
        values = self._values.get((lab, profile))
        return None if values is None else values[metric][0]

    def text(self, lab: str, profile: str, metric: str) -> str:
        """A headline figure as the table shows it ("not run" when not run)."""
        values = self._values.get((lab, profile))
        return "not run" if values is None else values[metric][1]


def _ReadAndWrite(headline: _Headline, data: dict) -> tuple[object, str]:
    value = headline.read(data)
    return value, headline.write(value)


def ComparisonHeader(figures: ProfileFigures) -> list[str]:
    """The comparison's columns: lab, metric, one per profile, the original report."""
    return ["lab", "metric"] + figures.profiles + [ORIGINAL_COLUMN]


def ComparisonRows(figures: ProfileFigures) -> list[list[str]]:
    """One row per headline figure of every lab: the figure under each profile ("not run"
    where its JSON is missing) and the original report's."""
    rows = []
    for lab, headlines in HEADLINES.items():
        for headline in headlines:
            cells = [figures.text(lab, profile, headline.metric)
                     for profile in figures.profiles]
            rows.append([lab, headline.metric] + cells + [headline.original_text])
    return rows


def MissingLines(figures: ProfileFigures) -> list[str]:
    """A line for each lab and profile whose JSON is missing, saying how to make it."""
    lines = []
    for lab, profile in figures.missing:
        filename = ProfileFile(lab, profile)
        option = "" if profile == "ideal" else f" --realism {profile}"
        lines.append(f"{lab} was not run under {profile}: {filename} is missing (`make run` "
                     f"writes it, as does `anno-drake {lab.replace(' ', '').lower()}{option} "
                     f"--json {filename}`).")
    return lines


def _Times(factor: float) -> str:
    """A factor in words a reader takes in at a glance: 2.7, 190, 4,600, about 10^11."""
    if factor < 100:
        return f"{factor:.2g}"
    if factor < 1e4:
        return f"{factor:,.0f}"
    return f"about 10^{round(math.log10(factor))}"


def Closeness(value: float, original: float, unit: str = "m") -> str:
    """How a figure compares with the original report's, in words: "within 2x of the
    original's 1.36e-02 m (0.73 times it)", or so many times smaller or larger."""
    reference = f"the original's {original:.2e} {unit}".rstrip()
    if value <= 0 or original <= 0:
        return f"{value:.2g} against {reference}"
    ratio = value / original
    if 1 / CLOSE_FACTOR <= ratio <= CLOSE_FACTOR:
        return f"within {CLOSE_FACTOR:g}x of {reference} ({ratio:.2g} times it)"
    if ratio < 1:
        return f"{_Times(1 / ratio)} times smaller than {reference}"
    return f"{_Times(ratio)} times larger than {reference}"


def IsClose(value: float, original: float) -> bool:
    """Whether a figure is within CLOSE_FACTOR of the original's, either way."""
    return value > 0 and original > 0 and 1 / CLOSE_FACTOR <= value / original <= CLOSE_FACTOR


# Where the original report's figures came from, lab by lab (docs/original-reports.md and each
# lab's page in docs/ give the details): what no simulator profile can reproduce.
ORIGINAL_SOURCES = {
    "Lab 1": "its FK errors are of the size Gazebo's joint controllers and the link pose read "
             "back from them give, which an exact simulation leaves out; its IK used a forearm "
             "of 0.229 m for the 0.2289 its results agree with (up to about 1e-4 m at the "
             "ee), and it printed 1.1e-3 m for a target its own coordinates put 1.1e-4 m off "
             "(docs/lab1-kinematics.md)",
    "Lab 2": "it printed its stop error as 1e-4 m while its own coordinates put the stop "
             "1.36e-2 m off, almost all of it in x, and the position formula it wrote down "
             "for 4 < t <= 7 s does not join the first piece (its program is not given, so "
             "whether the program had the slip is not known; docs/lab2-velocity.md)",
    "Lab 3": "it sent the planned joint speeds open loop, timed by hand at about half this "
             "plan's speeds, and its quintic's t^4 coefficient has a sign slip that matters "
             "with non-zero via accelerations; here the plan is fed forward with position "
             "feedback (docs/lab3-trajectory.md)",
    "Lab 4": "its program integrated the angular velocity open loop and took the Jacobian at "
             "the poses its IK gave for the ideal orientations, not at the measured angles, "
             "so nothing corrected the drift, which its printout shows still growing at the "
             "end (docs/lab4-fixed-point.md)",
    "Lab 5": "its count is its own plan's: quintics in joint space through a via point of "
             "its choice, timed by hand, where the course's limits allow 13; its 3.2 mm is the "
             "distance of one reached pose from the bell's centre (docs/lab5-bell.md)",
}


def CourseProfileSentence() -> str:
    """What the `course` profile models, with the figures of models/realism/course.yaml."""
    course = LoadRealism("course")
    return (
        "`course` moves the arm as the course's Gazebo did with its PositionJointInterface: "
        f"each joint set to its commanded position at {course.control_rate:g} Hz, that "
        "position integrated from the labs' velocity commands, which reach it as a "
        f"{course.command_rate:g} Hz stream with up to {course.command_jitter * 1e3:g} ms of "
        "timing jitter; but with exact kinematics and none of Gazebo's solver error. Where "
        "the figures under `course` stay far from the original's, what is left is the "
        "original's own code and report (docs/original-reports.md).")


def _Against(figures: ProfileFigures, lab: str, profile: str, metric: str,
             reference: str = "ideal") -> str:
    """"(2.7 times the ideal's)", "(3.3 times smaller than the ideal's)", or nothing when
    either figure is missing or zero."""
    value = figures.value(lab, profile, metric)
    other = figures.value(lab, reference, metric)
    if not isinstance(value, (int, float)) or not isinstance(other, (int, float)):
        return ""
    if value <= 0 or other <= 0:
        return ""
    if value >= other:
        return f" ({_Times(value / other)} times the {reference}'s)"
    return f" ({_Times(other / value)} times smaller than the {reference}'s)"


def _CourseVerdict(figures: ProfileFigures, lab: str, metrics: list[str]) -> str:
    close = [IsClose(figures.value(lab, "course", metric), _Original(lab, metric))
             for metric in metrics]
    if all(close):
        return ("so the course profile's motion alone accounts for the original's figure, "
                f"to within a factor of {CLOSE_FACTOR:g}.")
    return ("so `course` does not come near the original: the joints' motion and the command "
            "stream do not explain its figures, which have causes of their own: "
            f"{ORIGINAL_SOURCES[lab]}.")


def _Original(lab: str, metric: str) -> float:
    return next(headline.original for headline in HEADLINES[lab] if headline.metric == metric)


def _CourseFigures(figures: ProfileFigures, lab: str) -> tuple[str, list[str]]:
    """The sentence on the lab's figures under `course` against the original's, and the
    metrics it compares."""
    value = lambda metric: figures.value(lab, "course", metric)  # noqa: E731
    if lab == "Lab 1":
        metrics = ["largest FK position error (m)", "largest IK position error (m)"]
        text = (f"the largest FK error is {value(metrics[0]):.1e} m, "
                f"{Closeness(value(metrics[0]), _Original(lab, metrics[0]))}, and the "
                f"largest IK error {value(metrics[1]):.1e} m, "
                f"{Closeness(value(metrics[1]), _Original(lab, metrics[1]))} (by its own "
                "coordinates)")
    elif lab in ("Lab 2", "Lab 4"):
        closed, open_loop = [headline.metric for headline in HEADLINES[lab][:2]]
        metrics = [open_loop]
        what = "stops" if lab == "Lab 2" else "drifts at most"
        off = " off" if lab == "Lab 2" else ""
        text = (f"the arm {what} {value(closed):.1e} m{off} closed loop"
                f"{_Against(figures, lab, 'course', closed)} and {value(open_loop):.1e} m "
                f"open loop, the original's method{_Against(figures, lab, 'course', open_loop)}"
                f": {Closeness(value(open_loop), _Original(lab, open_loop))}")
    elif lab == "Lab 3":
        metrics = ["largest via error (m)"]
        text = (f"the largest via error is {value(metrics[0]):.1e} m"
                f"{_Against(figures, lab, 'course', metrics[0])}, "
                f"{Closeness(value(metrics[0]), _Original(lab, metrics[0]))}")
    else:
        metrics = ["largest strike distance (m)"]
        strikes = value("strikes")
        distance = value(metrics[0])
        text = (f"the arm strikes {strikes} times against the original's {SEED_STRIKES}; "
                + ("it never reached the bell" if distance is None else
                   f"its largest strike distance is {distance:.1e} m, "
                   f"{Closeness(distance, SEED_STRIKE_DISTANCE)}"))
        if distance is None:
            metrics = []
    return text, metrics


def CourseParagraph(figures: ProfileFigures, lab: str) -> str:
    """How close the lab's figures under `course` come to the original report's, and why
    they differ, from the numbers read."""
    if not figures.ran(lab, "course"):
        return (f"**{lab}.** Not run under `course` ({ProfileFile(lab, 'course')} is "
                "missing).")
    text, metrics = _CourseFigures(figures, lab)
    ending = _RunEndSentence(figures, lab, "course")
    if not metrics:
        return f"**{lab}.** Under `course` {text}.{ending}"
    return f"**{lab}.** Under `course` {text}; {_CourseVerdict(figures, lab, metrics)}{ending}"


def _RunEndSentence(figures: ProfileFigures, lab: str, profile: str) -> str:
    end = figures.value(lab, profile, _RUN_END.metric)
    return "" if end == "finished" else f" The run under `{profile}`: {end}."


@dataclass(frozen=True)
class Resonance:
    """One joint's PID servo taken alone, as the joint's inertia on a spring and a damper.

    Fields: `inertia` (kg m^2, the joint's diagonal entry of the arm's mass matrix at home,
    on the assumed masses of models/anno.sdf), the profile's `kp` (N m/rad) and `kd`
    (N m s/rad), `natural_frequency` sqrt(kp / inertia) (rad/s), `damping_ratio`
    kd / (2 sqrt(kp inertia)), `peak`, the servo's response to its reference at that
    frequency (|kp + i kd w| / (kd w) = sqrt(1 + 1 / (4 zeta^2))), and `loop_gain`: the labs'
    position feedback `gain` (1/s) integrated into the reference (gain / w) times that peak,
    an estimate of the gain around the labs' loop at the resonance (above 1, it rings).
    """

    profile: str
    joint: int
    inertia: float
    kp: float
    kd: float
    gain: float
    natural_frequency: float
    damping_ratio: float
    peak: float
    loop_gain: float


@functools.cache
def _HomeInertia(joint: int) -> float:
    plant = MakeArmControlPlant()
    return float(plant.CalcMassMatrix(plant.CreateDefaultContext())[joint - 1, joint - 1])


def ServoResonance(profile: str = "servo", joint: int = RESONANT_JOINT,
                   gain: float = DEFAULT_GAIN) -> Resonance:
    """The resonance of a `pid` profile's servo on one joint (1-6), see `Resonance`."""
    pid = LoadRealism(profile).pid
    inertia = _HomeInertia(joint)
    kp, kd = pid.kp[joint - 1], pid.kd[joint - 1]
    frequency = math.sqrt(kp / inertia)
    damping = kd / (2 * math.sqrt(kp * inertia))
    peak = math.sqrt(1 + 1 / (4 * damping**2))
    return Resonance(profile, joint, inertia, kp, kd, gain, frequency, damping, peak,
                     gain / frequency * peak)


def Rings(figures: ProfileFigures, lab: str, profile: str) -> bool | None:
    """Whether a velocity lab's run under the profile shows its feedback loop ringing: in
    Labs 2 and 4 the closed loop ending worse than the open loop, in Lab 3 the ee passing
    points 2 and 3 at more than twice the ideal's speed. None for the other labs, or when
    the run (or Lab 3's ideal one) is missing."""
    if lab not in ("Lab 2", "Lab 3", "Lab 4") or not figures.ran(lab, profile):
        return None
    if lab == "Lab 3":
        if not figures.ran(lab, "ideal"):
            return None
        metric = "ee speed through points 2/3 (m/s)"
        return max(figures.value(lab, profile, metric)) > 2 * max(
            figures.value(lab, "ideal", metric))
    closed, open_loop = [headline.metric for headline in HEADLINES[lab][:2]]
    return figures.value(lab, profile, closed) > figures.value(lab, profile, open_loop)


def _ServoSentence(figures: ProfileFigures, lab: str, profile: str) -> str:
    value = lambda metric: figures.value(lab, profile, metric)  # noqa: E731
    against = lambda metric: _Against(figures, lab, profile, metric)  # noqa: E731
    if lab == "Lab 1":
        fk, ik = "largest FK position error (m)", "largest IK position error (m)"
        text = (f"the largest FK error is {value(fk):.1e} m{against(fk)}, "
                f"{Closeness(value(fk), _Original(lab, fk))}, and the largest IK error "
                f"{value(ik):.1e} m{against(ik)}")
    elif lab in ("Lab 2", "Lab 4"):
        closed, open_loop = [headline.metric for headline in HEADLINES[lab][:2]]
        what = "stops" if lab == "Lab 2" else "drifts at most"
        off = " off" if lab == "Lab 2" else ""
        text = (f"the arm {what} {value(closed):.1e} m{off} closed loop{against(closed)} and "
                f"{value(open_loop):.1e} m open loop{against(open_loop)}, "
                f"{Closeness(value(open_loop), _Original(lab, open_loop))}")
        if Rings(figures, lab, profile):
            text += ": the feedback makes it worse than none, the loop rings"
        else:
            text += ": the feedback helps"
    elif lab == "Lab 3":
        via, speed = "largest via error (m)", "ee speed through points 2/3 (m/s)"
        text = (f"the largest via error is {value(via):.1e} m{against(via)}, "
                f"{Closeness(value(via), _Original(lab, via))}, the ee through "
                f"points 2 and 3 at {_join(value(speed), '.2g')} m/s")
        if Rings(figures, lab, profile):
            text += " (the ideal's " + _join(figures.value(lab, "ideal", speed), ".2g") + \
                    "): the loop rings"
    else:
        distance = value("largest strike distance (m)")
        text = (f"the arm strikes {value('strikes')} times"
                + ("" if distance is None else f", the largest strike distance {distance:.1e} m")
                + f", least clearance {value('least clearance to the obstacle (m)')} m, peak "
                f"acceleration {value('peak acceleration / limit'):.3g} times the limit"
                f"{against('peak acceleration / limit')}")
    return f"under `{profile}` {text}.{_RunEndSentence(figures, lab, profile)}"


def ServoParagraph(figures: ProfileFigures, lab: str) -> str:
    """The lab's figures under the PID profiles shown (servo, servo_stiff), from the
    numbers read."""
    sentences = []
    for profile in ("servo", "servo_stiff"):
        if profile not in figures.profiles:
            continue
        if figures.ran(lab, profile):
            sentences.append(_ServoSentence(figures, lab, profile))
        else:
            sentences.append(f"under `{profile}` not run ({ProfileFile(lab, profile)} is "
                             "missing).")
    text = " ".join(sentence[0].upper() + sentence[1:] for sentence in sentences)
    return f"**{lab}, PID servos.** {text}"


def ServoFinding(figures: ProfileFigures) -> str:
    """The finding on the vendor's gains: which velocity labs ring under `servo`, and the
    resonance of joint 2's servo that makes them ring (and `servo_stiff`'s, when shown)."""
    vendor = ServoResonance("servo")
    pid = LoadRealism("servo").pid
    ringing = [lab for lab in HEADLINES if Rings(figures, lab, "servo")]
    steady = [lab for lab in HEADLINES if Rings(figures, lab, "servo") is False]
    if ringing:
        runs = f"{_Labs(ringing)} ring under them (the paragraphs above say how it shows)"
    elif steady:
        runs = f"in these runs {_Labs(steady)} do not ring under them"
    else:
        runs = "no velocity lab was run under them"
    above = "above 1: the loop rings" if vendor.loop_gain > 1 else "below 1"
    title = "the vendor's servo gains ring" if ringing else "the vendor's servo gains"
    text = (
        f"**Finding: {title}.** The gains the vendor lists for its "
        f"trajectory controller (p {pid.kp[vendor.joint - 1]:g}, i "
        f"{pid.ki[vendor.joint - 1]:g} clamped at {pid.integral_clamp[vendor.joint - 1]:g} "
        f"N m, d {pid.kd[vendor.joint - 1]:g}, the `servo` profile): {runs}. Joint "
        f"{vendor.joint}'s servo on its inertia at home, {vendor.inertia:.3f} kg m^2 with the "
        "assumed masses (docs/realism.md), is a resonance at sqrt(kp / I) = "
        f"{vendor.natural_frequency:.1f} rad/s with a damping ratio kd / (2 sqrt(kp I)) = "
        f"{vendor.damping_ratio:.2f}; there it answers its reference {vendor.peak:.1f} times "
        f"over, and the labs' feedback at K = {vendor.gain:g} /s, integrated into the "
        f"reference, has a gain of K / w = {vendor.gain / vendor.natural_frequency:.2f}: "
        f"about {vendor.loop_gain:.2f} around the loop, {above}.")
    if "servo_stiff" in figures.profiles:
        stiff = ServoResonance("servo_stiff")
        text += (f" Under `servo_stiff` (p {stiff.kp:g}, d {stiff.kd:g}) the same joint is at "
                 f"{stiff.natural_frequency:.0f} rad/s with a damping ratio of "
                 f"{stiff.damping_ratio:.2f}, {stiff.loop_gain:.2f} around the loop.")
    return text


def _Labs(labs: list[str]) -> str:
    if len(labs) == 1:
        return labs[0]
    return ", ".join(labs[:-1]) + " and " + labs[-1]


def ComparisonParagraphs(figures: ProfileFigures) -> list[str]:
    """The report's words on the comparison, generated from the figures read: what `course`
    models, then per lab how close it comes to the original and why they differ, and the
    PID servos' figures, then the finding on the vendor's gains."""
    paragraphs = [CourseProfileSentence()]
    for lab in HEADLINES:
        paragraphs.append(CourseParagraph(figures, lab))
    for lab in HEADLINES:
        paragraphs.append(ServoParagraph(figures, lab))
    paragraphs.append(ServoFinding(figures))
    return paragraphs


def ComparisonTable(results_dir: Path) -> str:
    """The comparison across the realism profiles as a plain-text table, with a line for each
    missing run under it."""
    figures = ProfileFigures(results_dir)
    table = FormatTable(ComparisonHeader(figures), ComparisonRows(figures))
    return "\n".join([table] + MissingLines(figures))
