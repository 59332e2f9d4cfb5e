#!/usr/bin/env python3
"""Jog the simulated arm from a Meshcat page, as the course's students did in RViz.

The page (its URL is printed) shows the arm and, in its controls panel, six joint sliders
spanning the joint limits, six ee pose sliders (x, y, z in m; roll, pitch, yaw in rad, with
R = Rz(yaw) Ry(pitch) Rx(roll)) and a mode slider: 0 moves the arm by its joints, 1 by the ee
pose through the closed-form IK, on the branch nearest to where the arm is. The sliders of the
other mode follow the arm; the lines under them show the ee pose, the IK branch, the joint
nearest its limit, and whether the pose asked for can be reached. An unreachable pose leaves
the arm where it is (the page says why, its marker turns red, and the reason is printed).

Runs until Ctrl-C or the page's 'Stop teleop' button (Escape), or for --duration seconds.
"""

import sys

from anno_drake.cli import RunScript
from anno_drake.viz.teleop import main as TeleopMain


def main(argv=None) -> int:
    return TeleopMain(argv)


if __name__ == "__main__":
    sys.exit(RunScript(main))
