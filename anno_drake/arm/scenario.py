"""What every lab's scenario holds: the plant's own config and the simulator's.

A lab's scenario is one dataclass read from YAML (`anno_drake.common.yaml_config`): the lab's
inputs (Lab 5's scene, for instance) beside Drake's `MultibodyPlantConfig` (time step, discrete
solver, sampled output ports) and `SimulatorConfig`, so that a run is described by one file,
and a command-line option such as `--time-step` only writes into it.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_dump_typed
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.primitives import ConstantVectorSource

from anno_drake.arm.realism import RealismConfig
from anno_drake.arm.station import CheckPlantConfig, DefaultPlantConfig, StationConfig
from anno_drake.common.yaml_config import LoadTypedYaml, ScenarioError

# The plant's step (s): a shorter one adds steps the figures cannot show (and a typo such as
# 1e-6 would look like a hang); a step longer than a second steps over a whole lab's motion.
MIN_TIME_STEP = 1e-4
MAX_TIME_STEP = 1.0
# A run must cover at least this many plant steps: with fewer there is nothing to measure (no
# logged motion, no figure).
MIN_STEPS = 10


@dataclass(eq=False)
class LabScenario:
    """The parts of a lab's scenario every lab has.

    Attributes:
        plant_config: Drake's MultibodyPlantConfig for the arm's plant: `time_step` (s, the
            plant's discrete step, in [1e-4, 1]), `discrete_contact_approximation`,
            `use_sampled_output_ports` (false: the servos read the state of this step, not the
            last one's) and Drake's contact settings.
        simulator_config: Drake's SimulatorConfig (the plant is discrete, so the integrator
            settings matter only to continuous systems a replacement adds;
            `target_realtime_rate` paces the run, 0 is as fast as possible).
        realism: how the simulated arm departs from the ideal one (`RealismConfig`: the servo
            kind, the command stream, the sensors, model error, friction, the seed); default
            the ideal profile. `--realism NAME|FILE` lays a profile of models/realism/ on it.
    """

    plant_config: MultibodyPlantConfig = field(default_factory=DefaultPlantConfig)
    simulator_config: SimulatorConfig = field(default_factory=SimulatorConfig)
    realism: RealismConfig = field(default_factory=RealismConfig)

    def __eq__(self, other) -> bool:
        # Drake's config structs compare by identity; their YAML compares by value.
        return type(other) is type(self) and ScenarioYaml(other) == ScenarioYaml(self)


def ScenarioYaml(scenario) -> str:
    """A scenario as the YAML a scenario file would hold: every field, defaults included, the
    lab's own first and the plant's and simulator's configs last."""
    fields = yaml.safe_load(yaml_dump_typed(scenario))
    shared = ("realism", "plant_config", "simulator_config")
    ordered = {key: value for key, value in fields.items() if key not in shared}
    ordered.update({key: fields[key] for key in shared if key in fields})
    return yaml.dump(ordered, Dumper=_ScenarioDumper, sort_keys=False)


class _ScenarioDumper(yaml.SafeDumper):
    """Mappings in block style, lists of numbers on one line (as a person writes a pose)."""


_ScenarioDumper.add_representer(
    list, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data,
                                                         flow_style=True))


def CheckLabScenario(scenario: LabScenario) -> None:
    """Raises ScenarioError naming the first bad field of the plant's or simulator's config."""
    time_step = scenario.plant_config.time_step
    if not (math.isfinite(time_step) and MIN_TIME_STEP <= time_step <= MAX_TIME_STEP):
        raise ScenarioError(
            f"plant_config.time_step must be in [{MIN_TIME_STEP:g}, {MAX_TIME_STEP:g}] s, got "
            f"{time_step!r}"
        )
    try:
        CheckPlantConfig(scenario.plant_config)
    except ValueError as error:
        raise ScenarioError(f"plant_config: {error}") from error
    try:
        StationConfig().check(time_step)
    except ValueError as error:
        raise ScenarioError(
            f"plant_config.time_step {time_step:g} s is too long for the arm's servos: {error}"
        ) from error
    CheckSimulatorConfig(scenario.simulator_config)
    scenario.realism.check(time_step)


def CheckSimulatorConfig(config: SimulatorConfig, name: str = "simulator_config") -> None:
    """Raises ScenarioError naming a bad field of a SimulatorConfig.

    The labs' motions are timed from t = 0, so `start_time` must be 0.
    """
    if config.start_time != 0.0:
        raise ScenarioError(
            f"{name}.start_time must be 0 (every lab's motion is timed from t = 0), got "
            f"{config.start_time!r}"
        )
    rate = config.target_realtime_rate
    if not (math.isfinite(rate) and rate >= 0.0):
        raise ScenarioError(
            f"{name}.target_realtime_rate must be 0 (as fast as possible) or a positive rate, "
            f"got {rate!r}"
        )
    for key in ("max_step_size", "accuracy"):
        value = getattr(config, key)
        if not (math.isfinite(value) and value > 0.0):
            raise ScenarioError(f"{name}.{key} must be a positive number, got {value!r}")
    # Drake knows its integrators' names; ask it on a system without state.
    try:
        ApplySimulatorConfig(config, Simulator(ConstantVectorSource([0.0])))
    except (RuntimeError, ValueError) as error:
        first = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise ScenarioError(f"{name}.integration_scheme {config.integration_scheme!r}: "
                            f"{first}") from error


def LoadLabScenario(filename: str | Path | None = None, *, data: str | None = None,
                    overrides: Sequence[str] = ()) -> LabScenario:
    """Loads and checks the scenario of Labs 1 to 4 (their inputs are the course's, fixed; the
    scenario holds the plant's and simulator's configs).

    Args:
        filename: a YAML file; default none: every field at its default.
        data: YAML text instead of a file.
        overrides: YAML mappings laid on it in order (`--scenario-text`).

    Raises:
        ScenarioError: naming the bad field, in one line.
    """
    scenario = LoadTypedYaml(LabScenario, path=filename, text=data, overrides=overrides)
    CheckLabScenario(scenario)
    return scenario
