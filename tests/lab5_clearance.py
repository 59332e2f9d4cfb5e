"""How precisely a Lab 5 clearance can be compared: the jitter of SceneGraph's arm-obstacle
distance where the arm passes closest to the obstacle.

The arm's links are boxes and the obstacle a cylinder; their signed distance comes from an
iterative convex solver whose answer is not a smooth function of the pose: changes of q far
below anything physical (1e-8 rad) move it by up to a few micrometres near the closest
approach, where a smooth distance would move by about 1e-8 m. Two runs whose paths agree to
that level can therefore report least clearances that far apart, and a comparison of them
needs a tolerance of that size, measured rather than guessed.
"""

import numpy as np

from anno_drake.bell.scene import MakeLab5Geometry

# Configurations whose clearance is within this much of the plan's least are "near the
# closest approach" (m).
NEAR = 2e-3


def ClearanceJitter(scenario, plan, perturbation: float = 1e-8, samples: int = 400,
                    trials: int = 8, seed: int = 0) -> float:
    """The largest change of the arm-obstacle distance under random joint changes of
    `perturbation` rad, over configurations of the plan near its closest approach.

    Args:
        scenario: the Lab 5 scene the plan is for.
        plan: a `BellPlan` (its approach and swing are sampled).
        perturbation: the standard deviation of the joint changes (rad).
        samples: configurations sampled along each of the approach and the swing.
        trials: perturbations tried at each configuration near the closest approach.
        seed: the random generator's seed.

    Returns:
        The largest |distance(q + dq) - distance(q)| seen (m).
    """
    geometry = MakeLab5Geometry(scenario)
    rng = np.random.default_rng(seed)
    path = [segment.value(t) for segment in (plan.approach, plan.swing)
            for t in np.linspace(0.0, segment.duration, samples)]
    clearances = np.array([geometry.Clearances(q)[0] for q in path])
    near = [q for q, clearance in zip(path, clearances, strict=True)
            if clearance <= clearances.min() + NEAR]
    jitter = 0.0
    for q, clearance in ((q, geometry.Clearances(q)[0]) for q in near):
        for _ in range(trials):
            moved = geometry.Clearances(q + rng.normal(scale=perturbation, size=q.shape))[0]
            jitter = max(jitter, abs(moved - clearance))
    return jitter
