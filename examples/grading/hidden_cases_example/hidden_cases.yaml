# An example of the cases an instructor keeps out of the students' sight: the rubric names this
# file (`hidden:`), and a real one is kept beside the grader, not handed out. Same fields as the
# rubric's cases; visibility defaults to after_published here (Gradescope shows the test once
# the grades are published). Paths are relative to this file.
cases:
  - name: "Lab 5: the bell around an obstacle in the way, 20 s"
    lab: lab5
    scenario: ../../../models/scenarios/lab5_obstacle_between.yaml
    scenario_text: "{duration: 20}"
    figures:
      - {figure: strikes, full_at: 2, zero_at: 0, points: 2}
      - {figure: collisions, at_most: 0, points: 1}
