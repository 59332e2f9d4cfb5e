# Joint servos as on hardware: a PID per joint on effort, gravity acting, no model
# feed-forward. The gains are those the vendor's controller configuration lists for its
# trajectory controller: p 100 N m/rad, i 1 N m/(rad s) with the integral term clamped to
# 1 N m, d 1 N m s/rad, on every joint.
profile: servo
servo: pid
pid:
  kp: [100.0, 100.0, 100.0, 100.0, 100.0, 100.0]
  ki: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  kd: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
  integral_clamp: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
