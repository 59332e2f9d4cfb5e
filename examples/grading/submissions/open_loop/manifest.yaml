# The original report's Lab 2 method as a submission: qdot = J^-1 v, open loop, on its own DH
# Jacobian (examples/seed_open_loop_controller.py). Every other role is the built-in. It stops
# 4.0e-6 m from Lab 2's target and so loses the stop-error points of the example rubric.
student: Open loop (the seed's method)
roles:
  controller: ../../../seed_open_loop_controller.py:SeedController
