"""The fastest the bell task can go under joint velocity and acceleration limits.

Each joint moving alone from rest to rest over a distance d, at most v_max fast and a_max
hard, takes at least the bang-bang time: accelerate at a_max, coast at v_max if it gets there,
brake at a_max,

    T(d) = 2 sqrt(d / a_max)          when d <= v_max^2 / a_max (v_max never reached),
    T(d) = d / v_max + v_max / a_max  otherwise.

A segment in which every joint starts and ends at rest takes at least the largest of its
joints' times, whatever the path in between (an obstacle only makes it longer). The bell task
starts at rest at A, goes to B, and then swings B -> bell -> B, each swing from rest to rest,
so its strikes in a run are bounded by the approach and the swing alone.
"""

import math
from dataclasses import dataclass

import numpy as np


def RestToRestTimes(q_from, q_to, velocity_limit, acceleration_limit) -> np.ndarray:
    """The bang-bang rest-to-rest time of each joint between two positions (s).

    Args:
        q_from, q_to: joint positions (rad).
        velocity_limit, acceleration_limit: positive per-joint limits (rad/s, rad/s^2).
    """
    distance = np.abs(np.asarray(q_to, dtype=float) - np.asarray(q_from, dtype=float))
    velocity = np.asarray(velocity_limit, dtype=float)
    acceleration = np.asarray(acceleration_limit, dtype=float)
    triangle = 2.0 * np.sqrt(distance / acceleration)
    trapezoid = distance / velocity + velocity / acceleration
    return np.where(distance <= velocity**2 / acceleration, triangle, trapezoid)


def RestToRestTime(q_from, q_to, velocity_limit, acceleration_limit) -> float:
    """The least duration of a rest-to-rest motion between two positions: the slowest
    joint's bang-bang time (s)."""
    return float(np.max(RestToRestTimes(q_from, q_to, velocity_limit, acceleration_limit)))


@dataclass(frozen=True)
class StrikeBound:
    """The most strikes a run can have, and the times that bound it.

    Attributes:
        approach: least time A -> B, at rest at both ends (s).
        swing: least time B -> bell or back, at rest at both ends (s).
        first_strike: earliest possible first strike, approach + swing (s).
        cycle: least time B -> bell -> B, twice the swing (s).
        strikes: most strikes within the duration.
        duration: the run's simulated time (s).
        binding_joint_approach, binding_joint_swing: the slowest joint of each (1 to 6).
    """

    approach: float
    swing: float
    first_strike: float
    cycle: float
    strikes: int
    duration: float
    binding_joint_approach: int
    binding_joint_swing: int


def ComputeStrikeBound(q_a, q_b, q_bell, velocity_limit, acceleration_limit,
                       duration: float) -> StrikeBound:
    """The strike bound of a scene with the joint positions at A, B and the bell.

    The first strike comes no sooner than approach + swing; each later one a whole cycle
    after the one before.
    """
    approach_times = RestToRestTimes(q_a, q_b, velocity_limit, acceleration_limit)
    swing_times = RestToRestTimes(q_b, q_bell, velocity_limit, acceleration_limit)
    approach, swing = float(approach_times.max()), float(swing_times.max())
    first, cycle = approach + swing, 2.0 * swing
    if duration < first:
        strikes = 0
    elif cycle <= 0.0:
        # B and the bell at the same joint positions: no motion bounds the count.
        strikes = math.inf
    else:
        # A tiny allowance so that a strike due exactly at the end counts.
        strikes = int(math.floor((duration - first) / cycle + 1e-12)) + 1
    return StrikeBound(approach=approach, swing=swing, first_strike=first, cycle=cycle,
                       strikes=strikes, duration=float(duration),
                       binding_joint_approach=int(np.argmax(approach_times)) + 1,
                       binding_joint_swing=int(np.argmax(swing_times)) + 1)
