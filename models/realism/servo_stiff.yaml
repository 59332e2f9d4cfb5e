# A stiffer PID than the vendor's (servo.yaml), chosen here, not the vendor's. With p 100 the
# shoulder and elbow sag by centiradians under gravity and a 1 N m integral clamp cannot take
# the load out. These gains make each heavy joint (1 to 3) a loop of 20 to 40 Hz on its link
# inertia (damping ratio 0.6 to 1.2), with an integral term clamped at 10 N m (above the
# shoulder's gravity load, within its 30 N m limit) that takes the sag out with a time constant
# kp / ki of 0.5 s; the wrist joints (4 to 6, 10 N m) get a tenth of the heavy joints' gains,
# in proportion to their lighter load.
profile: servo_stiff
servo: pid
pid:
  kp: [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0]
  ki: [4000.0, 4000.0, 4000.0, 400.0, 400.0, 400.0]
  kd: [20.0, 20.0, 20.0, 2.0, 2.0, 2.0]
  integral_clamp: [10.0, 10.0, 10.0, 3.0, 3.0, 3.0]
