"""Watching a role's output while a lab runs: a NaN or a command beyond the limits stops the run
with a report of when, which port, and what it said, instead of a failure deep inside Drake.

The lab logs the role's output port (a C++ logger, no Python per step) and a `CommandWatch`
reads the new samples between the chunks that `SimulationProgress` advances the simulator by.
"""

from dataclasses import dataclass

import numpy as np

from anno_drake.harness.progress import SimulationObserver, SimulationProgress


class RoleFailure(RuntimeError):
    """A role's output made the lab stop; the message says when, where and what."""


@dataclass
class CommandWatch(SimulationObserver):
    """Checks every logged sample of a role's output port.

    Attributes:
        role: the role's name.
        port_name: the output port watched.
        logger: a VectorLogSink on that port (it must log at every step), or on a vector that
            holds the port's values in `rows`.
        lower, upper: the allowed range per entry (None: only finiteness is checked).
        what: what the range is, for the message (e.g. "the velocity limit").
        rows: where the port's values are in the logged vector (None: the whole vector). A
            watch given `rows` shares its log with others (one logger at every step instead of
            two): it leaves the log as it is and reads only the samples after those it has
            checked.
    """

    role: str
    port_name: str
    logger: object
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    what: str = "its limits"
    rows: slice | None = None

    def __post_init__(self):
        # A shared log's root context and how many of its samples are checked (another
        # context is read from its first sample).
        self._checked_context, self._checked = None, 0

    def Sample(self, context, time_offset: float) -> None:
        self.Check(context)

    def Check(self, context) -> None:
        """Raises RoleFailure for the first bad sample logged since the last check.

        A watch that owns its logger clears the checked samples, so each check reads only the
        new ones and the log does not grow over a long run; one that shares its log (`rows`)
        skips the samples it has checked.
        """
        log = self.logger.FindLog(context)
        count = log.num_samples()
        start = self._checked if context is self._checked_context else 0
        if count <= start:
            return
        # (views of the log: no copy of what was checked before)
        new, times = log.data()[:, start:], log.sample_times()[start:]
        if self.rows is not None:
            new = new[self.rows]
        bad_value = ~np.isfinite(new)
        bad_range = np.zeros_like(bad_value)
        if self.lower is not None:
            with np.errstate(invalid="ignore"):
                tolerance = 1e-9 * np.maximum(1.0, np.abs(self.upper))[:, None]
                bad_range = ((new < self.lower[:, None] - tolerance)
                             | (new > self.upper[:, None] + tolerance))
        bad = bad_value | bad_range
        if np.any(bad):
            column = int(np.flatnonzero(bad.any(axis=0))[0])
            index = int(np.flatnonzero(bad[:, column])[0])
            value = float(new[index, column])
            if bad_value[index, column]:
                reason = f"output {value} (not a finite number)"
            else:
                reason = (f"asked {value:.4g}, beyond {self.what} "
                          f"[{self.lower[index]:.4g}, {self.upper[index]:.4g}]")
            raise RoleFailure(
                f"the {self.role} stopped the run at t = {float(times[column]):.3f} s: its "
                f"'{self.port_name}'[{index}] {reason}"
            )
        if self.rows is None:
            log.Clear()
        else:
            self._checked_context, self._checked = context, count


def WatchRoleOutput(builder, system, role: str, port_name: str, lower=None, upper=None,
                    what: str = "its limits", period: float = 1e-3) -> CommandWatch:
    """Logs a role's output port at every step and returns the watch that checks it."""
    from pydrake.systems.primitives import LogVectorOutput

    logger = LogVectorOutput(system.GetOutputPort(port_name), builder, period)
    logger.set_name(f"log_{role}_{port_name}")
    return CommandWatch(
        role=role, port_name=port_name, logger=logger,
        lower=None if lower is None else np.asarray(lower, dtype=float),
        upper=None if upper is None else np.asarray(upper, dtype=float), what=what,
    )


def AdvanceWatched(simulator, end_time: float, watches, progress: SimulationProgress | None,
                   total_time: float | None = None) -> None:
    """Advances the simulator with the watches checking between chunks.

    A Drake error during the run (a NaN reaching the plant makes its solver fail) is reported
    as the watch's RoleFailure when a watch finds the cause, re-raised as it is otherwise. Any
    other exception (one a replacement raised, a KeyboardInterrupt) is re-raised as it is,
    with the simulated time it stopped at (see `SimulatedTimeOf`).
    """
    watches = list(watches)
    if progress is None:
        progress = SimulationProgress(enabled=False)
    added = [watch for watch in watches if watch not in progress.observers]
    progress.observers.extend(added)
    try:
        progress.AdvanceTo(simulator, end_time, total_time)
    except RoleFailure:
        raise
    except RuntimeError as error:
        _NoteSimulatedTime(error, simulator)
        for watch in watches:
            watch.Check(simulator.get_context())
        raise error
    except BaseException as error:
        _NoteSimulatedTime(error, simulator)
        raise
    finally:
        for watch in added:
            progress.observers.remove(watch)


# The attribute under which AdvanceWatched leaves the simulated time on an exception.
_TIME_ATTRIBUTE = "anno_drake_simulated_time"


def _NoteSimulatedTime(error: BaseException, simulator) -> None:
    if not hasattr(error, _TIME_ATTRIBUTE):
        try:
            setattr(error, _TIME_ATTRIBUTE, float(simulator.get_context().get_time()))
        except (AttributeError, TypeError):
            pass  # (an exception type that takes no attributes: the time is left out)


def SimulatedTimeOf(error: BaseException) -> float | None:
    """The simulated time (s) at which `AdvanceWatched` saw an exception, or None."""
    return getattr(error, _TIME_ATTRIBUTE, None)
