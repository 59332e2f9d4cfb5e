"""Random Lab 5 scenes: B, the bell and the obstacle drawn at random, each checked by the loader.

A scene is drawn from `SceneRanges` (all in the table's frame, metres, the arm's base at the
origin), written as the YAML text of a scenario file and loaded by `LoadLab5Scenario`: a draw is
kept exactly when the loader accepts it, so a generated file is valid by the same checks every
scenario file meets (B and the bell reachable tool-down inside the joint limits, the arm standing
at A, B and the bell clear of the obstacle, the table and its own base by the margin, ...). A
draw the loader refuses is drawn again, its reason counted (`RejectionReason`).

The draw (docs/sweeps.md gives the measured rejection rates):

- B and the bell: each at a horizontal distance `reach` from joint 1's axis and a height
  `height` above the table; their azimuths are `separation` apart about a middle azimuth
  drawn so that both stay within `azimuth` of the +x axis; which of the two is B is a coin.
- The obstacle: radius and height from their ranges, standing on the table. With probability
  `between_probability` it stands on the straight line from B to the bell (seen from above), a
  fraction `along` of the way from B, moved sideways by `aside` (so the swing must go over or
  around it); otherwise anywhere at `elsewhere_reach` from the axis, at any azimuth.
- Everything else is the default scene (A, the tool orientation, the limits, the margin, the
  duration), so a file gives only these three fields.

Coordinates are rounded to 0.1 mm and the obstacle's radius and height to 1 mm before the
check, so the file holds exactly what was checked; the same seed gives byte-identical files.
"""

import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import LoadLab5Scenario, ScenarioStrikeBound
from anno_drake.common.yaml_config import ScenarioError

# The most scenes one call writes: a sweep of thousands is many calls' work, and a typo such as
# 1e9 should fail at once rather than run for days.
MAX_COUNT = 100_000
# Draws allowed per scene asked for before giving up: at the default ranges about one draw in
# three is kept, so this is only reached with ranges that leave (almost) nothing valid.
MAX_DRAWS_PER_SCENE = 200


@dataclass(frozen=True)
class SceneRanges:
    """The ranges a random scene is drawn from (uniform in each; m, degrees).

    Attributes:
        reach: horizontal distance of B and of the bell from joint 1's axis (m).
        height: height of B and of the bell above the table (m).
        azimuth: B and the bell lie within this angle of the +x axis (degrees).
        separation: the angle between B's and the bell's azimuths (degrees).
        obstacle_radius, obstacle_height: the cylinder's size (m).
        between_probability: how often the obstacle stands between B and the bell.
        along: where between them, as a fraction of the way from B to the bell.
        aside: how far off that line, sideways, either side (m).
        elsewhere_reach: otherwise, its horizontal distance from joint 1's axis (m), at any
            azimuth.
    """

    reach: tuple[float, float] = (0.24, 0.38)
    height: tuple[float, float] = (0.05, 0.14)
    azimuth: float = 75.0
    separation: tuple[float, float] = (35.0, 90.0)
    obstacle_radius: tuple[float, float] = (0.015, 0.040)
    obstacle_height: tuple[float, float] = (0.08, 0.24)
    between_probability: float = 0.85
    along: tuple[float, float] = (0.3, 0.7)
    aside: float = 0.04
    elsewhere_reach: tuple[float, float] = (0.20, 0.45)


@dataclass(frozen=True)
class SampledScene:
    """A drawn scene that the loader accepted.

    Attributes:
        scenario: the loaded `Lab5Scenario`.
        text: the scenario file's YAML (only the drawn fields; a comment line says how the
            obstacle was placed).
        placement: "between" (on the line from B to the bell) or "elsewhere".
    """

    scenario: Lab5Scenario
    text: str
    placement: str


def _CheckRng(rng) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy Generator (numpy.random.default_rng(seed)), "
                        f"got {type(rng).__name__}")


def _Uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _Number(value: float, decimals: int) -> str:
    # The shortest text that reads back as the rounded double; -0.0 written as 0.0.
    return repr(round(float(value), decimals) + 0.0)


def _Point(values, decimals: int = 4) -> str:
    return "[" + ", ".join(_Number(value, decimals) for value in values) + "]"


def DrawScene(rng: np.random.Generator, ranges: SceneRanges = SceneRanges()) -> tuple[str, str]:
    """One draw from the ranges, unchecked: the scenario file's text and the placement.

    Args:
        rng: the random source; every draw takes the same number of numbers from it, so the
            n-th draw of a seed is the same whatever the ranges' outcome.
        ranges: what to draw from.

    Returns:
        (YAML text, "between" or "elsewhere").
    """
    _CheckRng(rng)
    # The same count of draws every time, used or not (the stream stays aligned).
    separation = math.radians(_Uniform(rng, ranges.separation))
    limit = math.radians(ranges.azimuth)
    middle = float(rng.uniform(-(limit - 0.5 * separation), limit - 0.5 * separation))
    b_first = bool(rng.random() < 0.5)
    reach_1, reach_2 = _Uniform(rng, ranges.reach), _Uniform(rng, ranges.reach)
    height_1, height_2 = _Uniform(rng, ranges.height), _Uniform(rng, ranges.height)
    radius = round(_Uniform(rng, ranges.obstacle_radius), 3)
    obstacle_height = round(_Uniform(rng, ranges.obstacle_height), 3)
    between = bool(rng.random() < ranges.between_probability)
    along = _Uniform(rng, ranges.along)
    aside = float(rng.uniform(-ranges.aside, ranges.aside))
    far = _Uniform(rng, ranges.elsewhere_reach)
    far_azimuth = float(rng.uniform(-math.pi, math.pi))

    sign = 1.0 if b_first else -1.0
    azimuth_b = middle + sign * 0.5 * separation
    azimuth_bell = middle - sign * 0.5 * separation
    b = np.array([reach_1 * math.cos(azimuth_b), reach_1 * math.sin(azimuth_b), height_1])
    bell = np.array([reach_2 * math.cos(azimuth_bell), reach_2 * math.sin(azimuth_bell),
                     height_2])
    b, bell = np.round(b, 4), np.round(bell, 4)
    if between:
        line = bell[:2] - b[:2]
        sideways = np.array([-line[1], line[0]]) / np.linalg.norm(line)
        xy = b[:2] + along * line + aside * sideways
        how = (f"between B and the bell, {along:.2f} of the way from B and {aside:+.4f} m "
               "aside")
    else:
        xy = far * np.array([math.cos(far_azimuth), math.sin(far_azimuth)])
        how = f"elsewhere, {far:.3f} m from the base axis"
    obstacle = [xy[0], xy[1], 0.5 * obstacle_height]
    text = "\n".join([
        f"waypoint_b: {_Point(b)}",
        "bell:",
        f"  center: {_Point(bell)}",
        f"obstacle:                    # {how}",
        f"  center: {_Point(obstacle[:2])[:-1]}, {_Number(obstacle[2], 6)}]",
        f"  radius: {_Number(radius, 3)}",
        f"  height: {_Number(obstacle_height, 3)}",
        "",
    ])
    return text, "between" if between else "elsewhere"


# How a loader's refusal is counted: the first pattern found in its message names the reason.
_REASONS = (
    ("cannot be reached", "out of reach"),
    ("from the table", "too close to the table"),
    ("from the obstacle", "too close to the obstacle"),
    ("lies inside the obstacle", "inside the obstacle"),
    ("overlaps the arm's base", "obstacle on the base"),
    ("the obstacle is", "obstacle too close to the base"),
    ("the arm's base", "too close to the base"),
    ("strike_tolerance", "B too close to the bell"),
)


def RejectionReason(message: str) -> str:
    """The reason a scenario was refused, from the loader's one-line message: the field it
    names (waypoint_b, bell.center, obstacle.center, start_pose) and what was wrong, e.g.
    "waypoint_b: out of reach", "bell.center: too close to the obstacle"."""
    field = message.split(":", 1)[0].split(" ", 1)[0]
    for pattern, reason in _REASONS:
        if pattern in message:
            return f"{field}: {reason}"
    return f"{field}: other"


def SampleLab5Scenario(rng: np.random.Generator, ranges: SceneRanges = SceneRanges(),
                       rejections: Counter | None = None) -> SampledScene | None:
    """One draw, kept if the scenario loader accepts it.

    Args:
        rng: the random source (`numpy.random.default_rng(seed)`).
        ranges: what to draw from.
        rejections: if given, a refused draw adds one to its `RejectionReason`.

    Returns:
        The scene, or None when the loader refused the draw.
    """
    text, placement = DrawScene(rng, ranges)
    try:
        scenario = LoadLab5Scenario(data=text)
    except ScenarioError as error:
        if rejections is not None:
            rejections[RejectionReason(str(error))] += 1
        return None
    return SampledScene(scenario=scenario, text=text, placement=placement)


def _CheckCount(count) -> int:
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
        raise ValueError(f"count must be a whole number of scenes, got {count!r}")
    if not 0 < count <= MAX_COUNT:
        raise ValueError(f"count must be between 1 and {MAX_COUNT}, got {count}")
    return int(count)


def _CheckSeed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
    return int(seed)


def RandomLab5Scenarios(count: int, seed: int, out_dir: Path, *,
                        ranges: SceneRanges = SceneRanges(),
                        rejections: Counter | None = None) -> list[Path]:
    """Writes `count` random, valid Lab 5 scenario files, `scene_000.yaml` ..., into `out_dir`.

    Each file holds B, the bell and the obstacle of one accepted draw (`SampleLab5Scenario`)
    under a comment with the seed, its index and its strike bound in the default 100 s. The
    same seed and ranges give byte-identical files.

    Args:
        count: how many scenes (1 to MAX_COUNT).
        seed: the seed of `numpy.random.default_rng` (a whole number >= 0).
        out_dir: the folder, made if missing; files of the same names are replaced.
        ranges: what to draw from.
        rejections: if given, counts the refused draws by reason.

    Returns:
        The files' paths, in order.

    Raises:
        ValueError: in one line: a bad count or seed, an out_dir that is a file, or ranges so
            narrow that MAX_DRAWS_PER_SCENE draws per scene found too few valid ones.
    """
    count, seed = _CheckCount(count), _CheckSeed(seed)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"out_dir {out_dir} is a file, not a folder")
    rng = np.random.default_rng(seed)
    width = max(3, len(str(count - 1)))
    texts, draws = [], 0
    while len(texts) < count:
        if draws >= MAX_DRAWS_PER_SCENE * count:
            raise ValueError(
                f"only {len(texts)} valid scenes in {draws} draws (seed {seed}): the ranges "
                "leave too few scenes the loader accepts"
            )
        draws += 1
        scene = SampleLab5Scenario(rng, ranges, rejections)
        if scene is None:
            continue
        bound = ScenarioStrikeBound(scene.scenario)
        texts.append(
            f"# Random Lab 5 scene {len(texts)} (seed {seed}, draw {draws}): "
            f"anno_drake.bell.random_scenes.\n"
            f"# Only B, the bell and the obstacle are drawn; the rest is the default scene.\n"
            f"# Strike bound in {bound.duration:g} s: {bound.strikes} (approach "
            f"{bound.approach:.3f} s, swing {bound.swing:.3f} s).\n" + scene.text
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for index, text in enumerate(texts):
        path = out_dir / f"scene_{index:0{width}d}.yaml"
        path.write_text(text)
        paths.append(path)
    return paths


def RejectionRates(draws: int, seed: int,
                   ranges: SceneRanges = SceneRanges()) -> tuple[Counter, Counter]:
    """Draws `draws` scenes and counts what the loader made of them (for the documentation).

    Returns:
        (the refused draws by reason, the accepted ones by placement).
    """
    rng = np.random.default_rng(_CheckSeed(seed))
    rejections, accepted = Counter(), Counter()
    for _ in range(_CheckCount(draws)):
        scene = SampleLab5Scenario(rng, ranges, rejections)
        if scene is not None:
            accepted[scene.placement] += 1
    return rejections, accepted
