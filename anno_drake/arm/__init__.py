"""The arm: its kinematics (numpy FK, IK and Jacobian), its joint limits, the station that adds
it to a Drake builder (plant, SceneGraph, joint servos, command interfaces) and its sensors.
The bottom layer: it imports nothing else from the package."""
