# The arm as the course's Gazebo moved it. The vendor's ROS stack gives every joint a position
# interface with no PID gains, so Gazebo set each joint to its commanded position at every
# step of its 300 Hz control loop; the labs' velocity commands reached it over a topic and
# were integrated into those positions. Here: the command stream at 100 Hz with up to 2 ms of
# timing jitter either way (the topic's rate and timing are assumptions: the course's scripts
# do not fix them), read by the 300 Hz loop, integrated into the position reference, which the
# ideal servo follows exactly.
profile: course
servo: computed_torque
control_rate: 300.0
command_rate: 100.0
command_jitter: 0.002
