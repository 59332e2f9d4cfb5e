"""The sweep file: a lab and the axes to cross, read typed from YAML, every error naming its field.

    lab: lab5
    scenarios: [models/scenarios/lab5_short.yaml, my_scene.yaml]   # an axis of files
    random_scenes: {count: 40, seed: 1}                           # Lab 5 only: more scenes
    realism: [ideal, course]                                       # an axis of profiles
    seeds: [0, 1]                                                  # an axis of seeds
    use: [{}, {bell_ringer: my_ringer.py:MyRinger}]                # an axis of replacements
    overrides: ["{duration: 20}", "{duration: 40}"]                # an axis of YAML texts
    scenario_text: ["{monitor_period: 0.01}"]                      # laid on every case
    time_limit_s: 600
    memory_limit_mb: 4000

The cases are the cross product of the axes given (an axis left out is one value: the lab's
default); the random scenes join the scenario files' axis. Each case's scenario text is the
file's `scenario_text` in order, then its `overrides` item. A relative path (a scenario, a
realism file, a replacement's `file.py`) is taken from the sweep file's folder when it is
there, else from the repository's root (so `models/scenarios/...` works from anywhere); one
in neither is refused when the file is read.
"""

import dataclasses
import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from anno_drake.common.yaml_config import (
    LoadTypedYaml,
    ParseYamlText,
    ReadYamlFile,
    ScenarioError,
    Shown,
)
from anno_drake.sweep.case import (
    DEFAULT_MEMORY_LIMIT_MB,
    DEFAULT_TIME_LIMIT_S,
    LAB_SCRIPTS,
    MIN_MEMORY_LIMIT_MB,
    REPOSITORY_ROOT,
    SweepCase,
)

# A sweep of more cases than this is surely a mistake in its axes.
MAX_CASES = 100_000
MAX_RANDOM_SCENES = 10_000


@dataclass
class RandomScenes:
    """Lab 5 scenes drawn by `anno_drake.bell.random_scenes` (count 0: none)."""

    count: int = 0
    seed: int = 0


@dataclass
class Replacements:
    """One value of the `use` axis, and a submission manifest's `roles`
    (`anno_drake.grade.manifest`): the roles replaced, each `file.py:Name` or `module:Name`
    ("" or left out: the built-in).

    Attributes:
        ik: Lab 1's IK.
        controller: Labs 2 and 4's velocity controller.
        trajectory: Lab 3's trajectory source.
        bell_ringer: Lab 5's bell ringer.
    """

    ik: str = ""
    controller: str = ""
    trajectory: str = ""
    bell_ringer: str = ""


@dataclass
class SweepFile:
    """A sweep file's fields (see the module docstring).

    The lists of strings are typed `list[str] | None` because the typed-YAML reader checks only
    lists of numbers and of mappings itself; `LoadSweepFile` checks them before it.
    """

    lab: str = ""
    scenarios: list[str] | None = None
    random_scenes: RandomScenes = field(default_factory=RandomScenes)
    realism: list[str] | None = None
    seeds: list[int] = field(default_factory=list)
    use: list[Replacements] = field(default_factory=list)
    overrides: list[str] | None = None
    scenario_text: list[str] | None = None
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    memory_limit_mb: int = DEFAULT_MEMORY_LIMIT_MB


_STRING_LISTS = ("scenarios", "realism", "overrides", "scenario_text")
# Fields whose items may be written as YAML mappings, turned into YAML text.
_YAML_TEXT_LISTS = ("overrides", "scenario_text")


def _Normalized(raw: dict) -> dict:
    """The fields the typed reader does not check, checked; YAML mappings given for the YAML
    texts written back as text."""
    raw = dict(raw)
    for name in _STRING_LISTS:
        if name not in raw or raw[name] is None:
            continue  # (a missing value is the reader's to name)
        value = raw[name]
        if not isinstance(value, list):
            raise ScenarioError(f"{name} must be a list, got {Shown(value)}")
        if not value:
            raise ScenarioError(f"{name} is an empty list: leave it out for the lab's default")
        items = []
        for index, item in enumerate(value):
            if name in _YAML_TEXT_LISTS and isinstance(item, dict):
                item = yaml.safe_dump(item, default_flow_style=True).strip()
            if not isinstance(item, str) or not item.strip():
                raise ScenarioError(f"{name}[{index}] must be a non-empty string, got "
                                    f"{Shown(item)}")
            items.append(item)
        raw[name] = items
    seeds = raw.get("seeds")
    if isinstance(seeds, list):
        for index, seed in enumerate(seeds):
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise ScenarioError(f"seeds[{index}] must be a whole number, at least 0, got "
                                    f"{Shown(seed)}")
    return raw


def _Resolve(path: str, folder: Path, name: str) -> str:
    """A relative path from the sweep file's folder, else the repository's root."""
    given = Path(path).expanduser()
    if given.is_absolute():
        candidates = [given]
    else:
        candidates = [folder / given, REPOSITORY_ROOT / given]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate.resolve())
    where = "" if given.is_absolute() else f" (looked in {folder} and the repository's root)"
    raise ScenarioError(f"{name}: no file {path}{where}")


def _ResolveSpec(spec: str, folder: Path, name: str) -> str:
    """A replacement's `file.py:Name` with its file resolved; `module:Name` as it is."""
    if ":" not in spec:
        raise ScenarioError(f"{name} must be 'file.py:Name' or 'module:Name', got {Shown(spec)}")
    target, attribute = spec.rsplit(":", 1)
    if not target or not attribute:
        raise ScenarioError(f"{name} must be 'file.py:Name' or 'module:Name', got {Shown(spec)}")
    if target.endswith(".py") or "/" in target:
        return f"{_Resolve(target, folder, name)}:{attribute}"
    return spec


def _CheckValues(sweep: SweepFile) -> None:
    if sweep.lab not in LAB_SCRIPTS:
        raise ScenarioError(f"lab must be one of {', '.join(LAB_SCRIPTS)}, got {Shown(sweep.lab)}"
                            if sweep.lab else f"lab is missing: one of {', '.join(LAB_SCRIPTS)}")
    count, seed = sweep.random_scenes.count, sweep.random_scenes.seed
    for name, value, lowest in (("random_scenes.count", count, 0),
                                ("random_scenes.seed", seed, 0)):
        if isinstance(value, float) or value < lowest:
            raise ScenarioError(f"{name} must be a whole number, at least {lowest}, got "
                                f"{Shown(value)}")
    if count > MAX_RANDOM_SCENES:
        raise ScenarioError(f"random_scenes.count must be at most {MAX_RANDOM_SCENES}, got "
                            f"{count}")
    if count and sweep.lab != "lab5":
        raise ScenarioError(f"random_scenes draws Lab 5 scenes; this sweep's lab is {sweep.lab}")
    if not (math.isfinite(sweep.time_limit_s) and sweep.time_limit_s > 0):
        raise ScenarioError(f"time_limit_s must be a positive number of seconds, got "
                            f"{Shown(sweep.time_limit_s)}")
    if isinstance(sweep.memory_limit_mb, float) or sweep.memory_limit_mb < MIN_MEMORY_LIMIT_MB:
        raise ScenarioError(f"memory_limit_mb must be a whole number, at least "
                            f"{MIN_MEMORY_LIMIT_MB} (pydrake's own need), got "
                            f"{Shown(sweep.memory_limit_mb)}")
    for index, replacements in enumerate(sweep.use):
        for role, spec in dataclasses.asdict(replacements).items():
            if spec and not _RoleFits(role, sweep.lab):
                raise ScenarioError(f"use[{index}].{role}: {sweep.lab} has no role {role}")


# The roles each lab takes (README "Your own IK, controller, trajectory or bell ringer").
_ROLES = {"lab1": ("ik",), "lab2": ("controller",), "lab3": ("trajectory",),
          "lab4": ("controller",), "lab5": ("bell_ringer",)}


def _RoleFits(role: str, lab: str) -> bool:
    return role in _ROLES[lab]


def LoadSweepFile(path: Path) -> SweepFile:
    """Reads and checks a sweep file, its relative paths resolved (see the module docstring).

    Raises:
        ScenarioError: one line naming the field (or the place in the file).
    """
    path = Path(path)
    raw = ParseYamlText(ReadYamlFile(path, "sweep"), "the sweep file")
    if raw is None:
        raise ScenarioError(f"the sweep file {path} is empty: it needs at least lab")
    if not isinstance(raw, dict):
        raise ScenarioError(f"the sweep file must be a mapping of fields, got {Shown(raw)}")
    raw = _Normalized(raw)
    sweep = LoadTypedYaml(SweepFile, text=yaml.safe_dump(raw), what="sweep file")
    _CheckValues(sweep)
    folder = path.resolve().parent
    if sweep.scenarios:
        sweep.scenarios = [_Resolve(item, folder, f"scenarios[{index}]")
                           for index, item in enumerate(sweep.scenarios)]
    if sweep.realism:
        sweep.realism = [
            _Resolve(item, folder, f"realism[{index}]")
            if item.endswith((".yaml", ".yml")) or "/" in item else item
            for index, item in enumerate(sweep.realism)]
    for index, replacements in enumerate(sweep.use):
        for role, spec in dataclasses.asdict(replacements).items():
            if spec:
                setattr(replacements, role,
                        _ResolveSpec(spec, folder, f"use[{index}].{role}"))
    return sweep


def RandomScenarioFiles(sweep: SweepFile, out_dir: Path) -> list[str]:
    """The random scenes' files, written into `out_dir/scenes/` (none when count is 0).

    Raises:
        ScenarioError: random scenes asked for and their generator not there.
    """
    if not sweep.random_scenes.count:
        return []
    try:
        from anno_drake.bell.random_scenes import RandomLab5Scenarios
    except ModuleNotFoundError as error:
        if error.name != "anno_drake.bell.random_scenes":
            raise
        raise ScenarioError("random_scenes: random scenes are not available yet "
                            "(anno_drake.bell.random_scenes is missing)") from None
    out_dir = Path(out_dir).resolve()
    files = RandomLab5Scenarios(sweep.random_scenes.count, sweep.random_scenes.seed,
                                out_dir / "scenes")
    return [str(Path(item).resolve()) for item in files]


def _ShortName(path: str) -> str:
    return Path(path).stem


def _UseLabel(replacements: dict) -> str:
    given = [f"{role}={spec.rsplit(':', 1)[1]}" for role, spec in replacements.items()]
    return "+".join(given) if given else "built-in"


def SweepCases(sweep: SweepFile, out_dir: Path) -> list[SweepCase]:
    """The sweep's cases: the cross product of its axes, each labelled by the values of the
    axes that were given.

    Args:
        sweep: the sweep file, as `LoadSweepFile` read it.
        out_dir: the sweep's output folder (random scenes are written into its `scenes/`).

    Raises:
        ScenarioError: too many cases, or random scenes that cannot be drawn.
    """
    scenario_axis = list(sweep.scenarios or []) + RandomScenarioFiles(sweep, out_dir)
    axes = {
        "scenario": scenario_axis or [None],
        "realism": list(sweep.realism or [None]),
        "seed": list(sweep.seeds or [None]),
        "use": [{role: spec for role, spec in dataclasses.asdict(item).items() if spec}
                for item in sweep.use] or [{}],
        "override": list(sweep.overrides or [None]),
    }
    total = math.prod(len(values) for values in axes.values())
    if total > MAX_CASES:
        raise ScenarioError(f"the sweep has {total} cases, more than {MAX_CASES}: fewer axis "
                            "values")
    given = {name for name, values in axes.items() if values != [None] and values != [{}]}
    cases = []
    for scenario, realism, seed, use, override in itertools.product(*axes.values()):
        parts = []
        if "scenario" in given:
            parts.append(_ShortName(scenario))
        if "realism" in given:
            parts.append(_ShortName(realism) if "/" in realism else realism)
        if "seed" in given:
            parts.append(f"seed={seed}")
        if "use" in given:
            parts.append(_UseLabel(use))
        if "override" in given:
            parts.append(override)
        texts = list(sweep.scenario_text or []) + ([override] if override is not None else [])
        cases.append(SweepCase(lab=sweep.lab, scenario=scenario, scenario_text=texts,
                               realism=realism, seed=seed, use=use,
                               label=" ".join(parts) or sweep.lab))
    return cases
