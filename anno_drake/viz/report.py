"""The report across the labs: each lab's figures, read from its JSON, beside the original
report's ("the seed") and, where it has them, the course's other report (both described in
docs/original-reports.md).

`make run` writes every lab's JSON into results/ and then `diagrams/report.py`, which prints
`ReportTable` and writes `results/report.md` (the same table in Markdown, the plots found
beside the JSON shown in the page, lab by lab, and links to the replays).
"""

import json
import math
import os
from pathlib import Path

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


def _ReadFigures(path: Path, lab: str) -> list[list[str]]:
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
    try:
        return _ROWS[lab](data)
    except KeyError as error:
        raise ReportError(f"{path}: missing key {error.args[0]!r} for {lab}") from error
    except (TypeError, ValueError, IndexError, AttributeError) as error:
        raise ReportError(f"{path}: not the figures of {lab}: a value of the wrong kind "
                          f"({error})") from error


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
        "how its figures are measured. Units: m, rad, s.",
        "",
        _markdown_table(HEADER, ReportRows(results_dir)),
    ]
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
