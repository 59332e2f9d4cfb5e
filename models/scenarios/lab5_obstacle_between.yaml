# Lab 5 with the obstacle on the straight line from B to the bell: the planner must go around
# it (over or beside). Only the fields that differ from the default scene are given; see
# `diagrams/lab5_bell.py --print-scenario` for all of them. Units: m, rad, s.
waypoint_b: [0.20, 0.20, 0.07]
bell:
  center: [0.32, -0.12, 0.10]
obstacle:                    # an upright cylinder standing on the table
  center: [0.27, 0.04, 0.09]   # its centre: z is half the height
  radius: 0.025
  height: 0.18
