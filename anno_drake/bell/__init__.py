"""Lab 5, the bell task, below the lab that wires it: the scenario (its fields, loading and
checks), the scene, the strike bound, the time-optimal planner, the ringer state machine and
its planned command, and the collision monitor. They build on `anno_drake.arm`."""
