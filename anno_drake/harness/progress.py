"""Advancing a simulation in chunks: a status line of simulated time, and observers.

Python that runs at every step of a simulation slows the whole simulation down, and a status
line needs only a few updates a second. `SimulationProgress.AdvanceTo` therefore advances the
simulator to its end time in chunks of simulated time (0.1 s by default) and, between chunks,
redraws the line and calls its observers. Advancing in chunks leaves the simulated results
unchanged: the diagrams are discrete, and the simulator takes the same steps either way.

The line is drawn only when the stream is a terminal, and only once a simulation has taken
more than a second of wall time (short ones pass without it); without a terminal and without
observers `AdvanceTo` is the plain `simulator.AdvanceTo`.

Several simulations advanced through one `SimulationProgress` (Lab 1's six commands, the
closed- and open-loop runs of Labs 2 and 4) are laid end to end on one timeline: each observer
is told the offset of the current simulation's time on it. The line names the simulation by its
diagram's name, or by the label last given to `SetLabel` (Labs 2 and 4 label their two runs).
"""

import sys
import time

DEFAULT_CHUNK = 0.1
# Redraw the status line at most this often (wall seconds).
REDRAW_INTERVAL = 0.2
# Show it only for simulations that have run longer than this (wall seconds).
SHOW_AFTER = 1.0


class SimulationObserver:
    """Something that looks at a simulation between chunks; override what you need."""

    def Begin(self, simulator, time_offset: float) -> None:
        """Called before a simulation's first chunk (before the simulator initializes)."""

    def Sample(self, context, time_offset: float) -> None:
        """Called after every chunk, and once at the start, with the root context."""


class SimulationProgress:
    """Advances simulators in chunks, showing simulated time on a terminal.

    Args:
        stream: where the status line goes (default sys.stdout); drawn only on a terminal.
        chunk: simulated seconds between redraws and observer calls.
        observers: SimulationObserver instances called between chunks.
        enabled: force the status line on or off (default: on when stream is a terminal).
    """

    def __init__(self, stream=None, chunk: float = DEFAULT_CHUNK, observers=(),
                 enabled: bool | None = None):
        if not chunk > 0:
            raise ValueError(f"chunk must be positive, got {chunk}")
        self._stream = stream if stream is not None else sys.stdout
        self._chunk = float(chunk)
        self.observers = list(observers)
        if enabled is None:
            isatty = getattr(self._stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self._enabled = enabled
        self._label = None
        self._simulator = None
        self._time_offset = 0.0
        self._last_redraw = -float("inf")
        self._line_width = 0

    @property
    def shows_line(self) -> bool:
        """Whether the status line is drawn."""
        return self._enabled

    @property
    def time_offset(self) -> float:
        """Where the current simulation's time zero sits on the shared timeline (s)."""
        return self._time_offset

    def SetLabel(self, label: str | None) -> None:
        """Names the simulations advanced from now on, on the status line (None: each by its
        diagram's name)."""
        self._label = label

    def AdvanceTo(self, simulator, end_time: float, total_time: float | None = None) -> None:
        """Advances `simulator` to `end_time` (simulated s) in chunks.

        Args:
            simulator: a Drake Simulator; a new one starts a new stretch of the timeline.
            end_time: where this call stops.
            total_time: the simulation's own end, shown on the line when a simulation is
                advanced in several calls (default end_time).
        """
        if simulator is not self._simulator:
            if self._simulator is not None:
                self._time_offset += self._simulator.get_context().get_time()
            self._simulator = simulator
            for observer in self.observers:
                observer.Begin(simulator, self._time_offset)
            for observer in self.observers:
                observer.Sample(simulator.get_context(), self._time_offset)
        if not self._enabled and not self.observers:
            simulator.AdvanceTo(end_time)
            return
        label = self._label if self._label is not None else simulator.get_system().get_name()
        total_time = end_time if total_time is None else total_time
        start = simulator.get_context().get_time()
        wall_start = time.perf_counter()
        count = 0
        now = start
        while now < end_time:
            count += 1
            now = min(start + count * self._chunk, end_time)
            simulator.AdvanceTo(now)
            for observer in self.observers:
                observer.Sample(simulator.get_context(), self._time_offset)
            if self._enabled:
                self._Redraw(label, now, total_time, now - start,
                             time.perf_counter() - wall_start, final=now >= total_time)

    def Finish(self) -> None:
        """Clears the status line (call once the simulations are done)."""
        if self._enabled and self._line_width:
            self._stream.write("\r" + " " * self._line_width + "\r")
            self._stream.flush()
            self._line_width = 0

    def _Redraw(self, label: str, now: float, total: float, simulated: float, wall: float,
                final: bool) -> None:
        wall_now = time.perf_counter()
        if not self._line_width and wall < SHOW_AFTER:
            return
        if not final and wall_now - self._last_redraw < REDRAW_INTERVAL:
            return
        self._last_redraw = wall_now
        fraction = min(max(now / total, 0.0), 1.0) if total > 0 else 1.0
        width = 24
        filled = int(round(fraction * width))
        rate = f", {simulated / wall:.2f}x real time" if wall > 0 else ""
        line = (f"{label}: [{'#' * filled}{'.' * (width - filled)}] "
                f"t = {now:.1f} / {total:.1f} s simulated{rate}")
        padding = " " * max(self._line_width - len(line), 0)
        self._stream.write("\r" + line + padding)
        self._stream.flush()
        self._line_width = len(line)


def Advance(simulator, end_time: float, progress: SimulationProgress | None = None,
            total_time: float | None = None) -> None:
    """`simulator.AdvanceTo(end_time)`, through `progress` when one is given."""
    if progress is None:
        simulator.AdvanceTo(end_time)
    else:
        progress.AdvanceTo(simulator, end_time, total_time)
