"""The command line shared by the lab scripts in `diagrams/`."""

import argparse
import json
import math
from pathlib import Path

import numpy as np


def MakeLabArgumentParser(description: str) -> argparse.ArgumentParser:
    """An argument parser with the options every lab script takes.

    Args:
        description: what the lab does, shown by --help.
    """
    parser = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--json", metavar="FILE", type=Path,
                        help="also write the lab's figures to FILE as JSON")
    parser.add_argument("--quiet", action="store_true", help="print nothing but errors")
    return parser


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
