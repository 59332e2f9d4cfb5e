# A submission that replaces no role: every lab runs its built-in IK, controller, trajectory
# and bell ringer, and so earns full marks on the example rubric.
student: Built-ins
roles: {}
