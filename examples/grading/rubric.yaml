# An example rubric: Labs 1, 2, 3 and a short Lab 5, quick to run (docs/grading.md).
#
#   anno-drake grade examples/grading/submissions --rubric examples/grading/rubric.yaml \
#       --out results/grading
#
# Lab 5 is shortened to 20 s of simulated time (two strikes at most: the first is due at
# 8.19 s, the next a cycle of 7.51 s later), so that grading a submission takes a minute or
# two rather than ten. Labs 1 to 3 run as they are. Figures are keys of each lab's JSON (its
# --help lists them); `*` is every item of a list, and the largest of them is scored.
name: Anno labs, example rubric
labs: [lab1, lab2, lab3, lab5]
# More cases, in a file the instructor keeps to themselves; this one is a public example.
hidden: hidden_cases_example/hidden_cases.yaml
cases:
  - name: "Lab 1: forward and inverse kinematics"
    lab: lab1
    figures:
      # The arm settles on its commands to about 1e-15 m (FK) and 1e-11 m (IK); an IK off by
      # more than a micrometre has a mistake in it, not rounding.
      - {figure: "fk.*.position_error", at_most: 1.0e-6, points: 2}
      - {figure: "ik.*.position_error", at_most: 1.0e-6, points: 2}
      - {figure: "ik.*.orientation_error", at_most: 1.0e-6, points: 1}
  - name: "Lab 2: the straight line"
    lab: lab2
    figures:
      # The built-in closed loop stops 2.4e-11 m from the target; an open-loop controller
      # (qdot = J^-1 v, no feedback on the pose) drifts, the seed's by 4.0e-6 m. A threshold of
      # 1e-6 m lies between the two, by more than a factor of 4 from the open loop's figure and
      # by five orders of magnitude from the closed loop's: it asks for feedback.
      - {figure: stop_error, at_most: 1.0e-6, points: 2}
      # Staying on the line: all the points up to 10 um off it, none at 1 mm, linear between.
      - {figure: max_path_deviation, full_at: 1.0e-5, zero_at: 1.0e-3, points: 2}
      - {figure: safety_stopped, at_most: 0, points: 1}
  - name: "Lab 3: the quintic trajectory"
    lab: lab3
    figures:
      - {figure: "waypoints.*.error", at_most: 1.0e-4, points: 2}
      - {figure: max_velocity_ratio, at_most: 1.0, points: 1}
      - {figure: max_acceleration_ratio, at_most: 1.0, points: 1}
  - name: "Lab 5: the bell, 20 s"
    lab: lab5
    scenario_text: "{duration: 20}"
    figures:
      # Two strikes fit in 20 s under the course's limits; one earns half.
      - {figure: strikes, full_at: 2, zero_at: 0, points: 4}
      - {figure: collisions, at_most: 0, points: 1}
      - {figure: min_clearance, at_least: 0.01, points: 1}
