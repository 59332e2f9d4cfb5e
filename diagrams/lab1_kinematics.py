#!/usr/bin/env python3
"""Lab 1: forward and inverse kinematics of the Anno arm under position control.

For each of the course's three FK groups the arm is commanded to the joint positions; for each of
the three IK targets the ee pose goes through the IK system (closed form, nearest branch) to the
arm. The arm starts at home, settles under its joint servos, and the ee pose is read from the
simulated plant. The table compares it with the computed pose and the seed's figures (the
original report's; docs/lab1-kinematics.md has the lab, docs/original-reports.md the report).

JSON (--json FILE):
  {"fk": [{"q", "computed", "simulated", "position_error", "orientation_error"}, ...],
   "ik": [{"target", "q", "solutions", "simulated", "position_error", "orientation_error"}, ...],
   "realism", "seed"}
poses as [x, y, z, roll, pitch, yaw], errors in m and rad (orientation: angle of R_a^T R_b);
"realism" names the realism profile (--realism) and "seed" its seed (--seed).

Viewing: --meshcat and --record FILE.html show the six motions one after another, with the
targets marked and the ee's trail; --plots DIR writes lab1_joints.png (q, qdot, qddot against
the limits), lab1_ee_path.png (the ee paths in 3-D with the targets) and lab1_errors.png (the
distance to each target over time).
"""

import sys

from anno_drake.arm.scenario import MIN_STEPS, LoadLabScenario
from anno_drake.cli import (
    CheckCoversSteps,
    LabSession,
    LoadScenario,
    MakeLabArgumentParser,
    MaxDuration,
    RunScript,
    TimeArgument,
)
from anno_drake.labs.lab1_kinematics import (
    DEFAULT_SETTLE_TIME,
    SEED_FK_POSITION_ERRORS,
    SEED_IK_POSITION_ERRORS,
    SEED_MAX_ORIENTATION_ERROR,
    RunLab1,
)
from anno_drake.viz.table import FormatTable

TRACE_PERIOD = 0.005


def _vector(values, digits: int = 4) -> str:
    return "[" + ", ".join(f"{value:.{digits}f}" for value in values) + "]"


def Report(results: dict) -> str:
    """The Lab 1 tables as text."""
    fk_rows = [
        [str(index + 1), _vector(entry["q"], 3), _vector(entry["computed"][:3], 6),
         _vector(entry["simulated"][:3], 6), f"{entry['position_error']:.1e}",
         f"{entry['orientation_error']:.1e}", f"{seed:.1e}"]
        for index, (entry, seed) in enumerate(zip(results["fk"], SEED_FK_POSITION_ERRORS))
    ]
    ik_rows = [
        [str(index + 1), _vector(entry["target"], 4), _vector(entry["q"], 4),
         str(len(entry["solutions"])), _vector(entry["simulated"][:3], 6),
         f"{entry['position_error']:.1e}", f"{entry['orientation_error']:.1e}", f"{seed:.1e}"]
        for index, (entry, seed) in enumerate(zip(results["ik"], SEED_IK_POSITION_ERRORS))
    ]
    return "\n".join([
        "Lab 1 - forward kinematics (commanded q, ee read from the simulated plant)",
        FormatTable(["#", "q (rad)", "computed ee (m)", "simulated ee (m)", "pos err (m)",
                     "rot err (rad)", "seed pos err (m)"], fk_rows),
        "",
        "Lab 1 - inverse kinematics (commanded ee pose through IK)",
        FormatTable(["#", "target pose", "IK q (rad)", "branches", "simulated ee (m)",
                     "pos err (m)", "rot err (rad)", "seed pos err (m)"], ik_rows),
        f"(seed's largest orientation error: {SEED_MAX_ORIENTATION_ERROR:.1e} rad)",
    ])


def _Visuals(results, trace):
    # (matplotlib is imported only when plots or a view are asked for)
    from anno_drake.viz.lab_visuals import Lab1Visuals

    return Lab1Visuals(results, trace)


def main(argv=None) -> int:
    parser = MakeLabArgumentParser(__doc__, roles=("ik",))
    parser.add_argument("--settle-time", type=TimeArgument(0.0, MaxDuration()),
                        default=DEFAULT_SETTLE_TIME, metavar="S",
                        help="simulated seconds each command is held (default %(default)s; "
                             f"at most {MaxDuration():g}, at least {MIN_STEPS} plant steps)")
    args = parser.parse_args(argv)
    scenario = LoadScenario(parser, args, LoadLabScenario)
    if isinstance(scenario, int):
        return scenario
    CheckCoversSteps(parser, "--settle-time", args.settle_time,
                     scenario.plant_config.time_step)
    # Lab 1 logs nothing itself: the session samples the arm every 5 ms for plots and views.
    session = LabSession(args, trace_period=TRACE_PERIOD)
    results = session.Run(RunLab1, settle_time=args.settle_time, scenario=scenario)
    if results is None:
        return session.status
    return session.Finish(results, Report(results), results,
                          lambda: _Visuals(results, session.trace))


if __name__ == "__main__":
    sys.exit(RunScript(main))
