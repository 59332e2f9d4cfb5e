# The vendor's PID servos (servo.yaml) with imperfect sensing and a late, slow command: the
# measured positions rounded to a 12-bit encoder's step (2 pi / 4096 rad) with Gaussian noise
# of 2e-4 rad on them and 0.01 rad/s on the velocities, the command arriving at 100 Hz and
# three plant steps late.
profile: noisy
servo: pid
pid:
  kp: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
  ki: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  kd: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  integral_clamp: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
encoder_resolution: 0.0015339807878856412
position_noise: 0.0002
velocity_noise: 0.01
command_rate: 100.0
command_delay_steps: 3
