#!/usr/bin/env python3
"""Lab 4: the ee turning about a fixed point, by the Jacobian.

The ee origin is held at home, (0.2289, 0, 0.454), while the tool turns: 45 degrees about the
world x axis and back, 45 degrees about the world y axis and back, then tilted 30 degrees and
swept once around a cone about the vertical, and back upright (27.5 s). The reference is a pure
rotation, V = [w; 0]; the controller sends qdot = J^+ (V + K * pose error) to the arm's velocity
interface, K = 10/s by default, and a second run with K = 0 (the course's qdot = J^-1 [0; w])
shows the drift without feedback. Positions are read from the simulated plant.

--fixed-point X Y Z (m), or the scenario's fixed_point, turns the tool about another point, as
the course lets a real-robot run choose (the option wins over the scenario): the arm starts
there with the tool down (the IK solution nearest home), and the whole motion is checked
reachable before the run (an IK solution within the joint limits every 5 ms along it, joint
speeds within the arm's 3 rad/s); if it is not, one line names the point and the first time out
of reach (exit status 2).

JSON (--json FILE): {"controller_label" (which controller ran), "fixed_point", "max_drift",
"rotation_deg",
"final_orientation_error", "open_loop_max_drift" (always the built-in controller at K = 0, for
comparison), "realism" (the realism profile's name), "seed" (its seed)} (m, degrees, rad).

Viewing: --meshcat and --record FILE.html show the closed-loop run with the fixed point, the
planned path of a point 0.1 m along the tool axis and its trail; --plots DIR writes
lab4_joints.png (q, qdot, qddot against the limits), lab4_ee_path.png (the drift of the ee
origin in 3-D, in mm), lab4_tool_path.png (the tool point, planned and simulated) and
lab4_errors.png (drift, orientation error and rotation over time).
"""

import sys

from anno_drake.cli import RunScript, VelocityLabMain
from anno_drake.labs.lab4_fixed_point import (
    FIXED_POINT,
    SEED_MAX_DRIFT,
    LoadLab4Scenario,
    RunLab4,
)
from anno_drake.viz.table import FormatTable, OpenLoopLabel

JSON_KEYS = ("controller_label", "fixed_point", "max_drift", "rotation_deg",
             "final_orientation_error", "open_loop_max_drift", "realism", "seed")


def Report(results: dict) -> str:
    """The Lab 4 figures as text."""
    rows = [
        ["largest drift of the ee origin (m)", f"{results['max_drift']:.2e}",
         f"{SEED_MAX_DRIFT:.2e}"],
        ["largest rotation from the start (deg)", f"{results['rotation_deg']:.2f}", ">= 40"],
        ["final orientation error (rad)", f"{results['final_orientation_error']:.2e}", "-"],
        ["max joint speed (rad/s)", f"{results['max_joint_speed']:.4f}", "-"],
        [OpenLoopLabel(results, "largest drift (m)"), f"{results['open_loop_max_drift']:.2e}",
         "-"],
    ]
    point = ", ".join(f"{value:g}" for value in results["fixed_point"])
    return "\n".join([
        "Lab 4 - rotation about a fixed point (velocity control)",
        f"controller: {results['controller_label']}",
        *([f"fixed point: ({point}) m"] if results.get("fixed_point_given") else []),
        FormatTable(["figure", "this simulation", "seed"], rows),
    ])


def _Visuals(results):
    # (matplotlib is imported only when plots or a view are asked for)
    from anno_drake.viz.lab_visuals import Lab4Visuals

    return Lab4Visuals(results)


def _AddOptions(parser) -> None:
    parser.add_argument("--fixed-point", nargs=3, type=float, metavar=("X", "Y", "Z"),
                        help="the point the ee origin is held at (m; default home's, "
                             f"{' '.join(f'{value:g}' for value in FIXED_POINT)}); the whole "
                             "motion is checked reachable before the run")


def _RunOptions(args) -> dict:
    return {} if args.fixed_point is None else {"fixed_point": args.fixed_point}


def main(argv=None) -> int:
    return VelocityLabMain(__doc__, RunLab4, Report, JSON_KEYS, _Visuals, argv,
                           add_options=_AddOptions, run_options=_RunOptions,
                           load=LoadLab4Scenario)


if __name__ == "__main__":
    sys.exit(RunScript(main))
