#!/usr/bin/env python3
"""Lab 5: ring the bell around the obstacle, as often as the course's motion limits allow.

From A the arm goes to B, then swings B -> bell -> B ... for the scenario's duration (100 s),
never closer to the obstacle than the clearance margin (10 mm; links 2 to 6 keep it from the
table too). The motion is planned before the simulation: a time-optimal B -> bell swing from
Drake's KinematicTrajectoryOptimization with SceneGraph distance constraints, reversed for the
way back, and an approach A -> B that joins it smoothly. A state machine (BellRinger) sequences
it through the arm's velocity interface, counting a strike when the ee origin comes within the
tolerance (5 mm) of the bell centre and only after a return within it of B; a CollisionMonitor
reads SceneGraph's distances during the simulation. Under the course limits at most 13 strikes,
each swing from rest at B to rest at the bell, fit in 100 s in the default scene
(docs/lab5-bell.md derives it); the seed (the original
report, docs/original-reports.md) reached 10. Every scene is compared with its own bound: the
joints' bang-bang rest-to-rest times under the velocity and acceleration limits, for the
approach A -> B and the swing B -> bell.

The arm is watched for what the plan did not foresee: a safety stop brings it to a controlled
stop when the clearance predicted a short horizon ahead at its current velocity would fall
below the margin, or when a joint stops following its commanded speed (a locked joint, a
frozen encoder); the run's "events" say when and why, and the script then exits with status 6
(5 when the arm collided), the outputs written as usual.

A scenario is checked before anything is planned: each bad field is named in a one-line error
(exit status 2), including a B or bell where the arm, standing there, would be closer than the
margin to the obstacle, the table or its own base.

The plant steps at 2 ms here (--time-step; the other labs at 1 ms): Lab 5's figures are the
same at 1 ms, the simulation twice as fast. The planned segments are stretched to whole steps
(at most one step per swing), so that the arm is at B and at the bell exactly at a step.

JSON (--json FILE): {"strikes", "strike_bound" (the scene's most strikes under its limits),
"on_schedule" (every segment started at its planned time; null for a replacement ringer),
"route" (the planner's route around the obstacle), "strike_times", "strike_errors",
"min_clearance" (arm to the obstacle), "min_table_clearance" (links 2 to 6 to the table),
"least_clearance" (every monitored pair; negative in penetration),
"min_clearance_is_lower_bound" (no pair came within the monitor's range, "monitor_range": the
true least distance is at least min_clearance), "collisions" (monitor samples in penetration),
"collided_pairs" ([{"pair": [link, scene part], "first_time", "max_depth", "samples"}]),
"cycle_time", "swing_bound", "approach_bound", "planning_time", "max_velocity_ratio",
"max_acceleration_ratio", "duration", "time_step", "realism" (the realism profile's name),
"seed" (its seed), "events" ([{"time", "kind", "detail"}]: the faults injected, "safety_stop",
"joint_fault", "resync" and "collision"; none in a nominal run), "safety_stopped"} (s, m;
ratios are the simulated peak |qdot| and |qddot| over the limits, all joints; duration is the
simulated time, time_step the plant's).

Viewing: --meshcat and --record FILE.html show the run with the obstacle, the bell, B, the
planned ee path and the ee's trail; --plots DIR writes lab5_joints.png (q, qdot, qddot against
the course's limits), lab5_ee_path.png (the ee path in 3-D around the obstacle),
lab5_errors.png (distance to the bell and to B over time), lab5_clearance.png (clearance to
the obstacle and the table over time) and lab5_strikes.png (strikes against time, with the
seed's, the other report's and the scene's bound). A status line shows the simulated time on a
terminal.
"""

import sys

from anno_drake.bell.scenario import LoadLab5Scenario
from anno_drake.cli import (
    LabSession,
    LoadScenario,
    MakeLabArgumentParser,
    RunScript,
    RunStatus,
)
from anno_drake.labs.lab5_bell import OTHER_REPORT_STRIKES, SEED_STRIKES, RunLab5
from anno_drake.viz.table import FormatTable

JSON_KEYS = ("strikes", "strike_bound", "on_schedule", "route", "strike_times",
             "strike_errors", "min_clearance", "min_table_clearance", "least_clearance",
             "min_clearance_is_lower_bound", "monitor_range", "collisions", "collided_pairs",
             "cycle_time", "swing_bound", "approach_bound", "planning_time",
             "max_velocity_ratio", "max_acceleration_ratio", "duration", "time_step",
             "realism", "seed", "events", "safety_stopped")


def _at_least(distance: float, monitor_range: float) -> str:
    # The monitor culls distances beyond its range, so the true minimum may be larger.
    return f">= {monitor_range:.3f}" if distance >= monitor_range else f"{distance:.4f}"


def _schedule(on_schedule) -> str:
    if on_schedule is None:
        return "- (a replacement ringer)"
    return "yes" if on_schedule else "no (a segment started after its planned time)"


def _collided_pairs(pairs) -> list[str]:
    return [f"  {' - '.join(pair['pair'])}: first at {pair['first_time']:.2f} s, deepest "
            f"{pair['max_depth']:.4f} m, {pair['samples']} samples" for pair in pairs]


def Report(results: dict) -> str:
    """The Lab 5 figures as text, the strikes against the scene's own bound."""
    errors = results["strike_errors"]
    monitor_range = results["monitor_range"]
    rows = [
        ["strikes", f"{results['strikes']} in {results['duration']:g} s (the scene's bound: "
                    f"{results['strike_bound']})",
         f"{SEED_STRIKES} (other report: {OTHER_REPORT_STRIKES})"],
        ["every segment on schedule", _schedule(results["on_schedule"]), "-"],
        ["largest strike distance from the bell centre (m)",
         f"{max(errors):.1e}" if errors else "-", "3.2e-03"],
        ["min clearance to the obstacle (m)",
         _at_least(results["min_clearance"], monitor_range), "-"],
        ["min clearance links 2-6 to the table (m)", _at_least(results["min_table_clearance"],
                                                               monitor_range), "-"],
        ["least clearance, every monitored pair (m)",
         _at_least(results["least_clearance"], monitor_range), "-"],
        ["collisions (samples in penetration)", str(results["collisions"]), "-"],
        ["cycle B -> bell -> B (s)", f"{results['cycle_time']:.4f}",
         f"bound {2 * results['swing_bound']:.4f}"],
        ["approach A -> B (s)", f"{results['approach_time']:.4f}",
         f"bound {results['approach_bound']:.4f}"],
        ["planning time (s)", f"{results['planning_time']:.2f}", "-"],
        ["peak velocity / limit (simulated, planned)",
         f"{results['max_velocity_ratio']:.4f}, {results['planned_velocity_ratio']:.4f}", "-"],
        ["peak acceleration / limit (simulated, planned)",
         f"{results['max_acceleration_ratio']:.4f}, "
         f"{results['planned_acceleration_ratio']:.4f}", "-"],
    ]
    times = ", ".join(f"{t:.2f}" for t in results["strike_times"])
    lines = [
        f"Lab 5 - ring the bell around the obstacle (route: {results['route']})",
        FormatTable(["figure", "this simulation", "seed"], rows),
        f"strike times (s): {times}",
    ]
    if results["collided_pairs"]:
        lines += ["collided pairs (arm part - scene part):",
                  *_collided_pairs(results["collided_pairs"])]
    if results["events"]:
        lines += ["events:", *(f"  {event['time']:.3f} s  {event['kind']}: {event['detail']}"
                              for event in results["events"])]
    return "\n".join(lines)


def _Visuals(results, scenario):
    # (matplotlib is imported only when plots or a view are asked for)
    from anno_drake.viz.lab_visuals import Lab5Visuals

    return Lab5Visuals(results, scenario)


def main(argv=None) -> int:
    parser = MakeLabArgumentParser(__doc__, roles=("bell_ringer",), duration=True,
                                   exports=True)
    args = parser.parse_args(argv)
    scenario = LoadScenario(parser, args, LoadLab5Scenario)
    if isinstance(scenario, int):
        return scenario
    session = LabSession(args)
    results = session.Run(RunLab5, scenario, role_arguments={"bell_ringer": "ringer"})
    if results is None:
        return session.status
    status = session.Finish(results, Report(results), {key: results[key] for key in JSON_KEYS},
                            lambda: _Visuals(results, scenario))
    # A run that collided or was stopped is written whole, and then said so by its status.
    return status or RunStatus(results)


if __name__ == "__main__":
    sys.exit(RunScript(main))
