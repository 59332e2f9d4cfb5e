"""A sweep's results as one table (CSV, markdown, text) and plots.

One row per case: its label, id, status, reason and wall time, and the lab's headline figures
read from its JSON (the keys each script's --help lists): Lab 5's strikes against the scene's
bound and its clearances; the worst errors of Labs 1 to 4.
"""

import collections
import csv
import io
import math
import os
from pathlib import Path

from anno_drake.sweep.case import KINDS, CaseResult
from anno_drake.viz.table import FormatTable


def _Largest(items, key):
    values = [item[key] for item in items or () if item.get(key) is not None]
    return max(values) if values else None


# Each lab's figures: (column, how it is read from the lab's JSON).
FIGURES = {
    "lab1": [
        ("fk_position_error_m", lambda r: _Largest(r.get("fk"), "position_error")),
        ("ik_position_error_m", lambda r: _Largest(r.get("ik"), "position_error")),
        ("ik_orientation_error_rad", lambda r: _Largest(r.get("ik"), "orientation_error")),
    ],
    "lab2": [
        ("stop_error_m", lambda r: r.get("stop_error")),
        ("max_path_deviation_m", lambda r: r.get("max_path_deviation")),
        ("max_joint_speed", lambda r: r.get("max_joint_speed")),
    ],
    "lab3": [
        ("via_error_m", lambda r: _Largest(r.get("waypoints"), "error")),
        ("duration_s", lambda r: r.get("duration")),
        ("max_velocity_ratio", lambda r: r.get("max_velocity_ratio")),
        ("max_acceleration_ratio", lambda r: r.get("max_acceleration_ratio")),
    ],
    "lab4": [
        ("max_drift_m", lambda r: r.get("max_drift")),
        ("final_orientation_error_rad", lambda r: r.get("final_orientation_error")),
    ],
    "lab5": [
        ("strikes", lambda r: r.get("strikes")),
        ("strike_bound", lambda r: r.get("strike_bound")),
        ("strikes_per_bound", lambda r: _Ratio(r.get("strikes"), r.get("strike_bound"))),
        ("min_clearance_m", lambda r: r.get("min_clearance")),
        ("collisions", lambda r: r.get("collisions")),
    ],
}
BASE_COLUMNS = ["label", "case_id", "status", "reason", "wall_s"]


def _Ratio(numerator, denominator):
    if numerator is None or not denominator:
        return None
    return numerator / denominator


def Columns(results: list[CaseResult]) -> list[str]:
    """The table's columns: the base ones, then the figures of each lab in the results."""
    labs = {result.case.lab for result in results}
    return BASE_COLUMNS + [name for lab in FIGURES if lab in labs for name, _ in FIGURES[lab]]


def Row(result: CaseResult) -> dict:
    """A case's row: its base columns and its lab's figures (None where there is no value)."""
    row = {"label": result.case.Describe(), "case_id": result.case_id, "status": result.status,
           "reason": result.reason, "wall_s": result.wall_s}
    for name, read in FIGURES[result.case.lab]:
        row[name] = read(result.result) if result.result is not None else None
    return row


def _Cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        if value != 0 and (abs(value) < 1e-3 or abs(value) >= 1e5):
            return f"{value:.3e}"
        return f"{value:.4f}".rstrip("0").rstrip(".") if value != int(value) else f"{value:g}"
    return str(value)


def Counts(results: list[CaseResult]) -> dict[str, int]:
    """How many cases ended as each kind (kinds with none left out), in KINDS' order."""
    counts = collections.Counter(result.status for result in results)
    return {kind: counts[kind] for kind in KINDS if counts[kind]}


def _WriteText(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)


def CsvText(results: list[CaseResult]) -> str:
    """The table as CSV (numbers in full)."""
    columns = Columns(results)
    stream = io.StringIO()
    writer = csv.DictWriter(stream, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for result in results:
        row = Row(result)
        writer.writerow({name: "" if row.get(name) is None else row.get(name)
                         for name in columns})
    return stream.getvalue()


def MarkdownText(results: list[CaseResult]) -> str:
    """The table as markdown, with the counts by kind above it."""
    columns = Columns(results)
    lines = ["# Sweep", "", CountsLine(results), ""]
    extra = Lab5Line(results)
    if extra:
        lines += [extra, ""]
    lines.append("| " + " | ".join(columns) + " |")
    lines.append("|" + "---|" * len(columns))
    for result in results:
        row = Row(result)
        cells = [_Cell(row.get(name)).replace("|", "\\|") for name in columns]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def CountsLine(results: list[CaseResult]) -> str:
    """One line: the cases by kind."""
    counts = Counts(results)
    cases = "1 case" if len(results) == 1 else f"{len(results)} cases"
    return f"{cases}: " + ", ".join(f"{count} {kind}" for kind, count in counts.items())


def Lab5Line(results: list[CaseResult]) -> str | None:
    """One line on Lab 5's cases that ran: strikes against the bound, the least clearance."""
    rows = [Row(result) for result in results if result.case.lab == "lab5"
            and result.result is not None]
    ratios = sorted(row["strikes_per_bound"] for row in rows
                    if row["strikes_per_bound"] is not None)
    if not ratios:
        return None
    at_bound = sum(1 for row in rows if row["strikes"] is not None
                   and row["strike_bound"] is not None and row["strikes"] >= row["strike_bound"])
    clearances = [row["min_clearance_m"] for row in rows if row["min_clearance_m"] is not None]
    median = ratios[len(ratios) // 2] if len(ratios) % 2 else (
        ratios[len(ratios) // 2 - 1] + ratios[len(ratios) // 2]) / 2
    line = (f"Lab 5: strikes / bound {ratios[0]:.3f} to {ratios[-1]:.3f} (median {median:.3f}), "
            f"{at_bound} of {len(rows)} at the bound")
    if clearances:
        line += f"; least clearance {min(clearances):.4f} m"
    return line


def TextTable(results: list[CaseResult], reason_width: int = 60) -> str:
    """The table for a terminal (reasons cut to `reason_width`), with the counts under it."""
    columns = [name for name in Columns(results) if name != "case_id"]
    rows = []
    for result in results:
        row = Row(result)
        reason = row["reason"]
        if len(reason) > reason_width:
            row["reason"] = reason[:reason_width - 3] + "..."
        rows.append([_Cell(row.get(name)) for name in columns])
    lines = [FormatTable(columns, rows), "", CountsLine(results)]
    extra = Lab5Line(results)
    if extra:
        lines.append(extra)
    return "\n".join(lines)


def WriteSummary(results: list[CaseResult], out_dir: Path, plots: bool = True) -> list[Path]:
    """Writes `summary.csv`, `summary.md` and (with `plots`) `plots/*.png` into `out_dir`.

    Returns:
        The files written.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in (("summary.csv", CsvText(results)),
                       ("summary.md", MarkdownText(results))):
        _WriteText(out_dir / name, text)
        written.append(out_dir / name)
    if plots:
        written += WritePlots(results, out_dir / "plots")
    return written


def WritePlots(results: list[CaseResult], folder: Path) -> list[Path]:
    """Failures by kind, and for Lab 5 strikes against each scene's bound and the least
    clearance per case (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []

    counts = Counts(results)
    figure, axes = plt.subplots(figsize=(7, 3.5))
    kinds = list(counts)
    colors = ["tab:green" if kind == "ok" else "tab:red" for kind in kinds]
    axes.bar(kinds, [counts[kind] for kind in kinds], color=colors)
    axes.set_ylabel("cases")
    axes.set_title(f"{len(results)} cases by how they ended")
    figure.tight_layout()
    written.append(_Save(figure, folder / "outcomes.png", plt))

    rows = [(result.case.Describe(), Row(result)) for result in results
            if result.case.lab == "lab5" and result.result is not None]
    bounded = [(label, row) for label, row in rows
               if row["strikes"] is not None and row["strike_bound"] is not None]
    if bounded:
        figure, axes = plt.subplots(figsize=(5, 5))
        bounds = [row["strike_bound"] for _, row in bounded]
        strikes = [row["strikes"] for _, row in bounded]
        top = max(bounds + strikes) + 1
        axes.plot([0, top], [0, top], color="0.6", linestyle="--", label="strikes = bound")
        axes.scatter(bounds, strikes, alpha=0.6, label="a case")
        axes.set_xlim(0, top)
        axes.set_ylim(0, top)
        axes.set_xlabel("the scene's strike bound")
        axes.set_ylabel("strikes")
        axes.set_title("Lab 5: strikes against each scene's bound")
        axes.legend(loc="upper left")
        figure.tight_layout()
        written.append(_Save(figure, folder / "strikes_vs_bound.png", plt))
    clearances = [(label, row["min_clearance_m"]) for label, row in rows
                  if row["min_clearance_m"] is not None]
    if clearances:
        figure, axes = plt.subplots(figsize=(max(6, 0.25 * len(clearances) + 2), 4))
        values = [value * 1000 for _, value in clearances]
        axes.bar(range(len(values)), values,
                 color=["tab:red" if value <= 0 else "tab:blue" for value in values])
        axes.axhline(0, color="black", linewidth=0.8)
        axes.set_xticks(range(len(values)))
        axes.set_xticklabels([label for label, _ in clearances], rotation=90, fontsize=6)
        axes.set_ylabel("least clearance to the obstacle, mm")
        axes.set_title("Lab 5: least clearance per case")
        figure.tight_layout()
        written.append(_Save(figure, folder / "clearance.png", plt))
    return written


def _Save(figure, path: Path, plt) -> Path:
    figure.savefig(path, dpi=100)
    plt.close(figure)
    return path
