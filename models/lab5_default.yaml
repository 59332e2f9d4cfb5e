# Lab 5, SPEC.md section 2: ring the bell around the bottle. Units: m, rad, s.
# Load with anno_drake.bell.scenario.LoadLab5Scenario; any field left out keeps this default. The
# loader refuses a B or bell where the arm, standing there, is closer than clearance_margin to
# the obstacle, the table or its own base (0.30 x 0.30 x 0.13 about the origin).
start_pose: [0.2289, 0.0, 0.454, 1.57, 0.0, 0.0]   # A: home, tool down
waypoint_b: [0.26, 0.15, 0.08]                     # B (the seed's z = 0.008 is a typo)
bell:
  center: [0.28, -0.24, 0.08]
  radius: 0.015
obstacle:                                          # upright cylinder on the table
  center: [0.27, 0.0, 0.11]
  radius: 0.03
  height: 0.22
tool_rpy_at_b: [1.57, 0.0, 0.0]                    # tool pointing down
tool_rpy_at_bell: [1.57, 0.0, 0.0]
free_tool_yaw: true                                # only the tool axis is prescribed
strike_tolerance: 0.005                            # at most 0.02, under half of |B - bell|
clearance_margin: 0.010
duration: 100.0                                    # at most 3600
limits:                                            # the course motion limits
  velocity: [0.7854, 0.6981, 0.7854, 0.9599, 0.9599, 0.9599]
  acceleration: [0.3491, 0.2618, 0.3491, 0.4363, 0.4363, 0.4363]
