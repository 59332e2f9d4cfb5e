# Lab 1 under every realism profile of models/realism/ (5 cases, about half a minute each on
# one core): how far the kinematics figures move from the ideal arm's.
lab: lab1
realism: [ideal, course, servo, servo_stiff, noisy]
