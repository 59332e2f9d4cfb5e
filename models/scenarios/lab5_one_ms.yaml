# Lab 5 at the other labs' plant step, 1 ms instead of 2 ms: the same strikes, clearance and
# peak ratios (the plan is stretched to whole steps either way), at twice the cost.
plant_config:
  time_step: 0.001
