"""A lab's block diagram as a picture: Drake's Graphviz text, drawn by Graphviz's `dot`.

`Diagram.GetGraphvizString` describes a diagram's systems, their named ports and the wires
between them; Graphviz's `dot` program lays that out as SVG (or PNG, PDF). The lab scripts'
`--diagram FILE.svg` writes it through `DiagramGraphRecorder`, an observer of the run that
keeps each diagram the lab simulates: Lab 1 simulates two (joint commands, and ee poses
through the IK role), and the graph then shows both side by side. Diagrams simulated again
under the same name (Lab 1's three commands of each kind, the open-loop run of Labs 2 and 4,
which has the closed-loop run's wiring) are drawn once.

`dot` is not a Python package: on Debian and Ubuntu it comes with the package `graphviz`.
"""

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from anno_drake.harness.progress import SimulationObserver

# The Debian (and Ubuntu) package that provides `dot`.
GRAPHVIZ_PACKAGE = "graphviz"
# Output formats, by the file's suffix, that `dot` writes with -T<format>.
FORMATS = ("svg", "png", "pdf")
# Levels of nesting drawn: 1 shows the lab's own systems, the arm station as one block with
# its ports (deeper levels open the station into the plant, SceneGraph and servo primitives).
DEFAULT_MAX_DEPTH = 1
# `dot` lays out a lab's diagram in well under a second; a run far longer means it is stuck.
DOT_TIMEOUT = 60.0


class DiagramGraphError(ValueError):
    """The diagram graph cannot be written: an unknown format, no `dot`, or `dot` failed.
    The message is one line and names the file."""


def DotProgram() -> str | None:
    """The path of Graphviz's `dot` on PATH, or None."""
    return shutil.which("dot")


def _Format(path: Path) -> str | None:
    suffix = Path(path).suffix.lower().lstrip(".")
    return suffix if suffix in FORMATS else None


def DiagramGraphProblem(path: Path, option: str = "--diagram") -> str | None:
    """Why the diagram graph cannot be written to `path`, or None when it can.

    Checks what can be known before a run: the file's suffix names a format `dot` writes,
    and `dot` is installed (whether the folder is writable is checked with the other outputs).

    Args:
        path: the file to write.
        option: the option's name, for the message.

    Returns:
        A one-line message naming the option and the path, or None.
    """
    path = Path(path)
    if _Format(path) is None:
        shown = path.suffix or "no suffix"
        return (f"{option} {path}: expected a file ending in "
                f"{', '.join('.' + name for name in FORMATS)}, got {shown}")
    if DotProgram() is None:
        return (f"{option} {path}: Graphviz's 'dot' program is not installed (on Debian or "
                f"Ubuntu: apt-get install {GRAPHVIZ_PACKAGE})")
    return None


def CombinedGraphviz(diagrams, max_depth: int = DEFAULT_MAX_DEPTH) -> str:
    """One Graphviz graph of one or more diagrams, each in its own frame, side by side.

    Args:
        diagrams: Drake Diagrams (or any Systems).
        max_depth: levels of nesting drawn (see DEFAULT_MAX_DEPTH).

    Returns:
        Graphviz text: a diagram's own `GetGraphvizString` when there is one.

    Raises:
        ValueError: when there is no diagram.
    """
    texts = [diagram.GetGraphvizString(max_depth=max_depth) for diagram in diagrams]
    if not texts:
        raise ValueError("no diagram to draw")
    if len(texts) == 1:
        return texts[0]
    # Each text is `digraph _<id> { ... }`; the bodies can share one graph because Drake names
    # every node after its system's id, which is unique in the process.
    bodies = [text[text.index("{") + 1:text.rindex("}")] for text in texts]
    return "digraph lab {\n" + "\n".join(bodies) + "\n}\n"


def RenderGraphviz(text: str, path: Path) -> Path:
    """Draws Graphviz text with `dot` into `path`, in the format its suffix names.

    The file is written whole or not at all (through a temporary file beside it).

    Raises:
        DiagramGraphError: for an unknown format, a missing `dot`, or `dot` failing (its first
            line of errors quoted).
    """
    path = Path(path)
    problem = DiagramGraphProblem(path, option="diagram")
    if problem:
        raise DiagramGraphError(problem)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(handle)
    partial = Path(name)
    try:
        try:
            finished = subprocess.run(
                [DotProgram(), f"-T{_Format(path)}", "-o", str(partial)], input=text.encode(),
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, timeout=DOT_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise DiagramGraphError(f"diagram {path}: Graphviz's dot did not finish in "
                                    f"{DOT_TIMEOUT:g} s") from None
        if finished.returncode != 0:
            lines = finished.stderr.decode(errors="replace").strip().splitlines()
            reason = lines[0] if lines else f"exit status {finished.returncode}"
            raise DiagramGraphError(f"diagram {path}: Graphviz's dot failed: {reason}")
        # (mkstemp makes the file private; an output is as readable as any other the user writes)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(partial, 0o666 & ~mask)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


class DiagramGraphRecorder(SimulationObserver):
    """Keeps the diagram of every simulation it observes (one per name) to draw them later.

    Add it to a `SimulationProgress`'s observers; after the run, `Write(path)`.
    """

    def __init__(self):
        self.diagrams = []

    def Begin(self, simulator, time_offset: float) -> None:
        diagram = simulator.get_system()
        if all(diagram.get_name() != kept.get_name() for kept in self.diagrams):
            self.diagrams.append(diagram)

    def Write(self, path: Path, max_depth: int = DEFAULT_MAX_DEPTH) -> Path:
        """Draws the diagrams kept so far into `path` (see `RenderGraphviz`).

        Raises:
            DiagramGraphError: when nothing was simulated, or the graph cannot be drawn.
        """
        if not self.diagrams:
            raise DiagramGraphError(f"diagram {path}: nothing was simulated, so there is no "
                                    "diagram to draw")
        return RenderGraphviz(CombinedGraphviz(self.diagrams, max_depth), path)
