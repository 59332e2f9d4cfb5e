# Every field of the Lab 5 scenario at a value other than its default (tests/test_scenario_files.py
# checks that it is so), run for a second. The one exception is simulator_config.start_time,
# which must be 0: every lab's motion is timed from t = 0.
start_pose: [0.2289, 0.0, 0.44, 1.57, 0.0, 0.1]
waypoint_b: [0.20, 0.20, 0.07]
bell:
  center: [0.32, -0.12, 0.10]
  radius: 0.012
obstacle:
  center: [0.27, 0.04, 0.09]
  radius: 0.025
  height: 0.18
tool_rpy_at_b: [1.57, 0.0, 0.2]
tool_rpy_at_bell: [1.57, 0.0, -0.2]
free_tool_yaw: false
strike_tolerance: 0.004
clearance_margin: 0.008
duration: 1.0
limits:
  velocity: [0.75, 0.65, 0.75, 0.9, 0.9, 0.9]
  acceleration: [0.33, 0.25, 0.33, 0.4, 0.4, 0.4]
monitor_period: 0.005
realism:
  profile: every_field
  servo: pid
  control_rate: 500.0
  command_rate: 250.0
  command_jitter: 0.001
  command_delay_steps: 2
  pid:
    kp: [150.0, 150.0, 150.0, 120.0, 120.0, 120.0]
    ki: [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]
    kd: [1.5, 1.5, 1.5, 1.2, 1.2, 1.2]
    integral_clamp: [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]
  encoder_resolution: 0.0005
  position_noise: 0.0001
  velocity_noise: 0.005
  payload_mass: 0.1
  mass_scale: 1.1
  viscous_friction: [0.01, 0.01, 0.01, 0.005, 0.005, 0.005]
  coulomb_friction: [0.05, 0.05, 0.05, 0.0, 0.0, 0.0]
  coulomb_velocity: 0.1
  seed: 9
  faults:
    - {kind: push, time: 0.5, duration: 0.01, joint: 1, link: link6, force: [0.1, 0.0, 0.0],
       torque: [0.0, 0.0, 0.0], hold: last}
plant_config:
  time_step: 0.001
  use_sampled_output_ports: true
  penetration_allowance: 0.002
  stiction_tolerance: 0.0002
  contact_model: point
  discrete_contact_approximation: lagged
  sap_near_rigid_threshold: 0.5
  contact_surface_representation: triangle
  adjacent_bodies_collision_filters: false
simulator_config:
  integration_scheme: runge_kutta2
  max_step_size: 0.05
  accuracy: 0.001
  use_error_control: false
  start_time: 0.0
  target_realtime_rate: 1000.0
  publish_every_time_step: true
