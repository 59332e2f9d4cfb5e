#!/usr/bin/env python3
"""Forward kinematics and the Jacobian, one pose a call: `fk` and `jacobian` (closed form, on
floats) against Drake's plant of the same arm (`SetPositions`, then `CalcRelativeTransform` or
`CalcJacobianSpatialVelocity`), on random joint vectors within the limits; also `fk_batch` per
pose on 100,000. Each time is the median of several repetitions.
"""

import argparse
import statistics
import time

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable

from anno_drake.arm.kinematics import fk, fk_batch, jacobian
from anno_drake.arm.limits import POSITION_LOWER, POSITION_UPPER
from anno_drake.arm.station import EE_FRAME_NAME, MakeArmControlPlant
from anno_drake.viz.table import FormatTable

CALLS = 5_000
BATCH = 100_000
REPETITIONS = 5
SEED = 20240608


def _per_call_us(function, arguments, repetitions: int = REPETITIONS) -> float:
    times = []
    for _ in range(repetitions):
        start = time.perf_counter()
        for argument in arguments:
            function(argument)
        times.append(time.perf_counter() - start)
    return statistics.median(times) / len(arguments) * 1e6


def Measure() -> dict:
    """The figures: fk_us, jacobian_us, drake_fk_us, drake_jacobian_us, fk_batch_us (per pose)."""
    rng = np.random.default_rng(SEED)
    q_all = list(rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(CALLS, 6)))
    plant = MakeArmControlPlant()
    context = plant.CreateDefaultContext()
    world, ee = plant.world_frame(), plant.GetFrameByName(EE_FRAME_NAME)
    origin = np.zeros(3)

    def drake_fk(q):
        plant.SetPositions(context, q)
        return plant.CalcRelativeTransform(context, world, ee)

    def drake_jacobian(q):
        plant.SetPositions(context, q)
        return plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, ee, origin,
                                                 world, world)

    q_batch = rng.uniform(POSITION_LOWER, POSITION_UPPER, size=(BATCH, 6))
    batch_times = []
    for _ in range(REPETITIONS):
        start = time.perf_counter()
        fk_batch(q_batch)
        batch_times.append(time.perf_counter() - start)
    return {
        "fk_us": _per_call_us(fk, q_all),
        "jacobian_us": _per_call_us(jacobian, q_all),
        "drake_fk_us": _per_call_us(drake_fk, q_all),
        "drake_jacobian_us": _per_call_us(drake_jacobian, q_all),
        "fk_batch_us": statistics.median(batch_times) / BATCH * 1e6,
    }


def Rows(figures: dict) -> list[list[str]]:
    """Table rows: figure, value."""
    return [
        ["fk (one pose) vs the plant's SetPositions + CalcRelativeTransform",
         f"{figures['fk_us']:.1f} us vs {figures['drake_fk_us']:.1f} us"],
        ["jacobian (one pose) vs SetPositions + CalcJacobianSpatialVelocity",
         f"{figures['jacobian_us']:.1f} us vs {figures['drake_jacobian_us']:.1f} us"],
        [f"fk_batch, {BATCH:,} poses", f"{figures['fk_batch_us']:.2f} us/pose"],
    ]


def main() -> None:
    argparse.ArgumentParser(description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args()
    print(FormatTable(["kinematics", "measured"], Rows(Measure())))


if __name__ == "__main__":
    main()
