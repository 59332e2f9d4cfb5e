#!/usr/bin/env python3
"""Lab 2: the ee along a straight line at a prescribed speed, by the Jacobian.

From home the ee origin moves along (1, 0, -1)/sqrt(2) with the speed profile
v(t) = 0.005 t (0..4 s), 0.02 m/s (4..7 s), 0.02 - 0.004 (t - 7) (7..12 s), 0 after: 0.15 m,
orientation fixed. The controller sends qdot = J^+ (V_des + K * pose error) to the arm's
velocity interface; K = 10/s by default, and a second run with K = 0 (the course's open-loop
qdot = J^-1 v) shows what the feedback buys. The stop is read from the simulated plant.

JSON (--json FILE): {"controller_label" (which controller ran), "theoretical_stop",
"simulated_stop", "stop_error", "max_path_deviation", "max_joint_speed", "open_loop_stop_error"
(always the built-in controller at K = 0, for comparison), "realism" (the realism profile's
name), "seed" (its seed)} (m, m/s, rad/s).

Viewing: --meshcat and --record FILE.html show the closed-loop run with the reference line
and the ee's trail; --plots DIR writes lab2_joints.png (q, qdot, qddot against the limits),
lab2_ee_path.png (the ee path in 3-D with the stop) and lab2_errors.png (distance from the
reference and from the line, orientation error, over time).
"""

import sys

from anno_drake.cli import RunScript, VelocityLabMain
from anno_drake.labs.lab2_velocity import (
    SEED_ACTUAL_ERROR,
    SEED_REPORTED_ERROR,
    SEED_SIMULATED_STOP,
    RunLab2,
)
from anno_drake.viz.table import FormatTable, OpenLoopLabel

JSON_KEYS = ("controller_label", "theoretical_stop", "simulated_stop", "stop_error",
             "max_path_deviation", "max_joint_speed", "open_loop_stop_error", "realism", "seed")


def _point(p) -> str:
    return "(" + ", ".join(f"{value:.6f}" for value in p) + ")"


def Report(results: dict) -> str:
    """The Lab 2 figures as text."""
    rows = [
        ["theoretical stop (m)", _point(results["theoretical_stop"]), "(0.3349, -, 0.3479)"],
        ["simulated stop (m)", _point(results["simulated_stop"]), _point(SEED_SIMULATED_STOP)],
        ["stop error (m)", f"{results['stop_error']:.2e}",
         f"{SEED_ACTUAL_ERROR:.2e} (reported {SEED_REPORTED_ERROR:.0e})"],
        ["max deviation from the line (m)", f"{results['max_path_deviation']:.2e}", "-"],
        ["max joint speed (rad/s)", f"{results['max_joint_speed']:.4f}", "-"],
        [OpenLoopLabel(results, "stop error (m)"), f"{results['open_loop_stop_error']:.2e}",
         "-"],
    ]
    return "\n".join([
        "Lab 2 - straight line by the Jacobian (velocity control)",
        f"controller: {results['controller_label']}",
        FormatTable(["figure", "this simulation", "seed"], rows),
        f"(the seed reported an error of {SEED_REPORTED_ERROR:.0e} m; its own stop "
        f"coordinates give {SEED_ACTUAL_ERROR:.2e} m, almost all of it in x)",
    ])


def _Visuals(results):
    # (matplotlib is imported only when plots or a view are asked for)
    from anno_drake.viz.lab_visuals import Lab2Visuals

    return Lab2Visuals(results)


def main(argv=None) -> int:
    return VelocityLabMain(__doc__, RunLab2, Report, JSON_KEYS, _Visuals, argv)


if __name__ == "__main__":
    sys.exit(RunScript(main))
