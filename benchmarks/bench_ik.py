#!/usr/bin/env python3
"""Inverse kinematics: the closed form (`ik_batch`, `ik_nearest`) against Drake's numerical
`InverseKinematics` solved by SNOPT from random initial guesses, on the same random poses.

The poses are fk of joint vectors drawn uniformly within the joint limits, so every one is
reachable. `ik_batch` solves all eight branches of all 100,000 with the joint limits applied;
`ik_nearest` is timed a call at a time, its reference a random joint vector, and counted a
success when its answer reproduces the pose to 1e-9; `ik_all` (every solution, checked and
sorted) is timed on the same poses and references; Drake's solver gets 200 of the poses,
its time is the `Solve` call alone (building the program is not counted), and a success is a
solution it reports successful that reproduces the pose to 1e-6. Each time is the median of
several repetitions.
"""

import argparse
import statistics
import time

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import SnoptSolver

from anno_drake.arm.kinematics import fk, fk_batch, ik_all, ik_batch, ik_nearest, rotation_angle
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmControlPlant
from anno_drake.viz.table import FormatTable

BATCH_POSES = 100_000
NEAREST_POSES = 2_000
DRAKE_POSES = 200
REPETITIONS = 5
SEED = 20240607
# Drake's constraints: the position box half-width (m) and the orientation bound (rad).
DRAKE_TOLERANCE = 1e-7
DRAKE_SUCCESS_ERROR = 1e-6


def RandomReachablePoses(count: int, seed: int = SEED) -> tuple[np.ndarray, np.ndarray]:
    """(joint vectors uniform within the limits, (count, 6); their ee transforms (count, 4, 4))."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(count, 6))
    return q, fk_batch(q)


def _pose_error(q, X) -> float:
    X_q = fk(q)
    return max(float(np.linalg.norm(X_q[:3, 3] - X[:3, 3])), rotation_angle(X_q[:3, :3], X[:3, :3]))


def MeasureIkBatch(X: np.ndarray, repetitions: int = REPETITIONS) -> float:
    """Poses per second of `ik_batch` (median of the repetitions)."""
    times = []
    for _ in range(repetitions):
        start = time.perf_counter()
        ik_batch(X)
        times.append(time.perf_counter() - start)
    return X.shape[0] / statistics.median(times)


def MeasureIkNearest(X: np.ndarray, q_near: np.ndarray,
                     repetitions: int = REPETITIONS) -> tuple[float, float]:
    """(microseconds per `ik_nearest` call, median of the repetitions; fraction of successes)."""
    X_list, q_list = list(X), list(q_near)
    times = []
    for _ in range(repetitions):
        start = time.perf_counter()
        solutions = [ik_nearest(X_i, q_i) for X_i, q_i in zip(X_list, q_list)]
        times.append(time.perf_counter() - start)
    successes = sum(_pose_error(q, X_i) <= 1e-9 for q, X_i in zip(solutions, X_list))
    return statistics.median(times) / len(X_list) * 1e6, successes / len(X_list)


def MeasureIkAll(X: np.ndarray, q_near: np.ndarray, repetitions: int = REPETITIONS) -> float:
    """Microseconds per `ik_all` call (median of the repetitions)."""
    X_list, q_list = list(X), list(q_near)
    times = []
    for _ in range(repetitions):
        start = time.perf_counter()
        for X_i, q_i in zip(X_list, q_list):
            ik_all(X_i, q_i)
        times.append(time.perf_counter() - start)
    return statistics.median(times) / len(X_list) * 1e6


def MeasureDrakeIk(X: np.ndarray, seed: int = SEED) -> tuple[float, float]:
    """(milliseconds per SNOPT solve, median over the poses; fraction of successes)."""
    plant = MakeArmControlPlant()
    world, ee = plant.world_frame(), plant.GetFrameByName(EE_FRAME_NAME)
    solver = SnoptSolver()
    if not solver.available() or not solver.enabled():
        raise RuntimeError("SNOPT is not available in this build of Drake")
    rng = np.random.default_rng(seed + 1)
    times, successes = [], 0
    for X_i in X:
        ik = InverseKinematics(plant)
        p = X_i[:3, 3]
        ik.AddPositionConstraint(ee, np.zeros(3), world, p - DRAKE_TOLERANCE, p + DRAKE_TOLERANCE)
        ik.AddOrientationConstraint(world, RotationMatrix(X_i[:3, :3]), ee, RotationMatrix(),
                                    DRAKE_TOLERANCE)
        program = ik.get_mutable_prog()
        program.SetInitialGuess(ik.q(), rng.uniform(POSITION_LOWER, POSITION_UPPER))
        start = time.perf_counter()
        result = solver.Solve(program)
        times.append(time.perf_counter() - start)
        if result.is_success():
            successes += _pose_error(result.GetSolution(ik.q()), X_i) <= DRAKE_SUCCESS_ERROR
    return statistics.median(times) * 1e3, successes / len(X)


def Measure() -> dict:
    """The IK figures: ik_batch_poses_per_s, ik_nearest_us, ik_nearest_success, ik_all_us,
    drake_ik_ms, drake_ik_success."""
    q, X = RandomReachablePoses(BATCH_POSES)
    rng = np.random.default_rng(SEED + 2)
    q_near = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(NEAREST_POSES, 6))
    nearest_us, nearest_success = MeasureIkNearest(X[:NEAREST_POSES], q_near)
    all_us = MeasureIkAll(X[:NEAREST_POSES], q_near)
    drake_ms, drake_success = MeasureDrakeIk(X[:DRAKE_POSES])
    return {
        "ik_batch_poses_per_s": MeasureIkBatch(X),
        "ik_nearest_us": nearest_us,
        "ik_nearest_success": nearest_success,
        "ik_all_us": all_us,
        "drake_ik_ms": drake_ms,
        "drake_ik_success": drake_success,
    }


def Rows(figures: dict) -> list[list[str]]:
    """Table rows: figure, value."""
    ratio = figures["drake_ik_ms"] * 1e3 / figures["ik_nearest_us"]
    return [
        [f"ik_batch, {BATCH_POSES:,} poses, all 8 branches, limits applied",
         f"{figures['ik_batch_poses_per_s']:,.0f} poses/s"],
        [f"ik_nearest, {NEAREST_POSES:,} poses", f"{figures['ik_nearest_us']:.1f} us/pose, "
         f"{100 * figures['ik_nearest_success']:.0f} % success"],
        [f"ik_all, {NEAREST_POSES:,} poses, every solution checked and sorted",
         f"{figures['ik_all_us']:.1f} us/pose"],
        [f"Drake InverseKinematics + SNOPT, {DRAKE_POSES} poses, random guess",
         f"{figures['drake_ik_ms']:.2f} ms/pose, "
         f"{100 * figures['drake_ik_success']:.0f} % success"],
        ["ik_nearest speed-up over Drake's numerical IK", f"{ratio:.0f}x"],
    ]


def main() -> None:
    argparse.ArgumentParser(description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    print(FormatTable(["inverse kinematics", "measured"], Rows(Measure())))


if __name__ == "__main__":
    main()
