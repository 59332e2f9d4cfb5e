"""Lab 5 scenes shared by several tests (YAML text for `LoadLab5Scenario(data=...)`)."""

# B, the bell and an obstacle elsewhere in reach, the obstacle on the straight line between B
# and the bell.
OBSTACLE_BETWEEN = """
waypoint_b: [0.20, 0.20, 0.07]
bell:
  center: [0.32, -0.12, 0.10]
obstacle:
  center: [0.26, 0.04, 0.09]
  radius: 0.025
  height: 0.18
"""
