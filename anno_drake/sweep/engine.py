"""Running a sweep's cases on Dask distributed: an embedded local cluster, or an existing one.

By default `RunSweep` starts a `LocalCluster` of single-threaded worker processes, one per core
(or `workers`), and closes it at the end; with `scheduler` it connects to a running cluster
(`dask scheduler` and a `dask worker ADDRESS` on each machine) and leaves it running. Each case
is one Dask task, `RunCase`, which runs the lab in a child process of the worker; the tasks are
submitted with `retries=2`, and the cases of a worker that is lost are rescheduled by Dask
itself on the others.

The output folder must be one every worker sees at the same path (a shared or network
filesystem when the workers are on other machines): the workers write the cases' records and
logs into it, and the sweep reads the records back there to skip what is done. A case whose
record is there is not run again unless `force` is given, so a sweep interrupted by Ctrl-C or a
crash resumes where it stopped.
"""

import logging
import os
import threading
from pathlib import Path

from anno_drake.sweep.case import (
    DEFAULT_MEMORY_LIMIT_MB,
    DEFAULT_TIME_LIMIT_S,
    CasePath,
    CaseResult,
    CheckLimits,
    ReadCaseResult,
    RunCase,
    SweepCase,
    WriteJsonAtomically,
)
from anno_drake.sweep.progress import SweepProgress

# How long to try to reach an existing scheduler before giving up (s).
CONNECT_TIMEOUT_S = 10
# Dask runs a task again this many times when it raises (RunCase raises only when the case
# cannot be run at all, e.g. the output folder is not writable on that worker).
TASK_RETRIES = 2


class SweepError(RuntimeError):
    """The sweep cannot run: a bad scheduler address, bad arguments. One line."""


# Dask's own periodic work, slowed for the embedded cluster. By default every worker samples
# its threads for the profiler every 10 ms and each server ticks its event loop every 20 ms;
# idle, that costs the scheduler and two workers about 0.15 of a core together (measured), which
# on a 2-core machine comes straight out of the two cases running there. A case is one long task
# and nothing here reads Dask's profiles, so these slower settings lose nothing (about 0.03 of a
# core measured). An existing cluster (`scheduler`) keeps its own configuration.
QUIET_DASK_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing": False,
}


def _StartCluster(workers: int):
    import dask
    from distributed import Client, LocalCluster

    # One process per worker, one thread each: a case is a child process that takes a core,
    # and a worker runs one at a time. The scheduler's web server on a free port (its usual
    # 8787 may be taken by another sweep, which would print a warning); no log lines (a case's
    # failure is in its record, and a worker cut off by Ctrl-C logs tracebacks that are noise).
    # The worker processes take the configuration from their nannies, which read it here.
    with dask.config.set(QUIET_DASK_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL)
        return Client(cluster), cluster


def _Connect(address: str):
    from distributed import Client

    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError, TypeError) as error:
        detail = " ".join(str(error).split()) or type(error).__name__
        raise SweepError(f"cannot reach the Dask scheduler at {address!r}: {detail}") from None


def _Running(client, keys: set) -> int:
    """How many of the sweep's tasks the cluster's workers are running now."""
    try:
        processing = client.processing()
        threads = sum(client.nthreads().values())
    except Exception:  # (a cluster going away while the line is redrawn)
        return 0
    # A worker holds the tasks it is given beyond its threads too; those wait.
    return min(threads, sum(1 for tasks in processing.values() for key in tasks if key in keys))


def RunSweep(cases: list[SweepCase], out_dir: Path, *, scheduler: str | None = None,
             workers: int | None = None, time_limit_s: float = DEFAULT_TIME_LIMIT_S,
             memory_limit_mb: int = DEFAULT_MEMORY_LIMIT_MB, progress: bool | None = True,
             force: bool = False) -> list[CaseResult]:
    """Runs the cases on Dask, skipping those already done in `out_dir`.

    Args:
        cases: the cases (two with the same id run once).
        out_dir: the output folder, on a filesystem every worker sees.
        scheduler: an existing Dask scheduler's address (tcp://host:port); None starts an
            embedded local cluster for the sweep and closes it at the end.
        workers: the embedded cluster's worker processes (default: the machine's cores).
        time_limit_s: each case's wall-time limit.
        memory_limit_mb: each case's address-space limit.
        progress: draw the status line on stderr: True when stderr is a terminal, "always"
            (or any other truthy value but True) regardless, False or None never.
        force: run every case again, records or not.

    Returns:
        Each case's record, in the order of `cases`. A case Dask could not run (its worker
        lost more often than Dask allows) is an "error" record that is not written, so that
        a rerun tries it again.

    Raises:
        SweepError: bad arguments, or no scheduler at `scheduler`.
        KeyboardInterrupt: after Ctrl-C, once the sweep's tasks are cancelled and its cluster
            closed (the records written so far stay).
    """
    try:
        CheckLimits(time_limit_s, memory_limit_mb)
    except ValueError as error:
        raise SweepError(str(error)) from None
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise SweepError(f"workers must be a whole number, at least 1, got {workers!r}")
    if scheduler is not None and workers is not None:
        raise SweepError("workers is for the embedded cluster; an existing scheduler's "
                         "cluster has the workers started for it")
    out_dir = Path(out_dir).resolve()
    (out_dir / "cases").mkdir(parents=True, exist_ok=True)
    ids = [case.case_id() for case in cases]
    done = {}
    if not force:
        for case_id in set(ids):
            record = ReadCaseResult(out_dir, case_id)
            if record is not None:
                done[case_id] = record
    to_run = {}
    for case, case_id in zip(cases, ids):
        if case_id not in done:
            to_run.setdefault(case_id, case)
    if to_run:
        done.update(_RunOnDask(to_run, out_dir, scheduler, workers, time_limit_s,
                               memory_limit_mb, progress))
    return [_Relabelled(done[case_id], case) for case, case_id in zip(cases, ids)]


def _Relabelled(record: CaseResult, case: SweepCase) -> CaseResult:
    """A record under the label its case has in this sweep (the id leaves the label out)."""
    if record.case.label == case.label:
        return record
    return CaseResult(case=case, case_id=record.case_id, status=record.status,
                      exit_code=record.exit_code, reason=record.reason, wall_s=record.wall_s,
                      result=record.result)


def _RunOnDask(to_run: dict, out_dir: Path, scheduler, workers, time_limit_s, memory_limit_mb,
               progress) -> dict:
    from distributed import as_completed

    if scheduler is None:
        client, cluster = _StartCluster(workers or os.cpu_count() or 1)
    else:
        client, cluster = _Connect(scheduler), None
    enabled = None if progress is True else bool(progress)
    line = SweepProgress(len(to_run), enabled=enabled)
    records = {}
    failed = 0
    futures = []
    stop = threading.Event()
    try:
        ids = list(to_run)
        keys = [f"anno-drake-case-{case_id}" for case_id in ids]
        futures = client.map(RunCase, [to_run[case_id] for case_id in ids], key=keys,
                             out_dir=out_dir, time_limit_s=time_limit_s,
                             memory_limit_mb=memory_limit_mb, retries=TASK_RETRIES, pure=False)
        by_key = dict(zip(keys, ids))
        pending = set(keys)

        def Redraw():
            while not stop.wait(1.0):
                line.Update(done=len(records), failed=failed,
                            running=_Running(client, pending))

        drawer = None
        if line.enabled:
            drawer = threading.Thread(target=Redraw, daemon=True)
            drawer.start()
        for future in as_completed(futures):
            case_id = by_key[future.key]
            pending.discard(future.key)
            try:
                record = future.result()
                # The worker wrote it into the shared folder; writing it here too keeps the
                # sweep's own folder whole should that folder not be shared after all.
                WriteJsonAtomically(CasePath(out_dir, case_id), record.to_json())
            except Exception as error:  # the task failed in Dask: its worker lost, say
                detail = " ".join(str(error).split())
                record = CaseResult(case=to_run[case_id], case_id=case_id, status="error",
                                    exit_code=None, wall_s=0.0,
                                    reason=f"Dask could not run it: {type(error).__name__}: "
                                           f"{detail}"[:300])
            records[case_id] = record
            failed += record.failed
            line.Update(done=len(records), failed=failed, running=_Running(client, pending),
                        force=True)
        stop.set()
        if drawer is not None:
            drawer.join()
        line.Close()
        return records
    except BaseException:
        stop.set()
        line.Close()
        client.cancel(futures, force=True)
        raise
    finally:
        stop.set()
        client.close()
        if cluster is not None:
            cluster.close()
