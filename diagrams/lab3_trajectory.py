#!/usr/bin/env python3
"""Lab 3: a quintic joint trajectory through four ee waypoints, inside the course's limits.

The course's waypoints (docs/lab3-trajectory.md; home, then (0.3, 0.25, 0.322),
(0.3, 0.1, 0.172) and (0.3, -0.1, 0.122) with the tool pitched -1.57) go through IK on one
branch. A quintic per joint per segment joins them, the via velocities and accelerations chosen to
minimise the squared jerk over the whole path (so the arm passes points 2 and 3 at speed), the
segment durations the shortest that keep every joint within the course's velocity and
acceleration limits (times 0.999, a margin for tracking). The joint velocities go to the arm's
velocity interface as feed-forward, with position feedback on the planned q; the ee position and
speed at each via time are read from the simulated plant.

With a trajectory of your own (--use trajectory=...) the report names it, its tracking is
measured against its own output, and the ee is measured at its own via times when its system
declares them (a `via_times()` method: the start and the three via times, s); else at the
built-in's, and the report says so.

JSON (--json FILE): {"trajectory_label", "waypoints": [{"target", "time", "reached", "error",
"speed"}, ...], "via_times" (where the ee was measured), "via_times_declared" (null for the
built-in), "duration", "motion_end" (when the role's commanded speeds last moved),
"still_moving_at_end", "max_joint_tracking_error" (rad, arm against the role's own output),
"max_velocity_ratio", "max_acceleration_ratio", "realism" (the realism profile's name),
"seed" (its seed)} (m, m/s, s; ratios are the simulated peak
|qdot| / v_max and |qddot| / a_max over all joints).

Viewing: --meshcat and --record FILE.html show the run with the planned ee path, the
waypoints and the ee's trail; --plots DIR writes lab3_joints.png (q, qdot, qddot against the
course's limits), lab3_ee_path.png (planned and simulated ee paths in 3-D with the waypoints)
and lab3_errors.png (tracking errors and ee speed over time, via times marked).
"""

import sys

from anno_drake.cli import LabSession, LoadScenario, MakeLabArgumentParser, RunScript
from anno_drake.labs.lab3_trajectory import SEED_ERRORS, SEED_SPEEDS, RunLab3
from anno_drake.viz.table import FormatTable

JSON_KEYS = ("trajectory_label", "waypoints", "via_times", "via_times_declared", "duration",
             "motion_end", "still_moving_at_end", "max_joint_tracking_error",
             "max_velocity_ratio", "max_acceleration_ratio", "realism", "seed")


def Report(results: dict) -> str:
    """The Lab 3 figures as text."""
    rows = []
    seed_speeds = SEED_SPEEDS + [0.0]
    for index, (entry, seed_error, seed_speed) in enumerate(
        zip(results["waypoints"], SEED_ERRORS, seed_speeds)
    ):
        rows.append([
            str(index + 2), f"{entry['time']:.3f}",
            "(" + ", ".join(f"{value:.4f}" for value in entry["target"][:3]) + ")",
            f"{entry['error']:.1e}", f"{seed_error:.1e}", f"{entry['speed']:.4f}",
            f"{seed_speed:.3f}" if index < 2 else "~0",
        ])
    label = results["trajectory_label"]
    if results["via_times_declared"] is False:
        if results["still_moving_at_end"]:
            duration = (f"it was still moving when the run ended at "
                        f"{results['motion_end']:.3f} s (declare its via times and the run "
                        "lasts to its last one)")
        else:
            duration = (f"its motion ends at {results['motion_end']:.3f} s (its own commanded "
                        "speeds)")
    else:
        duration = (f"duration {results['duration']:.3f} s (segments "
                    + ", ".join(f"{d:.3f}" for d in results["segment_durations"]) + " s)")
    lines = [
        f"Lab 3 - {label} through the via points (velocity control)",
        FormatTable(["point", "time (s)", "target (m)", "error (m)", "seed error (m)",
                     "ee speed (m/s)", "seed speed (m/s)"], rows),
        f"{duration}; peak |qdot| / v_max = {results['max_velocity_ratio']:.4f}, "
        f"peak |qddot| / a_max = {results['max_acceleration_ratio']:.4f} (simulated); "
        f"the arm stayed within {results['max_joint_tracking_error']:.1e} rad of what "
        f"{label} commanded",
    ]
    if results["via_times_declared"] is False:
        lines.append(
            f"(measured at the built-in trajectory's via times: {label} declares none; give "
            "its system a via_times() method returning the start and its three via times, "
            "in s, and the lab measures at those)")
    return "\n".join(lines)


def _Visuals(results):
    # (matplotlib is imported only when plots or a view are asked for)
    from anno_drake.viz.lab_visuals import Lab3Visuals

    return Lab3Visuals(results)


def main(argv=None) -> int:
    parser = MakeLabArgumentParser(__doc__, roles=("trajectory",), exports=True)
    args = parser.parse_args(argv)
    from anno_drake.arm.scenario import LoadLabScenario

    scenario = LoadScenario(parser, args, LoadLabScenario)
    if isinstance(scenario, int):
        return scenario
    session = LabSession(args)
    results = session.Run(RunLab3, role_arguments={"trajectory": "source"}, scenario=scenario)
    if results is None:
        return session.status
    return session.Finish(results, Report(results), {key: results[key] for key in JSON_KEYS},
                          lambda: _Visuals(results))


if __name__ == "__main__":
    sys.exit(RunScript(main))
