"""Plain-text tables with aligned columns, for the reports and the benchmarks."""


def FormatTable(header: list[str], rows: list[list[str]]) -> str:
    """Formats rows of strings as a plain-text table with aligned columns."""
    widths = [max(len(str(cell)) for cell in column) for column in zip(header, *rows)]
    lines = ["  ".join(str(cell).ljust(width) for cell, width in zip(header, widths))]
    lines.append("  ".join("-" * width for width in widths))
    for row in rows:
        lines.append("  ".join(str(cell).ljust(width) for cell, width in zip(row, widths)))
    return "\n".join(lines)


def OpenLoopLabel(results: dict, figure: str) -> str:
    """The row name of a velocity lab's open-loop figure: the open loop is always the built-in
    controller's (K = 0), which a report with a controller of one's own must say."""
    if results["controller_label"].startswith("your "):
        return f"for comparison, the built-in open loop (K = 0): {figure}"
    return f"open loop (K = 0) {figure}"
