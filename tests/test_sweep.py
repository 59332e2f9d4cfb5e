"""Sweeps run for real: on the embedded Dask cluster, on a Dask cluster of separate scheduler and
worker processes, with cases that fail in every way a case can, and rerun.

Every case is a real child process running a lab's script. They are kept short: Lab 5 runs
10 s of its 100 (the approach and the first strike, enough to compare every figure with the
lab run directly), and the failing cases are Lab 1 with an IK replacement
(tests/data/sweep_faulty_ik.py) that fails when the lab calls it, before anything is
simulated, so that each ends within the child's start-up time.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from anno_drake.sweep import engine
from anno_drake.sweep.case import CasePath, SweepCase
from anno_drake.sweep.engine import RunSweep, SweepError
from anno_drake.sweep.summary import CsvText

FAULTY = "tests/data/sweep_faulty_ik.py"
LAB5_SHORT = ["{duration: 10}"]


def _Faulty(name: str) -> dict:
    return {"ik": f"{FAULTY}:{name}"}


def _Record(out_dir: Path, result) -> dict:
    return json.loads(CasePath(out_dir, result.case_id).read_text())


def test_three_cases_on_the_embedded_cluster_give_the_labs_own_figures(tmp_path,
                                                                        lab5_script_run):
    # The lab's script run directly, in this process: its 10 s with --duration 10 (conftest.py,
    # shared with test_visuals.py), the same scenario as the case's --scenario-text.
    assert lab5_script_run.status == 0
    expected = lab5_script_run.data
    assert expected["duration"] == 10.0
    cases = [SweepCase("lab5", scenario_text=LAB5_SHORT, label="lab5 10 s"),
             SweepCase("lab1", scenario_text=["{plant_config: {time_stp: 0.001}}"],
                       label="typo"),
             SweepCase("lab1", use=_Faulty("Raises"), label="raises")]
    out_dir = tmp_path / "sweep"
    results = RunSweep(cases, out_dir, workers=2, time_limit_s=300, progress=False)

    assert [result.case for result in results] == cases
    lab5, typo, raises = results
    assert (lab5.status, lab5.exit_code, lab5.reason) == ("ok", 0, "")
    assert expected["strikes"] >= 1 and lab5.result["strikes"] == expected["strikes"]
    assert lab5.result["min_clearance"] == expected["min_clearance"]
    # Every figure but the planner's own wall time is the direct run's, to the bit.
    assert {key: value for key, value in lab5.result.items() if key != "planning_time"} == {
        key: value for key, value in expected.items() if key != "planning_time"}
    assert 0 < lab5.wall_s < 300

    assert (typo.status, typo.exit_code, typo.result) == ("bad_input", 2, None)
    assert "unknown field 'plant_config.time_stp'" in typo.reason
    assert (raises.status, raises.exit_code) == ("role_failed", 4)
    assert raises.reason.startswith("error: the ik replacement Raises raised RuntimeError: "
                                    "this IK always fails")
    # Each record is on disk as returned, and the table has the lab's figures.
    for result in results:
        assert _Record(out_dir, result) == json.loads(json.dumps(result.to_json()))
    row = CsvText(results).splitlines()[1].split(",")
    assert row[:3] == ["lab5 10 s", lab5.case_id, "ok"]
    assert row[-5:] == [str(expected["strikes"]), str(expected["strike_bound"]),
                        repr(expected["strikes"] / expected["strike_bound"]),
                        repr(expected["min_clearance"]), str(expected["collisions"])]


def test_cases_that_hang_abort_or_eat_memory_are_recorded_and_a_rerun_skips_them(tmp_path):
    scenario = tmp_path / "lab1.yaml"
    scenario.write_text("plant_config: {time_step: 0.001}\n")
    cases = [SweepCase("lab1", use=_Faulty("Hangs"), label="hangs"),
             SweepCase("lab1", scenario=str(scenario), use=_Faulty("Aborts"), label="aborts"),
             SweepCase("lab1", use=_Faulty("EatsMemory"), label="eats memory")]
    # The hung case is waited out to the limit, so the test takes at least that long; the
    # same limit applies to the cases that fail at start-up, so it must cover a child's start
    # on a busy machine: a Lab 1 child reaches its IK in about 2 s of CPU (measured on a quiet
    # machine), and 12 s allows six times that (30 s here cost 18 s more of every run).
    limit = 12.0
    out_dir = tmp_path / "sweep"
    start = time.monotonic()
    results = RunSweep(cases, out_dir, workers=2, time_limit_s=limit, memory_limit_mb=2000,
                       progress=False)
    elapsed = time.monotonic() - start
    hangs, aborts, memory = results
    assert (hangs.status, hangs.exit_code) == ("timeout", -signal.SIGKILL)
    assert hangs.reason == f"still running after the time limit of {limit:g} s (killed)"
    # Killed at the limit, not long after it.
    assert limit <= hangs.wall_s < limit + 2
    assert (aborts.status, aborts.exit_code) == ("crashed", -signal.SIGABRT)
    assert aborts.reason.startswith("killed by SIGABRT")
    assert memory.status == "memory"
    assert memory.reason.startswith("ran out of memory under the limit of 2000 MB: error: the "
                                    "ik replacement EatsMemory raised MemoryError")
    # The sweep went on around the hung case: the other two ran beside it on the second worker.
    assert elapsed < limit + aborts.wall_s + memory.wall_s + 15

    # A rerun starts no child: every record and log is left as it was.
    files = sorted((out_dir / "cases").glob("*.json")) + sorted((out_dir / "logs").glob("*"))
    stamps = {path: path.stat().st_mtime_ns for path in files}
    again = RunSweep(cases, out_dir, workers=2, time_limit_s=limit, progress=False)
    assert [result.to_json() for result in again] == [result.to_json() for result in results]
    assert {path: path.stat().st_mtime_ns for path in files} == stamps

    # An edited scenario file makes its case another one: it alone runs.
    scenario.write_text("plant_config: {time_step: 0.0005}\n")
    edited = RunSweep(cases, out_dir, workers=2, time_limit_s=limit, progress=False)
    assert [result.case_id == old.case_id for result, old in zip(edited, results)] == [
        True, False, True]
    assert edited[1].status == "crashed"
    new_files = set((out_dir / "cases").glob("*.json")) | set((out_dir / "logs").glob("*"))
    assert new_files - set(files) == {CasePath(out_dir, edited[1].case_id),
                                      out_dir / "logs" / f"{edited[1].case_id}.log"}
    assert {path: path.stat().st_mtime_ns for path in files} == stamps


def _FreePort() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _Stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.fixture
def dask_cluster(tmp_path):
    """A `dask scheduler` and two `dask worker` processes on 127.0.0.1, stopped at the end."""
    from distributed import Client

    dask = str(Path(sys.executable).with_name("dask"))
    address = f"tcp://127.0.0.1:{_FreePort()}"
    quiet = {"cwd": tmp_path, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL,
             "start_new_session": True}
    processes = []
    try:
        processes.append(subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
             "--dashboard-address", ":0"], **quiet))
        for _ in range(2):
            processes.append(subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                 "--dashboard-address", ":0"], **quiet))
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            _Stop(process)


def _Parent(pid: int) -> int:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(next(line.split()[1] for line in status.splitlines()
                    if line.startswith("PPid:")))


def _KillTheWorkerOfTheFirstChild(out_dir: Path, killed: dict) -> None:
    """Waits for a lab child writing into out_dir, then kills the worker that started it."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        for entry in Path("/proc").iterdir():
            try:
                command = (entry / "cmdline").read_bytes().split(b"\0")
            except (OSError, ValueError):
                continue
            if b"lab1_kinematics.py" in b" ".join(command) and str(out_dir).encode() in (
                    b" ".join(command)) and b"--use" not in command:
                killed["child"] = int(entry.name)
                killed["worker"] = _Parent(killed["child"])
                os.kill(killed["worker"], signal.SIGKILL)
                return
        time.sleep(0.2)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_sweep_runs_on_a_separate_dask_scheduler_and_workers(dask_cluster, tmp_path):
    import threading

    cases = [SweepCase("lab1", label="lab1"),
             SweepCase("lab1", use=_Faulty("Raises"), label="raises")]
    out_dir = tmp_path / "sweep"
    # The worker running the Lab 1 case is killed once the case has started: Dask runs the
    # case again on a worker that is left (the killed one's nanny starts it again too).
    killed = {}
    killer = threading.Thread(target=_KillTheWorkerOfTheFirstChild, args=(out_dir, killed))
    killer.start()
    results = RunSweep(cases, out_dir, scheduler=dask_cluster, time_limit_s=300,
                       progress=False)
    killer.join()
    assert set(killed) == {"child", "worker"}
    # The lab the lost worker had started did not outlive it.
    assert not Path(f"/proc/{killed['child']}").exists() or (
        "zombie" in Path(f"/proc/{killed['child']}/status").read_text())
    lab1, raises = results
    assert (lab1.status, raises.status) == ("ok", "role_failed")
    # Lab 1's own figures came back through the cluster (its FK to rounding, its IK to 1e-11).
    assert len(lab1.result["fk"]) == 3 and len(lab1.result["ik"]) == 3
    assert max(item["position_error"] for item in lab1.result["fk"]) < 1e-13
    assert max(item["position_error"] for item in lab1.result["ik"]) < 1e-10
    for result in results:
        assert _Record(out_dir, result)["status"] == result.status
    # The cluster is the test's: the sweep leaves it running.
    from distributed import Client

    with Client(dask_cluster, timeout=30) as client:
        assert len(client.scheduler_info()["workers"]) == 2


def test_a_scheduler_that_is_not_there_is_one_clean_error(tmp_path, monkeypatch):
    monkeypatch.setattr(engine, "CONNECT_TIMEOUT_S", 2)
    address = f"tcp://127.0.0.1:{_FreePort()}"
    with pytest.raises(SweepError) as error:
        RunSweep([SweepCase("lab1")], tmp_path / "out", scheduler=address, progress=False)
    assert str(error.value).startswith(f"cannot reach the Dask scheduler at '{address}': ")
    assert "\n" not in str(error.value)
    with pytest.raises(SweepError, match="cannot reach the Dask scheduler at 'nonsense://x'"):
        RunSweep([SweepCase("lab1")], tmp_path / "out", scheduler="nonsense://x",
                 progress=False)


def test_the_embedded_clusters_workers_run_with_dasks_periodic_work_slowed():
    # The quiet settings must reach the worker processes (they read them from their nannies),
    # not only this process: each worker reports its own configuration.
    import dask

    client, cluster = engine._StartCluster(1)
    try:
        keys = list(engine.QUIET_DASK_CONFIG)
        reported = client.run(lambda: {key: dask.config.get(key) for key in keys})
    finally:
        client.close()
        cluster.close()
    assert len(reported) == 1
    assert list(reported.values())[0] == engine.QUIET_DASK_CONFIG
    # And the setting does not outlive the cluster in the process that started it.
    assert dask.config.get("distributed.worker.profile.enabled") is True
