r"""The seed's Lab 2 method as a controller replacement: qdot = J(q)^-1 V, open loop.

(The seed is the course's original report, docs/original-reports.md; the lab is
docs/lab2-velocity.md.)

The seed built the Jacobian column by column from the DH frames, z_i x (p_N - p_i) for the
linear part and z_i for the angular part, inverted it, and sent the joint velocities. This
is that method, written the way a student would, on its own DH chain (not the library's
kinematics), and with no feedback on the pose: what the lab measures is the drift that
open-loop integration leaves.

Run it in Lab 2 or Lab 4:

    python diagrams/lab2_velocity.py \
        --use controller=examples/seed_open_loop_controller.py:SeedController
"""

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

# The course's modified DH table (alpha_{i-1}, a_{i-1}, d_i) and joint offsets.
ALPHA = [0.0, np.pi / 2, 0.0, np.pi / 2, -np.pi / 2, np.pi / 2]
A = [0.0, 0.0, 0.225, 0.0, 0.0, 0.0]
D = [0.284, 0.0, 0.0, 0.2289, 0.0, 0.055]
OFFSET = [0.0, np.pi / 2, 0.0, 0.0, -np.pi / 2, 0.0]


def link_transform(alpha, a, d, theta):
    """Craig's modified DH transform from frame i-1 to frame i."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array([
        [ct, -st, 0.0, a],
        [st * ca, ct * ca, -sa, -sa * d],
        [st * sa, ct * sa, ca, ca * d],
        [0.0, 0.0, 0.0, 1.0],
    ])


def seed_jacobian(q):
    """Rows [angular; linear], as Drake orders spatial velocities."""
    T = np.eye(4)
    origins, axes = [], []
    for i in range(6):
        T = T @ link_transform(ALPHA[i], A[i], D[i], q[i] + OFFSET[i])
        origins.append(T[:3, 3].copy())
        axes.append(T[:3, 2].copy())
    tip = origins[-1]
    J = np.zeros((6, 6))
    for i in range(6):
        J[:3, i] = axes[i]
        J[3:, i] = np.cross(axes[i], tip - origins[i])
    return J


class SeedController(LeafSystem):
    """qdot = J^-1 V_desired, evaluated whenever the arm reads it (every plant step)."""

    def __init__(self):
        super().__init__()
        self._V_port = self.DeclareVectorInputPort("V_WE_desired", 6)
        self._state_port = self.DeclareVectorInputPort("arm_state", 12)
        self.DeclareVectorOutputPort("velocity_command", 6, self._Calc)

    def _Calc(self, context: Context, output: BasicVector) -> None:
        q = self._state_port.Eval(context)[:6]
        V = self._V_port.Eval(context)
        output.SetFromVector(np.linalg.solve(seed_jacobian(q), V))
