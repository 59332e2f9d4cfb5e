# The lab-5 scene of SPEC.md section 2, around the arm's base frame (= world frame).
directives:
- add_model:
    name: table
    file: package://anno_drake/table.sdf
- add_weld:
    parent: world
    child: table::top
- add_model:
    name: bottle
    file: package://anno_drake/bottle.sdf
- add_weld:
    parent: world
    child: bottle::body
    X_PC:
      translation: [0.27, 0.0, 0.11]
- add_model:
    name: bell
    file: package://anno_drake/bell.sdf
- add_weld:
    parent: world
    child: bell::body
    X_PC:
      translation: [0.28, -0.24, 0.08]
- add_model:
    name: waypoint_b
    file: package://anno_drake/marker.sdf
- add_weld:
    parent: world
    child: waypoint_b::body
    X_PC:
      translation: [0.26, 0.15, 0.08]
