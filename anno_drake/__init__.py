"""The PROBOT Anno arm and a robotics course's five labs, simulated in Drake.

The package is grouped by concept, one folder a layer; a module imports only from its own
folder or from a folder below it (`tests/test_layout.py` checks this, lazy imports included):

0. `common/`   reading typed YAML (scenarios, configs) safely, every error naming its field
1. `arm/`      the arm: kinematics, joint limits, the station (plant, servos), sensors, and what
               every lab's scenario holds (the plant's and the simulator's configs)
2. `systems/`  LeafSystems around it: IK, Jacobian controller, Cartesian reference, quintics
3. `bell/`     Lab 5's parts: scenario, scene, strike bound, planner, ringer, collision monitor
4. `harness/`  running a lab: the replaceable roles, the watch on their outputs, progress
5. `labs/`     lab1 ... lab5: `Make<Lab>Diagram` and `Run<Lab>`; what the velocity labs share
6. `viz/`      Meshcat recordings, plots, each lab's visuals, the arm trace, tables, the report
7. `sweep/`    many runs of a lab at once on Dask, each a child process under its limits
8. `grade/`    submissions scored against a rubric, as a sweep; Gradescope's results.json
9. `cli.py`    the scripts' shared command line, on top of everything it runs and shows
10. `command.py` the `anno-drake` console script, which runs the scripts by subcommand

The names a user starts from are importable from here (`from anno_drake import RunLab1`).
They load on first use, so `import anno_drake` imports neither pydrake nor numpy: the command
line installs its Ctrl-C hook before the heavy imports.
"""

import importlib
from importlib import metadata

try:
    __version__ = metadata.version("anno-drake")
except metadata.PackageNotFoundError:  # (run from a source tree without installing it)
    __version__ = "0.1.0"

# Each public name and the module that defines it.
_EXPORTS = {
    "fk": "anno_drake.arm.kinematics",
    "ik_all": "anno_drake.arm.kinematics",
    "ik_nearest": "anno_drake.arm.kinematics",
    "MakeArmStation": "anno_drake.arm.station",
    "StationConfig": "anno_drake.arm.station",
    "Lab5Scenario": "anno_drake.bell.config",
    "LoadLab5Scenario": "anno_drake.bell.scenario",
    "LabScenario": "anno_drake.arm.scenario",
    "LoadLabScenario": "anno_drake.arm.scenario",
    "MakeLab1Diagram": "anno_drake.labs.lab1_kinematics",
    "RunLab1": "anno_drake.labs.lab1_kinematics",
    "MakeLab2Diagram": "anno_drake.labs.lab2_velocity",
    "RunLab2": "anno_drake.labs.lab2_velocity",
    "MakeLab3Diagram": "anno_drake.labs.lab3_trajectory",
    "RunLab3": "anno_drake.labs.lab3_trajectory",
    "MakeLab4Diagram": "anno_drake.labs.lab4_fixed_point",
    "RunLab4": "anno_drake.labs.lab4_fixed_point",
    "MakeLab5Diagram": "anno_drake.labs.lab5_bell",
    "RunLab5": "anno_drake.labs.lab5_bell",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    """Imports a public name's module on first use (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'anno_drake' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
