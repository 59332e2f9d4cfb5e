"""The bang-bang bound of the bell task against its closed forms and the default scene's
(docs/lab5-bell.md)."""

import math

import numpy as np
import pytest

from anno_drake.bell.config import Lab5Scenario
from anno_drake.bell.scenario import ScenarioJointTargets
from anno_drake.bell.strike_bound import ComputeStrikeBound, RestToRestTime, RestToRestTimes


def _distance_covered(time: float, velocity: float, acceleration: float) -> float:
    """Distance of the bang-bang profile of the given duration, integrated numerically."""
    t = np.linspace(0.0, time, 200_001)
    speed = np.minimum.reduce([acceleration * t, acceleration * (time - t),
                               np.full_like(t, velocity)])
    return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t)))


@pytest.mark.parametrize("distance", [1e-4, 0.3, 1.2319, 1.7, 2.5, 6.0])
def test_time_covers_exactly_the_distance(distance):
    velocity, acceleration = 0.7854, 0.3491
    time = RestToRestTime([0.0], [distance], [velocity], [acceleration])
    assert _distance_covered(time, velocity, acceleration) == pytest.approx(distance, rel=1e-6)


def test_triangle_and_trapezoid_meet_where_the_velocity_limit_is_just_reached():
    velocity, acceleration = 0.6981, 0.2618
    corner = velocity**2 / acceleration
    below, above = RestToRestTimes([0.0, 0.0], [corner * (1 - 1e-12), corner * (1 + 1e-12)],
                                   [velocity] * 2, [acceleration] * 2)
    assert below == pytest.approx(2 * velocity / acceleration, rel=1e-9)
    assert above == pytest.approx(below, rel=1e-9)


def test_spec_default_scene_bound():
    scenario = Lab5Scenario()
    targets = ScenarioJointTargets(scenario)
    velocity, acceleration = scenario.limits.validated()
    bound = ComputeStrikeBound(targets["A"], targets["B"], targets["bell"], velocity,
                               acceleration, 100.0)
    # docs/lab5-bell.md: joint 1 swings 1.2319 rad at 0.3491 rad/s^2, joint 2 travels 1.2835
    # at 0.2618.
    assert bound.swing == pytest.approx(2 * math.sqrt(1.2319 / 0.3491), abs=2e-3)
    assert bound.approach == pytest.approx(2 * math.sqrt(1.2835 / 0.2618), abs=2e-3)
    assert (bound.binding_joint_swing, bound.binding_joint_approach) == (1, 2)
    assert bound.strikes == 13
    # The 13th strike is due at about 98.4 s.
    assert bound.first_strike + 12 * bound.cycle == pytest.approx(98.35, abs=0.05)


def test_count_at_the_edges():
    args = ([0.0], [1.0], [1.0], [1.0])
    # 1 rad at 1 rad/s, 1 rad/s^2: 2 s from A to B, 2 s a swing (A == bell here).
    assert ComputeStrikeBound(*args[:2], [0.0], *args[2:], 3.999).strikes == 0
    assert ComputeStrikeBound(*args[:2], [0.0], *args[2:], 4.0).strikes == 1
    assert ComputeStrikeBound(*args[:2], [0.0], *args[2:], 7.999).strikes == 1
    assert ComputeStrikeBound(*args[:2], [0.0], *args[2:], 8.0).strikes == 2
