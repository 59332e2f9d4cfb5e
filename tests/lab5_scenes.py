"""Lab 5 scenes shared by several tests (YAML text for `LoadLab5Scenario(data=...)`)."""

from anno_drake.bell.scenario import SCENARIOS_DIR

# B, the bell and an obstacle elsewhere in reach, the obstacle on the straight line between B
# and the bell: the shipped scenario file, so that the tests and users run the same scene.
OBSTACLE_BETWEEN = (SCENARIOS_DIR / "lab5_obstacle_between.yaml").read_text()
