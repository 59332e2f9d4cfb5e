"""Joint limits of the PROBOT Anno arm and the course's motion limits.

All values are in the course's joint convention (q, with theta_i = q_i + offset_i; docs/arm.md),
in radians, rad/s and rad/s^2.
"""

from dataclasses import dataclass, field

import numpy as np

NUM_JOINTS = 6

# Position limits from the vendor's model, in the q convention.
POSITION_LOWER = np.array([-3.1416, -2.0071, -0.6981, -3.1416, -0.7854, -3.1416])
POSITION_UPPER = np.array([3.1416, 2.0071, 3.8397, 3.1416, 3.9270, 3.1416])

# Hardware velocity limit, every joint.
HARDWARE_VELOCITY_LIMIT = np.full(NUM_JOINTS, 3.0)

# The course's motion limits for the trajectory labs and the bell task.
COURSE_VELOCITY_LIMIT = np.array([0.7854, 0.6981, 0.7854, 0.9599, 0.9599, 0.9599])
COURSE_ACCELERATION_LIMIT = np.array([0.3491, 0.2618, 0.3491, 0.4363, 0.4363, 0.4363])


@dataclass
class MotionLimits:
    """Per-joint velocity and acceleration limits.

    Attributes:
        velocity: six positive joint speed limits (rad/s).
        acceleration: six positive joint acceleration limits (rad/s^2).
    """

    velocity: list[float] = field(default_factory=lambda: COURSE_VELOCITY_LIMIT.tolist())
    acceleration: list[float] = field(
        default_factory=lambda: COURSE_ACCELERATION_LIMIT.tolist()
    )

    def validated(self, name: str = "limits") -> tuple[np.ndarray, np.ndarray]:
        """Returns (velocity, acceleration) as arrays after checking them.

        Raises:
            ValueError: naming the field when a limit is missing, non-finite or not positive.
        """
        out = []
        for field_name in ("velocity", "acceleration"):
            values = np.asarray(getattr(self, field_name), dtype=float)
            label = f"{name}.{field_name}"
            if values.shape != (NUM_JOINTS,):
                raise ValueError(
                    f"{label} must have {NUM_JOINTS} entries, got shape {values.shape}"
                )
            bad = np.flatnonzero(~np.isfinite(values) | (values <= 0))
            if bad.size:
                j = int(bad[0])
                raise ValueError(
                    f"{label}[{j}] (joint {j + 1}) must be a positive finite number, "
                    f"got {float(values[j])}"
                )
            out.append(values)
        return out[0], out[1]
