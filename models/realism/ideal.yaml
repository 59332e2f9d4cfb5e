# The ideal arm, the labs' default: computed-torque servos on the exact model, the command read
# at every plant step, exact sensing. Every other field keeps its default.
profile: ideal
