"""LeafSystems the labs wire around the arm and the maths they run: the IK system, the Jacobian
velocity controller, the Cartesian references and their source, and the quintic trajectory
maths with its source. They build on `anno_drake.arm` only."""
