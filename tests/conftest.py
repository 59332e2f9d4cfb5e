"""What the test modules share: each lab's nominal run, simulated once per test process, and
the grouping that keeps the tests of one expensive fixture on one pytest-xdist worker.

The nominal runs are the labs' own (`RunLab1()` ... `RunLab4()`, every setting at its default),
with the servo's demanded torque read at every step on the side: the modules that check the
labs' figures and the effort-limit test read the same simulation instead of each running it
again. Likewise Lab 3's script and Lab 5's (10 s of it) are run once with every output it
writes, for the tests of those outputs and the tests that compare another run's figures with
the script's own. A test must not change what it is handed (the dicts and logs are shared).
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.framework import EventStatus

TESTS = Path(__file__).resolve().parent


@dataclass(frozen=True)
class NominalRun:
    """A lab's default run: what its Run function returned, and the largest torque (N m, per
    joint) the servo demanded at any step of any simulation the run made."""

    results: dict
    peak_torque: np.ndarray


def TrackPeakTorques(patch: pytest.MonkeyPatch, module) -> np.ndarray:
    """Makes every Simulator `module` creates (through `patch`) report the station's demanded
    torques at every step to a monitor that changes nothing; returns the array (N m, per joint)
    that then holds the largest of each joint's over all of them."""
    peak = np.zeros(6)
    original = module.Simulator

    def make(diagram, context=None):
        simulator = original(diagram, context) if context is not None else original(diagram)
        station = diagram.GetSubsystemByName("station")
        port = station.GetOutputPort("arm.torque_commanded")

        def monitor(root_context):
            tau = port.Eval(station.GetMyContextFromRoot(root_context))
            np.maximum(peak, np.abs(tau), out=peak)
            return EventStatus.DidNothing()

        simulator.set_monitor(monitor)
        return simulator

    patch.setattr(module, "Simulator", make)
    return peak


def _RunMeasuringTorques(module, run) -> NominalRun:
    """Calls `run()` with the station's demanded torques tracked (`TrackPeakTorques`) and
    returns both."""
    with pytest.MonkeyPatch.context() as patch:
        peak = TrackPeakTorques(patch, module)
        results = run()
    peak.flags.writeable = False
    return NominalRun(results, peak)


@pytest.fixture
def track_peak_torques(monkeypatch):
    """`TrackPeakTorques` for one test: call it with a lab module before running the lab."""
    return lambda module: TrackPeakTorques(monkeypatch, module)


@pytest.fixture(scope="session")
def lab1_nominal() -> NominalRun:
    from anno_drake.labs import lab1_kinematics

    return _RunMeasuringTorques(lab1_kinematics, lab1_kinematics.RunLab1)


@pytest.fixture(scope="session")
def lab2_nominal() -> NominalRun:
    """Lab 2 closed loop and open loop (the torques are the larger of the two runs')."""
    from anno_drake.labs import lab2_velocity, velocity

    return _RunMeasuringTorques(velocity, lab2_velocity.RunLab2)


@pytest.fixture(scope="session")
def lab3_nominal() -> NominalRun:
    from anno_drake.labs import lab3_trajectory

    return _RunMeasuringTorques(lab3_trajectory, lab3_trajectory.RunLab3)


@pytest.fixture(scope="session")
def lab4_nominal() -> NominalRun:
    """Lab 4 closed loop and open loop (the torques are the larger of the two runs')."""
    from anno_drake.labs import lab4_fixed_point, velocity

    return _RunMeasuringTorques(velocity, lab4_fixed_point.RunLab4)


@dataclass(frozen=True)
class ScriptRun:
    """A lab script of `diagrams/` run in-process with --json, --plots and --record: its exit
    status, its JSON read back (None if it wrote none), and the folder it wrote into (the JSON
    `<script>.json`, the plots and the replay `<script>.html`)."""

    status: int
    data: dict | None
    folder: Path


def _RunScript(tmp_path_factory, name: str, *extra: str) -> ScriptRun:
    from lab_scripts import LoadScript

    folder = tmp_path_factory.mktemp(name)
    json_path = folder / f"{name}.json"
    # File names in `extra` are the folder's.
    extra = [str(folder / value) if value.endswith((".csv", ".json")) else value
             for value in extra]
    status = LoadScript(name).main(["--quiet", "--json", str(json_path), "--plots", str(folder),
                                    "--record", str(folder / f"{name}.html"), *extra])
    data = json.loads(json_path.read_text()) if json_path.exists() else None
    return ScriptRun(status, data, folder)


@pytest.fixture(scope="session")
def lab3_script_run(tmp_path_factory) -> ScriptRun:
    """`diagrams/lab3_trajectory.py`, every setting at its default, which also exports what it
    commanded at 100 Hz (`lab3.csv` and `lab3.json` in its folder; the exports change no
    figure)."""
    return _RunScript(tmp_path_factory, "lab3_trajectory", "--export-rate", "100",
                      "--export-velocity", "lab3.csv", "--export-trajectory", "lab3.json")


@pytest.fixture(scope="session")
def lab5_script_run(tmp_path_factory) -> ScriptRun:
    """`diagrams/lab5_bell.py --duration 10`: 10 s of the 100, the approach and the first
    strike, which is all that the tests reading it need (the 100 s run is test_lab5.py's)."""
    return _RunScript(tmp_path_factory, "lab5_bell", "--duration", "10")


# --- grouping for pytest-xdist -----------------------------------------------------------------


def _SharedFixtures(item) -> list[tuple[str, str, int]]:
    """The module- or session-scoped fixtures defined under tests/ that `item` needs, directly
    or through other fixtures, each as (where it is defined, its name, which of its parameters:
    each parameter of a parametrized fixture is a fixture of its own)."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return []
    indices = getattr(getattr(item, "callspec", None), "indices", {})
    shared = []
    for name in info.names_closure:
        definitions = info.name2fixturedefs.get(name)
        if not definitions:
            continue
        definition = definitions[-1]
        if definition.scope not in ("module", "package", "session"):
            continue
        code = getattr(definition.func, "__code__", None)
        if code is None or not Path(code.co_filename).resolve().is_relative_to(TESTS):
            continue
        shared.append((definition.baseid, name, indices.get(name, -1)))
    return shared


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist (`--dist loadgroup`), puts the tests that share an expensive fixture
    in one group, so that the fixture is built once and not once on each worker. Tests sharing
    one fixture and another join one group with both (the groups are the connected parts)."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    parent: dict = {}

    def root(key):
        while parent.setdefault(key, key) != key:
            parent[key] = parent[parent[key]]
            key = parent[key]
        return key

    needs = {}
    for item in items:
        shared = _SharedFixtures(item)
        needs[item.nodeid] = shared
        for other in shared[1:]:
            parent[root(other)] = root(shared[0])
    for item in items:
        shared = needs[item.nodeid]
        if shared:
            baseid, name, index = root(shared[0])
            # Not "name[index]": xdist reads the group from the test's id after its last "@"
            # only when that "@" comes after the id's last "]", so a group name ending in "]"
            # is no group at all (each of its tests was scheduled alone).
            suffix = f".{index}" if index >= 0 else ""
            item.add_marker(pytest.mark.xdist_group(f"{baseid or 'tests'}::{name}{suffix}"))
