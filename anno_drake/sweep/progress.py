"""The sweep's status line: cases done, failed and running, the rate and the time left."""

import sys
import time

# Redraw at most this often (wall seconds).
REDRAW_INTERVAL = 0.5


def FormatDuration(seconds: float) -> str:
    """A duration as a person reads it: 45 s, 12 min, 2.3 h."""
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


class SweepProgress:
    """A one-line status on a stream, redrawn in place; drawn only when enabled.

    Args:
        total: the cases to run (those already done excluded).
        stream: where the line goes (default sys.stderr).
        enabled: draw it (default: when the stream is a terminal).
    """

    def __init__(self, total: int, stream=None, enabled: bool | None = None):
        self._stream = stream if stream is not None else sys.stderr
        if enabled is None:
            isatty = getattr(self._stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.total = total
        self.done = 0
        self.failed = 0
        self.running = 0
        self._start = time.monotonic()
        self._drawn = 0.0
        self._width = 0

    def Update(self, *, done: int, failed: int, running: int, force: bool = False) -> None:
        """Sets the counts and redraws the line (at most every REDRAW_INTERVAL, unless forced)."""
        self.done, self.failed, self.running = done, failed, running
        now = time.monotonic()
        if not self.enabled or (not force and now - self._drawn < REDRAW_INTERVAL):
            return
        self._drawn = now
        line = self.Line(now - self._start)
        padding = " " * max(0, self._width - len(line))
        self._width = len(line)
        self._stream.write(f"\r{line}{padding}")
        self._stream.flush()

    def Line(self, elapsed_s: float) -> str:
        """The status after `elapsed_s` wall seconds."""
        parts = [f"sweep: {self.done}/{self.total} done", f"{self.failed} failed",
                 f"{self.running} running"]
        if self.done > 0 and elapsed_s > 0:
            rate = self.done / elapsed_s
            parts.append(f"{rate * 60:.1f} cases/min")
            parts.append(f"about {FormatDuration((self.total - self.done) / rate)} left")
        else:
            parts.append(f"{FormatDuration(elapsed_s)} so far")
        return ", ".join(parts)

    def Close(self) -> None:
        """Ends the line (a newline after the last redraw)."""
        if self.enabled and self._width:
            self._stream.write("\n")
            self._stream.flush()
            self._width = 0
