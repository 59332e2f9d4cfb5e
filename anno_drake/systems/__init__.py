"""LeafSystems the labs wire around the arm: the IK system, the Jacobian velocity controller,
the Cartesian reference source, and the quintic trajectory maths with its source. They build
on `anno_drake.arm` only."""
